"""The core run: a procedural building is explored to the target, reproducibly, through the API and CLI."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from space_ti import SimConfig
from space_ti.errors import SpaceError
from space_ti.scenes import Scene, make_plan
from space_ti.simulation import Simulation

ROBOTS = 32


@pytest.fixture(scope="module")
def plan():
    return make_plan()


def test_space_covers_the_procedural_building(plan):
    sim = Simulation(Scene(plan, "space", ROBOTS), SimConfig(), seed=1)
    sim.run()
    m = sim.metrics()
    assert not m["censored"]
    assert m["coverage"] >= 0.95
    assert m["coverage_curve"][m["t_cov"]] >= 0.95 > m["coverage_curve"][m["t_cov"] - 1]
    assert np.all(np.diff(m["coverage_curve"]) >= 0)
    # Derived from the curves as documented: no robot drives faster than the wheel-speed bound, and the
    # path is per square metre of the area covered at T_cov.
    cfg = sim.config
    assert 0 < m["path_length"] <= ROBOTS * cfg.wheel_speed * cfg.tick * m["ticks"]
    covered = m["coverage"] * sim.layout.reach_cells * plan.cell ** 2
    assert m["path_per_area"] == pytest.approx(m["path_length"] / covered, rel=1e-6)
    counted = ROBOTS * (m["t_cov"] - cfg.startup_ticks)
    assert m["contact_rate"] == pytest.approx(100 * m["contacts"] / counted, rel=1e-12)
    assert sim.tick_of() == m["t_cov"], "an environment stops at its own T_cov"
    sim.close()


def test_same_seed_same_run_other_seed_other_run(plan):
    def run(seed):
        sim = Simulation(Scene(plan, "space", ROBOTS), SimConfig(max_time=40.0), seed=seed, record=True)
        sim.run()
        out = sim.metrics(), sim.trajectory()
        sim.close()
        return out

    (m1, t1), (m2, t2), (m3, t3) = run(5), run(5), run(6)
    assert m1 == m2
    assert np.array_equal(t1, t2)
    assert t1.shape == (401, ROBOTS, 3)
    assert not np.array_equal(t1, t3)


def test_scenes_of_one_capacity_class_share_a_state_and_nothing_leaks_between_them():
    """A state pooled from a larger map and swarm of the same class runs a smaller scene exactly as a fresh
    state does: the tick reads the scene's sizes, not the capacities, and nothing of the last scene remains."""
    from space_ti.maps import procedural_map
    from space_ti.capacity import state_key

    config = SimConfig(max_time=30.0)
    small, large = procedural_map(3, width=10.0, height=9.0, rooms=4), procedural_map(4, width=12.0, height=9.0,
                                                                                   rooms=5)
    assert small.occ.shape != large.occ.shape
    assert state_key(2, 5, small.occ.shape, config, "space") == state_key(2, 9, large.occ.shape, config, "space")

    def run(p):
        n = 5 if p is small else 9
        sim = Simulation(Scene(p, "space", n), config, seeds=[1, 2], record=True)
        sim.run()
        out = sim.state, json.dumps(sim.all_metrics()), sim.trajectory(1), sim.explore_field(1), sim.known_map(1)
        sim.close()
        return out

    fresh = run(small)
    other = run(large)
    again = run(small)
    assert other[0] is fresh[0] is again[0], "the pool did not hand the state on: nothing was tested"
    assert other[1] != fresh[1]
    assert again[1] == fresh[1]
    for a, b in zip(again[2:], fresh[2:]):
        assert a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("method", ["space", "alloc"])
