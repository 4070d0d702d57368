"""Line-of-sight sensing into the shared map, and the explore and density deposits."""

import hashlib

import numpy as np
import taichi as ti

from space_ti.kernels.pheromone import deposit_weight, rebase_if_due
from space_ti.kernels.state import C, D_DH, D_DW, D_H, D_ROBOTS, D_W, FREE, OBSTACLE, P, UNKNOWN


@ti.func
def grid_cell(p, size: ti.f32, W: ti.i32, H: ti.i32) -> ti.i32:
    """Flat index of the cell holding point p in a W x H grid of cells `size` metres wide, clamped to it."""
    inv = 1.0 / size
    cx = ti.min(ti.max(ti.cast(ti.floor(p.x * inv), ti.i32), 0), W - 1)
    cy = ti.min(ti.max(ti.cast(ti.floor(p.y * inv), ti.i32), 0), H - 1)
    return cy * W + cx


@ti.func
def cell_of(st: ti.template(), p) -> ti.i32:
    return grid_cell(p, st.consts[C.cell_size], st.dims[D_W], st.dims[D_H])


# Wall tests are skipped where the clearance bound exceeds the reach by this much (metres): float32
# rounding of the bound can then never hide a wall.
CLEAR_MARGIN = 1e-3


@ti.func
def far_from_walls(st: ti.template(), p, reach: ti.f32) -> ti.i32:
    """Whether no wall cell lies within `reach` of point p, from the clearance bound of p's cell: wall
    tests of robots in open space need no scan."""
    return ti.cast(st.clearance[cell_of(st, p)] * st.consts[C.cell_size] > reach + CLEAR_MARGIN, ti.i32)


@ti.func
def for_each_wall_cell(st: ti.template(), p, reach: ti.f32, visit: ti.template(), acc: ti.template()):
    """visit(st, lo, acc) for each wall cell (lo its lower-left corner in metres) of the square of cells
    within `reach` of p, row by row; for none when the clearance bound of p's cell rules walls out."""
    cell = st.consts[C.cell_size]
    span = ti.cast(ti.ceil(reach / cell), ti.i32)
    if far_from_walls(st, p, reach) == 1:
        span = -1
    cx = ti.cast(ti.floor(p.x / cell), ti.i32)
    cy = ti.cast(ti.floor(p.y / cell), ti.i32)
    for oy in range(-span, span + 1):
        for ox in range(-span, span + 1):
            x = ti.min(ti.max(cx + ox, 0), st.dims[D_W] - 1)
            y = ti.min(ti.max(cy + oy, 0), st.dims[D_H] - 1)
            if st.occ[y * st.dims[D_W] + x] == 1:
                visit(st, ti.math.vec2(x * cell, y * cell), acc)


@ti.func
def density_cell_of(st: ti.template(), p) -> ti.i32:
    return grid_cell(p, st.consts[C.density_cell], st.dims[D_DW], st.dims[D_DH])


@ti.func
def through(st: ti.template(), b: ti.i32, p: ti.i32, dy: ti.i32, dx: ti.i32, pdy: ti.i32, pdx: ti.i32,
            cy: ti.i32, cx: ti.i32) -> ti.i32:
    """Whether offset (dy, dx) is seen through parent p at (pdy, pdx): the parent is visible and free, and
    a diagonal step does not slip between two walls touching at a corner."""
    seen = ti.cast(st.scratch[b, p], ti.i32)
    if seen == 1 and dy != pdy and dx != pdx:
        W = st.dims[D_W]
        if st.occ[(cy + pdy) * W + cx + dx] == 1 and st.occ[(cy + dy) * W + cx + pdx] == 1:
            seen = 0
    return seen


