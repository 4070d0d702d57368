"""Per-tick measurements, written into per-environment curves so every metric is derived after the run
from integers and fixed-order sums."""

import taichi as ti

from space_ti.anatomy import ALIGNED_COS, CROSSING, FOLLOWING, HEAD_ON, JAM, JAM_SPEED_FRACTION
from space_ti.kernels.neighbours import for_each_neighbour
from space_ti.kernels.sensing import cell_of, for_each_wall_cell
from space_ti.kernels.state import C, D_ROBOTS, P


# What `touch_wall` reads (a point, the reach that counts as touching) and finds.
WallTouch = ti.types.struct(p=ti.math.vec2, reach=ti.f32, hit=ti.i32)


@ti.func
def touch_wall(st: ti.template(), lo, w: ti.template()):
    cell = st.consts[C.cell_size]
    if (w.p - ti.min(ti.max(w.p, lo), lo + cell)).norm() < w.reach:
        w.hit = 1


@ti.func
def near_wall(st: ti.template(), b: ti.i32, i: ti.i32, reach: ti.f32) -> ti.i32:
    w = WallTouch(p=st.pos[b, i], reach=reach, hit=0)
    for_each_wall_cell(st, w.p, reach, touch_wall, w)
    return w.hit


@ti.func
def encounter(st: ti.template(), b: ti.i32, i: ti.i32, j: ti.i32) -> ti.i32:
    """The kind of a contact (space_ti.anatomy.ENCOUNTERS): jam when both move slower than a fraction of the
    wheel speed, else head-on, following or crossing by the angle between the headings."""
    slow = ti.static(JAM_SPEED_FRACTION) * st.params[b, P.wheel_speed]
    kind = CROSSING
    if st.vel[b, i].norm() < slow and st.vel[b, j].norm() < slow:
        kind = JAM
    else:
        aligned = ti.cos(st.theta[b, i] - st.theta[b, j])
        if aligned < -ti.static(ALIGNED_COS):
            kind = HEAD_ON
        elif aligned > ti.static(ALIGNED_COS):
            kind = FOLLOWING
    return kind


# What `count_contact` and `dissect_contact` read (robot i's position, the contact distance) and count.
Contacts = ti.types.struct(p=ti.math.vec2, contact=ti.f32, pairs=ti.i32)


@ti.func
def in_contact(st: ti.template(), b: ti.i32, i: ti.i32, j: ti.i32, c: ti.template()) -> ti.i32:
    """Whether i and a later robot j are in contact: the one test both the count and the anatomy use, so the
    splits add up to the count."""
    touching = 0
    if j > i and (st.pos[b, j] - c.p).norm() < c.contact:
        touching = 1
    return touching


@ti.func
def count_contact(st: ti.template(), b: ti.i32, i: ti.i32, j: ti.i32, c: ti.template()):
    c.pairs += in_contact(st, b, i, j, c)


@ti.func
def dissect_contact(st: ti.template(), b: ti.i32, i: ti.i32, j: ti.i32, c: ti.template()):
    """A contact into the heat map at the pair's midpoint and into its encounter's counter; integer adds, so
    the totals do not depend on the order of the pairs."""
    if in_contact(st, b, i, j, c) == 1:
        st.heat[b, cell_of(st, 0.5 * (st.pos[b, i] + st.pos[b, j]))] += 1
        st.encounters[b, encounter(st, b, i, j)] += 1


@ti.func
def counts_contacts(st: ti.template(), b: ti.i32, t: ti.i32) -> ti.i32:
    """Whether tick t is one whose contacts the metrics count: after the start-up window, and not after the
    tick that reached the coverage target (the coverage is monotone, so the previous tick's tells)."""
    counted = 0
    if t > ti.cast(st.consts[C.startup_ticks], ti.i32):
        if ti.cast(st.cover_curve[b, t - 1], ti.f32) < st.consts[C.target_cells]:
            counted = 1
    return counted


@ti.func
def measure(st: ti.template(), b: ti.i32, t: ti.i32):
    """The tick's velocities (displacement since `drive` over the tick), contacts (robot pairs with centres
    closer than 2r + clearance) and, on a counted tick, their anatomy, robots within the clearance of a
    wall, path driven this tick, and coverage; marks the environment done at the coverage target."""
    for i in range(st.dims[D_ROBOTS]):
        st.vel[b, i] = (st.pos[b, i] - st.prev[b, i]) / st.consts[C.tick]
    radius = st.consts[C.robot_radius]
    contact = 2.0 * radius + st.consts[C.contact_clearance]
    c = Contacts(p=ti.math.vec2(0.0, 0.0), contact=contact, pairs=0)
    walls = 0
    path = 0.0
    for i in range(st.dims[D_ROBOTS]):
        c.p = st.pos[b, i]
        for_each_neighbour(st, b, i, c.p, contact, count_contact, c)
        walls += near_wall(st, b, i, radius + st.consts[C.contact_clearance])
        path += st.vel[b, i].norm() * st.consts[C.tick]
    # The anatomy in a second pass, run only on a counted tick with contacts: its stores inside the counting
    # loop, which runs every tick, made every tick slower (docs/performance.md).
    if c.pairs > 0 and counts_contacts(st, b, t) == 1:
        for i in range(st.dims[D_ROBOTS]):
            c.p = st.pos[b, i]
            for_each_neighbour(st, b, i, c.p, contact, dissect_contact, c)
    st.contact_curve[b, t] = c.pairs
    st.wall_curve[b, t] = walls
    st.path_curve[b, t] = path
    st.cover_curve[b, t] = st.covered[b]
    if st.consts[C.stop_at_target] > 0.0 and ti.cast(st.covered[b], ti.f32) >= st.consts[C.target_cells]:
        st.done[b] = 1
