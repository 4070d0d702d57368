"""Layer 1 guidance from field gradients, Layer 2 reactive safety, and the differential drive.

Gradients are four-neighbour central differences at the robot's own cell; a neighbour that is an obstacle
or unreachable takes the centre's value (flat), so no gradient points into a wall or beyond the known map.
"""

import math

import taichi as ti

from space_ti.kernels.pheromone import field_value
from space_ti.kernels.sensing import cell_of, density_cell_of, far_from_walls
from space_ti.kernels.state import C, D_DH, D_DW, D_W, FAR, FREE, NEIGHBOURS4, P, PROX_RAYS
from space_ti.kernels.neighbours import for_each_neighbour

vec2 = ti.math.vec2


@ti.func
def unit(v) -> vec2:
    n = v.norm()
    r = vec2(0.0, 0.0)
    if n > 1e-12:
        r = v / n
    return r


@ti.func
def central_difference(nb) -> vec2:
    """The gradient from the values at the NEIGHBOURS4 (west, east, south, north)."""
    return vec2(nb[1] - nb[0], nb[3] - nb[2]) * 0.5


@ti.func
def rim_distance(grid: ti.template(), row: ti.i32, c: ti.i32, W: ti.i32) -> ti.i32:
    """A wavefront distance grid[row, :] at cell c; a cell outside the wavefront's domain (the thin rim
    by a wall, where a robot may stand) reads as if the wavefront had taken one more step onto it."""
    d = grid[row, c]
    if d >= FAR:
        d = ti.min(ti.min(grid[row, c + 1], grid[row, c - 1]), ti.min(grid[row, c + W], grid[row, c - W]))
        if d < FAR:
            d += 1
    return d


@ti.func
def distance_gradient(grid: ti.template(), row: ti.i32, c: ti.i32, W: ti.i32):
    """Gradient of a wavefront distance grid[row, :] at cell c, neighbours it does not reach read flat;
    and the distance at c (FAR: none, and the gradient is zero)."""
    d0 = rim_distance(grid, row, c, W)
    g = vec2(0.0, 0.0)
    if d0 < FAR:
        nb = ti.Vector([0.0, 0.0, 0.0, 0.0])
        for k in ti.static(range(4)):
            d = grid[row, c + ti.static(NEIGHBOURS4[k][0]) + ti.static(NEIGHBOURS4[k][1]) * W]
            nb[k] = ti.cast(d if d < FAR else d0, ti.f32)
        g = central_difference(nb)
    return g, d0


@ti.func
def explore_gradient(st: ti.template(), b: ti.i32, c: ti.i32, t: ti.i32) -> vec2:
    """Gradient of phi_e on the occupancy grid; cells not known to be free are flat."""
    W = st.dims[D_W]
    gamma = st.params[b, P.gamma_e]
    v0 = field_value(st.phi_v, st.phi_base, st.pow_e, b, c, t, gamma)
    nb = ti.Vector([v0, v0, v0, v0])
    for k in ti.static(range(4)):
        n = c + ti.static(NEIGHBOURS4[k][0]) + ti.static(NEIGHBOURS4[k][1]) * W
        if st.known[b, n] == FREE:
            nb[k] = field_value(st.phi_v, st.phi_base, st.pow_e, b, n, t, gamma)
    return central_difference(nb)


@ti.func
def density_gradient(st: ti.template(), b: ti.i32, p, t: ti.i32) -> vec2:
    """Gradient of rho on the density grid; cells outside the map or without free space are flat."""
    Wd, Hd = st.dims[D_DW], st.dims[D_DH]
    c = density_cell_of(st, p)
    cy = c // Wd
    cx = c - cy * Wd
    gamma = st.params[b, P.gamma_rho]
    v0 = field_value(st.rho_v, st.rho_base, st.pow_r, b, c, t, gamma)
    nb = ti.Vector([v0, v0, v0, v0])
    for k in ti.static(range(4)):
        nx = cx + ti.static(NEIGHBOURS4[k][0])
        ny = cy + ti.static(NEIGHBOURS4[k][1])
        if 0 <= nx < Wd and 0 <= ny < Hd:
            n = ny * Wd + nx
            if st.density_free[n] == 1:
                nb[k] = field_value(st.rho_v, st.rho_base, st.pow_r, b, n, t, gamma)
    return central_difference(nb)


@ti.func
def repellent_terms(st: ti.template(), b: ti.i32, i: ti.i32, c: ti.i32, t: ti.i32, attraction) -> vec2:
    """attraction + w_e unit(-grad phi_e) + w_rho unit(-grad rho) for robot i at cell c, summed in that order.
    The method's choice of terms arrives as effective weights in `params` (zero for an unused term)."""
    g = attraction
    if st.params[b, P.w_e] > 0.0:
        g += st.params[b, P.w_e] * unit(-explore_gradient(st, b, c, t))
    if st.params[b, P.w_rho] > 0.0:
        g += st.params[b, P.w_rho] * unit(-density_gradient(st, b, st.pos[b, i], t))
    return g


