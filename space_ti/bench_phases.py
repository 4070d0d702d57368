"""The SPACE tick split into one kernel per stage, for the benchmark's per-stage times.

Each kernel runs one stage of `kernels.step.tick` for every environment, and launching them in tick order
performs exactly the fused tick (the stages only meet through fields), so the timed dynamics are the real
ones. Each launch carries the launch overhead the fused kernel avoids; the bench measures an empty launch
and subtracts it.
"""

import taichi as ti

from space_ti.kernels.frontier import frontier_bfs
from space_ti.kernels.metrics import measure
from space_ti.kernels.neighbours import build_hash
from space_ti.kernels.physics import resolve_collisions
from space_ti.kernels.sensing import cell_of, deposit_density, deposit_explore, prepare_deposits, refresh_visibility
from space_ti.kernels.state import C_DT, D_ROBOTS
from space_ti.kernels.step import act

STAGES = ("sensing", "deposit", "bfs", "fields", "control", "neighbours", "collisions", "metrics")


@ti.kernel
def empty(st: ti.template()):
    for b in range(st.envs):
        st.scratch[b, 0] = st.scratch[b, 0]


@ti.kernel
def sensing(st: ti.template()):
    for b in range(st.envs):
        for i in range(st.dims[D_ROBOTS]):
            c0 = cell_of(st, st.pos[b, i])
            if c0 != st.vis_cell[b, i]:
                refresh_visibility(st, b, i, c0)


@ti.kernel
def deposit(st: ti.template()):
    for b in range(st.envs):
        w = prepare_deposits(st, b, st.tick[b] + 1)
        for i in range(st.dims[D_ROBOTS]):
            deposit_explore(st, b, i, w[0])
            deposit_density(st, b, i, w[1])


@ti.kernel
def bfs(st: ti.template()):
    for b in range(st.envs):
        frontier_bfs(st, b)


@ti.kernel
def fields(st: ti.template(), method: ti.template()):
    for b in range(st.envs):
        method.update_fields(st, b, st.tick[b] + 1)


@ti.kernel
def control(st: ti.template(), method: ti.template()):
    for b in range(st.envs):
        act(st, method, b, st.tick[b] + 1)


@ti.kernel
def neighbours(st: ti.template()):
    for b in range(st.envs):
        build_hash(st, b)


@ti.kernel
def collisions(st: ti.template()):
    for b in range(st.envs):
        resolve_collisions(st, b)


@ti.kernel
def metrics(st: ti.template()):
    for b in range(st.envs):
        t = st.tick[b] + 1
        for i in range(st.dims[D_ROBOTS]):
            st.vel[b, i] = (st.pos[b, i] - st.prev[b, i]) / st.consts[C_DT]
        measure(st, b, t)
        st.tick[b] = t
