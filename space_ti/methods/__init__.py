"""Method registry: one module per method, one line here per method."""

from __future__ import annotations

from space_ti.errors import SpaceError
from space_ti.methods.alloc import Alloc
from space_ti.methods.base import Method
from space_ti.methods.field import Frontier, Mmpf, Space
from space_ti.methods.lane import Lane
from space_ti.methods.random_walk import RandomWalk

REGISTRY: dict[str, type[Method]] = {m.name: m for m in (Frontier, Mmpf, Space, Alloc, Lane, RandomWalk)}


def method_class(name: str) -> type[Method]:
    try:
        return REGISTRY[name]
    except KeyError:
        raise SpaceError(f"unknown method {name!r} (choose from {', '.join(sorted(REGISTRY))})") from None


def method_names() -> list[str]:
    return list(REGISTRY)