@ti.func
def field_guidance(st: ti.template(), b: ti.i32, i: ti.i32, t: ti.i32) -> vec2:
    """g_i = w_f unit(-grad D_f) + w_e unit(-grad phi_e) + w_rho unit(-grad rho), world frame (eq. 3)."""
    c = cell_of(st, st.pos[b, i])
    grad, _ = distance_gradient(st.dist, b, c, st.dims[D_W])
    return repellent_terms(st, b, i, c, t, st.params[b, P.w_f] * unit(-grad))


@ti.func
def proximity_vector(st: ti.template(), b: ti.i32, i: ti.i32) -> vec2:
    """r_i from a ring of PROX_RAYS rays, robot frame: away from the nearest obstacles, magnitude in [0, 1]."""
    p = st.pos[b, i]
    th = st.theta[b, i]
    ct, sn = ti.cos(th), ti.sin(th)
    radius = st.consts[C.robot_radius]
    reach = st.consts[C.proximity_range]
    step = 0.5 * st.consts[C.cell_size]
    steps = ti.cast(ti.ceil(reach / step), ti.i32)
    acc = vec2(0.0, 0.0)
    total = 0.0
    strongest = 0.0
    # Rays cannot reach a wall from a cell this far from every wall: all readings are zero.
    if far_from_walls(st, p, radius + reach) == 0:
        for k in ti.static(range(PROX_RAYS)):
            ax = ti.static(math.cos(2 * math.pi * k / PROX_RAYS))
            ay = ti.static(math.sin(2 * math.pi * k / PROX_RAYS))
            d = vec2(ct * ax - sn * ay, sn * ax + ct * ay)
            reading = 0.0
            for s in range(steps):
                gap = ti.min((s + 1) * step, reach)
                if st.occ[cell_of(st, p + d * (radius + gap))] == 1:
                    reading = 1.0 - gap / reach
                    break
            acc += reading * vec2(ax, ay)
            total += reading
            strongest = ti.max(strongest, reading)
    r = vec2(0.0, 0.0)
    if total > 0.0:
        r = -acc / total * strongest
    return r


# What `repel` reads (robot i's position, heading cosine and sine, d_n, w_t) and sums (push, side).
Repulsion = ti.types.struct(p=vec2, ct=ti.f32, sn=ti.f32, dn=ti.f32, wt=ti.f32, push=vec2, side=vec2)


@ti.func
def repel(st: ti.template(), b: ti.i32, i: ti.i32, j: ti.i32, r: ti.template()):
    """Neighbour j's share of robot i's repulsion a(d)(-b_ij), robot frame, and of the handed sidestep."""
    rel = st.pos[b, j] - r.p
    d = rel.norm()
    if d < r.dn and d > 1e-9:
        a = 1.0 - d / r.dn
        bw = rel / d
        br = vec2(r.ct * bw.x + r.sn * bw.y, -r.sn * bw.x + r.ct * bw.y)
        r.push -= a * br
        if r.wt > 0.0 and br.x > 0.0 and (st.vel[b, j] - st.vel[b, i]).dot(bw) < 0.0:
            r.side += a * vec2(br.y, -br.x)


@ti.func
def reactive_command(st: ti.template(), b: ti.i32, i: ti.i32) -> vec2:
    """Layer 2 (eq. 4): u_i = R(theta)^T g_i + w_n sum a(d)(-b_ij) + w_o r_i, then the paper's forward and
    turn rates. Returns (linear speed, angular rate) from the clamped wheel speeds.

    The handed tangential term (weight P.w_t, zero except for the lane method) sidesteps to the right of the
    line of sight for a neighbour ahead that is closing in.
    """
    p = st.pos[b, i]
    th = st.theta[b, i]
    ct, sn = ti.cos(th), ti.sin(th)
    g = st.guide[b, i]
    u = vec2(ct * g.x + sn * g.y, -sn * g.x + ct * g.y)
    r = Repulsion(p=p, ct=ct, sn=sn, dn=st.params[b, P.d_n], wt=st.params[b, P.w_t], push=vec2(0.0, 0.0),
                  side=vec2(0.0, 0.0))
    for_each_neighbour(st, b, i, p, r.dn, repel, r)
    u += st.params[b, P.w_n] * r.push + r.wt * r.side + st.params[b, P.w_o] * proximity_vector(st, b, i)
    e = 0.0
    if u.norm() > 1e-12:
        e = ti.atan2(u.y, u.x)
    v = st.params[b, P.wheel_speed]
    forward = v * ti.max(0.0, ti.cos(e))
    turn = v * ti.tanh(2.0 * e)
    left = ti.min(ti.max(forward - turn, -v), v)
    right = ti.min(ti.max(forward + turn, -v), v)
    return vec2(0.5 * (left + right), (right - left) / st.consts[C.wheel_base])


@ti.func
def drive(st: ti.template(), b: ti.i32, i: ti.i32, cmd):
    """Differential-drive pose integration over one tick (midpoint heading)."""
    dt = st.consts[C.tick]
    th = st.theta[b, i]
    mid = th + 0.5 * cmd.y * dt
    step = cmd.x * dt * vec2(ti.cos(mid), ti.sin(mid))
    st.pos[b, i] = st.pos[b, i] + step
    th += cmd.y * dt
    if th > math.pi:
        th -= 2 * math.pi
    elif th < -math.pi:
        th += 2 * math.pi
    st.theta[b, i] = th
