"""The one typed configuration of a run: every parameter, its unit, default, bounds and why.

SI units (metres, seconds, radians) here; the simulator converts to cells and ticks at one boundary
(`space_ti.simulation.Simulation.__init__`). Loadable from TOML, overridable with ``key=value``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from space_ti.errors import SpaceError
from space_ti.methods import OWN_PARAMETERS
from space_ti.parameters import param as _p

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@dataclass(frozen=True)
class SharedConfig:
    """The parameters every method shares; `SimConfig` adds those each method declares beside itself."""

    # Robot: the ARGoS foot-bot.
    robot_radius: float = _p(0.085, "m", 0.01, 1.0, kernel=True, doc="foot-bot body radius")
    wheel_base: float = _p(0.14, "m", 0.01, 2.0, kernel=True, doc="foot-bot inter-wheel distance")
    wheel_speed: float = _p(0.2, "m/s", 0.0, 2.0, lo_open=True, hot=True,
                            doc="v, the wheel-speed bound of Layer 2; a cruise below the foot-bot's 0.3 m/s top speed")
    tick: float = _p(0.1, "s", 0.001, 1.0, kernel=True, doc="control period; ARGoS runs 10 ticks per second")
    # Sensing.
    sensing_radius: float = _p(2.0, "m", 0.1, 20.0, doc="r_s, line-of-sight occupancy sensing radius")
    rab_range: float = _p(0.8, "m", 0.05, 10.0, doc="range-and-bearing range; d_n may not exceed it")
    proximity_range: float = _p(0.25, "m", 0.0, 2.0, lo_open=True, kernel=True,
                                doc="reach of the 24 proximity rays beyond the body")
    # Layer 2: reactive safety, identical for every method.
    d_n: float = _p(0.5, "m", 0.0, 10.0, lo_open=True, hot=True, doc="personal-space radius of a(d) = max(0, 1 - d/d_n)")
    w_n: float = _p(4.0, "1", 0.0, 100.0, hot=True, doc="neighbour-repulsion weight, the single shared safety parameter")
    w_o: float = _p(1.0, "1", 0.0, 100.0, hot=True, doc="obstacle-avoidance weight of the proximity vector r_i")
    # Layer 1: field guidance.
    w_f: float = _p(1.0, "1", 0.0, 100.0, hot=True, doc="frontier-distance weight, the efficiency drive")
    w_e: float = _p(0.4, "1", 0.0, 100.0, hot=True, doc="explore-pheromone weight (SPACE only)")
    w_rho: float = _p(0.6, "1", 0.0, 100.0, hot=True, doc="density weight (SPACE and MMPF)")
    gamma_e: float = _p(0.99, "1/tick", 0.0, 1.0, lo_open=True, hot=True, doc="explore-pheromone decay per tick")
    gamma_rho: float = _p(0.7, "1/tick", 0.0, 1.0, lo_open=True, hot=True, doc="density decay per tick, much faster than gamma_e")
    density_cell: float = _p(0.5, "m", 0.02, 5.0, kernel=True,
                             doc="cell of the density grid: the scale at which crowding is counted")
    field_period: float = _p(1.0, "s", 0.0, 100.0, lo_open=True, doc="T_f, the period of the frontier-distance BFS")
    # World discretisation and metrics.
    cell_size: float = _p(0.1, "m", 0.02, 1.0, kernel=True, doc="occupancy-grid cell edge")
    door_width: float = _p(0.9, "m", 0.2, 5.0, doc="width of doors carved to join isolated free components")
    contact_clearance: float = _p(0.05, "m", 0.0, 1.0, kernel=True,
                                  doc="a pair is in contact when centres are closer than 2r + this")
    start_gap: float = _p(0.05, "m", 0.0, 1.0, kernel=True,
                          doc="free space between neighbouring bodies of the start lattice; each robot then moves "
                              "up to half of it at random, so bodies never overlap")
    startup_window: float = _p(5.0, "s", 0.0, 1e6, doc="contacts in this first stretch are placement artefacts, not counted")
    coverage_target: float = _p(0.95, "1", 0.0, 1.0, lo_open=True, doc="the coverage that ends a run")
    max_time: float = _p(1500.0, "s", 0.0, 1e7, lo_open=True, doc="a run that has not covered by then is censored")
    overlap_tolerance: float = _p(0.002, "m", 0.0, 0.1, lo_open=True, kernel=True,
                                  doc="largest robot overlap the collision solver leaves")
    # Contact anatomy: where a contact happened (space_ti/anatomy.py). They classify cells after a run and
    # change no simulation result.
    narrow_width: float = _p(1.35, "m", 0.0, 20.0, lo_open=True,
                             doc="anatomy: free width below which a stretch shorter than corridor_length is a "
                                 "doorway or narrow passage (1.5 door widths)")
    corridor_width: float = _p(2.5, "m", 0.0, 20.0, lo_open=True,
                               doc="anatomy: free width below which a long stretch is a corridor")
    corridor_length: float = _p(4.0, "m", 0.0, 1000.0, lo_open=True,
                                doc="anatomy: length from which a narrow stretch is a corridor, not a doorway")
    start_radius: float = _p(1.0, "m", 0.0, 100.0,
                             doc="anatomy: cells this close to a robot's start point are the start area")

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            choices = f.metadata["choices"]
            if choices:
                if value not in choices:
                    raise SpaceError(f"parameter {f.name}: {value!r} is not one of {', '.join(choices)}")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise SpaceError(f"parameter {f.name}: expected a number, got {value!r}")
            value = float(value)
            if not math.isfinite(value):
                raise SpaceError(f"parameter {f.name}: must be finite, got {value}")
            m = f.metadata
            lo, hi = m["lo"], m["hi"]
            below = value <= lo if m["lo_open"] else value < lo
            if (lo is not None and below) or (hi is not None and value > hi):
                left = "(" if m["lo_open"] else "["
                unit = "" if m["unit"] == "1" else f" {m['unit']}"  # "1" marks a pure number
                raise SpaceError(f"parameter {f.name}: {value} is outside {left}{lo}, {hi}]{unit}")
            if m["whole"] and value != int(value):
                raise SpaceError(f"parameter {f.name}: must be a whole number, got {value}")
            object.__setattr__(self, f.name, value)
        if self.d_n > self.rab_range:
            raise SpaceError(f"parameter d_n: {self.d_n} m exceeds rab_range {self.rab_range} m")
        if self.cell_size > 2 * self.robot_radius * 4:
            raise SpaceError(f"parameter cell_size: {self.cell_size} m is too coarse for robot_radius {self.robot_radius} m")
        # Ticks are 32-bit integers in the kernels, and per-tick curves are sized by them.
        if self.max_time / self.tick >= 2**31 - 1:
            raise SpaceError(f"parameter max_time: {self.max_time:g} s is {self.max_time / self.tick:.3g} ticks of "
                             f"{self.tick} s, more than the kernels' 32-bit tick counter holds")

    # Conversions to the kernel units, in one place.
    def ticks(self, seconds: float) -> int:
        return max(1, int(round(seconds / self.tick)))

    @property
    def field_period_ticks(self) -> int:
        return self.ticks(self.field_period)

    @property
    def startup_ticks(self) -> int:
        return int(round(self.startup_window / self.tick))

    @property
    def max_ticks(self) -> int:
        return self.ticks(self.max_time)

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)

    def replace(self, **changes: Any) -> "SimConfig":
        unknown = sorted(set(changes) - set(names()))
        if unknown:
            raise SpaceError(f"unknown configuration key {unknown[0]!r} (see `space-ti params`)")
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_dict(cls, data: dict[str, Any], origin: str = "configuration") -> "SimConfig":
        unknown = sorted(set(data) - set(names()))
        if unknown:
            raise SpaceError(f"{origin}: unknown configuration key {unknown[0]!r}")
        return cls(**data)


def _owned(method: str, declared) -> tuple:
    """A method's declared parameter as a SimConfig field that names its owner."""
    kind = str if declared.metadata["choices"] else float
    return kind, field(default=declared.default, metadata={**declared.metadata, "method": method})


