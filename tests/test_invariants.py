"""Physical invariants checked after every tick, over random procedural buildings, swarm sizes, seeds,
methods and hot parameters; and a long run that keeps memory flat and the invariants true.

The building size and the swarm sizes come from small sets, so hypothesis mostly revisits state shapes
the tick kernel is already compiled for.
"""

from __future__ import annotations

import math
import resource
import tracemalloc

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from space_ti.config import SimConfig
from space_ti.maps import procedural_map
from space_ti.methods import REGISTRY
from space_ti.scenes import Scene
from space_ti.simulation import Simulation

UNKNOWN, FREE = 0, 1


def oracle_frontier_distance(known: np.ndarray, cspace: np.ndarray) -> np.ndarray:
    """4-connected BFS steps from frontier cells (known free, robot-feasible, with an unknown 4-neighbour)
    over known free robot-feasible cells; -1 where no frontier is reachable."""
    walk = (known == FREE) & cspace
    unknown = np.pad(known == UNKNOWN, 1)
    frontier = walk & (unknown[:-2, 1:-1] | unknown[2:, 1:-1] | unknown[1:-1, :-2] | unknown[1:-1, 2:])
    dist = np.where(frontier, 0, -1)
    front = frontier
    step = 0
    while front.any():
        step += 1
        p = np.pad(front, 1)
        grown = (p[:-2, 1:-1] | p[2:, 1:-1] | p[1:-1, :-2] | p[1:-1, 2:]) & walk & (dist < 0)
        dist[grown] = step
        front = grown
    return dist


def wall_clearance(occ: np.ndarray, cell: float, xy: np.ndarray) -> np.ndarray:
    """Distance from each robot centre to the nearest obstacle cell's square (within 3 cells)."""
    h, w = occ.shape
    cx, cy = np.floor(xy[:, 0] / cell).astype(int), np.floor(xy[:, 1] / cell).astype(int)
    best = np.full(len(xy), np.inf)
    for dy in range(-3, 4):
        for dx in range(-3, 4):
            ox, oy = np.clip(cx + dx, 0, w - 1), np.clip(cy + dy, 0, h - 1)
            gx = np.maximum(np.maximum(ox * cell - xy[:, 0], xy[:, 0] - (ox + 1) * cell), 0.0)
            gy = np.maximum(np.maximum(oy * cell - xy[:, 1], xy[:, 1] - (oy + 1) * cell), 0.0)
            best = np.where(occ[oy, ox] == 1, np.minimum(best, np.hypot(gx, gy)), best)
    return best


