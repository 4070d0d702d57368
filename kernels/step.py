"""The tick: named phases in a fixed order (the paper's Algorithm 1), fused into one kernel.

Every phase is a Taichi function of (state, method, environment, tick). Three phase lists are the three
kinds of tick: tick -1 places the robots, tick 0 senses and builds the first fields without moving, and
every later tick is TICK. The same names drive the bench's per-stage kernels (space_ti.bench_phases) and
the NumPy reference (space_ti.reference.PHASES).

A launch costs tens of microseconds here, so one launch runs many ticks: environments run in parallel
and each runs its ticks serially, robot by robot. That order is what makes a run bit-identical whatever
the thread count, and a batched seed identical to the same seed run alone.
"""

import math

import taichi as ti

from space_ti.anatomy import ENCOUNTERS
from space_ti.kernels import control, metrics, physics, sensing
from space_ti.kernels.frontier import frontier_bfs, update_frontier_distance
from space_ti.kernels.neighbours import build_hash
from space_ti.kernels.pheromone import rebase
from space_ti.kernels.rng import STREAM_HEADING, STREAM_PLACEMENT, uniform
from space_ti.kernels.state import C, D_DH, D_DW, D_H, D_ROBOTS, D_W, OFF_GRAPH_FAR, P, UNKNOWN


@ti.func
def scatter(st: ti.template(), method: ti.template(), b: ti.i32, t: ti.i32):
    """Seeded start: each robot moves up to gap/2 off its lattice point (so disks still do not overlap)
    and gets a uniform random heading."""
    seed = st.seed[b]
    gap = st.consts[C.start_gap]
    for i in range(st.dims[D_ROBOTS]):
        a = 2.0 * math.pi * uniform(seed, i, 0, STREAM_PLACEMENT)
        r = 0.5 * gap * ti.sqrt(uniform(seed, i, 1, STREAM_PLACEMENT))
        st.pos[b, i] = st.pos[b, i] + r * ti.math.vec2(ti.cos(a), ti.sin(a))
        st.theta[b, i] = math.pi * (2.0 * uniform(seed, i, 0, STREAM_HEADING) - 1.0)


@ti.func
def stand(st: ti.template(), method: ti.template(), b: ti.i32, t: ti.i32):
    """The robots stand where they were placed: the velocity `measure` reads is zero."""
    for i in range(st.dims[D_ROBOTS]):
        st.prev[b, i] = st.pos[b, i]


@ti.func
def sense(st: ti.template(), method: ti.template(), b: ti.i32, t: ti.i32):
    sensing.sense_all(st, b)


@ti.func
def deposit(st: ti.template(), method: ti.template(), b: ti.i32, t: ti.i32):
    """Unit deposits; evaporation is implicit in the scaled fields (kernels/pheromone.py)."""
    sensing.deposit_all(st, b, t)


@ti.func
def fields(st: ti.template(), method: ti.template(), b: ti.i32, t: ti.i32):
    """Every T_f ticks: D_f if the method keeps it, then whatever fields the method keeps itself."""
    if t % ti.cast(st.consts[C.field_period_ticks], ti.i32) == 0:
        if st.consts[C.keep_D_f] > 0.0:
            update_frontier_distance(st, b)
        else:
            st.revealed_n[b] = 0  # the cells revealed since the last update, which no D_f update reads
        method.update_fields(st, b, t)


@ti.func
def guidance(st: ti.template(), method: ti.template(), b: ti.i32, t: ti.i32):
    for i in range(st.dims[D_ROBOTS]):
        st.guide[b, i] = method.guidance(st, b, i, t)


@ti.func
def react(st: ti.template(), method: ti.template(), b: ti.i32, t: ti.i32):
    """The shared reactive layer, every robot deciding from the same positions."""
    for i in range(st.dims[D_ROBOTS]):
        st.cmd[b, i] = control.reactive_command(st, b, i)