SimConfig = dataclasses.make_dataclass(
    "SimConfig",
    [(name, *_owned(method, declared)) for method, table in OWN_PARAMETERS.items() for name, declared in table.items()],
    bases=(SharedConfig,), frozen=True,
    namespace={"__module__": __name__,
               "__doc__": "Every parameter of a run: the shared ones, then those each method owns "
                          "(`space_ti/methods/*_params.py`)."})


def names() -> list[str]:
    return [f.name for f in fields(SimConfig)]


def hot_names() -> list[str]:
    return [f.name for f in fields(SimConfig) if f.metadata["hot"]]


def kernel_constant_names() -> list[str]:
    return [f.name for f in fields(SimConfig) if f.metadata["kernel"]]


def choice_names() -> list[str]:
    return [f.name for f in fields(SimConfig) if f.metadata["choices"]]


def owner(name: str) -> str:
    """The method that declares parameter `name`; "" for a shared one."""
    return SimConfig.__dataclass_fields__[name].metadata["method"]


def describe() -> list[tuple[str, float | str, str, str]]:
    """(name, default, unit, why) for every parameter, for `space-ti params` and the README; a method's own
    parameter says its method first."""
    return [(f.name, f.default, f.metadata["unit"],
             f"{f.metadata['method']}: {f.metadata['doc']}" if f.metadata["method"] else f.metadata["doc"])
            for f in fields(SimConfig)]