@ti.func
def reveal_visible(st: ti.template(), b: ti.i32, c0: ti.i32):
    """Walk the visibility tree of the sensing disk from cell c0, revealing what is visible, and mark the
    visible free cells in scratch[b, :]. A cell is visible when one of its (at most two) parents on the line
    to the centre is visible and free."""
    # Each disk entry and grid cell is loaded once and `covered` is summed locally: in the fused tick the
    # optimiser does not merge repeated accesses by itself.
    W = st.dims[D_W]
    cy = c0 // W
    cx = c0 - cy * W
    added = 0
    revealed = st.revealed_n[b]
    for k in range(st.disk_size):
        dy = st.disk[k, 0]
        dx = st.disk[k, 1]
        seen = 1
        if st.disk[k, 4] >= 0:
            seen = through(st, b, st.disk[k, 4], dy, dx, st.disk[k, 2], st.disk[k, 3], cy, cx)
            if seen == 0 and st.disk[k, 7] >= 0:
                seen = through(st, b, st.disk[k, 7], dy, dx, st.disk[k, 5], st.disk[k, 6], cy, cx)
        transparent = 0
        if seen == 1:
            c = (cy + dy) * W + cx + dx
            wall = st.occ[c]
            if st.known[b, c] == UNKNOWN:
                st.known[b, c] = ti.cast(OBSTACLE if wall == 1 else FREE, ti.i8)
                st.revealed[b, revealed] = c
                revealed += 1
                if st.reach[c] == 1:
                    added += 1
            if wall == 0:
                transparent = 1
        st.scratch[b, k] = ti.cast(transparent, ti.u8)
    st.covered[b] = st.covered[b] + added
    st.revealed_n[b] = revealed
    st.sensed_from[b, c0] = ti.u8(1)


@ti.func
def list_runs(st: ti.template(), b: ti.i32, c0: ti.i32, base: ti.i32) -> ti.i32:
    """The free cells marked in scratch[b, :] by a walk from c0, as runs along the grid rows (first cell,
    length), into vis_pool[base], vis_pool[base + 1], ...: how many."""
    W = st.dims[D_W]
    cy = c0 // W
    cx = c0 - cy * W
    n = 0
    for r in range(st.disk_row_count):
        first = st.disk_rows[r, 2]
        length = st.disk_rows[r + 1, 2] - first if r + 1 < st.disk_row_count else st.disk_size - first
        row_start = (cy + st.disk_rows[r, 0]) * W + cx + st.disk_rows[r, 1]
        run = -1
        for j in range(length):
            if st.scratch[b, st.disk_order[first + j]] == 1:
                if run < 0:
                    run = j
            elif run >= 0:
                st.vis_pool[base + n] = ti.math.ivec2(row_start + run, j - run)
                n += 1
                run = -1
        if run >= 0:
            st.vis_pool[base + n] = ti.math.ivec2(row_start + run, length - run)
            n += 1
    return n


@ti.func
def copy_to_table(st: ti.template(), c0: ti.i32, own: ti.i32, n: ti.i32):
    """Copy the n runs a walk from c0 listed at vis_pool[own] into the table, where `publish_noted` makes them
    readable between launches: a robot of an environment running at once must not read them half copied."""
    if n > 0 and st.table_fill[0] <= st.table_capacity:  # the bound keeps the counter from overflowing
        first = ti.atomic_add(st.table_fill[0], n)
        if first + n <= st.table_capacity:
            for r in range(n):
                st.vis_pool[first + r] = st.vis_pool[own + r]
            st.noted[ti.atomic_add(st.noted_n[0], 1)] = ti.math.ivec3(c0, first, n)


@ti.func
def own_runs(st: ti.template(), b: ti.i32, i: ti.i32) -> ti.i32:
    """Where robot i of environment b lists its own runs in vis_pool."""
    return st.table_capacity + (b * st.robot_capacity + i) * st.runs_per_robot


# Deposits are plain read-add-writes: `+=` on a field is an atomic add in Taichi, a compare-and-swap loop
# for floats on the CPU, and an environment's robots run on one thread anyway.
@ti.func
def deposit_explore(st: ti.template(), b: ti.i32, i: ti.i32, w: ti.f32):
    first = st.vis_first[b, i]
    for r in range(st.vis_n[b, i]):
        run = st.vis_pool[first + r]
        for c in range(run[0], run[0] + run[1]):
            st.phi_v[b, c] = st.phi_v[b, c] + w


@ti.func
def deposit_density(st: ti.template(), b: ti.i32, i: ti.i32, w: ti.f32):
    c = density_cell_of(st, st.pos[b, i])
    st.rho_v[b, c] = st.rho_v[b, c] + w


