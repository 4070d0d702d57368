"""`space-ti claims-map`: where the paper's claims hold over the parameter points of sensitivity and
calibration databases (`space_ti.sweep.claims_map`)."""

from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("claims-map", help="share of Morris points / calibration trials where each claim holds")
    p.add_argument("databases", nargs="+", metavar="runs.sqlite",
                   help="the runs.sqlite of `space-ti sensitivity` or `space-ti calibrate` output folders")
    p.add_argument("-o", "--out", metavar="DIR", default="claims-map", help="output folder (default claims-map/)")
    p.set_defaults(func=main)


def main(args) -> int:
    from space_ti.commands.sensitivity import output_folder
    from space_ti.errors import SpaceError
    from space_ti.sweep.claims_map import TRADEOFF, point_claims, summarise, tradeoff, write_outputs
    from space_ti.sweep.report import counted

    points, labels = [], {}
    for db in args.databases:
        if not Path(db).is_file():
            raise SpaceError(f"{db}: no such results database")
        found, incomplete = point_claims(db)
        labels[str(db)] = f"{db}: {counted(len(found), 'point')}" + (
            f" ({counted(incomplete, 'point')} left out: not all runs stored and ok)" if incomplete else "")
        points += found
    out = output_folder(args.out)
    summaries = summarise(points)
    paths = write_outputs(out, summaries, labels, points)
    for s in summaries:
        share = "--" if s.points == 0 else f"{100 * s.holds:.0f} %"
        near = "" if s.nearest is None else f"; nearest {s.nearest[0]:.3g} at {s.nearest[1]}"
        print(f"{s.source} claim {s.claim}: holds at {share} of {s.points} decided points{near}")
    for across, up in TRADEOFF:
        both = [f"{point} ({source})" for source, point, _, _, inside in tradeoff(points, across, up) if inside]
        print(f"claim {across}'s and claim {up}'s measures both in range: at {', '.join(both) if both else 'no point'}")
    print(f"table: {paths['claims_map.md']}  figures: {paths['claims_map.png']}, {paths['claims_map_tradeoff.png']}")
    return 0
