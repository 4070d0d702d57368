"""Each kernel function against an independent oracle on small random cases.

The kernels run through test-local `@ti.kernel` wrappers over a small `SwarmState`, so each is checked on
its own, on inputs chosen here rather than reached by a simulation.
"""

import math
from collections import deque
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import taichi as ti

from space_ti import runtime
from space_ti.config import SimConfig
from space_ti.kernels import state as S

runtime.init()

from space_ti.kernels.control import drive  # noqa: E402
from space_ti.kernels.frontier import frontier_bfs, update_frontier_distance  # noqa: E402
from space_ti.kernels.neighbours import build_hash, query_span, row_run  # noqa: E402
from space_ti.kernels.pheromone import deposit_weight, field_value, rebase_if_due  # noqa: E402
from space_ti.kernels.physics import resolve_collisions  # noqa: E402
from space_ti.kernels.sensing import reveal_visible  # noqa: E402

H, W, N = 40, 48, 48
CONFIG = SimConfig()
CELL, RADIUS = CONFIG.cell_size, CONFIG.robot_radius


def walled(occ):
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 1
    return occ


def make_state(occ, robots=N, disk_radius=12.0, bucket=0.25):
    cols = int(math.ceil(occ.shape[1] * CELL / bucket)) + 1
    disk = S.sensing_disk(disk_radius)
    free = np.ones((2, 2), np.uint8)
    st = S.SwarmState(1, robots, occ.size, free.size, disk, 8)
    st.load_scene(occ, 1 - occ, 1 - occ, free, disk, cols, robots)
    st.consts.from_numpy(S.C.pack({**CONFIG.to_dict(), "bucket": bucket,
                                   "field_period_ticks": CONFIG.field_period_ticks,
                                   "startup_ticks": CONFIG.startup_ticks, "target_cells": 0,
                                   "stop_at_target": 0.0, "keep_D_f": 1.0, "keep_phi_e": 1.0, "keep_rho": 1.0}))
    return st


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(20240611)


@pytest.fixture(scope="module")
def grid():
    """One random map shared by the tests below, so kernels compile once for one state shape."""
    r = np.random.default_rng(7)
    occ = walled((r.random((H, W)) < 0.12).astype(np.uint8))
    occ[10:30, 20] = 1  # a long straight wall, so some cells are plainly hidden
    return occ, make_state(occ)


# ---------------------------------------------------------------------------------------------- BFS
@ti.kernel
def run_bfs(st: ti.template()):
    for _ in range(1):  # serial, like the tick: a kernel's outermost loops run in parallel
        frontier_bfs(st, 0, st.dist, st.queue)


def python_bfs(known, cspace):
    walk = (known == S.FREE) & (cspace == 1)
    dist = np.where(walk, S.FAR, S.OFF_GRAPH_FAR).astype(np.int64)
    queue = deque()
    for y, x in zip(*np.nonzero(walk)):
        if any(known[y + dy, x + dx] == S.UNKNOWN for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0))):
            dist[y, x] = 0
            queue.append((y, x))
    while queue:
        y, x = queue.popleft()
        for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            if walk[y + dy, x + dx] and dist[y + dy, x + dx] > dist[y, x] + 1:
                dist[y + dy, x + dx] = dist[y, x] + 1
                queue.append((y + dy, x + dx))
    return dist


def test_bfs_distances_match_a_plain_bfs(grid, rng):
    occ, st = grid
    cspace = 1 - occ
    for unknown_share in (0.02, 0.2, 0.6):
        known = np.where(occ == 1, S.OBSTACLE, S.FREE).astype(np.int8)
        known[rng.random(occ.shape) < unknown_share] = S.UNKNOWN
        known[[0, -1], :] = known[:, [0, -1]] = S.OBSTACLE
        st.known.from_numpy(known.reshape(1, -1))
        run_bfs(st)
        want = python_bfs(known, cspace)
        got = st.dist.to_numpy()[0].reshape(occ.shape)
        np.testing.assert_array_equal(got, want)
        assert (want[(want > 0) & (want < S.FAR)]).size > 0  # distances beyond the sources were checked


