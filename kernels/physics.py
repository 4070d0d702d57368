"""Rigid-disk contacts: robot-robot and robot-wall, resolved by Gauss-Seidel projection.

Robots are visited in id order and every push is applied at once, so the result is deterministic.
"""

import taichi as ti

from space_ti.kernels.neighbours import query_span, row_run
from space_ti.kernels.sensing import far_from_walls
from space_ti.kernels.state import C, COLLISION_SWEEPS, D_H, D_ROBOTS, D_W

vec2 = ti.math.vec2
# An overlap this small (0.1 mm, far below the tolerance, above float32 rounding of positions tens of
# metres from the origin) is left alone, so pushes that rounding undoes cannot keep robots unsettled.
SETTLED = 1e-4


@ti.func
def push_out_of_walls(st: ti.template(), b: ti.i32, i: ti.i32) -> ti.f32:
    """Move robot i so its disk clears every obstacle cell; returns the deepest penetration found. Most
    robots are far from any wall, which the clearance bound of their cell tells without a scan."""
    cell = st.consts[C.cell_size]
    radius = st.consts[C.robot_radius]
    p = st.pos[b, i]
    span = ti.cast(ti.ceil(radius / cell), ti.i32)
    if far_from_walls(st, p, radius) == 1:
        span = -1
    cx = ti.cast(ti.floor(p.x / cell), ti.i32)
    cy = ti.cast(ti.floor(p.y / cell), ti.i32)
    deepest = 0.0
    for oy in range(-span, span + 1):
        for ox in range(-span, span + 1):
            x = ti.min(ti.max(cx + ox, 0), st.dims[D_W] - 1)
            y = ti.min(ti.max(cy + oy, 0), st.dims[D_H] - 1)
            if st.occ[y * st.dims[D_W] + x] == 1:
                lo = vec2(x * cell, y * cell)
                q = ti.min(ti.max(p, lo), lo + cell)
                rel = p - q
                d = rel.norm()
                if d < radius:
                    deepest = ti.max(deepest, radius - d)
                    if d > 1e-7:
                        p += rel / d * (radius - d)
                    else:
                        # Centre inside the wall cell: leave by the nearest face.
                        centre = lo + 0.5 * cell
                        away = p - centre
                        if ti.abs(away.x) >= ti.abs(away.y):
                            p.x = centre.x + ti.math.sign(away.x + 1e-12) * (0.5 * cell + radius)
                        else:
                            p.y = centre.y + ti.math.sign(away.y + 1e-12) * (0.5 * cell + radius)
    st.pos[b, i] = p
    return deepest


@ti.func
def resolve_collisions(st: ti.template(), b: ti.i32):
    """Gauss-Seidel sweeps in robot order until no overlap exceeds the tolerance.

    Only robots moved since their last turn take a turn, checking every neighbour (in both directions):
    a pair neither of whose robots moved is still apart, so in a jam the later sweeps cost only the
    robots still being pushed, not the whole swarm. (Checking each pair only once per sweep measured
    slower: 12.1 against 8.1 collision CPU-ms per tick at KTH N = 4096.)
    """
    radius = st.consts[C.robot_radius]
    contact = 2.0 * radius
    for i in range(st.dims[D_ROBOTS]):
        st.unsettled[b, i] = 1
    for _ in range(COLLISION_SWEEPS):
        worst = 0.0
        for i in range(st.dims[D_ROBOTS]):
            if st.unsettled[b, i] == 0:
                continue
            st.unsettled[b, i] = 0
            moved = 0
            x0, x1, y0, y1 = query_span(st, st.pos[b, i], contact)
            for by in range(y0, y1 + 1):
                xa = x0
                while xa <= x1:
                    xa, q0, q1, lo, hi = row_run(st, b, by, xa, x1)
                    for q in range(q0, q1):
                        j = st.hash_ids[b, q]
                        if j != i and lo <= st.bucket_of[b, j] <= hi:
                            rel = st.pos[b, j] - st.pos[b, i]
                            d = rel.norm()
                            if d < contact - SETTLED:
                                worst = ti.max(worst, contact - d)
                                n = vec2(1.0, 0.0)
                                if d > 1e-9:
                                    n = rel / d
                                half = 0.5 * (contact - d)
                                st.pos[b, i] = st.pos[b, i] - half * n
                                st.pos[b, j] = st.pos[b, j] + half * n
                                st.unsettled[b, j] = 1
                                moved = 1
            deepest = push_out_of_walls(st, b, i)
            worst = ti.max(worst, deepest)
            if moved == 1 or deepest > SETTLED:
                st.unsettled[b, i] = 1
        if worst <= st.consts[C.overlap_tolerance]:
            break
