"""`space-ti point-config`: one parameter point of a sensitivity or calibration database (a Morris point or
a calibration trial) as a --config file, so that a point the claims map found near a claim can be run at
full size, e.g. `space-ti reproduce --config F.toml --where seed=1,2,3,4,5`."""

from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("point-config", help="a Morris point or calibration trial of a database as a --config file")
    p.add_argument("database", metavar="runs.sqlite", help="the runs.sqlite of `space-ti sensitivity` or `calibrate`")
    p.add_argument("point", metavar="NAME", help="the point, as the claims map names it (morris-0029, trial-0005)")
    p.add_argument("-o", "--out", required=True, metavar="F.toml", help="the configuration file to write")
    p.set_defaults(func=main)


def point_params(db: str | Path, name: str) -> dict[str, float]:
    """The point's parameters, whole-numbered ones as integers (`write_calibrated` checks them as a
    configuration before it writes)."""
    from space_ti.errors import SpaceError
    from space_ti.sweep.bounds import BOUNDS
    from space_ti.sweep.points import stored_points

    if not Path(db).is_file():
        raise SpaceError(f"{db}: no such results database")
    points = {n: params for n, _, params in stored_points(db)}
    if name not in points:
        listed = ", ".join(list(points)[:3]) + (", ..." if len(points) > 3 else "")
        raise SpaceError(f"{db}: no point {name!r} (it has {len(points)}: {listed})")
    whole = {b.name for b in BOUNDS if b.whole}
    return {k: int(round(v)) if k in whole else float(v) for k, v in points[name].items()}


def main(args) -> int:
    from space_ti import __version__
    from space_ti.io import check_output
    from space_ti.sweep.calibrate import write_calibrated

    out = check_output(args.out, (".toml",), "configurations")
    params = point_params(args.database, args.point)
    write_calibrated(out, params, [f"point {args.point} of {args.database} (space-ti {__version__} point-config)",
                                   "use it with --config (run, sweep, figure, reproduce)"])
    print(f"wrote {out}: {len(params)} parameters of {args.point}")
    return 0