@ti.kernel
def run_update(st: ti.template()):
    for _ in range(1):
        update_frontier_distance(st, 0)


def reveal(st, known, cells):
    """Reveal `cells` (flat indices) of the true map as sensing does: set them known and list them."""
    occ = st.occ.to_numpy()[: known.size].reshape(known.shape)
    flat = known.reshape(-1)
    flat[cells] = np.where(occ.reshape(-1)[cells] == 1, S.OBSTACLE, S.FREE)
    st.known.from_numpy(flat.reshape(1, -1))
    listed = np.zeros((1, st.cells), np.int32)
    listed[0, : cells.size] = cells
    st.revealed.from_numpy(listed)
    st.revealed_n.from_numpy(np.array([cells.size], np.int32))
    run_update(st)


def start_unknown(st, shape):
    """The state after `clear`: nothing known, so no cell on the graph D_f is defined on."""
    known = np.zeros(shape, np.int8)
    st.known.from_numpy(np.zeros((1, st.cells), np.int8))
    st.dist.from_numpy(np.full((1, st.cells), S.OFF_GRAPH_FAR, np.int32))
    return known


def test_incremental_distances_match_a_plain_bfs_after_every_reveal(grid, rng):
    """Cells revealed in blobs around random points, as a robot's sensing disk reveals them: after each
    batch the updated D_f is the plain BFS of the map as now known; some batches raise distances."""
    occ, st = grid
    known = start_unknown(st, occ.shape)
    before = python_bfs(known, 1 - occ)
    raised = 0
    ys, xs = np.mgrid[: occ.shape[0], : occ.shape[1]]
    while (known == S.UNKNOWN).any():
        cy, cx = rng.integers(0, occ.shape[0]), rng.integers(0, occ.shape[1])
        blob = ((ys - cy) ** 2 + (xs - cx) ** 2 <= rng.integers(1, 5) ** 2) & (known == S.UNKNOWN)
        cells = np.flatnonzero(blob)
        if cells.size == 0:
            continue
        reveal(st, known, rng.permutation(cells).astype(np.int32))
        want = python_bfs(known, 1 - occ)
        np.testing.assert_array_equal(st.dist.to_numpy()[0, : occ.size].reshape(occ.shape), want)
        raised += int(((want > before) & (before < S.FAR)).any())
        before = want
    assert raised > 5


def test_a_frontier_cell_that_stops_being_frontier_raises_the_distances_it_supported():
    """A corridor explored from inside towards both ends: when its right end turns out to be a dead end,
    the cells that were nearer the right frontier cell take their distance to the left one."""
    occ = np.ones((5, 40), np.uint8)
    occ[2, 1:31] = 0  # a corridor x = 1 ... 30, closed at x = 31
    st = make_state(occ)
    known = start_unknown(st, occ.shape)

    def columns(x0, x1):
        return np.array([y * 40 + x for x in range(x0, x1) for y in (1, 2, 3)], np.int32)

    reveal(st, known, columns(5, 30))
    d = st.dist.to_numpy()[0, 80:120]
    assert (d[5], d[29], d[26]) == (0, 0, 3)  # two frontier cells, x = 5 and x = 29
    reveal(st, known, columns(30, 32))
    got = st.dist.to_numpy()[0, : occ.size].reshape(occ.shape)
    np.testing.assert_array_equal(got, python_bfs(known, 1 - occ))
    assert list(got[2, 26:31]) == [21, 22, 23, 24, 25]


# ---------------------------------------------------------------------------------------------- line of sight
@ti.kernel
def reveal_from(st: ti.template(), c0: ti.i32):
    for _ in range(1):
        reveal_visible(st, 0, c0)


