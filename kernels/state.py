"""All simulation state, in Taichi fields with the batch (environment) dimension first.

One `SwarmState` holds B environments of one map with N robots each. Grids and robot arrays are sized to
capacity classes, not to the scene, and the scene's sizes (map dimensions, N) are read from the `dims`
field: compiled kernels depend on a field's shape, and compiling the fused tick costs seconds, so scenes
of one class share the state and its kernels (`load_scene` swaps a scene in). Fields are allocated
through a FieldsBuilder so a state can be freed (`destroy`).
Parameters that may change while running (sliders) live in the `params` field, per environment;
constants fixed for the life of a state live in `consts`.
"""

from __future__ import annotations

import functools

import numpy as np
import taichi as ti

from space_ti.anatomy import ENCOUNTERS
from space_ti.config import hot_names, kernel_constant_names

# Unknown / free / obstacle, as stored in `known`.
UNKNOWN, FREE, OBSTACLE = 0, 1, 2
FAR = 1 << 30  # frontier distance of a cell no frontier can be reached from
# A wavefront distance off the graph of known traversable cells, which reads as FAR (unreachable) to every
# reader: waves then find the graph by its values alone, without reading the map.
OFF_GRAPH_FAR = FAR + 1
RADIX_BITS = 8  # the digit of the D_f update's radix sort
# The four neighbours (dx, dy) of a grid cell, in the order every wavefront offers them: west, east, south,
# north. Gradients are (east - west, north - south) / 2.
NEIGHBOURS4 = ((-1, 0), (1, 0), (0, -1), (0, 1))



class Columns:
    """Named columns of a packed row of float32 values: `P.w_e` is the column of w_e, a Python int, so a
    kernel reading `st.params[b, P.w_e]` compiles it to a constant index."""

    def __init__(self, names):
        self.names = tuple(names)
        for k, name in enumerate(self.names):
            setattr(self, name, k)

    def __len__(self) -> int:
        return len(self.names)

    def pack(self, values) -> np.ndarray:
        """The row of `values` (a mapping by name, which must name every column)."""
        return np.array([values[name] for name in self.names], np.float32)

    def unpack(self, row) -> dict[str, float]:
        return {name: float(row[k]) for k, name in enumerate(self.names)}


# Hot parameters: columns of `params[b, :]`, written from Python, read every tick.
P = Columns(hot_names())

# Sizes of the loaded scene: map and density grid in cells, bucket columns, robots, hash slots in use and
# the columns of the hash's tile (see kernels/neighbours.py).
D_W, D_H, D_DW, D_DH, D_BUCKET_COLS, D_ROBOTS, D_HASH, D_HASH_COLS = range(8)
NUM_DIMS = 8

# Constants of a run: columns of `consts[:]`, the configuration's kernel constants and what a run derives
# from the configuration and its scene (spatial-hash bucket side in metres, T_f and the start-up window in
# ticks, the covered cells that end a run, whether reaching them does, and 1 for each shared field the
# method keeps: D_f, phi_e, rho).
C = Columns(kernel_constant_names() + ["bucket", "field_period_ticks", "startup_ticks", "target_cells",
                                       "stop_at_target", "keep_D_f", "keep_phi_e", "keep_rho"])

POW_TABLE = 1 << 14  # gamma^k is looked up for k below this, computed beyond it
# The visibility table (kernels/sensing.py): the free runs seen from a cell, copied there by the first robot
# to walk it, for a method that deposits on them. A free cell sees 38 runs on average on KTH 50010539 and 32 on
# HouseExpo 0a1b29db, whose reachable cells are 0.47 and 0.66 of their capacity classes; a cell the budget
# leaves out is walked at every entry.
TABLE_RUNS_PER_CELL = 28
TABLE_RUN_LIMIT = 1 << 23  # 64 MiB of runs, so a huge map's table stays a fraction of its per-environment fields
PROX_RAYS = 24  # the foot-bot's ring of proximity sensors
COLLISION_SWEEPS = 64  # an upper bound: a sweep that leaves no overlap above tolerance ends the loop


