"""How a parameter is declared: the one helper that SimConfig's shared fields and every method's own
declarations (`space_ti/methods/*_params.py`) use. Taichi-free, and free of the configuration itself, so
a method's declarations can be collected by `space_ti.config` without importing the method."""

from dataclasses import field


def param(default, unit: str, lo=None, hi=None, *, lo_open=False, hot=False, kernel=False, whole=False,
          choices: tuple[str, ...] = (), doc: str = ""):
    """A parameter. `hot`: may change while running, so the kernels read it from the per-environment
    `params` field; `kernel`: fixed for a run and read by the kernels from `consts`. Either gives it a
    column there by name (`kernels.state.P` and `C`), so declaring it is all a kernel needs. `choices`:
    the names of the readings it may take instead of a number, read on the Python side only."""
    if choices and (hot or kernel or default not in choices):
        raise ValueError("a choice parameter is read on the Python side and defaults to one of its choices")
    return field(default=default, metadata=dict(unit=unit, lo=lo, hi=hi, lo_open=lo_open, hot=hot, kernel=kernel,
                                                whole=whole, choices=tuple(choices), doc=doc, method=""))