def supercover_clear(occ, y0, x0, y1, x1, width=0.0, samples=200):
    """Whether the straight segment between two cell centres, thickened by `width` cells to each side,
    touches no wall cell other than the target: the cells under finely sampled points of it."""
    length = math.hypot(y1 - y0, x1 - x0) or 1.0
    ny, nx = (x1 - x0) / length, -(y1 - y0) / length
    offsets = np.linspace(-width, width, int(4 * width) + 1) if width else [0.0]
    for s in np.linspace(0.0, 1.0, samples)[:-1]:
        for o in offsets:
            y, x = y0 + 0.5 + s * (y1 - y0) + o * ny, x0 + 0.5 + s * (x1 - x0) + o * nx
            for ey in (-1e-6, 1e-6):
                for ex in (-1e-6, 1e-6):
                    cy, cx = int(math.floor(y + ey)), int(math.floor(x + ex))
                    if (cy, cx) != (y1, x1) and 0 <= cy < occ.shape[0] and 0 <= cx < occ.shape[1] and occ[cy, cx] == 1:
                        return False
    return True


def free_component(occ, y, x):
    seen = np.zeros(occ.shape, bool)
    seen[y, x] = True
    queue = deque([(y, x)])
    while queue:
        cy, cx = queue.popleft()
        for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            ny, nx = cy + dy, cx + dx
            if not seen[ny, nx] and occ[ny, nx] == 0:
                seen[ny, nx] = True
                queue.append((ny, nx))
    return seen


def test_line_of_sight(grid, rng):
    occ, st = grid
    radius = 12.0
    free = np.argwhere(occ[13:27, 13:35] == 0) + (13, 13)
    for y, x in free[rng.choice(len(free), 6, replace=False)]:
        st.known.fill(0)
        st.revealed_n.fill(0)  # as `clear` does: a cell is revealed once per run
        st.scratch.fill(0)
        reveal_from(st, int(y * W + x))
        seen = st.known.to_numpy()[0].reshape(occ.shape) != S.UNKNOWN
        yy, xx = np.mgrid[0:H, 0:W]
        in_disk = (yy - y) ** 2 + (xx - x) ** 2 <= radius * radius
        assert not (seen & ~in_disk).any()
        # Nothing behind a wall: a seen free cell is reachable from the robot without crossing a wall,
        # and a seen wall touches such a cell.
        comp = free_component(occ, y, x)
        assert not (seen & (occ == 0) & ~comp).any()
        grown = comp.copy()
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                grown |= np.roll(np.roll(comp, dy, 0), dx, 1)
        assert not (seen & ~grown).any()
        # Everything with a clear corridor is seen: a tree's chains cannot all be straight (they stray
        # about a cell from the line), so the corridor is 3 cells wide on each side.
        for ty, tx in zip(*np.nonzero(in_disk)):
            if not seen[ty, tx] and supercover_clear(occ, y, x, ty, tx, width=3.0):
                pytest.fail(f"cell ({ty}, {tx}) has a clear corridor from ({y}, {x}) but was not revealed")


@pytest.mark.xfail(strict=True, reason="known: even with two parents per cell the visibility tree hides a few "
                   "cells with a clear straight line in clutter (2 of 591 in a 40 x 48 random map, was 60 of 522)")
def test_every_cell_with_a_clear_straight_line_is_seen(grid):
    occ, st = grid
    y, x = 20, 14
    st.known.fill(0)
    st.revealed_n.fill(0)
    st.scratch.fill(0)
    reveal_from(st, int(y * W + x))
    seen = st.known.to_numpy()[0].reshape(occ.shape) != S.UNKNOWN
    yy, xx = np.mgrid[0:H, 0:W]
    for ty, tx in zip(*np.nonzero((yy - y) ** 2 + (xx - x) ** 2 <= 144)):
        assert seen[ty, tx] or not supercover_clear(occ, y, x, ty, tx)


# ---------------------------------------------------------------------------------------------- spatial hash
@ti.kernel
def visit_order(st: ti.template(), i: ti.i32, radius: ti.f32, out: ti.template()) -> ti.i32:
    """The robots a query from robot i reads, in the order it reads them."""
    n = 0
    for _ in range(1):
        build_hash(st, 0)
        x0, x1, y0, y1 = query_span(st, st.pos[0, i], radius)
        for by in range(y0, y1 + 1):
            xa = x0
            while xa <= x1:
                xa, q0, q1, lo, hi = row_run(st, 0, by, xa, x1)
                for q in range(q0, q1):
                    j = st.hash_ids[0, q]
                    if lo <= st.bucket_of[0, j] <= hi:
                        out[n] = j
                        n += 1
    return n


