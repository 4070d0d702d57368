"""The tick split into one kernel per phase of `kernels.step.TICK`, for the benchmark's per-stage times
and the reference test.

Each kernel runs one phase for every environment at the next tick (the last one then counts the tick), and
launching them in TICK's order performs exactly the fused tick (phases only meet through fields), so the
timed dynamics are the real ones. Each launch carries the launch overhead the fused kernel avoids; the
bench measures an empty launch and subtracts it.
"""

import taichi as ti

from space_ti.kernels.step import PHASES, TICK

STAGES = TICK


@ti.kernel
def empty(st: ti.template()):
    for b in range(st.envs):
        st.scratch[b, 0] = st.scratch[b, 0]


def _stage_kernel(phase, last: bool):
    @ti.kernel
    def stage(st: ti.template(), method: ti.template()):
        for b in range(st.envs):
            t = st.tick[b] + 1
            phase(st, method, b, t)
            if ti.static(last):
                st.tick[b] = t

    return stage


KERNELS = {name: _stage_kernel(PHASES[name], name == TICK[-1]) for name in TICK}
