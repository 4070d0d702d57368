"""The plausible box of the parameters the paper leaves unstated: the one table that sensitivity screening
(`space-ti sensitivity`) and calibration (`space-ti calibrate`) search, with why each bound is plausible.

Taichi-free, like `space_ti.config`, so the commands print it and reject bad bounds at once.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from space_ti.config import SimConfig, parse_list
from space_ti.errors import SpaceError


@dataclass(frozen=True)
class Bound:
    name: str
    lo: float
    hi: float
    why: str

    @property
    def whole(self) -> bool:
        return _meta(self.name)["whole"]

    @property
    def unit(self) -> str:
        return _meta(self.name)["unit"]


# Whole-numbered rows span a multiple of 3, so Morris's four levels (0, 1/3, 2/3, 1 of the range) are whole.
BOUNDS = (
    Bound("contact_clearance", 0.01, 0.10, "what counts as a contact: 1 cm, a touch, to 10 cm, a near miss; the "
          "paper does not say"),
    Bound("start_gap", 0.01, 0.20, "how tightly the swarm starts clustered: bodies 1 cm apart to 20 cm (about a "
          "body's width); 256 robots then still fit in the smallest home the presets admit"),
    Bound("startup_window", 2.0, 20.0, "the stretch of placement artefacts left out, from the first 20 ticks to "
          "four times the default"),
    Bound("wheel_speed", 0.1, 0.3, "a cruise from half the default to the foot-bot's 0.3 m/s top speed"),
    Bound("sensing_radius", 1.0, 4.0, "a short-range depth sensor: 1 to 4 m of line of sight"),
    Bound("d_n", 0.3, 0.6, "personal space from 0.3 m (a body's width beyond contact) to the default plus a fifth; "
          "at most the smallest rab_range, so every point of the box is a valid configuration"),
    Bound("rab_range", 0.6, 1.5, "neighbour sensing from just above the largest d_n to about twice the default"),
    Bound("w_n", 1.0, 8.0, "neighbour repulsion from equal to the frontier drive to eight times it"),
    Bound("w_e", 0.1, 1.0, "explore-pheromone weight up to equal to the frontier drive; not off, which makes "
          "SPACE the MMPF method"),
    Bound("w_rho", 0.1, 1.0, "density weight up to equal to the frontier drive; not off, which makes MMPF the "
          "frontier method"),
    Bound("gamma_e", 0.95, 0.999, "explored space remembered for 2 s to 100 s (1 / (1 - gamma) ticks)"),
    Bound("gamma_rho", 0.5, 0.95, "a robot's passage forgotten within 0.2 s to 2 s"),
    Bound("density_cell", 0.2, 1.0, "crowding counted from about one robot diameter to a corridor's width"),
    Bound("field_period", 0.5, 2.0, "the frontier BFS from twice to half the default rate"),
    Bound("w_t", 0.25, 2.0, "lane's handed sidestep from a quarter to twice the frontier drive"),
    Bound("alloc_clusters", 4, 16, "MinPos frontier clusters from half to twice the default (its parameter's "
          "maximum)"),
)


def _meta(name: str) -> dict:
    return next(f.metadata for f in fields(SimConfig) if f.name == name)


def _number(text: str, item: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise SpaceError(f"--bound {item!r}: {text!r} is not a number") from None


def parse_bounds(items: list[str]) -> dict[str, tuple[float, float]]:
    """``["w_n=2:6"]`` from the command line into {name: (lo, hi)}; checked by `resolve`."""
    out: dict[str, tuple[float, float]] = {}
    for item in items:
        name, sep, span = item.partition("=")
        lo, colon, hi = span.partition(":")
        if not sep or not colon or not name.strip():
            raise SpaceError(f"--bound {item!r}: expected NAME=LO:HI")
        if name.strip() in out:
            raise SpaceError(f"--bound {item!r}: {name.strip()} is bounded twice")
        out[name.strip()] = (_number(lo, item), _number(hi, item))
    return out


def resolve(overrides: dict[str, tuple[float, float]] | None = None, only: str | None = None) -> list[Bound]:
    """The box: `BOUNDS`, narrowed to the comma-separated names of `only`, with `overrides` replacing rows.
    Every bound must lie inside its parameter's own range and every point of the box must be a valid
    configuration; otherwise one error naming the bound."""
    table = {b.name: b for b in BOUNDS}
    overrides = overrides or {}
    for name in overrides:
        if name not in table:
            raise SpaceError(f"--bound {name}: not a parameter of the box (choose from {', '.join(table)})")
    if only is not None:
        names = parse_list(only, "--params")
        unknown = [n for n in names if n not in table]
        if unknown:
            raise SpaceError(f"--params: {unknown[0]!r} is not a parameter of the box (choose from {', '.join(table)})")
        missing = [n for n in overrides if n not in names]
        if missing:
            raise SpaceError(f"--bound {missing[0]}: not among --params")
    else:
        names = list(table)
    box = [Bound(n, *overrides[n], "given on the command line") if n in overrides else table[n] for n in names]
    for b in box:
        if not b.lo < b.hi:
            raise SpaceError(f"--bound {b.name}={b.lo:g}:{b.hi:g}: the lower bound must be below the upper")
        if b.whole and (b.lo != int(b.lo) or b.hi != int(b.hi)):
            raise SpaceError(f"--bound {b.name}={b.lo:g}:{b.hi:g}: {b.name} takes whole numbers")
        for value in (b.lo, b.hi):
            try:
                SimConfig().replace(**{b.name: value})
            except SpaceError as exc:
                raise SpaceError(f"--bound {b.name}={b.lo:g}:{b.hi:g}: {exc}") from None
    _check_corners(box)
    return box


def _check_corners(box: list[Bound]) -> None:
    """The one joint constraint among the box's parameters, d_n <= rab_range, at its worst corner."""
    by = {b.name: b for b in box}
    d_n = by["d_n"].hi if "d_n" in by else SimConfig.d_n
    rab = by["rab_range"].lo if "rab_range" in by else SimConfig.rab_range
    if d_n > rab:
        raise SpaceError(f"--bound: d_n up to {d_n:g} m exceeds rab_range down to {rab:g} m, so part of the box "
                         f"is not a valid configuration")


def table_lines(box: list[Bound]) -> list[str]:
    """The box as a Markdown table, default beside the bounds."""
    lines = ["| parameter | default | low | high | unit | why plausible |", "|---|---:|---:|---:|---|---|"]
    for b in box:
        unit = "" if b.unit == "1" else b.unit
        lines.append(f"| `{b.name}` | {getattr(SimConfig, b.name):g} | {b.lo:g} | {b.hi:g} | {unit} | {b.why} |")
    return lines
