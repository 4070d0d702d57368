"""Scenes: a map, a swarm and a method. Presets for experiments are TOML files in this folder."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from space_ti.config import SimConfig
from space_ti.errors import SpaceError
from space_ti.maps import FloorPlan, load_map, procedural_map

PRESET_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Scene:
    plan: FloorPlan
    method: str = "space"
    robots: int = 128

    def __post_init__(self):
        # The methods bring Taichi (a second and 250 MB to start); a map alone does not need it.
        from space_ti.methods import method_class

        method_class(self.method)
        if isinstance(self.robots, bool) or not isinstance(self.robots, int) or self.robots <= 0:
            raise SpaceError(f"robots: need a positive whole number, got {self.robots!r}")


def make_plan(map_path: str | Path | None = None, procedural: int | None = None, *, map_scale: float = 1.0,
              config: SimConfig | None = None) -> FloorPlan:
    """A map file if given, else the embedded procedural building (seed 1 unless said), processed for
    `config`'s cell size, door width and robot radius (the defaults without one)."""
    config = config or SimConfig()
    if map_path is not None and procedural is not None:
        raise SpaceError("give either a map file or a procedural seed, not both")
    if map_path is not None:
        return load_map(map_path, cell=config.cell_size, scale=map_scale, door_width=config.door_width,
                        robot_radius=config.robot_radius)
    return procedural_map(seed=1 if procedural is None else procedural, cell=config.cell_size,
                          door_width=config.door_width, robot_radius=config.robot_radius)