def test_a_state_made_room_for_a_larger_map_runs_the_scene_as_its_own_does(method):
    """A sweep sizes every state for its largest map (`min_cells`). Allocation keeps fields of its own per
    grid cell, so it is tested beside SPACE."""
    from space_ti.capacity import grid_cells, state_key
    from space_ti.maps import procedural_map

    config = SimConfig(max_time=30.0)
    p = procedural_map(3, width=10.0, height=9.0, rooms=4)
    cells, density_cells = grid_cells(p.occ.shape, config)
    room = (4 * cells, 4 * density_cells)
    assert state_key(2, 6, p.occ.shape, config, method) != state_key(2, 6, p.occ.shape, config, method,
                                                                      min_cells=room)

    def run(**kw):
        sim = Simulation(Scene(p, method, 6), config, seeds=[1, 2], record=True, **kw)
        sim.run()
        out = (sim.state.cells, json.dumps(sim.all_metrics()), sim.trajectory(1), sim.explore_field(1),
               sim.known_map(1), sim.frontier_distance(0), sim.contact_heat(1))
        assert json.dumps(sim.metrics(1)) == json.dumps(sim.all_metrics()[1])
        assert [h.tobytes() for h in sim.contact_heats()] == [sim.contact_heat(b).tobytes() for b in range(2)]
        sim.close()
        return out

    own, roomy = run(), run(min_cells=room)
    assert roomy[0] >= 4 * own[0] > 0
    assert roomy[1] == own[1]
    for a, b in zip(roomy[2:], own[2:]):
        assert a.shape == b.shape and a.tobytes() == b.tobytes()


def test_live_parameter_change_takes_effect(plan):
    cfg = SimConfig(max_time=20.0)
    base = Simulation(Scene(plan, "space", ROBOTS), cfg, seed=2)
    base.step(100)
    ref = base.positions().copy()
    base.close()
    sim = Simulation(Scene(plan, "space", ROBOTS), cfg, seed=2)
    sim.step(50)
    sim.set_params(w_e=0.0, w_rho=0.0, d_n=0.3)
    sim.step(50)
    assert not np.array_equal(sim.positions(), ref)
    assert sim.config.w_e == 0.0
    with pytest.raises(SpaceError, match="cell_size"):
        sim.set_params(cell_size=0.2)
    sim.close()


def test_every_kernel_parameter_reaches_its_column_by_name(plan):
    """Each hot parameter (after set_params, with the method's effective weights) and each kernel constant
    is in the kernels' fields under its own name."""
    from space_ti.config import hot_names, kernel_constant_names
    from space_ti.kernels.state import C, P

    sim = Simulation(Scene(plan, "space", ROBOTS), SimConfig(max_time=20.0), seed=2)
    changed = {name: 0.9 * getattr(sim.config, name) for name in hot_names()}
    sim.set_params(**changed)
    want = {**changed, **sim.method.weights(sim.config)}
    assert P.unpack(sim.state.params.to_numpy()[0]) == pytest.approx(want, rel=1e-6)
    consts = C.unpack(sim.state.consts.to_numpy())
    assert {n: consts[n] for n in kernel_constant_names()} == pytest.approx(
        {n: getattr(sim.config, n) for n in kernel_constant_names()}, rel=1e-6)
    sim.close()


def test_live_decay_change_keeps_the_fields_and_decays_at_the_new_rate(plan):
    sim = Simulation(Scene(plan, "space", ROBOTS), SimConfig(max_time=20.0), seed=2)
    sim.step(40)
    phi, rho = sim.explore_field(), sim.density_field()
    sim.set_params(gamma_e=0.5, gamma_rho=0.9)
    np.testing.assert_allclose(sim.explore_field(), phi, rtol=1e-6)
    np.testing.assert_allclose(sim.density_field(), rho, rtol=1e-6)
    seen = sim.known_map() != 0
    sim.step(1)
    fresh = np.zeros(phi.shape, bool)
    fresh.reshape(-1)[np.concatenate(sim.visible_cells())] = True
    old = seen & ~fresh  # cells with no deposit this tick: only the new decay acts on them
    assert old.sum() > 100
    np.testing.assert_allclose(sim.explore_field()[old], 0.5 * phi[old], rtol=1e-5)
    sim.close()


def test_fields_have_the_paper_meaning(plan):
    sim = Simulation(Scene(plan, "space", ROBOTS), SimConfig(), seed=3)
    sim.step(30)
    known = sim.known_map()
    phi, rho, dist = sim.explore_field(), sim.density_field(), sim.frontier_distance()
    assert (phi >= 0).all() and (rho >= 0).all()
    assert phi[known == 0].max() == 0, "only sensed cells carry explore pheromone"
    assert dist[known != 1].max() == -1, "D_f is defined on known free cells only"
    assert (dist == 0).sum() > 0, "frontier cells are sources of D_f"
    sim.close()