@functools.lru_cache(maxsize=8)
def sensing_disk(radius_cells: float) -> np.ndarray:
    """Offsets of the sensing disk as rows (dy, dx, parent_dy, parent_dx, parent, second_dy, second_dx,
    second), a visibility tree: line of sight costs one pass over the disk.

    Rows are ordered so that parents, one Chebyshev step closer to the centre, come first. The parent is
    the candidate whose whole chain back to the centre strays least from the straight line to the offset;
    the second parent (or -1) is another candidate within one cell of that line. A cell is visible through
    either, so a digital line's wobble hides almost nothing, and nothing is seen through a wall, since a
    wall is never a parent.
    """
    r = int(np.floor(radius_cells))
    ys, xs = np.mgrid[-r:r + 1, -r:r + 1]
    inside = ys * ys + xs * xs <= radius_cells * radius_cells
    dy, dx = ys[inside], xs[inside]
    steps = np.maximum(np.abs(dy), np.abs(dx))
    order = np.lexsort((dx, dy, dy * dy + dx * dx, steps))
    dy, dx, steps = dy[order], dx[order], steps[order]
    index = {(int(a), int(b)): k for k, (a, b) in enumerate(zip(dy, dx))}
    chains: list[np.ndarray] = [np.zeros((0, 2))]
    rows = [(0, 0, 0, 0, -1, 0, 0, -1)]
    for k in range(1, len(dy)):
        y, x, n = int(dy[k]), int(dx[k]), int(steps[k])
        norm = np.hypot(y, x)
        ranked = []
        for py in (y - 1, y, y + 1):
            for px in (x - 1, x, x + 1):
                j = index.get((py, px))
                if j is None or max(abs(py), abs(px)) != n - 1:
                    continue
                chain = np.vstack([chains[j], [(py, px)]])
                stray = np.abs(chain[:, 0] * x - chain[:, 1] * y) / norm
                ranked.append(((round(float(stray.max()), 9), round(float(stray[-1]), 9), py, px), j, chain))
        ranked.sort(key=lambda item: item[0])
        (_, j, chain), others = ranked[0], ranked[1:]
        chains.append(chain)
        near = [o for o in others if o[0][1] < 1.0]
        q = near[0][1] if near else -1
        rows.append((y, x, int(dy[j]), int(dx[j]), j, int(dy[q]) if near else 0, int(dx[q]) if near else 0, q))
    table = np.array(rows, dtype=np.int32)
    table.flags.writeable = False  # shared by every caller through the cache
    return table