@ti.func
def prepare_deposits(st: ti.template(), b: ti.i32, t: ti.i32) -> ti.math.vec2:
    """Rebase the fields if due; the weights of tick t's unit deposits (explore, density)."""
    ge = st.params[b, P.gamma_e]
    gr = st.params[b, P.gamma_rho]
    rebase_if_due(st.phi_v, st.phi_base, st.pow_e, b, t, ge, st.dims[D_W] * st.dims[D_H])
    rebase_if_due(st.rho_v, st.rho_base, st.pow_r, b, t, gr, st.dims[D_DW] * st.dims[D_DH])
    return ti.math.vec2(deposit_weight(st.phi_base, st.pow_e, b, t, ge),
                        deposit_weight(st.rho_base, st.pow_r, b, t, gr))


@ti.func
def sense_all(st: ti.template(), b: ti.i32):
    """Layer 1a for every robot of environment b, in robot order. What a robot sees depends only on its
    cell (and the static walls), so the visible set changes only when it changes cell, and a second look
    from a cell the environment has sensed from reveals nothing. The explore deposit needs the set listed:
    from the visibility table, or by a walk for a cell it does not hold, whose runs the first robot to walk
    the cell copies into it. A robot's runs are the same from either, so results do not depend on what the
    table holds."""
    listing = ti.cast(st.consts[C.keep_phi_e] > 0.0, ti.i32)
    for i in range(st.dims[D_ROBOTS]):
        c0 = cell_of(st, st.pos[b, i])
        if c0 != st.vis_cell[b, i]:
            st.vis_cell[b, i] = c0
            tabulated = st.table_span[c0]
            walk_to_list = listing == 1 and tabulated[1] == 0
            # One call site: the walk is the tick's largest function, and each inlined copy costs compile time.
            if walk_to_list or st.sensed_from[b, c0] == 0:
                reveal_visible(st, b, c0)
            if walk_to_list:
                own = own_runs(st, b, i)
                n = list_runs(st, b, c0, own)
                st.vis_first[b, i] = own
                st.vis_n[b, i] = n
                # Environments running at once may walk the same cell: the atomic lets one copy it.
                if ti.atomic_max(st.table_noted[c0], 1) == 0:
                    copy_to_table(st, c0, own, n)
            elif listing == 1:
                st.vis_first[b, i] = tabulated[0]
                st.vis_n[b, i] = tabulated[1]


@ti.func
def deposit_all(st: ti.template(), b: ti.i32, t: ti.i32):
    """Every robot's unit deposits of tick t into the fields the method keeps, in robot order (so sums are
    in a fixed order)."""
    w = prepare_deposits(st, b, t)
    explore = st.consts[C.keep_phi_e] > 0.0
    density = st.consts[C.keep_rho] > 0.0
    for i in range(st.dims[D_ROBOTS]):
        if explore:
            deposit_explore(st, b, i, w[0])
        if density:
            deposit_density(st, b, i, w[1])


@ti.kernel
def clear_table(st: ti.template()):
    for c in range(st.cells):
        st.table_span[c] = ti.math.ivec2(0, 0)
        st.table_noted[c] = 0
    st.noted_n[0] = 0
    st.table_fill[0] = 0


# The most ticks between two publications of the runs robots copied into the table, within one long step: a
# launch and a read of the count every 100 ticks cost under 1 % of a 16-robot tick's time.
TABLE_PERIOD = 100


@ti.kernel
def publish(st: ti.template(), n: ti.i32):
    for k in range(n):
        e = st.noted[k]
        st.table_span[e[0]] = ti.math.ivec2(e[1], e[2])


def start_table(st, occ: np.ndarray) -> None:
    """Keep the visibility table if it lists the loaded map (its walls and sensing disk), else empty it. A new
    state's table is empty: its fields start at zero."""
    digest = hashlib.sha1(repr(occ.shape).encode() + occ.tobytes() + st.disk.to_numpy().tobytes()).hexdigest()
    if st.table_of != digest:
        if st.table_of is not None:
            clear_table(st)
        st.table_of = digest


def publish_noted(st) -> None:
    """Make the runs robots copied into the visibility table since the last call readable. Where in the table
    they are follows the order environments running at once copied them; what a cell's runs are does not."""
    n = int(st.noted_n[0])
    if n:
        publish(st, n)
        st.noted_n[0] = 0
