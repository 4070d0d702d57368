"""`space-ti claims-map`: where the paper's claims hold over the parameter points of sensitivity and
calibration databases (`space_ti.sweep.claims_map`)."""

from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    from space_ti.commands.report import add_paper_args

    p = sub.add_parser("claims-map", help="share of Morris points / calibration trials where each claim holds")
    p.add_argument("databases", nargs="+", metavar="runs.sqlite",
                   help="the runs.sqlite of `space-ti sensitivity` or `space-ti calibrate` output folders")
    add_paper_args(p, "score each point against the paper's Table I too")
    p.add_argument("-o", "--out", metavar="DIR", default="claims-map", help="output folder (default claims-map/)")
    p.set_defaults(func=main)


def main(args) -> int:
    from space_ti.commands.report import paper_table_of
    from space_ti.commands.sensitivity import output_folder
    from space_ti.errors import SpaceError
    from space_ti.sweep.claims_map import (TRADEOFF, coverage_fall, point_claims, summarise, table1_summary,
                                           tradeoff, write_outputs)
    from space_ti.sweep.report import counted

    paper = paper_table_of(args.paper, args.maps_dir)
    points, labels = [], {}
    for db in args.databases:
        if not Path(db).is_file():
            raise SpaceError(f"{db}: no such results database")
        found, incomplete = point_claims(db, None if paper is None else paper[1])
        labels[str(db)] = f"{db}: {counted(len(found), 'point')}" + (
            f" ({counted(incomplete, 'point')} left out: not all runs stored and ok)" if incomplete else "")
        points += found
    out = output_folder(args.out)
    summaries = summarise(points)
    table1 = None if paper is None else table1_summary(points)
    paths = write_outputs(out, summaries, labels, points, table1, None if paper is None else paper[1])
    for s in summaries:
        share = "--" if s.points == 0 else f"{100 * s.holds:.0f} %"
        near = "" if s.nearest is None else f"; nearest {s.nearest[0]:.3g} at {s.nearest[1]}"
        print(f"{s.source} claim {s.claim}: holds at {share} of {s.points} decided points{near}")
    for across, up in TRADEOFF:
        both = [f"{point} ({source})" for source, point, _, _, inside in tradeoff(points, across, up) if inside]
        print(f"claim {across}'s and claim {up}'s measures both in range: at {', '.join(both) if both else 'no point'}")
    for t in table1 or ():
        nearest = "" if t.nearest is None else f"; lowest RMS log-ratio {t.nearest[0]:.2f} at {t.nearest[1]}"
        together = "" if t.together is None else (f"; at best the farther dataset's congested rates are "
                                                  f"{t.together[0]:.3g}x off, at {t.together[1]}")
        print(f"{t.source} against Table I ({paper[0]}): {t.within} of {t.points} points within 2x on average"
              f"{nearest}{together}")
    for c in coverage_fall(points, None if paper is None else paper[1]):
        told = "" if c.paper is None else f" (Table I: {c.paper[0]:.2f}x and {c.paper[1]:.2f}x, Δ {c.paper[2]:+.0f} %)"
        print(f"{c.source} {c.dataset}: coverage time from N = {c.small} to {c.N} falls {c.frontier[0]:.2f}-"
              f"{c.frontier[2]:.2f}x for frontier, {c.space[0]:.2f}-{c.space[2]:.2f}x for SPACE; Δ at N = {c.small} "
              f"{c.delta[0]:+.1f} to {c.delta[2]:+.1f} %{told}")
    figures = ["claims_map.png", "claims_map_tradeoff.png"] + (["claims_map_table1.png"] if table1 is not None else [])
    print(f"table: {paths['claims_map.md']}  figures: {', '.join(str(paths[f]) for f in figures)}")
    return 0
