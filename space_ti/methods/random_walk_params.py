"""The random walk's own parameters (Taichi-free: `space_ti.config` collects them into SimConfig)."""

from space_ti.parameters import param

PARAMETERS = {
    "walk_persistence": param(0.99, "1", 0.0, 0.999, hot=True,
                              doc="wrapped-Cauchy concentration of the turning angle per tick"),
}
