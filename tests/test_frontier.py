"""D_f, updated from the cells revealed since its last update, equals the full multi-source BFS at every
update of whole runs on real maps, for every method that keeps D_f (which move the robots, and so reveal the
map, each in its own way). After each T_f ticks a check kernel recomputes the BFS from scratch for every
environment that has just updated and counts the cells where the two differ.

Every method runs to its end on a HouseExpo home; on the KTH floor SPACE runs by default, the other methods
under `--slow` (a floor's run is thousands of ticks).
"""

import os
from pathlib import Path

import numpy as np
import pytest
import taichi as ti

from space_ti import runtime
from space_ti.config import SimConfig
from space_ti.methods import REGISTRY
from space_ti.scenes import Scene, make_plan
from space_ti.simulation import Simulation

runtime.init()

from space_ti.kernels.frontier import frontier_bfs  # noqa: E402
from space_ti.kernels.state import C, D_H, D_W  # noqa: E402

MAPS = Path(os.environ.get("SPACE_TI_MAPS") or Path(__file__).resolve().parents[2] / "shared" / "maps")
FLOORS = {
    "houseexpo": ("houseexpo/0a1b29dba355df2ab02630133187bfab.json", 1.0),
    "kth": ("kth/osu_gazebo_worlds/50010539.world", 0.5),
}
ROBOTS = 16
SEEDS = [1, 2]
# The random walk keeps no D_f (tests/test_methods.py pins that its tick leaves D_f untouched).
MATRIX = [pytest.param(f, m, marks=[pytest.mark.slow] if f == "kth" and m != "space" else [])
          for f in FLOORS for m in sorted(REGISTRY) if "D_f" in REGISTRY[m].keeps(SimConfig())]


@ti.kernel
def count_mismatches(st: ti.template(), full: ti.template(), queue: ti.template(), out: ti.template()):
    """out[b] += (cells where D_f differs from the full BFS, 1) for each environment b at an update tick."""
    for b in range(st.envs):
        if st.tick[b] % ti.cast(st.consts[C.field_period_ticks], ti.i32) == 0:
            frontier_bfs(st, b, full, queue)
            wrong = 0
            for c in range(st.dims[D_W] * st.dims[D_H]):
                if full[b, c] != st.dist[b, c]:
                    wrong += 1
            out[b] += ti.math.ivec2(wrong, 1)


@pytest.mark.parametrize("floor,method", MATRIX)
def test_frontier_distance_is_the_full_bfs_at_every_update(floor, method):
    if not MAPS.is_dir():
        pytest.skip(f"no maps at {MAPS}")
    rel, scale = FLOORS[floor]
    config = SimConfig()
    sim = Simulation(Scene(make_plan(MAPS / rel, map_scale=scale, config=config), method, ROBOTS), config,
                     seeds=SEEDS)
    st = sim.state
    fb = ti.FieldsBuilder()
    full, queue = ti.field(ti.i32), ti.field(ti.i32)
    out = ti.Vector.field(2, ti.i32)
    fb.dense(ti.ij, (st.envs, st.cells)).place(full, queue)
    fb.dense(ti.i, st.envs).place(out)
    tree = fb.finalize()
    try:
        period = config.field_period_ticks
        count_mismatches(st, full, queue, out)  # tick 0, the first update, is done when the simulation starts
        while sim.ticks_done < sim.max_ticks and not sim.finished():
            sim.step(period)
            count_mismatches(st, full, queue, out)
        wrong, updates = out.to_numpy().T
        ticks = np.array([sim.tick_of(b) for b in range(len(SEEDS))])
    finally:
        tree.destroy()
        sim.close()
    assert wrong.tolist() == [0] * len(SEEDS)
    assert (updates >= ticks // period).all() and ticks.min() > 20 * period  # every update of a real run