def test_too_many_robots_is_a_clear_error(plan):
    with pytest.raises(SpaceError, match="do not fit"):
        Simulation(Scene(plan, "space", 100000), SimConfig(), seed=1)


def test_the_start_gap_spaces_the_start_lattice_and_the_contact_clearance_moves_no_robot(plan):
    """The start lattice's pitch is 2r + start_gap, each robot starts within start_gap / 2 of its point, and
    what counts as a contact leaves the start alone."""
    def start(**changes):
        sim = Simulation(Scene(plan, "space", ROBOTS), SimConfig(**changes), seed=4)
        out = sim.start_xy.copy(), sim.start_pose()[:, :2].astype(np.float64)
        sim.close()
        return out

    def pitch(xy):
        return np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))[np.triu_indices(ROBOTS, 1)].min()

    r = SimConfig.robot_radius
    lattice, placed = start(start_gap=0.2)
    assert pitch(lattice) == pytest.approx(2 * r + 0.2, abs=1e-9)
    off = np.hypot(*(placed - lattice).T)
    assert 0.05 < off.max() <= 0.1 + 1e-5
    assert pitch(placed) >= 2 * r - 1e-5, "bodies do not overlap at the start"
    other_clearance = start(start_gap=0.2, contact_clearance=0.09)
    assert np.array_equal(other_clearance[0], lattice) and np.array_equal(other_clearance[1], placed)
    tight, _ = start(start_gap=0.01)
    assert pitch(tight) == pytest.approx(2 * r + 0.01, abs=1e-9)


def test_cli_run_writes_results(tmp_path):
    out = tmp_path / "run.json"
    snap = tmp_path / "end.png"
    cold = {**os.environ, "TI_OFFLINE_CACHE_FILE_PATH": str(tmp_path / "cache")}  # so the tick compiles here
    proc = subprocess.run([sys.executable, "-m", "space_ti.cli", "run", "--robots", str(ROBOTS), "--seed", "4",
                           "--set", "max_time=30", "--out", str(out), "--snapshot", str(snap)],
                          capture_output=True, text=True, timeout=300, env=cold)
    assert proc.returncode == 0, proc.stderr
    assert "TaichiWarning" not in proc.stderr, proc.stderr  # a compile warning is noise in a user's terminal
    (line,) = proc.stdout.splitlines()  # stdout is the result alone: no Taichi banner
    assert line.startswith("procedural-s1 space ")
    assert "T_cov=" in line and "contact rate=" in line and "robot-ticks/s" in line
    doc = json.loads(out.read_text())
    assert doc["config"]["max_time"] == 30.0 and doc["robots"] == ROBOTS and doc["method"] == "space"
    assert doc["metrics"]["censored"] is True and doc["metrics"]["ticks"] == 300
    assert doc["space_ti_version"]
    assert snap.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_released_state_is_freed_only_when_the_pool_settles():
    """A simulation's finalizer may run inside the garbage collector, while a kernel compiles or another
    state's fields are built: releasing only queues; fields are freed when the pool settles."""
    from space_ti.capacity import StatePool

    freed = []

    class Item:
        def __init__(self, name):
            self.name = name

        def destroy(self):
            freed.append(self.name)

    pool = StatePool(keep=1)
    items = [(Item(f"state{k}"), Item(f"method{k}")) for k in range(3)]
    for k, item in enumerate(items):
        pool.release(("key", k), item)
    assert freed == [] and pool.free == {}
    assert pool.take(("key", 2)) is items[2]
    assert freed == ["method0", "state0", "method1", "state1"]
    pool.release(("key", 2), items[2])
    assert not any(pool.free.values()) and freed == ["method0", "state0", "method1", "state1"]
    pool.settle()
    assert pool.free == {("key", 2): [items[2]]}


