"""`python -m space_ti.maps info MAP [--cell C] [--scale S] [--png OUT]`: what the loader makes of a map file."""

from __future__ import annotations

import argparse
import sys

from space_ti.errors import SpaceError

from . import describe, load_map, procedural_map, render_map_png


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m space_ti.maps")
    sub = ap.add_subparsers(dest="cmd", required=True)
    info = sub.add_parser("info", help="print size, free and reachable area, doors carved, start point")
    info.add_argument("map", help="map file, or 'procedural'")
    info.add_argument("--cell", type=float, default=0.1)
    info.add_argument("--scale", type=float, default=1.0)
    info.add_argument("--radius", type=float, default=0.085)
    info.add_argument("--png", help="also write a picture of the map here")
    a = ap.parse_args(argv)
    try:
        plan = procedural_map(cell=a.cell) if a.map == "procedural" else load_map(a.map, cell=a.cell, scale=a.scale)
        for k, v in describe(plan, a.radius).items():
            print(f"{k}: {v}")
        if a.png:
            render_map_png(plan, a.png)
    except SpaceError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