class Checker:
    """Everything that must hold after a tick; remembers what must not decrease."""

    def __init__(self, sim: Simulation):
        self.sim = sim
        cfg, plan = sim.config, sim.scene.plan
        self.occ, self.cell, self.r = plan.occ, plan.cell, cfg.robot_radius
        # A body may graze the rim of the reachable region, its centre never leaves it by more than a cell.
        reach = np.pad(sim.layout.reach, 1)
        self.near_reach = (reach[1:-1, 1:-1] | reach[:-2, 1:-1] | reach[2:, 1:-1] | reach[1:-1, :-2] | reach[1:-1, 2:])
        self.min_gap = 2 * self.r - cfg.overlap_tolerance
        self.min_wall = self.r - cfg.overlap_tolerance
        self.period = cfg.field_period_ticks
        self.coverage = [0.0] * sim.envs
        self.known = [np.zeros(plan.occ.shape, np.int8)] * sim.envs
        self.df_checks = 0

    def __call__(self, env: int) -> None:
        sim, t = self.sim, self.sim.tick_of(env)
        xy, th = sim.positions(env).astype(np.float64), sim.headings(env)
        where = f"env {env} tick {t}"
        assert np.isfinite(xy).all() and np.isfinite(th).all(), f"{where}: non-finite pose"
        assert (np.abs(th) <= math.pi + 1e-5).all(), f"{where}: heading outside [-pi, pi]"
        h, w = self.occ.shape
        cx, cy = np.floor(xy[:, 0] / self.cell).astype(int), np.floor(xy[:, 1] / self.cell).astype(int)
        assert ((cx >= 0) & (cx < w) & (cy >= 0) & (cy < h)).all(), f"{where}: robot off the map"
        assert (self.occ[cy, cx] == 0).all(), f"{where}: robot centre inside an obstacle cell"
        assert self.near_reach[cy, cx].all(), f"{where}: robot outside the reachable region"
        clear = wall_clearance(self.occ, self.cell, xy)
        assert clear.min() >= self.min_wall, f"{where}: robot {clear.argmin()} {self.r - clear.min():.4f} m into a wall"
        d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
        d[np.diag_indices(len(xy))] = np.inf
        i, j = np.unravel_index(np.argmin(d), d.shape)
        assert d[i, j] >= self.min_gap, f"{where}: robots {i} and {j} overlap by {2 * self.r - d[i, j]:.4f} m"
        for name, f in (("phi_e", sim.explore_field(env)), ("rho", sim.density_field(env))):
            assert np.isfinite(f).all() and (f >= 0).all(), f"{where}: {name} negative or not finite"
            assert name in sim.keeps or not f.any(), f"{where}: {name}, which {sim.scene.method} keeps not, has values"
        known = sim.known_map(env)
        assert ((known == self.known[env]) | (self.known[env] == UNKNOWN)).all(), f"{where}: a known cell changed"
        self.known[env] = known
        cov = sim.coverage(env)
        assert cov >= self.coverage[env], f"{where}: coverage fell from {self.coverage[env]} to {cov}"
        self.coverage[env] = cov
        seen = int(((known != UNKNOWN) & sim.layout.reach).sum())
        assert seen == round(cov * sim.layout.reach_cells), f"{where}: coverage is not the known reachable share"
        if t % self.period == 0:
            df = sim.frontier_distance(env)
            ref = oracle_frontier_distance(known, sim.layout.cspace)
            bad = np.argwhere(df != ref)
            assert bad.size == 0, f"{where}: D_f differs from the BFS oracle at {len(bad)} cells, first {bad[0]}: " \
                                  f"{df[tuple(bad[0])]} vs {ref[tuple(bad[0])]}"
            self.df_checks += 1


BUILDING = dict(width=12.0, height=9.0)  # every seed and room count gives the same grid shape


ROBOTS = 10


# One compiled state per method; hypothesis varies the building, seed and hot parameters on it.
@pytest.mark.parametrize("method", sorted(REGISTRY))
@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(map_seed=st.integers(0, 10_000), rooms=st.integers(1, 6), seed=st.integers(0, 2**31 - 1),
       w_n=st.floats(0.0, 8.0), d_n=st.floats(0.2, 0.8), w_e=st.floats(0.0, 2.0), gamma_e=st.floats(0.5, 1.0))
def test_invariants_hold_every_tick(method, map_seed, rooms, seed, w_n, d_n, w_e, gamma_e):
    robots = ROBOTS
    plan = procedural_map(map_seed, rooms=rooms, **BUILDING)
    cfg = SimConfig(max_time=8.0, w_n=w_n, d_n=d_n, w_e=w_e, gamma_e=gamma_e)
    sim = Simulation(Scene(plan, method, robots), cfg, seed=seed, stop_at_target=False)
    check = Checker(sim)
    check(0)
    for _ in range(sim.max_ticks):
        sim.step(1)
        check(0)
    assert check.df_checks == sim.max_ticks // check.period + 1
    sim.close()


@pytest.mark.slow
def test_long_run_memory_flat_and_invariants_hold():
    """100,000 ticks of 64 robots on the default building, exploring past full coverage."""
    plan = procedural_map(1)
    sim = Simulation(Scene(plan, "space", 64), SimConfig(max_time=10_000.0), seed=11, stop_at_target=False)
    check = Checker(sim)
    check(0)
    tracemalloc.start()
    rss = []
    for k in range(100):
        sim.step(1000)
        check(0)
        if k == 4:
            base_py = tracemalloc.get_traced_memory()[0]
        rss.append(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
    py_growth = tracemalloc.get_traced_memory()[0] - base_py
    tracemalloc.stop()
    assert sim.tick_of(0) == 100_000
    assert check.df_checks == 101
    assert rss[-1] - rss[4] < 64 * 1024, f"peak RSS grew {(rss[-1] - rss[4]) / 1024:.0f} MiB after warm-up"
    assert py_growth < 4 << 20, f"Python heap grew {py_growth / 2**20:.1f} MiB"
    sim.close()
