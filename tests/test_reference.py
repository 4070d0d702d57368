"""The NumPy reference against the kernels, phase by phase, on the same input.

A small simulation is run for a while so every phase has something to do; then each stage kernel of
`space_ti.bench_phases` runs once, and the reference phase runs on a copy of the state taken just before.
Integers must agree exactly, floats to float32 rounding. The stage kernels are the bench's, so the last
test also checks that running them in order is exactly the fused tick.
"""

import numpy as np
import pytest

from space_ti import reference as R
from space_ti.config import SimConfig
from space_ti.maps import procedural_map
from space_ti.scenes import Scene


@pytest.fixture(scope="module")
def phases():
    from space_ti import bench_phases

    return bench_phases


def make_sim(method="space", robots=40, seed=3, warm=25):
    from space_ti.simulation import Simulation

    plan = procedural_map(seed=2, width=12.0, height=9.0, rooms=4)
    sim = Simulation(Scene(plan, method, robots), SimConfig(), seed=seed, stop_at_target=False)
    sim.step(warm)
    return sim


def fields_at(sim, t):
    """A reference copy of the simulation with its fields read at tick t."""
    st = sim.state
    now = st.tick.to_numpy()
    st.tick.from_numpy(np.full_like(now, t))
    ref = R.from_simulation(sim)
    st.tick.from_numpy(now)
    return ref


def check_sense(sim, ref, t):
    np.testing.assert_array_equal(sim.known_map().reshape(-1), ref.known)
    assert int(sim.state.covered.to_numpy()[0]) == ref.covered
    for got, cells in zip(sim.visible_cells(), ref.visible, strict=True):
        np.testing.assert_array_equal(got, np.sort(cells))


def check_deposit(sim, ref, t):
    now = fields_at(sim, t)  # the kernel's fields as read at tick t
    np.testing.assert_allclose(now.phi, ref.phi, rtol=1e-5)
    np.testing.assert_allclose(now.rho, ref.rho, rtol=1e-5)


def check_fields(sim, ref, t):
    np.testing.assert_array_equal(sim.state.dist.to_numpy()[0, : ref.known.size], ref.dist)


def check_guidance(sim, ref, t):
    np.testing.assert_allclose(sim.state.guide.to_numpy()[0, : ref.robots], ref.guide, rtol=1e-5, atol=1e-6)


def check_react(sim, ref, t):
    np.testing.assert_allclose(sim.state.cmd.to_numpy()[0, : ref.robots], ref.cmd, rtol=1e-4, atol=1e-5)


def check_drive(sim, ref, t):
    np.testing.assert_allclose(sim.positions(), ref.pos, atol=1e-5)
    np.testing.assert_allclose(sim.headings(), ref.theta, atol=1e-5)


def check_collide(sim, ref, t):
    np.testing.assert_allclose(sim.positions(), ref.pos, atol=1e-5)


def check_measure(sim, ref, t):
    st, m = sim.state, ref.measured
    assert sim.tick_of() == t
    assert st.contact_curve.to_numpy()[0, t] == m["contacts"]
    assert st.wall_curve.to_numpy()[0, t] == m["wall_contacts"]
    assert st.cover_curve.to_numpy()[0, t] == m["covered"]
    assert st.path_curve.to_numpy()[0, t] == pytest.approx(m["path"], rel=1e-5)


CHECKS = {"sense": check_sense, "deposit": check_deposit, "fields": check_fields, "guidance": check_guidance,
          "react": check_react, "drive": check_drive, "collide": check_collide, "measure": check_measure}


def tick_against_reference(phases, sim):
    """One tick, each phase's kernel against the reference phase on a copy of the state taken just before."""
    t = sim.tick_of() + 1
    deposited = False
    for name in phases.STAGES:
        # The fields stand at tick t - 1 until this tick's deposit, at tick t after it.
        ref = fields_at(sim, t if deposited else t - 1)
        ref.tick = t
        phases.KERNELS[name](sim.state, sim.method)
        R.PHASES[name](ref)
        CHECKS[name](sim, ref, t)
        deposited = deposited or name == "deposit"