def parse_assignments(items: list[str]) -> dict[str, float | str]:
    """``["w_e=0.3", "lane_base=space"]`` from the command line into a dict of floats (a choice parameter's
    value stays a name, which SimConfig checks)."""
    out: dict[str, float] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise SpaceError(f"--set {item!r}: expected key=value")
        if key not in names():
            raise SpaceError(f"--set {item!r}: unknown configuration key {key!r}")
        if key in choice_names():
            out[key] = raw.strip()
            continue
        try:
            out[key] = float(raw)
        except ValueError:
            raise SpaceError(f"--set {item!r}: {raw!r} is not a number") from None
    return out



def parse_list(text: str, flag: str, item=str, kind: str = "names", *, unique: bool = True) -> list:
    """A comma-separated command-line list, every item converted by `item`. An empty item is a typo, not
    a default; with `unique`, a repeat is an error too (a seed or method twice would run twice)."""
    parts = [p.strip() for p in text.split(",")]
    if not all(parts):
        raise SpaceError(f"{flag} {text!r}: an empty item (expected comma-separated {kind})")
    try:
        values = [item(p) for p in parts]
    except ValueError:
        raise SpaceError(f"{flag} {text!r}: expected comma-separated {kind}") from None
    if unique:
        repeat = next((v for i, v in enumerate(values) if v in values[:i]), None)
        if repeat is not None:
            raise SpaceError(f"{flag} {text!r}: {repeat} is listed twice")
    return values

def read_toml(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise SpaceError(f"{path}: no such file") from None
    except OSError as exc:
        raise SpaceError(f"{path}: cannot read ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SpaceError(f"{path}: invalid TOML ({exc})") from None


def file_overrides(path: str | Path) -> dict[str, Any]:
    """A TOML file's ``[sim]`` table (or its top level), its keys checked."""
    raw = read_toml(path)
    data = dict(raw.get("sim", raw))
    SimConfig.from_dict(data, str(path))
    return data


def load_config(path: str | Path | None = None, overrides: dict[str, float] | None = None) -> SimConfig:
    """Defaults, then a TOML file's ``[sim]`` table (or its top level), then command-line overrides."""
    data: dict[str, Any] = file_overrides(path) if path is not None else {}
    data.update(overrides or {})
    return SimConfig.from_dict(data, "configuration" if path is None else str(path))
