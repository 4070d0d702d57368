"""`space-ti maps info|show`: what a floorplan file becomes after reading, carving and measuring."""

from __future__ import annotations

from space_ti.commands.common import add_map_args
from space_ti.config import SimConfig
from space_ti.io import check_image_output


def register(sub) -> None:
    p = sub.add_parser("maps", help="inspect floorplans")
    msub = p.add_subparsers(dest="maps_command", metavar="ACTION", required=True)
    for name, helptext in (("info", "size, free and reachable area, doors carved"), ("show", "render to PNG")):
        q = msub.add_parser(name, help=helptext)
        q.add_argument("file", nargs="?", help="floorplan file (omit for the procedural default)")
        add_map_args(q)
        q.add_argument("--cell", type=float, default=SimConfig().cell_size, help="cell size in metres")
        if name == "show":
            q.add_argument("-o", "--out", required=True, metavar="map.png")
        q.set_defaults(func=main)


def main(args) -> int:
    from space_ti.maps import describe, render_map_image
    from space_ti.scenes import make_plan

    if args.maps_command == "show":
        check_image_output(args.out)
    config = SimConfig(cell_size=args.cell)
    path = args.file or args.map
    plan = make_plan(path, args.procedural if path is None else None, map_scale=args.map_scale, config=config)
    if args.maps_command == "info":
        for key, value in describe(plan, config.robot_radius).items():
            print(f"{key}: {value}")
    else:
        render_map_image(plan, args.out, radius=config.robot_radius)
        print(f"wrote {args.out}")
    return 0
