"""The field terms of eq. 3 a method can build on, by reading. The paper defines frontier, MMPF and SPACE
by these terms, and adds MinPos allocation "to the field" and the lane rule "to the reactive layer"
without saying on which terms; `alloc_base` and `lane_base` choose. Taichi-free."""

from space_ti.parameters import param

BASES = {"frontier": ("w_f",), "density": ("w_f", "w_rho"), "space": ("w_f", "w_e", "w_rho")}

# The shared field each term reads. A field no kept term reads is not maintained: a run of a method that
# ignores it is the same run without its cost.
FIELD_OF_TERM = {"w_f": "D_f", "w_e": "phi_e", "w_rho": "rho"}
FIELDS = tuple(FIELD_OF_TERM.values())


def base_param(method: str, what: str, default: str):
    """The parameter choosing the field terms `method` keeps beside `what`, its own part."""
    return param(default, "-", choices=tuple(BASES),
                 doc=f"field terms kept beside {what}: frontier (D_f only), density (D_f and density, MMPF's) "
                     f"or space (all three, SPACE's); the method `{method}+space` sets it")