# ---------------------------------------------------------------------------------------------- visibility table
def table_cells(sim) -> dict[int, np.ndarray]:
    """The free cells the visibility table lists for each cell it holds."""
    st = sim.state
    span, pool = st.table_span.to_numpy()[: sim.scene.plan.occ.size], st.vis_pool.to_numpy()
    return {int(c): np.concatenate([np.arange(s, s + n) for s, n in pool[first: first + m]])
            for c, (first, m) in enumerate(span) if m > 0}


def test_the_visibility_table_lists_what_the_walk_sees(plan):
    """Every cell the table holds, once robots have stood there, lists the free cells the NumPy reference's
    line of sight sees from it."""
    from space_ti.reference import visibility

    sim = Simulation(Scene(plan, "space", ROBOTS), SimConfig(), seed=4)
    sim.step(200)  # the table publishes at tick 100 what robots copied before
    listed = table_cells(sim)
    assert len(listed) > 300, "robots found too few cells for the table to list"
    assert set(listed) <= set(np.flatnonzero(sim.layout.reach)) | set(sim.state.vis_cell.to_numpy()[0, :ROBOTS])
    occ = plan.occ.reshape(-1)
    centres = np.array(sorted(listed), np.int64)
    cells, seen = visibility(occ, plan.occ.shape[1], sim.state.disk.to_numpy(), centres)
    free = seen & (occ[cells] == 0)
    for k, c in enumerate(centres):
        np.testing.assert_array_equal(listed[int(c)], np.sort(cells[k][free[k]]), err_msg=f"cell {c}")
    sim.close()


def test_a_run_does_not_depend_on_what_the_visibility_table_holds(plan):
    """The same seed with an empty table, with the table the first run left, and with every cell barred from
    it (each walked at every entry): the same metrics and trajectory."""
    from space_ti.kernels.sensing import clear_table

    def run(prepare):
        sim = Simulation(Scene(plan, "space", ROBOTS), SimConfig(max_time=40.0), seed=5, record=True)
        held = prepare(sim.state)
        sim.run()
        out = json.dumps(sim.metrics(), sort_keys=True), sim.trajectory(), held, int(sim.state.table_fill[0])
        sim.close()
        return out

    def empty(st):
        clear_table(st)
        return 0

    def barred(st):
        clear_table(st)
        st.table_noted.fill(1)  # as if every cell had been copied, or found no room: none will be
        return 0

    cold = run(empty)
    warm = run(lambda st: int((st.table_span.to_numpy()[:, 1] > 0).sum()))
    walked = run(barred)
    assert cold[3] > 0 and warm[2] > 300, "the table was not used"
    assert walked[3] == 0, "a barred cell was copied"
    for other in (warm, walked):
        assert other[0] == cold[0]
        assert other[1].tobytes() == cold[1].tobytes()


def test_a_full_visibility_table_leaves_the_cells_beyond_it_to_the_walk(plan, monkeypatch):
    """A table with room for the runs of a few cells fills, and the cells beyond it are walked at every entry:
    the same runs as with an ample table."""
    from space_ti import capacity
    from space_ti.kernels import state as S

    # Each run makes a state of its own and frees it when closed, so no later test gets the small one.
    monkeypatch.setattr(capacity.pool, "keep", 0)

    def run():
        sim = Simulation(Scene(plan, "space", ROBOTS), SimConfig(max_time=30.0), seeds=[11, 12, 13], record=True)
        sim.run()
        st = sim.state
        out = ([json.dumps(sim.metrics(e), sort_keys=True) for e in range(3)], [sim.trajectory(e) for e in range(3)],
               st.table_capacity, int(st.table_fill[0]), int((st.table_span.to_numpy()[:, 1] > 0).sum()))
        sim.close()
        return out

    ample = run()
    monkeypatch.setattr(S, "table_runs", lambda cells, table: 400 if table else 0)
    small = run()
    assert small[2] == 400 and small[3] > 400 and small[4] > 0, "the small table did not fill"
    assert ample[3] <= ample[2] and ample[4] > small[4]
    assert small[0] == ample[0]
    for a, b in zip(small[1], ample[1]):
        assert a.tobytes() == b.tobytes()
