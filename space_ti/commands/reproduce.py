"""`space-ti reproduce`: the paper's two sweeps (HouseExpo homes, KTH floors) and then its report."""

from __future__ import annotations

from pathlib import Path

from space_ti.commands.sweep import add_selection_args
from space_ti.presets import PAPER_PRESETS


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="sweep both paper presets and write Table I and Fig. 1")
    p.add_argument("-o", "--out", metavar="DIR",
                   help="folder for results.sqlite and the report (default reproduce/ or reproduce-quick/)")
    p.add_argument("--homes", metavar="PRESET_OR_FILE",
                   help="the homes' preset instead of paper-houseexpo (its 16 homes stratified by size), e.g. "
                        "largest-houseexpo, the 16 largest, or heldout-houseexpo, homes no other preset uses")
    p.add_argument("--floors", metavar="PRESET_OR_FILE",
                   help="the floors' preset instead of paper-kth, e.g. heldout-kth, floors paper-kth does not use")
    add_selection_args(p)
    p.set_defaults(func=main)


def main(args) -> int:
    from space_ti.commands.report import paper_table_of, report
    from space_ti.commands.sweep import planned_preset, sweep_tasks
    from space_ti.io import check_writable
    from space_ti.sweep.preset import share_room

    paper = paper_table_of(None, args.maps_dir)  # a broken Table I fails before anything is made
    names = tuple(given or paper for given, paper in zip((args.homes, args.floors), PAPER_PRESETS))
    planned = [planned_preset(name, args) for name in names]  # so does a missing map or an unknown preset
    # One room for both presets: where their batches are of one size (--quick), the floors' states are
    # then the homes' and load from Taichi's cache what the homes compiled.
    share_room([t for _, tasks in planned for t in tasks])
    out = Path(args.out or ("reproduce-quick" if args.quick else "reproduce"))
    out.mkdir(parents=True, exist_ok=True)
    db = out / "results.sqlite"
    check_writable(str(db))
    failed = sweep_tasks(planned, args, str(db)).failed
    paths = report(str(db), str(out), paper=paper)
    print(f"Table I: {paths['table1.md']}  Fig. 1: {paths['fig1.png']}  (database {db}; rerun to resume)")
    return 1 if failed else 0