@ti.func
def drive(st: ti.template(), method: ti.template(), b: ti.i32, t: ti.i32):
    for i in range(st.dims[D_ROBOTS]):
        st.prev[b, i] = st.pos[b, i]
        control.drive(st, b, i, st.cmd[b, i])


@ti.func
def collide(st: ti.template(), method: ti.template(), b: ti.i32, t: ti.i32):
    """Robots have moved: the solver's queries need the hash of the moved positions, and `measure` and the
    next tick's queries the hash of the settled ones."""
    build_hash(st, b)
    physics.resolve_collisions(st, b)
    build_hash(st, b)


@ti.func
def measure(st: ti.template(), method: ti.template(), b: ti.i32, t: ti.i32):
    metrics.measure(st, b, t)


# Every phase, in the one order all lists follow.
PHASES = {f.__name__: f for f in (scatter, stand, sense, deposit, fields, guidance, react, drive, collide, measure)}
PLACEMENT = ("scatter", "collide")  # tick -1
START = ("stand", "sense", "deposit", "fields", "measure")  # tick 0
TICK = ("sense", "deposit", "fields", "guidance", "react", "drive", "collide", "measure")  # ticks 1, 2, ...
KINDS = (PLACEMENT, START, TICK)
for _kind in KINDS:
    assert [p for p in PHASES if p in _kind] == list(_kind), f"{_kind} is out of phase order"
# Per phase, the kinds of tick it runs in, as bits: one inlined copy of each phase serves all three kinds.
_RUNS_IN = tuple(sum(1 << k for k, kind in enumerate(KINDS) if name in kind) for name in PHASES)
_FUNCS = tuple(PHASES.values())


@ti.func
def tick(st: ti.template(), method: ti.template(), b: ti.i32, t: ti.i32):
    kind = ti.min(t, 1) + 1  # the index in KINDS of tick t >= -1
    for k in ti.static(range(len(PHASES))):
        if (ti.static(_RUNS_IN[k]) >> kind) & 1 == 1:
            ti.static(_FUNCS[k])(st, method, b, t)


@ti.kernel
def clear(st: ti.template()):
    """Everything a run accumulates back to its start: one launch instead of a fill per field, since every
    kernel costs start-up time to parse and compile."""
    for b, c in ti.ndrange(st.envs, st.dims[D_W] * st.dims[D_H]):
        st.known[b, c] = ti.cast(UNKNOWN, ti.i8)
        st.sensed_from[b, c] = ti.u8(0)
        st.dist[b, c] = OFF_GRAPH_FAR  # D_f of a map with nothing known, which the first update starts from
        st.phi_v[b, c] = 0.0
        st.heat[b, c] = 0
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
    for b, k in ti.ndrange(st.envs, ti.static(len(ENCOUNTERS))):
        st.encounters[b, k] = 0
    for b in range(st.envs):
        st.phi_base[b] = 0
        st.rho_base[b] = 0
        st.covered[b] = 0
        st.revealed_n[b] = 0
        st.done[b] = 0
        st.tick[b] = -2  # tick -1 places the robots, tick 0 starts the fields


@ti.kernel
def rebase_fields(st: ti.template()):
    """Bring both fields' bases to the present, so the decays can change without changing any value."""
    for b in range(st.envs):
        t = st.tick[b]
        rebase(st.phi_v, st.phi_base, st.pow_e, b, t, st.params[b, P.gamma_e], st.dims[D_W] * st.dims[D_H])
        rebase(st.rho_v, st.rho_base, st.pow_r, b, t, st.params[b, P.gamma_rho], st.dims[D_DW] * st.dims[D_DH])


@ti.kernel
def rehash(st: ti.template()):
    """The spatial hash of the positions as they are, for positions set between ticks: a tick's queries
    before `collide` read the hash as of the last one."""
    for b in range(st.envs):
        build_hash(st, b)


@ti.kernel
def frontier_distance_now(st: ti.template()):
    """D_f of every environment's known map from scratch: what `Simulation.frontier_distance` shows for a
    method that keeps none."""
    for b in range(st.envs):
        frontier_bfs(st, b, st.dist, st.queue)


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
