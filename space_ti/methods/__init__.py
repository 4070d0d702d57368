"""Method registry: one module per method, one line here per method."""

from __future__ import annotations

from space_ti.errors import SpaceError
from space_ti.methods.base import Method
from space_ti.methods.field import Frontier, Mmpf, Space

REGISTRY: dict[str, type[Method]] = {m.name: m for m in (Frontier, Mmpf, Space)}


def method_class(name: str) -> type[Method]:
    try:
        return REGISTRY[name]
    except KeyError:
        raise SpaceError(f"unknown method {name!r} (choose from {', '.join(sorted(REGISTRY))})") from None


def method_names() -> list[str]:
    return list(REGISTRY)