def disk_rows(disk: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """The sensing disk by rows, for listing what a robot sees as runs of consecutive cells.

    Returns rows (dy, first dx, offset into order), order (disk indices row by row, left to right) and the
    most runs any visibility can produce (a row of L cells holds at most ceil(L / 2)).
    """
    order = np.lexsort((disk[:, 1], disk[:, 0])).astype(np.int32)
    dys, starts, counts = np.unique(disk[order, 0], return_index=True, return_counts=True)
    rows = np.stack([dys, disk[order[starts], 1], starts], axis=1).astype(np.int32)
    return rows, order, int(((counts + 1) // 2).sum())


def table_runs(cells: int, table: bool) -> int:
    """Runs the visibility table of a state of `cells` cells holds: none without a table."""
    return min(cells * TABLE_RUNS_PER_CELL, TABLE_RUN_LIMIT) if table else 0


def _power_of_two(n: int, least: int) -> int:
    return max(least, 1 << (int(n) - 1).bit_length())


def cell_capacity(cells: int) -> int:
    """The capacity class of a grid of `cells` cells: the next power of two (at least 1024), so maps of
    one class share compiled kernels and a map wastes less than half of its grid fields."""
    return _power_of_two(cells, 1024)


def robot_capacity(robots: int) -> int:
    """The capacity class of N robots: the next power of two, at least 256, so a sweep's usual sizes
    (16 ... 256) share one state and its compiled kernels."""
    return _power_of_two(robots, 256)


def hash_slots(robots: int) -> int:
    """Spatial-hash slots for N robots, a power of two: 64 a robot up to 4,096 slots, at least four a robot.
    Once a swarm spreads beyond the table's tile, a query reads the entries of buckets a tile apart too and
    mispredicts on each (at four a robot a spread-out N = 256's react query read 15 entries for 3.6 in its
    span), while each build clears the table twice a tick. Measured in one process (docs/performance.md),
    4,096 slots cut the tick by 3-24 % at N = 16 ... 256; at N = 1024 sixteen a robot saved 5 % once spread
    and cost 6 % in the start crowd, so four stay. A query reads entries in an order the table does not set."""
    return _power_of_two(max(4 * robots, min(64 * robots, 4096)), 64)


def hash_tile_columns(slots: int) -> int:
    """Columns of the square-ish tile of buckets the hash slots stand for: a power of two."""
    return 1 << (slots.bit_length() // 2)


def wall_clearance(occ: np.ndarray) -> np.ndarray:
    """A lower bound, in cells, on the distance from any point of a cell to the nearest wall cell: the exact
    centre-to-centre distance less a cell diagonal. Kernels use it to skip wall tests far from walls."""
    import cv2

    centres = cv2.distanceTransform((occ == 0).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return np.maximum(centres - np.sqrt(2.0), 0.0).astype(np.float32)


@ti.data_oriented
class SwarmState:
    def __init__(self, envs: int, robots: int, cells: int, density_cells: int, disk: np.ndarray, max_ticks: int,
                 record_chunk: int = 0, table: bool = False):
        """Fields for B environments of up to `robots` robots on grids of up to `cells` (and
        `density_cells`) cells, with room for a visibility table if `table`; `load_scene` puts a scene in."""
        B, N = envs, robots
        K = disk.shape[0]
        rows, _, runs = disk_rows(disk)
        self.envs, self.robot_capacity, self.disk_size = B, N, K
        self.cells, self.density_cells = cells, density_cells
        self.disk_row_count = rows.shape[0]
        self.max_ticks = max_ticks
        self.hash_capacity = hash_slots(N)
        self.record_chunk = record_chunk
        # Taichi's CPU backend runs a parallel loop of fewer than about a thousand iterations on one thread;
        # the environment loops iterate (env, spare) pairs, working only at spare == 0, so that B
        # environments are spread over the threads.
        self.spread = max(1, -(-1024 // B))
        fb = ti.FieldsBuilder()

        def place(dtype, shape, n=0):
            f = ti.Vector.field(n, dtype) if n else ti.field(dtype)
            fb.dense(ti.axes(*range(len(shape))), shape).place(f)
            return f

        # The map, shared by all environments.
        # Grids are flat (row-major, y up): neighbours are c +- 1 and c +- W, with W = dims[D_W].
        # The density field lives on a coarser grid whose cell is the personal-space scale: a robot count
        # per 0.1 m cell would only ever see neighbours that already touch.
        self.dims = place(ti.i32, (NUM_DIMS,))
        self.occ = place(ti.u8, (cells,))
        self.cspace = place(ti.u8, (cells,))
        self.reach = place(ti.u8, (cells,))
        self.density_free = place(ti.u8, (density_cells,))
        self.clearance = place(ti.f32, (cells,))
        self.disk = place(ti.i32, (K, 8))
        self.disk_rows = place(ti.i32, (rows.shape[0], 3))
        self.disk_order = place(ti.i32, (K,))
        self.consts = place(ti.f32, (len(C),))
        # Per environment.
        self.seed = place(ti.i32, (B,))
        self.tick = place(ti.i32, (B,))
        self.done = place(ti.i32, (B,))
        self.params = place(ti.f32, (B, len(P)))
        self.pow_e = place(ti.f32, (B, POW_TABLE))
        self.pow_r = place(ti.f32, (B, POW_TABLE))
        self.known = place(ti.i8, (B, cells))
        self.sensed_from = place(ti.u8, (B, cells))  # 1: a robot has sensed from this cell (kernels/sensing.py)
        # Scaled by gamma^(tick - base); see kernels/pheromone.py.
        self.phi_v = place(ti.f32, (B, cells))
        self.phi_base = place(ti.i32, (B,))
        self.rho_v = place(ti.f32, (B, density_cells))
        self.rho_base = place(ti.i32, (B,))
        self.dist = place(ti.i32, (B, cells))
        self.queue = place(ti.i32, (B, cells))
        # Cells revealed since D_f was last updated (each cell is revealed once per run), then the queue of
        # the update's lower wave.
        self.revealed = place(ti.i32, (B, cells))
        self.revealed_n = place(ti.i32, (B,))
        self.radix_count = place(ti.i32, (B, 1 << RADIX_BITS))  # the D_f update's sort
        self.scratch = place(ti.u8, (B, K))
        self.covered = place(ti.i32, (B,))
        self.cover_curve = place(ti.i32, (B, max_ticks + 1))
        self.contact_curve = place(ti.i32, (B, max_ticks + 1))
        self.wall_curve = place(ti.i32, (B, max_ticks + 1))
        self.path_curve = place(ti.f32, (B, max_ticks + 1))
        # Contact anatomy of the counted ticks: pair-ticks per cell of the pair's midpoint, and per encounter.
        self.heat = place(ti.i32, (B, cells))
        self.encounters = place(ti.i32, (B, len(ENCOUNTERS)))
        # Per robot.
        self.pos = place(ti.f32, (B, N), 2)
        self.theta = place(ti.f32, (B, N))
        self.vel = place(ti.f32, (B, N), 2)
        self.guide = place(ti.f32, (B, N), 2)
        self.cmd = place(ti.f32, (B, N), 2)
        self.prev = place(ti.f32, (B, N), 2)
        self.vis_cell = place(ti.i32, (B, N))
        # What robot i sees and deposits on, for a method that keeps phi_e: vis_n runs of consecutive free
        # cells (first cell, length) from vis_pool[vis_first]. The pool holds the visibility table, then each
        # robot's own runs (from `own_runs`) for a cell the table leaves out.
        self.runs_per_robot = runs
        self.table_capacity = table_runs(cells, table)
        self.vis_first = place(ti.i32, (B, N))
        self.vis_n = place(ti.i32, (B, N))
        self.vis_pool = place(ti.i32, (self.table_capacity + B * N * runs,), 2)
        # The table: per cell (first run, runs), no runs where it holds none (a new state's fields are zero);
        # whether a robot has copied a cell's runs into it (or found no room); the copies since the table
        # last published them, as (cell, first run, runs); and its runs in use.
        self.table_span = place(ti.i32, (cells,), 2)
        self.table_noted = place(ti.i32, (cells,))
        self.noted = place(ti.i32, (cells,), 3)
        self.noted_n = place(ti.i32, (1,))
        self.table_fill = place(ti.i32, (1,))
        self.table_of = None  # the digest of the map and disk the table lists (kernels/sensing.py)
        # Spatial hash: robots sorted by bucket, rebuilt whenever positions change.
        self.bucket_of = place(ti.i32, (B, N))
        self.hash_start = place(ti.i32, (B, self.hash_capacity + 1))
        self.hash_fill = place(ti.i32, (B, self.hash_capacity))
        self.hash_ids = place(ti.i32, (B, N))
        self.unsettled = place(ti.i32, (B, N))  # the collision solver's: moved since its last turn
        self.record = place(ti.f32, (B, max(1, record_chunk), N), 3)
        self._tree = fb.finalize()
        self.map_shape = self.density_shape = (0, 0)
        self.robot_count = 0

    def load_scene(self, occ: np.ndarray, cspace: np.ndarray, reach: np.ndarray, density_free: np.ndarray,
                   disk: np.ndarray, bucket_cols: int, robots: int) -> None:
        """Put a scene in (the map's grids, sensing disk and bucket columns, the robot count); the rest of
        the state is left to `clear`. Kernels read the sizes from `dims`; `map_shape`, `density_shape` and
        `robot_count` say them to Python, which slices the capacity-sized fields with them."""
        H, W = occ.shape
        Hd, Wd = density_free.shape
        if H * W > self.cells or Hd * Wd > self.density_cells:
            raise ValueError(f"a {W} x {H} map does not fit a state of {self.cells} cells")
        if disk.shape[0] != self.disk_size:
            raise ValueError(f"a sensing disk of {disk.shape[0]} cells is not this state's {self.disk_size}")
        if not 0 < robots <= self.robot_capacity:
            raise ValueError(f"{robots} robots do not fit a state of {self.robot_capacity}")
        self.map_shape, self.density_shape, self.robot_count = (H, W), (Hd, Wd), robots
        dims = np.zeros(NUM_DIMS, np.int32)
        dims[[D_W, D_H, D_DW, D_DH, D_BUCKET_COLS]] = W, H, Wd, Hd, bucket_cols
        slots = hash_slots(robots)
        dims[[D_ROBOTS, D_HASH, D_HASH_COLS]] = robots, slots, hash_tile_columns(slots)
        self.dims.from_numpy(dims)

        def grid(values: np.ndarray, size: int, dtype) -> np.ndarray:
            out = np.zeros(size, dtype)
            out[: values.size] = values.reshape(-1)
            return out

        self.density_free.from_numpy(grid(density_free, self.density_cells, np.uint8))
        self.occ.from_numpy(grid(occ, self.cells, np.uint8))
        self.clearance.from_numpy(grid(wall_clearance(occ), self.cells, np.float32))
        self.cspace.from_numpy(grid(cspace, self.cells, np.uint8))
        self.reach.from_numpy(grid(reach, self.cells, np.uint8))
        self.disk.from_numpy(disk)
        rows, order, _ = disk_rows(disk)
        self.disk_rows.from_numpy(rows)
        self.disk_order.from_numpy(order)

    def destroy(self) -> None:
        self._tree.destroy()