# A 4.5 m query spans more bucket columns (37) than the smaller tables' tiles have (8 and 16), so a row is
# read as several runs and reaches some slots twice; the state's own table (64 columns) holds the map.
QUERIES = ((W * CELL, 0.5), (1.0, 0.2), (0.6, 0.8), (W * CELL, 0.17), (W * CELL, 4.5))
TABLES = (64, 256, S.hash_slots(N))


@contextmanager
def hash_table(st, slots: int):
    """The state's spatial hash with `slots` slots (at most its capacity) inside the block."""
    dims = st.dims.to_numpy()
    resized = dims.copy()
    resized[[S.D_HASH, S.D_HASH_COLS]] = slots, S.hash_tile_columns(slots)
    st.dims.from_numpy(resized)
    try:
        yield
    finally:
        st.dims.from_numpy(dims)


@pytest.mark.parametrize("slots", TABLES)
def test_neighbour_pairs_from_the_hash_match_brute_force(grid, rng, slots):
    """Each query finds every robot within its radius, once: a robot missed or read twice changes the count."""
    _, st = grid
    assert S.hash_tile_columns(TABLES[1]) < int(math.ceil(2 * 4.5 / 0.25)) + 1 < S.hash_tile_columns(TABLES[2])
    out = ti.field(ti.i32, shape=N)
    for spread, radius in QUERIES:
        pos = (rng.random((N, 2)) * spread).astype(np.float32)
        pos[:4] = [[0.0, 0.0], [0.01, 0.0], [spread, spread], [0.0, spread]]  # map edges and corners
        st.pos.from_numpy(pos[None])
        d = np.linalg.norm(pos[None].astype(np.float64) - pos[:, None], axis=-1)
        got = 0
        with hash_table(st, slots):
            for i in range(N):
                n = visit_order(st, i, radius, out)
                js = out.to_numpy()[:n]
                got += int(((js > i) & (d[i, js] < radius)).sum())
        assert got == int(np.triu(d < radius, k=1).sum())


