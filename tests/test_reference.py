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


def test_every_phase_matches_the_reference(phases):
    sim = make_sim()
    st = sim.state
    n = st.robot_count
    for _ in range(3):  # a few ticks, each phase checked on the kernel's own input
        t = sim.tick_of() + 1

        ref = R.from_simulation(sim)
        phases.sensing(st)
        visible = R.sense(ref)
        np.testing.assert_array_equal(sim.known_map().reshape(-1), ref.known)
        assert int(st.covered.to_numpy()[0]) == ref.covered
        for got, cells in zip(sim.visible_cells(), visible, strict=True):
            np.testing.assert_array_equal(got, np.sort(cells))

        phases.deposit(st)
        R.deposit_and_evaporate(ref, visible)
        st.tick.from_numpy(np.array([t], np.int32))  # the fields as read at tick t
        np.testing.assert_allclose(sim.explore_field().reshape(-1), ref.phi, rtol=1e-5)
        np.testing.assert_allclose(sim.density_field().reshape(-1), ref.rho, rtol=1e-5)
        st.tick.from_numpy(np.array([t - 1], np.int32))

        phases.bfs(st)
        np.testing.assert_array_equal(st.dist.to_numpy()[0, : ref.known.size], R.frontier_distance(ref.known, ref.cspace, ref.width))

        st.tick.from_numpy(np.array([t], np.int32))  # the copy reads fields at tick t
        ref = R.from_simulation(sim)
        st.tick.from_numpy(np.array([t - 1], np.int32))
        phases.control(st, sim.method)
        ref.guide = R.guidance(ref)
        np.testing.assert_allclose(st.guide.to_numpy()[0, :n], ref.guide, rtol=1e-5, atol=1e-6)
        ref.guide = st.guide.to_numpy()[0, :n]
        ref.cmd = R.reactive(ref)
        np.testing.assert_allclose(st.cmd.to_numpy()[0, :n], ref.cmd, rtol=1e-4, atol=1e-5)
        ref.cmd = st.cmd.to_numpy()[0, :n]
        R.drive(ref)
        np.testing.assert_allclose(st.pos.to_numpy()[0, :n], ref.pos, atol=1e-5)
        np.testing.assert_allclose(st.theta.to_numpy()[0, :n], ref.theta, atol=1e-5)

        ref = R.from_simulation(sim)
        phases.neighbours(st)
        phases.collisions(st)
        R.resolve_collisions(ref)
        np.testing.assert_allclose(st.pos.to_numpy()[0, :n], ref.pos, atol=1e-5)

        phases.neighbours(st)
        phases.metrics(st)
        ref = R.from_simulation(sim)
        m = R.measure(ref)
        assert st.contact_curve.to_numpy()[0, t] == m["contacts"]
        assert st.wall_curve.to_numpy()[0, t] == m["wall_contacts"]
        assert st.cover_curve.to_numpy()[0, t] == m["covered"]
        assert st.path_curve.to_numpy()[0, t] == pytest.approx(m["path"], rel=1e-5)
        assert sim.tick_of() == t


def test_collisions_in_a_crowd_match_the_reference(phases):
    """The phase test above rarely meets an overlap; here the start lattice is squeezed to 70 % around
    its centre, so dozens of pairs overlap and the solver's visiting order matters."""
    sim = make_sim(warm=0)
    st = sim.state
    pos = sim.positions().astype(np.float64)
    centre = pos.mean(axis=0)
    sim.set_poses((centre + 0.7 * (pos - centre)).astype(np.float32), sim.headings())
    phases.neighbours(st)
    ref = R.from_simulation(sim)
    d = np.linalg.norm(ref.pos[None].astype(np.float64) - ref.pos[:, None], axis=-1)
    assert np.triu(d < 2 * ref.radius, k=1).sum() > 50
    phases.collisions(st)
    R.resolve_collisions(ref)
    np.testing.assert_allclose(sim.positions(), ref.pos, atol=1e-5)


def test_stage_kernels_in_order_are_the_fused_tick(phases):
    fused, staged = make_sim(warm=9), make_sim(warm=9)
    fused.step(3)
    st = staged.state
    for _ in range(3):
        t = staged.tick_of() + 1
        phases.sensing(st)
        phases.deposit(st)
        if t % staged.config.field_period_ticks == 0:
            phases.bfs(st)
            phases.fields(st, staged.method)
        phases.control(st, staged.method)
        phases.neighbours(st)
        phases.collisions(st)
        phases.neighbours(st)
        phases.metrics(st)
    for name in ("pos", "theta", "vel", "known", "phi_v", "rho_v", "dist", "contact_curve", "path_curve"):
        np.testing.assert_array_equal(getattr(st, name).to_numpy(), getattr(fused.state, name).to_numpy(), err_msg=name)


def test_reference_tick_runs_and_covers():
    ref = R.from_simulation(make_sim(warm=0))
    first = ref.covered
    for _ in range(12):
        m = R.tick(ref)
    assert m["covered"] > first
    assert np.isfinite(ref.pos).all()
    d = np.linalg.norm(ref.pos[None] - ref.pos[:, None], axis=-1) + np.eye(ref.robots)
    assert d.min() > 2 * ref.radius - 0.01
