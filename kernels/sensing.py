"""Line-of-sight sensing into the shared map, and the explore and density deposits."""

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
def refresh_visibility(st: ti.template(), b: ti.i32, i: ti.i32, c0: ti.i32, listing: ti.i32):
    """Walk the visibility tree of the sensing disk from cell c0: reveal what is visible, then, if `listing`,
    list the visible free cells as runs along the grid rows.

    A cell is visible when one of its (at most two) parents on the line to the centre is visible and free.
    """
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
    st.vis_cell[b, i] = c0
    if listing == 1:
        list_visible_runs(st, b, i, c0)


@ti.func
def list_visible_runs(st: ti.template(), b: ti.i32, i: ti.i32, c0: ti.i32):
    """Robot i's visible free cells from cell c0, marked in scratch[b, :] by the walk, as runs along the rows."""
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
                st.vis_run[b, i, n] = ti.math.ivec2(row_start + run, j - run)
                n += 1
                run = -1
        if run >= 0:
            st.vis_run[b, i, n] = ti.math.ivec2(row_start + run, length - run)
            n += 1
    st.vis_n[b, i] = n


# Deposits are plain read-add-writes: `+=` on a field is an atomic add in Taichi, a compare-and-swap loop
# for floats on the CPU, and an environment's robots run on one thread anyway.
@ti.func
def deposit_explore(st: ti.template(), b: ti.i32, i: ti.i32, w: ti.f32):
    for r in range(st.vis_n[b, i]):
        run = st.vis_run[b, i, r]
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
    cell (and the static walls), so the visible set is recomputed only when it changes cell. Only the explore
    deposit needs the set listed; without it a cell the environment has already sensed from is skipped, as a
    second look from it reveals nothing."""
    listing = ti.cast(st.consts[C.keep_phi_e] > 0.0, ti.i32)
    for i in range(st.dims[D_ROBOTS]):
        c0 = cell_of(st, st.pos[b, i])
        if c0 != st.vis_cell[b, i]:
            if listing == 1 or st.sensed_from[b, c0] == 0:
                refresh_visibility(st, b, i, c0, listing)
            else:
                st.vis_cell[b, i] = c0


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
