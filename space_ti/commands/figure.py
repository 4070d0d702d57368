"""`space-ti figure`: trajectory grids, from explicit arguments or a preset in scenes/ (fig3, fig4).

A preset is a TOML file in the scenes folder with a [figure] table (and optionally a [sim] table); its map
path is relative to the map data folder. A preset's method list may name methods this build does not
have yet: those rows are left out with a note. A method the user names is checked strictly.
"""

from __future__ import annotations

import sys
import time

from space_ti.commands.common import add_config_args, add_map_args, config_from, plan_from, positive_int
from space_ti.errors import SpaceError
from space_ti.paths import MAPS_ENV, maps_dir
from space_ti.presets import presets

FIGURE_KEYS = {"kind", "map", "map_scale", "robots", "methods", "ticks", "seed", "panel_width", "width_in"}


def _common(q, preset: bool) -> None:
    q.add_argument("--robots", type=positive_int, default=None if preset else 256, help="swarm size N (default 256)")
    q.add_argument("--methods", metavar="A,B,..", default=None if preset else "frontier,mmpf,alloc,lane,space",
                   help="rows, top to bottom")
    q.add_argument("--ticks", metavar="T1,T2,..", default=None if preset else "1000,2000,3000,4000,5000",
                   help="columns: the instants, in ticks")
    q.add_argument("--seed", type=int, default=None if preset else 1, help="random seed (default 1)")
    q.add_argument("--panel-width", type=positive_int, default=None if preset else 640, metavar="PX",
                   help="pixels per panel across (default 640)")
    q.add_argument("--width-in", type=float, default=None if preset else 7.0, metavar="IN",
                   help="printed figure width in inches; fonts are sized for it (default 7)")
    q.add_argument("--workers", type=positive_int, default=None, metavar="K",
                   help="rows simulated at once, each in its own process (default: one per core)")
    add_config_args(q)
    q.add_argument("-o", "--out", required=True, metavar="fig.png", help=".png, .pdf or .svg")
    q.set_defaults(func=main, preset=None)


def register(sub) -> None:
    p = sub.add_parser("figure", help="trajectory-grid figures (the paper's Figs. 3 and 4)")
    fsub = p.add_subparsers(dest="figure_command", metavar="FIGURE", required=True)
    q = fsub.add_parser("trajectories", help="rows of methods, columns of instants, on one map")
    add_map_args(q)
    _common(q, preset=False)
    for name, path in presets("figure").items():
        q = fsub.add_parser(name, help=f"the preset {path.name}")
        q.add_argument("--maps-dir", metavar="DIR", help="map data folder (default $SPACE_TI_MAPS or ../shared/maps)")
        _common(q, preset=True)
        q.set_defaults(preset=path)


def preset_methods(listed: list[str]) -> tuple[list[str], list[str]]:
    """The preset's methods this build has, and those it lacks."""
    from space_ti.methods import method_names, variant_names

    known = set(method_names() + variant_names())
    return [m for m in listed if m in known], [m for m in listed if m not in known]


def resolve_preset(args):
    """The preset's settings, overridden by any the user gave; returns (settings, sim table)."""
    from space_ti.config import read_toml

    raw = read_toml(args.preset)
    fig = dict(raw["figure"])
    unknown = sorted(set(fig) - FIGURE_KEYS)
    if unknown:
        raise SpaceError(f"{args.preset}: unknown [figure] key {unknown[0]!r}")
    if fig.get("kind", "trajectories") != "trajectories":
        raise SpaceError(f"{args.preset}: unknown figure kind {fig['kind']!r}")
    for key in ("map", "robots", "methods", "ticks", "seed"):
        if key not in fig:
            raise SpaceError(f"{args.preset}: [figure] needs {key!r}")
    return fig, dict(raw.get("sim", {}))


def main(args) -> int:
    from space_ti.config import SimConfig, load_config, parse_assignments, parse_list
    from space_ti.io import check_output
    from space_ti.render.trajectories import (DISPLAY, FIGURE_SUFFIXES, check_ticks, panel_images, path_densities,
                                              run_methods, save_grid)
    from space_ti.scenes import make_plan
    from space_ti.sweep.runner import default_workers

    check_output(args.out, FIGURE_SUFFIXES, "figures")
    if args.preset is None:
        config = config_from(args)
        plan = plan_from(args, config)
        methods = parse_list(args.methods, "--methods", kind="method names")
        ticks, robots, seed = parse_list(args.ticks, "--ticks", int, "whole numbers"), args.robots, args.seed
        panel_width, width_in = args.panel_width, args.width_in
    else:
        fig, sim_table = resolve_preset(args)
        base = SimConfig.from_dict(sim_table, str(args.preset))
        config = load_config(args.config, parse_assignments(args.set)) if args.config else base.replace(
            **parse_assignments(args.set))
        if args.methods is not None:
            methods = parse_list(args.methods, "--methods", kind="method names")
        else:
            methods, missing = preset_methods(list(fig["methods"]))
            if missing:
                print(f"space-ti: note: leaving out {', '.join(missing)} (not in this build's methods)",
                      file=sys.stderr)
            if not methods:
                raise SpaceError(f"{args.preset}: none of its methods exist in this build")
        ticks = ([int(t) for t in fig["ticks"]] if args.ticks is None
                 else parse_list(args.ticks, "--ticks", int, "whole numbers"))
        robots = args.robots if args.robots is not None else int(fig["robots"])
        seed = args.seed if args.seed is not None else int(fig["seed"])
        panel_width = args.panel_width if args.panel_width is not None else int(fig.get("panel_width", 640))
        width_in = args.width_in if args.width_in is not None else float(fig.get("width_in", 7.0))
        data = maps_dir(args.maps_dir)
        if not data.is_dir():
            raise SpaceError(f"map data folder {data} not found (give --maps-dir or set {MAPS_ENV})")
        path = data / fig["map"]
        if not path.is_file():
            raise SpaceError(f"{path}: map of preset {args.preset.stem} not found")
        plan = make_plan(path, map_scale=float(fig.get("map_scale", 1.0)), config=config)
    check_ticks(ticks)
    if not width_in > 0:
        raise SpaceError(f"--width-in: must be positive, got {width_in}")
    t0 = time.perf_counter()
    ppc = panel_width / plan.occ.shape[1]
    # A row's ink is drawn as it arrives, while the workers simulate the others.
    densities: list = [None] * len(methods)
    runs = run_methods(plan, methods, robots, ticks, seed, config, args.threads,
                       workers=args.workers or default_workers(),
                       arrived=lambda k, run: densities.__setitem__(k, path_densities(run, plan, ppc)))
    t1 = time.perf_counter()
    grid = panel_images(runs, plan, ppc, config.robot_radius, densities)
    lay = save_grid(grid, [DISPLAY.get(m, m) for m in methods], [f"t = {t}" for t in ticks], args.out,
                    ppc / plan.cell, width_in)
    t2 = time.perf_counter()
    print(f"wrote {args.out}: {len(methods)} x {len(ticks)} panels, {lay.width_px} x {lay.height_px} px "
          f"({width_in:g} in at {lay.dpi:.0f} dpi); simulated in {t1 - t0:.1f} s (paths inked meanwhile), "
          f"drawn in {t2 - t1:.1f} s")
    return 0
