"""Experiment presets: a TOML file naming maps, methods, swarm sizes, seeds and SimConfig overrides,
expanded into the cartesian product of runs and grouped into tasks (one batched simulation each).

Format (every key is checked; an unknown one is an error naming it)::

    name = "my-sweep"                  # optional, defaults to the file stem
    dataset = "HouseExpo"              # label of this dataset in the report (default: the name)
    description = "..."                # optional free text
    maps = ["houseexpo/x.json", "procedural:1"]   # relative to the maps dir, or the embedded building
    all_maps = ["houseexpo/*.json"]    # optional: globs that `--all` uses instead of `maps`
    map_scale = 1.0                    # metres multiplier for every map (KTH worlds: 0.5)
    methods = ["frontier", "space"]
    robots = [16, 64]                  # swarm sizes N
    seeds = 4                          # seeds 1..4, or an explicit list [3, 7]
    batch_seeds = 4                    # at most this many seeds of one (map, method, N) per simulation
    [sim]                              # SimConfig overrides (see `space-ti params`)
    max_time = 600.0
    [quick]                            # optional: what `--quick` replaces (maps, methods, robots, seeds, batch_seeds)
    maps = ["houseexpo/x.json"]
"""

from __future__ import annotations

import glob
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from space_ti.capacity import grid_cells
from space_ti.config import SimConfig, parse_list, read_toml
from space_ti.errors import SpaceError
from space_ti.paths import MAPS_ENV
from space_ti.presets import presets
from space_ti.provenance import model_fingerprint, planned_scene_hash

PROCEDURAL = "procedural:"

_TOP_KEYS = {"name", "dataset", "description", "maps", "all_maps", "map_scale", "methods", "robots", "seeds",
             "batch_seeds", "sim", "quick"}
_QUICK_KEYS = {"maps", "methods", "robots", "seeds", "batch_seeds"}


@dataclass(frozen=True)
class Preset:
    name: str
    dataset: str
    source: str
    maps: tuple[str, ...]          # explicit entries, or empty when map_globs (--all) selects them
    map_globs: tuple[str, ...]
    map_scale: float
    methods: tuple[str, ...]
    robots: tuple[int, ...]
    seeds: tuple[int, ...]
    batch_seeds: int
    config: SimConfig
    description: str = ""


@dataclass(frozen=True)
class Run:
    """One (map, method, N, seed) with the key that identifies its result."""

    key: str
    map_spec: str
    method: str
    robots: int
    seed: int


@dataclass
class Task:
    """Seeds of one (map, method, N) run as one batched simulation in a worker."""

    dataset: str
    map_spec: str
    map_path: str | None
    map_scale: float
    map_name: str
    map_hash: str
    scene_hash: str
    method: str
    robots: int
    config: dict
    grid_shape: tuple[int, int]
    runs: list[Run] = field(default_factory=list)
    min_cells: tuple[int, int] = (0, 0)  # the state's room, (grid, density grid) cells: see `share_room`

    @property
    def seeds(self) -> list[int]:
        return [r.seed for r in self.runs]

    @property
    def state_key(self) -> tuple:
        """Tasks with equal keys reuse one worker's fields and compiled kernels (see capacity.state_key)."""
        from space_ti.capacity import state_key
        from space_ti.methods import method_class

        return state_key(len(self.runs), self.robots, self.grid_shape, SimConfig.from_dict(self.config, "task"),
                         method_class(self.method).name, min_cells=self.min_cells)

    def to_dict(self) -> dict:
        return {"dataset": self.dataset, "map_spec": self.map_spec, "map_path": self.map_path,
                "map_scale": self.map_scale, "map_name": self.map_name, "map_hash": self.map_hash,
                "scene_hash": self.scene_hash,
                "method": self.method, "robots": self.robots, "config": self.config,
                "min_cells": list(self.min_cells), "runs": [(r.key, r.seed) for r in self.runs]}


def preset_names() -> list[str]:
    return list(presets("sweep"))


def find_preset(name_or_file: str) -> Path:
    """A path to an existing TOML file, or the name of a sweep preset in `scenes/`."""
    path = Path(name_or_file)
    if path.suffix == ".toml" or os.sep in name_or_file or path.is_file():
        if not path.is_file():
            raise SpaceError(f"{name_or_file}: no such preset file")
        return path
    candidate = presets("sweep").get(name_or_file)
    if candidate is None:
        raise SpaceError(f"unknown preset {name_or_file!r} (choose from {', '.join(preset_names())}, "
                         f"or give a .toml file)")
    return candidate


def _check_keys(table: dict, allowed: set[str], where: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise SpaceError(f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(sorted(allowed))})")


