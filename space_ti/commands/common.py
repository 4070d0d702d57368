"""Arguments that several commands share, and turning them into a scene and a configuration."""

from __future__ import annotations

import argparse

from space_ti.config import SimConfig, load_config, parse_assignments
from space_ti.errors import SpaceError


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{value} must be positive")
    return value


def positive_ints(text: str) -> tuple[int, ...]:
    """A comma-separated list of positive whole numbers, e.g. swarm sizes."""
    values = tuple(positive_int(part.strip()) for part in text.split(","))
    if len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"{text!r} names a number twice")
    return values


def add_map_args(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--map", metavar="PATH", help="floorplan file: HouseExpo .json, Gazebo .world, ROS .yaml, KTH .xml")
    g.add_argument("--procedural", metavar="SEED", type=int, help="the embedded procedural building with this seed (default 1)")
    p.add_argument("--map-scale", type=float, default=1.0, metavar="S",
                   help="multiply the file's metres by S (KTH worlds are drawn at twice their scale: use 0.5)")


def add_config_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="F.toml", help="parameters from a TOML file (a [sim] table or top-level keys)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one parameter (repeatable)")
    p.add_argument("--threads", type=positive_int, default=None, help="Taichi CPU threads (default: all cores)")


def config_from(args) -> SimConfig:
    return load_config(args.config, parse_assignments(args.set))


def plan_from(args, config: SimConfig):
    from space_ti.scenes import make_plan

    if args.map_scale <= 0 or args.map_scale != args.map_scale:
        raise SpaceError(f"--map-scale: must be positive, got {args.map_scale}")
    return make_plan(args.map, args.procedural, map_scale=args.map_scale, config=config)