@pytest.mark.parametrize("method", ["space", "frontier"])  # frontier: a method that keeps D_f alone
def test_every_phase_matches_the_reference(phases, method):
    """Each phase of the tick table, kernel against reference, on a copy of the kernel's state taken just
    before it; the three ticks include one that rebuilds D_f."""
    sim = make_sim(method, warm=8)
    period = sim.config.field_period_ticks
    assert any((sim.tick_of() + k) % period == 0 for k in (1, 2, 3))
    for _ in range(3):
        tick_against_reference(phases, sim)


def test_a_tick_after_poses_set_between_ticks_matches_the_reference(phases):
    """`set_poses` moves robots across the spatial hash's buckets, and the phases before `collide` query the
    hash: they must find the robots where they were put. Reversed ids put every robot on another's spot, so a
    query of the hash as it was would read the wrong robots."""
    sim = make_sim(warm=8)
    sim.set_poses(sim.positions()[::-1].copy(), sim.headings()[::-1].copy())
    tick_against_reference(phases, sim)


def test_collisions_in_a_crowd_match_the_reference(phases):
    """The phase test above rarely meets an overlap; here the start lattice is squeezed to 70 % around
    its centre, so dozens of pairs overlap and the solver's visiting order matters."""
    sim = make_sim(warm=0)
    st = sim.state
    pos = sim.positions().astype(np.float64)
    centre = pos.mean(axis=0)
    sim.set_poses((centre + 0.7 * (pos - centre)).astype(np.float32), sim.headings())
    ref = R.from_simulation(sim)
    d = np.linalg.norm(ref.pos[None].astype(np.float64) - ref.pos[:, None], axis=-1)
    assert np.triu(d < 2 * ref.radius, k=1).sum() > 50
    phases.KERNELS["collide"](st, sim.method)
    R.resolve_collisions(ref)
    np.testing.assert_allclose(sim.positions(), ref.pos, atol=1e-5)


def test_stage_kernels_in_order_are_the_fused_tick(phases):
    fused, staged = make_sim(warm=9), make_sim(warm=9)
    fused.step(3)
    st = staged.state
    for _ in range(3):
        for name in phases.STAGES:
            phases.KERNELS[name](st, staged.method)
    for name in ("pos", "theta", "vel", "known", "phi_v", "rho_v", "dist", "contact_curve", "path_curve"):
        np.testing.assert_array_equal(getattr(st, name).to_numpy(), getattr(fused.state, name).to_numpy(), err_msg=name)


def test_reference_ticks_are_the_fused_tick_and_keep_its_invariants():
    """A whole reference tick from the kernel's state is the fused tick to float32 rounding. Over a dozen
    more ticks (where the two drift apart in summation order) coverage grows and counts exactly the known
    reachable cells, and the solver leaves no overlap beyond the configured tolerance."""
    sim = make_sim(warm=0)
    ref = R.from_simulation(sim)
    sim.step(1)
    m = R.tick(ref)
    st, t = sim.state, sim.tick_of()
    np.testing.assert_allclose(sim.positions(), ref.pos, atol=1e-5)
    assert (st.contact_curve.to_numpy()[0, t], st.cover_curve.to_numpy()[0, t]) == (m["contacts"], m["covered"])
    first = ref.covered
    tol = sim.config.overlap_tolerance
    for _ in range(12):
        before = ref.covered
        m = R.tick(ref)
        assert m["covered"] >= before
        assert m["covered"] == int(((ref.known != R.UNKNOWN) & (ref.reach == 1)).sum())
        d = np.linalg.norm(ref.pos[None] - ref.pos[:, None], axis=-1) + np.eye(ref.robots)
        assert d.min() >= 2 * ref.radius - tol - 1e-6
    assert m["covered"] > first
    assert np.isfinite(ref.pos).all()
