"""Rigid-disk contacts: robot-robot and robot-wall, resolved by Gauss-Seidel projection.

Robots are visited in id order and every push is applied at once, so the result is deterministic.
"""

import taichi as ti

from space_ti.kernels.neighbours import for_each_neighbour
from space_ti.kernels.sensing import for_each_wall_cell
from space_ti.kernels.state import C, COLLISION_SWEEPS, D_ROBOTS

vec2 = ti.math.vec2
# An overlap this small (0.1 mm, far below the tolerance, above float32 rounding of positions tens of
# metres from the origin) is left alone, so pushes that rounding undoes cannot keep robots unsettled.
SETTLED = 1e-4


# What `push_out` reads (the cell edge, the robot radius) and changes (the robot's position, the deepest
# penetration met).
WallPush = ti.types.struct(p=vec2, cell=ti.f32, radius=ti.f32, deepest=ti.f32)


@ti.func
def push_out(st: ti.template(), lo, w: ti.template()):
    """Move the disk at w.p clear of the wall cell with lower-left corner lo."""
    cell, radius = w.cell, w.radius
    q = ti.min(ti.max(w.p, lo), lo + cell)
    rel = w.p - q
    d = rel.norm()
    if d < radius:
        w.deepest = ti.max(w.deepest, radius - d)
        if d > 1e-7:
            w.p += rel / d * (radius - d)
        else:
            # Centre inside the wall cell: leave by the nearest face.
            centre = lo + 0.5 * cell
            away = w.p - centre
            if ti.abs(away.x) >= ti.abs(away.y):
                w.p.x = centre.x + ti.math.sign(away.x + 1e-12) * (0.5 * cell + radius)
            else:
                w.p.y = centre.y + ti.math.sign(away.y + 1e-12) * (0.5 * cell + radius)


@ti.func
def push_out_of_walls(st: ti.template(), b: ti.i32, i: ti.i32) -> ti.f32:
    """Move robot i so its disk clears every obstacle cell; returns the deepest penetration found. Most
    robots are far from any wall, which the clearance bound of their cell tells without a scan."""
    w = WallPush(p=st.pos[b, i], cell=st.consts[C.cell_size], radius=st.consts[C.robot_radius], deepest=0.0)
    for_each_wall_cell(st, w.p, w.radius, push_out, w)
    st.pos[b, i] = w.p
    return w.deepest


# What `push_apart` reads (the contact distance) and sums (the largest overlap, whether robot i moved).
Overlap = ti.types.struct(contact=ti.f32, worst=ti.f32, moved=ti.i32)


@ti.func
def push_apart(st: ti.template(), b: ti.i32, i: ti.i32, j: ti.i32, o: ti.template()):
    rel = st.pos[b, j] - st.pos[b, i]
    d = rel.norm()
    if d < o.contact - SETTLED:
        o.worst = ti.max(o.worst, o.contact - d)
        n = vec2(1.0, 0.0)
        if d > 1e-9:
            n = rel / d
        half = 0.5 * (o.contact - d)
        st.pos[b, i] = st.pos[b, i] - half * n
        st.pos[b, j] = st.pos[b, j] + half * n
        st.unsettled[b, j] = 1
        o.moved = 1


@ti.func
def resolve_collisions(st: ti.template(), b: ti.i32):
    """Gauss-Seidel sweeps in robot order until no overlap exceeds the tolerance.

    Only robots moved since their last turn take a turn, checking every neighbour (in both directions):
    a pair neither of whose robots moved is still apart, so in a jam the later sweeps cost only the
    robots still being pushed, not the whole swarm. (Checking each pair only once per sweep is slower in
    dense crowds; docs/performance.md has the measurement.)
    """
    radius = st.consts[C.robot_radius]
    contact = 2.0 * radius
    for i in range(st.dims[D_ROBOTS]):
        st.unsettled[b, i] = 1
    for _ in range(COLLISION_SWEEPS):
        o = Overlap(contact=contact, worst=0.0, moved=0)
        for i in range(st.dims[D_ROBOTS]):
            if st.unsettled[b, i] == 0:
                continue
            st.unsettled[b, i] = 0
            o.moved = 0
            for_each_neighbour(st, b, i, st.pos[b, i], contact, push_apart, o)
            deepest = push_out_of_walls(st, b, i)
            o.worst = ti.max(o.worst, deepest)
            if o.moved == 1 or deepest > SETTLED:
                st.unsettled[b, i] = 1
        if o.worst <= st.consts[C.overlap_tolerance]:
            break
