"""The method interface: a method is defined by how it forms the guidance g_i.

A method is a small `@ti.data_oriented` class. The simulator core calls two Taichi functions of it inside
the tick kernel, `update_fields` (every T_f ticks, after D_f) and `guidance` (every tick, per robot), and
Python hooks: `weights` maps the configuration onto the effective weights the shared kernels read, `keeps`
names the shared fields the tick maintains for it, and `field_bytes` declares the memory of any fields the
method allocates itself. Everything else, the reactive layer included, is the same for every method.
"""


import taichi as ti

from space_ti.config import SimConfig
from space_ti.kernels.control import field_guidance
from space_ti.methods.bases import FIELD_OF_TERM


@ti.data_oriented
class Method:
    name = ""
    description = ""
    parameters: tuple[str, ...] = ()  # configuration keys this method reads beyond the shared layer
    uses = ("w_f", "w_e", "w_rho")  # field terms it keeps, the others zeroed; all it may keep if `terms` reads them

    def __init__(self, state):
        self.state = state

    @classmethod
    def field_bytes(cls, envs: int, robots: int, cells: int) -> int:
        """Bytes of the fields the method allocates itself for B environments, N robots and grids of `cells`
        cells (capacities), counted against the memory budget before any is allocated."""
        return 0

    @classmethod
    def terms(cls, config: SimConfig) -> tuple[str, ...]:
        """The weights of the field terms this run keeps."""
        return cls.uses

    @classmethod
    def keeps(cls, config: SimConfig) -> tuple[str, ...]:
        """The shared fields (of FIELDS) this run reads, and so the tick maintains."""
        kept = cls.terms(config)
        return tuple(FIELD_OF_TERM[term] for term in FIELD_OF_TERM if term in kept)

    @classmethod
    def may_list(cls) -> bool:
        """Whether a run of this method, in some reading, keeps phi_e and so lists what its robots see: its
        state then has room for a visibility table, which its readings share with the state. A method whose
        reading chooses its terms (lane, alloc) leaves `uses` at all three."""
        return "w_e" in cls.uses

    def weights(self, config: SimConfig) -> dict:
        """Effective values of the hot parameters that depend on the method, by name."""
        w = {"w_f": config.w_f, "w_e": config.w_e, "w_rho": config.w_rho, "w_t": 0.0}
        kept = self.terms(config)
        return {k: (v if k in kept else 0.0) for k, v in w.items()}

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