def _str_list(value, key: str, origin: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
        raise SpaceError(f"{origin}: {key} must be a non-empty list of strings")
    if len(set(value)) != len(value):
        raise SpaceError(f"{origin}: {key} lists an entry twice")
    return tuple(value)


def _int_list(value, key: str, origin: str, lo: int) -> tuple[int, ...]:
    if (not isinstance(value, list) or not value
            or not all(isinstance(v, int) and not isinstance(v, bool) and v >= lo for v in value)):
        raise SpaceError(f"{origin}: {key} must be a non-empty list of whole numbers >= {lo}")
    if len(set(value)) != len(value):
        raise SpaceError(f"{origin}: {key} lists a value twice")
    return tuple(value)


def _seeds(value, origin: str) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool):
        if value < 1:
            raise SpaceError(f"{origin}: seeds must be at least 1, got {value}")
        return tuple(range(1, value + 1))
    seeds = _int_list(value, "seeds", origin, 0)
    if max(seeds) >= 2**31:
        raise SpaceError(f"{origin}: seeds must be below 2^31")
    return seeds


def _positive_int(value, key: str, origin: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise SpaceError(f"{origin}: {key} must be a positive whole number, got {value!r}")
    return value


def load_preset(name_or_file: str, *, quick: bool = False, all_maps: bool = False) -> Preset:
    path = find_preset(name_or_file)
    origin = str(path)
    raw = read_toml(path)
    _check_keys(raw, _TOP_KEYS, origin)
    for required in ("maps", "methods", "robots", "seeds"):
        if required not in raw:
            raise SpaceError(f"{origin}: missing key {required!r}")
    data = dict(raw)
    if quick:
        q = raw.get("quick")
        if not isinstance(q, dict):
            raise SpaceError(f"{origin}: has no [quick] table, so --quick has nothing to select")
        _check_keys(q, _QUICK_KEYS, f"{origin} [quick]")
        data.update(q)
    elif "quick" in raw:
        if not isinstance(raw["quick"], dict):
            raise SpaceError(f"{origin}: quick must be a table")
        _check_keys(raw["quick"], _QUICK_KEYS, f"{origin} [quick]")
    if all_maps:
        if "all_maps" not in raw:
            raise SpaceError(f"{origin}: has no all_maps key, so --all has nothing to select")
        maps, globs = (), _str_list(raw["all_maps"], "all_maps", origin)
    else:
        maps, globs = _str_list(data["maps"], "maps", origin), ()
    sim = raw.get("sim", {})
    if not isinstance(sim, dict):
        raise SpaceError(f"{origin}: sim must be a table of parameters")
    config = SimConfig.from_dict(sim, f"{origin} [sim]")
    scale = raw.get("map_scale", 1.0)
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not scale > 0:
        raise SpaceError(f"{origin}: map_scale must be a positive number, got {scale!r}")
    name = raw.get("name", path.stem)
    dataset = raw.get("dataset", name)
    for key, value in (("name", name), ("dataset", dataset), ("description", raw.get("description", ""))):
        if not isinstance(value, str):
            raise SpaceError(f"{origin}: {key} must be a string")
    return Preset(name=name, dataset=dataset, source=origin, maps=maps, map_globs=globs,
                  map_scale=float(scale), methods=_str_list(data["methods"], "methods", origin),
                  robots=_int_list(data["robots"], "robots", origin, 1), seeds=_seeds(data["seeds"], origin),
                  batch_seeds=_positive_int(data.get("batch_seeds", 8), "batch_seeds", origin), config=config,
                  description=raw.get("description", ""))


def map_specs(preset: Preset, maps_dir: Path) -> list[str]:
    """The preset's map entries; under --all, its globs expanded (sorted, so the order is stable)."""
    if not preset.map_globs:
        return list(preset.maps)
    found: list[str] = []
    for pattern in preset.map_globs:
        hits = sorted(Path(p).relative_to(maps_dir).as_posix() for p in glob.glob(str(maps_dir / pattern)))
        if not hits:
            raise SpaceError(f"{preset.source}: all_maps pattern {pattern!r} matches nothing under {maps_dir}")
        found.extend(h for h in hits if h not in found)
    return found


def resolve_map(spec: str, maps_dir: Path) -> tuple[str | None, int | None]:
    """(file path, procedural seed) of one map entry."""
    if spec.startswith(PROCEDURAL):
        try:
            return None, int(spec[len(PROCEDURAL):])
        except ValueError:
            raise SpaceError(f"map {spec!r}: expected procedural:<whole number>") from None
    path = maps_dir / spec
    if not path.is_file():
        raise SpaceError(f"map {spec} not found under {maps_dir} (give --maps-dir or set {MAPS_ENV})")
    return str(path.resolve()), None


def run_key(map_hash: str, scene: str, method: str, robots: int, seed: int, config: dict) -> str:
    """What identifies a result: the map file's content, the scene the run consumes (see
    `space_ti.provenance`), the method, N, the seed, every parameter and the model code."""
    doc = json.dumps({"map": map_hash, "scene": scene, "method": method, "robots": robots, "seed": seed,
                      "config": config, "model": model_fingerprint()}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(doc.encode()).hexdigest()


def parse_where(items: list[str]) -> dict[str, set[str]]:
    """``["N=256", "method=space,frontier"]`` into {field: allowed values}; fields N, method, map, seed."""
    aliases = {"n": "robots", "robots": "robots", "method": "method", "map": "map", "seed": "seed"}
    out: dict[str, set[str]] = {}
    for item in items:
        key, sep, values = item.partition("=")
        field_name = aliases.get(key.strip().lower())
        if not sep or field_name is None:
            raise SpaceError(f"--where {item!r}: expected N=.., method=.., map=.. or seed=.. "
                             f"(comma-separated values)")
        vals = set(parse_list(values, f"--where {key.strip()}", kind="values", unique=False))
        out[field_name] = out[field_name] & vals if field_name in out else vals
    return out


def _selected(where: dict[str, set[str]], field_name: str, *values) -> bool:
    allowed = where.get(field_name)
    return allowed is None or any(str(v) in allowed for v in values)


def expand(preset: Preset, maps_dir: Path, where: dict[str, set[str]] | None = None,
           batch_seeds: int | None = None, cache: dict | None = None) -> list[Task]:
    """The preset's tasks, ordered by (map, N, method); the runner regroups them by state key. Loads every
    map once, for its content hash and grid size, and to fail early; `cache` keeps the loaded maps and
    their layouts across calls (sensitivity and calibration expand one preset for many configurations)."""
    from space_ti.methods import configured, method_names, variant_names
    from space_ti.scenes import make_plan

    where = where or {}
    batch = batch_seeds or preset.batch_seeds
    methods = [m for m in preset.methods if _selected(where, "method", m)]
    unknown = [m for m in methods if m not in method_names() + variant_names()]
    if unknown:
        raise SpaceError(f"{preset.source}: method {unknown[0]!r} is not available in this build "
                         f"(registered: {', '.join(method_names())}, and the readings "
                         f"{', '.join(variant_names())}; exclude it with --where method=...)")
    robots = [n for n in preset.robots if _selected(where, "robots", n)]
    seeds = [s for s in preset.seeds if _selected(where, "seed", s)]
    cfg = preset.config
    # A variant's reading is part of its configuration, so of its key and its stored config.
    config = {m: configured(m, cfg).to_dict() for m in methods}
    tasks: list[Task] = []
    cache = {} if cache is None else cache
    plans, layouts = cache.setdefault("plans", {}), cache.setdefault("layouts", {})
    for spec in map_specs(preset, maps_dir):
        if not _selected(where, "map", spec, Path(spec).stem):
            continue
        path, proc = resolve_map(spec, maps_dir)
        # The map processing reads only these parameters (space_ti.scenes.make_plan).
        plan_key = (path, proc, preset.map_scale, cfg.cell_size, cfg.door_width, cfg.robot_radius)
        if plan_key not in plans:
            plans[plan_key] = make_plan(path, proc, map_scale=preset.map_scale, config=cfg)
        plan = plans[plan_key]
        for n in robots:
            scene = planned_scene_hash(plan, cfg, n, layouts)
            for method in methods:
                runs = [Run(run_key(plan.content_hash, scene, method, n, s, config[method]), spec, method, n, s)
                        for s in seeds]
                for i in range(0, len(runs), batch):
                    tasks.append(Task(preset.dataset, spec, path, preset.map_scale if path else 1.0, plan.name,
                                      plan.content_hash, scene, method, n, config[method], plan.occ.shape,
                                      runs[i:i + batch]))
    if not tasks:
        raise SpaceError(f"{preset.source}: --where selects no runs")
    return share_room(tasks)


def share_room(tasks: list[Task]) -> list[Task]:
    """Size every task's state for the largest map among them (`Task.min_cells`), and return them. Each grid
    capacity is a compile of every kernel, so tasks of one (batch, N, method) then share one state and its
    kernels whatever their maps, while a state larger than its map costs memory, not ticks. A study of
    several presets (reproduce, sensitivity, calibration) shares one room over all of them."""
    sizes = {}
    for t in tasks:
        cfg = SimConfig.from_dict(t.config, "task")
        key = (t.grid_shape, cfg.cell_size, cfg.density_cell)
        if key not in sizes:
            sizes[key] = grid_cells(t.grid_shape, cfg)
    room = tuple(max(cells) for cells in zip(*sizes.values()))
    for t in tasks:
        t.min_cells = room
    return tasks
