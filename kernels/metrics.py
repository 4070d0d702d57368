"""Per-tick measurements, written into per-environment curves so every metric is derived after the run
from integers and fixed-order sums."""

import taichi as ti

from space_ti.kernels.neighbours import query_span, row_run
from space_ti.kernels.sensing import far_from_walls
from space_ti.kernels.state import C, D_H, D_ROBOTS, D_W


@ti.func
def near_wall(st: ti.template(), b: ti.i32, i: ti.i32, reach: ti.f32) -> ti.i32:
    cell = st.consts[C.cell_size]
    p = st.pos[b, i]
    span = ti.cast(ti.ceil(reach / cell), ti.i32)
    if far_from_walls(st, p, reach) == 1:
        span = -1
    cx = ti.cast(ti.floor(p.x / cell), ti.i32)
    cy = ti.cast(ti.floor(p.y / cell), ti.i32)
    hit = 0
    for oy in range(-span, span + 1):
        for ox in range(-span, span + 1):
            x = ti.min(ti.max(cx + ox, 0), st.dims[D_W] - 1)
            y = ti.min(ti.max(cy + oy, 0), st.dims[D_H] - 1)
            if st.occ[y * st.dims[D_W] + x] == 1:
                lo = ti.math.vec2(x * cell, y * cell)
                if (p - ti.min(ti.max(p, lo), lo + cell)).norm() < reach:
                    hit = 1
    return hit


@ti.func
def measure(st: ti.template(), b: ti.i32, t: ti.i32):
    """The tick's velocities (displacement since `drive` over the tick), contacts (robot pairs with centres
    closer than 2r + clearance), robots within the clearance of a wall, path driven this tick, and
    coverage; marks the environment done at the coverage target."""
    for i in range(st.dims[D_ROBOTS]):
        st.vel[b, i] = (st.pos[b, i] - st.prev[b, i]) / st.consts[C.tick]
    radius = st.consts[C.robot_radius]
    contact = 2.0 * radius + st.consts[C.contact_clearance]
    pairs = 0
    walls = 0
    path = 0.0
    for i in range(st.dims[D_ROBOTS]):
        p = st.pos[b, i]
        x0, x1, y0, y1 = query_span(st, p, contact)
        for by in range(y0, y1 + 1):
            xa = x0
            while xa <= x1:
                xa, q0, q1, lo, hi = row_run(st, b, by, xa, x1)
                for q in range(q0, q1):
                    j = st.hash_ids[b, q]
                    if j > i and lo <= st.bucket_of[b, j] <= hi and (st.pos[b, j] - p).norm() < contact:
                        pairs += 1
        walls += near_wall(st, b, i, radius + st.consts[C.contact_clearance])
        path += st.vel[b, i].norm() * st.consts[C.tick]
    st.contact_curve[b, t] = pairs
    st.wall_curve[b, t] = walls
    st.path_curve[b, t] = path
    st.cover_curve[b, t] = st.covered[b]
    if st.consts[C.stop_at_target] > 0.0 and ti.cast(st.covered[b], ti.f32) >= st.consts[C.target_cells]:
        st.done[b] = 1
