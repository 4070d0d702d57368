"""Method registry: one module per method, one line here per method.

This package's own import is Taichi-free: it holds the methods' parameter declarations (the
`*_params.py` modules beside each method, which `space_ti.config` collects into SimConfig) and loads the
method classes, which bring Taichi, on first use of `REGISTRY` or `method_class`.
"""

from __future__ import annotations

import functools
import importlib

from space_ti.errors import SpaceError
from space_ti.methods import alloc_params, lane_params, random_walk_params

# (module, class) of each method; the class's `name` is its name in the registry.
_CLASSES = (("field", "Frontier"), ("field", "Mmpf"), ("field", "Space"), ("alloc", "Alloc"), ("lane", "Lane"),
            ("random_walk", "RandomWalk"))

# The parameters each method declares beside itself, by method name.
OWN_PARAMETERS = {"alloc": alloc_params.PARAMETERS, "lane": lane_params.PARAMETERS,
                  "random": random_walk_params.PARAMETERS}


@functools.lru_cache(maxsize=1)
def _registry() -> dict:
    classes = [getattr(importlib.import_module(f"space_ti.methods.{module}"), cls) for module, cls in _CLASSES]
    return {cls.name: cls for cls in classes}


def __getattr__(name):
    if name == "REGISTRY":
        return _registry()
    raise AttributeError(name)


def readings(method: str) -> tuple[str, ...]:
    """The field terms a method can build on (`<method>_base`); none for a method without that choice."""
    declared = OWN_PARAMETERS.get(method, {}).get(f"{method}_base")
    return declared.metadata["choices"] if declared is not None else ()


def variant_settings(name: str) -> dict[str, str]:
    """What a method variant sets: `lane+space` is lane with lane_base = "space", so both readings of a
    method can stand side by side in one sweep, database and report; a plain name sets nothing."""
    method, sep, reading = name.partition("+")
    if not sep:
        return {}
    if not readings(method):
        takers = ", ".join(m for m in OWN_PARAMETERS if readings(m))
        raise SpaceError(f"unknown method {name!r} (only {takers} take a +reading)")
    if reading not in readings(method):
        raise SpaceError(f"unknown method {name!r} (the reading of {method} is one of {', '.join(readings(method))})")
    return {f"{method}_base": reading}


def configured(name: str, config):
    """`config` as a run of method `name` uses it: with the reading a variant names, which a configuration
    may repeat but not contradict."""
    settings = variant_settings(name)
    method = name.partition("+")[0]
    for key, value in settings.items():
        given = getattr(config, key)
        if given not in (value, OWN_PARAMETERS[method][key].default):
            raise SpaceError(f"method {name!r} sets {key} = {value}, but the configuration says {given}")
    return config.replace(**settings) if settings else config


def method_class(name: str):
    variant_settings(name)
    try:
        return _registry()[name.partition("+")[0]]
    except KeyError:
        raise SpaceError(f"unknown method {name!r} (choose from {', '.join(sorted(_registry()))})") from None


def method_names() -> list[str]:
    return list(_registry())


def variant_names() -> list[str]:
    return [f"{m}+{r}" for m in method_names() for r in readings(m)]