@pytest.mark.parametrize("slots", TABLES)
def test_a_query_reads_its_span_in_bucket_order_then_robot_order(grid, rng, slots):
    """What sums over neighbours add up in, so results cannot depend on how buckets share slots, nor on the
    size of the table."""
    _, st = grid
    out = ti.field(ti.i32, shape=N)
    for spread, radius in QUERIES:
        st.pos.from_numpy((rng.random((N, 2)) * spread).astype(np.float32)[None])
        for i in (0, N // 2):
            with hash_table(st, slots):
                n = visit_order(st, i, radius, out)
            bucket = st.bucket_of.to_numpy()[0, :N]
            cols = st.dims.to_numpy()[S.D_BUCKET_COLS]
            bx, by = bucket % cols, bucket // cols
            x0, x1, y0, y1 = (int(v) for v in span_of(st, i, radius))
            inside = np.nonzero((bx >= x0) & (bx <= x1) & (by >= y0) & (by <= y1))[0]
            want = inside[np.lexsort((inside, bucket[inside]))]
            assert out.to_numpy()[:n].tolist() == want.tolist()


@ti.kernel
def span_of(st: ti.template(), i: ti.i32, radius: ti.f32) -> ti.math.ivec4:
    x0, x1, y0, y1 = query_span(st, st.pos[0, i], radius)
    return ti.math.ivec4(x0, x1, y0, y1)


# ---------------------------------------------------------------------------------------------- pheromone
@ti.kernel
def deposit_at(st: ti.template(), c: ti.i32, t: ti.i32, times: ti.i32, gamma: ti.f32):
    for _ in range(1):
        rebase_if_due(st.phi_v, st.phi_base, st.pow_e, 0, t, gamma, st.dims[S.D_W] * st.dims[S.D_H])
        w = deposit_weight(st.phi_base, st.pow_e, 0, t, gamma)
        for _k in range(times):
            st.phi_v[0, c] += w


@ti.kernel
def read_at(st: ti.template(), c: ti.i32, t: ti.i32, gamma: ti.f32) -> ti.f32:
    return field_value(st.phi_v, st.phi_base, st.pow_e, 0, c, t, gamma)


@pytest.mark.parametrize("gamma", [0.97, 0.2])  # 0.2 moves the base every 29 ticks
def test_scaled_evaporation_matches_the_formula(grid, rng, gamma):
    _, st = grid
    st.pow_e.from_numpy(np.power(gamma, np.arange(S.POW_TABLE, dtype=np.float64)).astype(np.float32)[None])
    st.phi_v.fill(0)
    st.phi_base.fill(0)
    c, quiet, t = 5 * W + 7, 6 * W + 7, 0
    eager = quiet_eager = 0.0
    for _ in range(100):
        t += 1
        d = int(rng.integers(0, 4)) if rng.random() < 0.5 else 0
        deposit_at(st, c, t, d, gamma)
        eager = gamma * (eager + d)  # eqs. 1-2: deposit, then evaporate
        quiet_eager = gamma * (quiet_eager + (1 if t == 1 else 0))
        if t == 1:
            deposit_at(st, quiet, t, 1, gamma)
        assert read_at(st, c, t, gamma) == pytest.approx(eager, rel=1e-5, abs=1e-30)
        assert read_at(st, quiet, t, gamma) == pytest.approx(quiet_eager, rel=1e-4, abs=1e-37)
    assert (st.phi_base.to_numpy()[0] > 0) == (gamma ** 100 < 1e-20)  # the base moved only when due
    before = read_at(st, c, t, gamma)
    for k in (1, 7, 300, S.POW_TABLE + 5):  # the last one past the table, on the pow path
        assert read_at(st, c, t + k, gamma) == pytest.approx(before * gamma ** k, rel=1e-4, abs=1e-38)


def test_scaled_fields_equal_an_eager_run():
    from space_ti import reference as R
    from space_ti.config import SimConfig
    from space_ti.maps import procedural_map
    from space_ti.scenes import Scene
    from space_ti.simulation import Simulation

    sim = Simulation(Scene(procedural_map(seed=2, width=12.0, height=9.0, rooms=4), "space", 40), SimConfig(),
                     seed=3, stop_at_target=False)
    ref = R.from_simulation(sim)
    phi, rho = ref.phi.astype(np.float64), ref.rho.astype(np.float64)
    ge, gr = sim.config.gamma_e, sim.config.gamma_rho
    for _ in range(30):
        pos = sim.positions()
        sim.step(1)
        d = np.bincount(np.concatenate(sim.visible_cells()), minlength=phi.size)
        phi = ge * (phi + d)
        rho = gr * (rho + np.bincount(R.density_cell_of(ref, pos), minlength=rho.size))
    np.testing.assert_allclose(sim.explore_field().reshape(-1), phi, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(sim.density_field().reshape(-1), rho, rtol=1e-5, atol=1e-6)
    assert phi.max() > 1.0


# ---------------------------------------------------------------------------------------------- collisions
@ti.kernel
def collide(st: ti.template()):
    for _ in range(1):
        build_hash(st, 0)
        resolve_collisions(st, 0)


def overlaps_left(st, occ, pos):
    st.pos.from_numpy(pos[None].astype(np.float32))
    collide(st)
    p = st.pos.to_numpy()[0].astype(np.float64)
    d = np.linalg.norm(p[None] - p[:, None], axis=-1) + np.eye(len(p))
    walls = np.argwhere(occ == 1)[:, ::-1] * CELL  # lower-left corner (x, y) of each wall cell
    wall_gap = min(np.linalg.norm(np.clip(q[None], walls, walls + CELL) - q, axis=1).min() for q in p)
    return 2 * RADIUS - d.min(), RADIUS - wall_gap


@pytest.fixture(scope="module")
def room():
    occ = walled(np.zeros((30, 30), np.uint8))
    occ[12:18, 14] = 1
    return occ, make_state(occ, robots=60)


def test_no_overlaps_after_dense_placement_and_a_tick_of_driving(room, rng):
    """Robots packed at random until no more fit near one another, each then moved up to one tick of
    driving at full speed (0.02 m) in a random direction: the overlaps a tick can create."""
    occ, st = room
    for _ in range(3):
        pos = []
        while len(pos) < 60:
            q = 0.3 + rng.random(2) * 1.6
            if all(np.hypot(*(q - o)) >= 2 * RADIUS for o in pos) and not (1.3 <= q[0] <= 1.6 and 1.1 <= q[1] <= 1.9):
                pos.append(q)
        a = rng.random(60) * 2 * np.pi
        pos = np.array(pos) + 0.02 * np.stack([np.cos(a), np.sin(a)], -1)
        pair, wall = overlaps_left(st, occ, pos)
        assert pair <= CONFIG.overlap_tolerance + 1e-5 and wall <= CONFIG.overlap_tolerance + 1e-5


def test_no_overlaps_in_a_jammed_pack(room):
    """Every robot overlapping its lattice neighbours by 0.034 m, a jam at a door, with eight fixed jitters."""
    occ, st = room
    lattice = np.stack(np.meshgrid(np.arange(10), np.arange(6)), -1).reshape(-1, 2)
    for seed in range(8):
        pos = 0.4 + lattice * 2 * RADIUS * 0.8 + np.random.default_rng(seed).normal(0, 0.01, (60, 2))
        pair, wall = overlaps_left(st, occ, pos)
        tol = CONFIG.overlap_tolerance + 1e-5
        assert pair <= tol and wall <= tol, f"seed {seed}: {pair:.4f} m left"


# ---------------------------------------------------------------------------------------------- drive
@ti.kernel
def drive_for(st: ti.template(), ticks: ti.i32, v: ti.f32, w: ti.f32):
    for _ in range(1):
        for _t in range(ticks):
            for i in range(st.dims[S.D_ROBOTS]):
                drive(st, 0, i, ti.math.vec2(v, w))


@pytest.mark.parametrize("v,w", [(0.2, 0.0), (0.2, 1.5), (0.1, -2.8), (0.0, 2.0)])
def test_drive_follows_the_closed_form_arc(grid, v, w):
    _, st = grid
    th0 = np.linspace(-3.0, 3.0, N).astype(np.float32)
    p0 = np.full((N, 2), 2.0, np.float32)
    st.pos.from_numpy(p0[None])
    st.theta.from_numpy(th0[None])
    ticks, dt = 50, 0.1
    drive_for(st, ticks, v, w)
    T = ticks * dt
    if w == 0.0:
        want = p0 + v * T * np.stack([np.cos(th0), np.sin(th0)], -1)
    else:
        want = p0 + v / w * np.stack([np.sin(th0 + w * T) - np.sin(th0), np.cos(th0) - np.cos(th0 + w * T)], -1)
    # The midpoint rule drives v dt along the chord's direction, the arc's chord is 2 v/w sin(w dt / 2).
    bound = ticks * v * dt * (w * dt) ** 2 / 24 + 1e-4
    assert np.abs(st.pos.to_numpy()[0] - want).max() <= bound
    heading = np.angle(np.exp(1j * (th0 + w * T)))
    np.testing.assert_allclose(np.exp(1j * st.theta.to_numpy()[0]), np.exp(1j * heading), atol=1e-4)
    assert np.all(np.abs(st.theta.to_numpy()[0]) <= math.pi + 1e-6)


def test_a_kernel_that_does_not_compile_names_its_file_line_and_source():
    """`space_ti.runtime` renders Taichi's source positions plainly (it is faster); an error still points
    at the code."""

    @ti.kernel
    def broken() -> ti.i32:
        return no_such_name  # noqa: F821

    with pytest.raises(Exception) as err:
        broken()
    text = str(err.value)
    assert f'{Path(__file__).name}", line' in text and "in broken" in text
    assert "return no_such_name" in text and "no_such_name" in text.splitlines()[-1]
