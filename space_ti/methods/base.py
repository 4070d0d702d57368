"""The method interface: a method is defined by how it forms the guidance g_i.

A method is a small `@ti.data_oriented` class. The simulator core calls two Taichi functions of it inside
the tick kernel, `update_fields` (every T_f ticks, after D_f) and `guidance` (every tick, per robot), and
one Python hook, `weights`, that maps the configuration onto the effective weights the shared kernels
read. Everything else, the reactive layer included, is the same for every method.
"""


import taichi as ti

from space_ti.config import SimConfig
from space_ti.kernels.control import field_guidance
from space_ti.kernels.state import P_WE, P_WF, P_WRHO, P_WT


@ti.data_oriented
class Method:
    name = ""
    description = ""
    parameters: tuple[str, ...] = ()  # configuration keys this method reads beyond the shared layer
    uses = (P_WF, P_WE, P_WRHO)  # field terms it keeps; the others are zeroed

    def __init__(self, state):
        self.state = state

    def weights(self, config: SimConfig) -> dict:
        """Effective weights for the params columns that depend on the method."""
        w = {P_WF: config.w_f, P_WE: config.w_e, P_WRHO: config.w_rho, P_WT: 0.0}
        return {k: (v if k in self.uses else 0.0) for k, v in w.items()}

    def destroy(self) -> None:
        """Free fields the method allocated itself; the state pool calls this when it evicts a state."""

    def reset(self, config: SimConfig, seeds: list) -> None:
        """Clear per-run state of the method before tick 0."""

    @ti.func
    def update_fields(self, st: ti.template(), b: ti.i32, t: ti.i32):
        pass

    @ti.func
    def guidance(self, st: ti.template(), b: ti.i32, i: ti.i32, t: ti.i32) -> ti.math.vec2:
        return field_guidance(st, b, i, t)
