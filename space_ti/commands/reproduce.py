"""`space-ti reproduce`: the paper's two sweeps (HouseExpo homes, KTH floors) and then its report."""

from __future__ import annotations

from pathlib import Path

from space_ti.commands.sweep import add_selection_args
from space_ti.presets import PAPER_PRESETS


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="sweep both paper presets and write Table I and Fig. 1")
    p.add_argument("-o", "--out", metavar="DIR",
                   help="folder for results.sqlite and the report (default reproduce/ or reproduce-quick/)")
    add_selection_args(p)
    p.set_defaults(func=main)


def main(args) -> int:
    from space_ti.commands.report import paper_table_of, report
    from space_ti.commands.sweep import sweep_preset

    paper = paper_table_of(None, args.maps_dir)  # a broken Table I fails before anything is made
    out = Path(args.out or ("reproduce-quick" if args.quick else "reproduce"))
    out.mkdir(parents=True, exist_ok=True)
    db = out / "results.sqlite"
    failed = 0
    for name in PAPER_PRESETS:
        failed += sweep_preset(name, args, str(db)).failed
    paths = report(str(db), str(out), paper=paper)
    print(f"Table I: {paths['table1.md']}  Fig. 1: {paths['fig1.png']}  (database {db}; rerun to resume)")
    return 1 if failed else 0
