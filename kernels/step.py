"""The tick, as named phases in a fixed order (ARGoS-style), fused into one kernel.

A launch costs tens of microseconds here, so one launch runs many ticks: environments run in parallel
and each runs its ticks serially, robot by robot. That order is what makes a run bit-identical whatever
the thread count, and a batched seed identical to the same seed run alone.
"""

import math

import taichi as ti

from space_ti.kernels.control import drive, reactive_command
from space_ti.kernels.frontier import frontier_bfs
from space_ti.kernels.metrics import measure
from space_ti.kernels.neighbours import build_hash
from space_ti.kernels.pheromone import rebase
from space_ti.kernels.physics import resolve_collisions
from space_ti.kernels.rng import STREAM_HEADING, STREAM_PLACEMENT, uniform
from space_ti.kernels.sensing import sense_and_deposit
from space_ti.kernels.state import (C_CONTACT, C_DT, C_FIELD_PERIOD, D_DH, D_DW, D_H, D_ROBOTS, D_W, P_GE, P_GR,
                                    UNKNOWN)


@ti.func
def update_fields(st: ti.template(), method: ti.template(), b: ti.i32, t: ti.i32):
    if t % ti.cast(st.consts[C_FIELD_PERIOD], ti.i32) == 0:
        frontier_bfs(st, b)
        method.update_fields(st, b, t)


@ti.func
def act(st: ti.template(), method: ti.template(), b: ti.i32, t: ti.i32):
    """Guidance (per method), then the shared reactive layer, all decided from the same positions; then
    every robot drives."""
    for i in range(st.dims[D_ROBOTS]):
        st.guide[b, i] = method.guidance(st, b, i, t)
    for i in range(st.dims[D_ROBOTS]):
        st.cmd[b, i] = reactive_command(st, b, i)
    for i in range(st.dims[D_ROBOTS]):
        st.prev[b, i] = st.pos[b, i]
        drive(st, b, i, st.cmd[b, i])


@ti.func
def scatter(st: ti.template(), b: ti.i32):
    """Seeded start: each robot moves up to gap/2 off its lattice point (so disks still do not overlap)
    and gets a uniform random heading."""
    seed = st.seed[b]
    gap = st.consts[C_CONTACT]
    for i in range(st.dims[D_ROBOTS]):
        a = 2.0 * math.pi * uniform(seed, i, 0, STREAM_PLACEMENT)
        r = 0.5 * gap * ti.sqrt(uniform(seed, i, 1, STREAM_PLACEMENT))
        st.pos[b, i] = st.pos[b, i] + r * ti.math.vec2(ti.cos(a), ti.sin(a))
        st.theta[b, i] = math.pi * (2.0 * uniform(seed, i, 0, STREAM_HEADING) - 1.0)


@ti.func
def tick(st: ti.template(), method: ti.template(), b: ti.i32, t: ti.i32):
    """Tick t >= 1 in full. Tick -1 places the robots (scatter, then contacts resolved) and tick 0 senses
    and builds the fields without moving: the start shares the tick's phases, so it adds no kernel to
    parse and compile."""
    if t >= 0:
        # sense -> deposit -> evaporate (implicit in the scaled fields)
        sense_and_deposit(st, b, t)
        # fields (D_f every T_f ticks, plus whatever the method keeps)
        update_fields(st, method, b, t)
    if t > 0:
        # guidance -> reactive layer -> drive
        act(st, method, b, t)
    if t < 0:
        scatter(st, b)
    if t != 0:
        # collide
        build_hash(st, b)
        resolve_collisions(st, b)
    build_hash(st, b)
    if t > 0:
        for i in range(st.dims[D_ROBOTS]):
            st.vel[b, i] = (st.pos[b, i] - st.prev[b, i]) / st.consts[C_DT]
    if t >= 0:
        # measure
        measure(st, b, t)


@ti.kernel
def clear(st: ti.template()):
    """Everything a run accumulates back to its start: one launch instead of a fill per field, since every
    kernel costs start-up time to parse and compile."""
    for b, c in ti.ndrange(st.envs, st.dims[D_W] * st.dims[D_H]):
        st.known[b, c] = ti.cast(UNKNOWN, ti.i8)
        st.phi_v[b, c] = 0.0
    for b, c in ti.ndrange(st.envs, st.dims[D_DW] * st.dims[D_DH]):
        st.rho_v[b, c] = 0.0
    for b, t in ti.ndrange(st.envs, st.max_ticks + 1):
        st.cover_curve[b, t] = 0
        st.contact_curve[b, t] = 0
        st.wall_curve[b, t] = 0
        st.path_curve[b, t] = 0.0
    for b, i in ti.ndrange(st.envs, st.robot_capacity):
        st.vel[b, i] = ti.math.vec2(0.0, 0.0)
        st.guide[b, i] = ti.math.vec2(0.0, 0.0)
        st.cmd[b, i] = ti.math.vec2(0.0, 0.0)
        st.vis_n[b, i] = 0
        st.vis_cell[b, i] = -1
    for b in range(st.envs):
        st.phi_base[b] = 0
        st.rho_base[b] = 0
        st.covered[b] = 0
        st.done[b] = 0
        st.tick[b] = -2  # tick -1 places the robots, tick 0 starts the fields


@ti.kernel
def rebase_fields(st: ti.template()):
    """Bring both fields' bases to the present, so the decays can change without changing any value."""
    for b in range(st.envs):
        t = st.tick[b]
        rebase(st.phi_v, st.phi_base, st.pow_e, b, t, st.params[b, P_GE], st.dims[D_W] * st.dims[D_H])
        rebase(st.rho_v, st.rho_base, st.pow_r, b, t, st.params[b, P_GR], st.dims[D_DW] * st.dims[D_DH])


@ti.kernel
def advance(st: ti.template(), method: ti.template(), ticks: ti.i32, record_from: ti.i32,
            record: ti.template()):
    """Run up to `ticks` ticks in every environment that is not done; with `record`, store the poses of
    each tick t >= record_from at record[b, t - record_from]."""
    for b, spare in ti.ndrange(st.envs, st.spread):
        if spare > 0:
            continue
        for _ in range(ticks):
            if st.done[b] == 0 and st.tick[b] < st.max_ticks:
                t = st.tick[b] + 1
                tick(st, method, b, t)
                st.tick[b] = t
                if ti.static(record):
                    if t >= record_from:
                        for i in range(st.dims[D_ROBOTS]):
                            p = st.pos[b, i]
                            st.record[b, t - record_from, i] = ti.math.vec3(p.x, p.y, st.theta[b, i])
