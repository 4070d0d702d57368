"""`space-ti report`: Table I and the contact anatomy (Markdown, LaTeX, CSV), Fig. 1 (PNG, PDF), the contact
heat maps (PNG) and their numbers (JSON)."""

from __future__ import annotations

from pathlib import Path

from space_ti.errors import SpaceError


def register(sub) -> None:
    p = sub.add_parser("report", help="Table I, Fig. 1 and the contact anatomy from a sweep's results database")
    p.add_argument("db", metavar="results.sqlite", help="database written by `space-ti sweep`")
    p.add_argument("-o", "--out", default="report", metavar="DIR", help="output folder (default ./report)")
    p.add_argument("--readings", metavar="M+R,...",
                   help="report these readings (e.g. alloc+density,lane+space) as their methods, in Table I and the "
                        "claims, leaving out the method's other readings; default: every method name as stored")
    add_paper_args(p, "compare Table I with the paper's, cell by cell")
    p.set_defaults(func=main)


def add_paper_args(p, what: str) -> None:
    """--paper and the --maps-dir its default is found beside, read by `paper_table_of`."""
    p.add_argument("--paper", metavar="table1.csv",
                   help=f"{what} (default: paper/table1.csv beside the maps folder, when it is there)")
    p.add_argument("--maps-dir", metavar="DIR",
                   help="the maps folder the default --paper is found beside (default $SPACE_TI_MAPS, else "
                        "../shared/maps)")


def paper_table_of(arg: str | None, maps: str | None) -> tuple[Path, list] | None:
    """The paper's Table I to compare with, read: --paper (which must exist), else the default if it
    exists. A file that is there but is not Table I is an error either way."""
    from space_ti.paths import paper_table
    from space_ti.sweep.table1 import read_paper

    path = paper_table(arg, maps)
    if arg and not path.is_file():
        raise SpaceError(f"{path}: no such file (the paper's Table I, --paper)")
    return (path, read_paper(path)) if path.is_file() else None


def report(db: str, out: str, readings: str | None = None, paper: tuple[Path, list] | None = None) -> dict[str, Path]:
    from space_ti.config import parse_list
    from space_ti.sweep.claims import claim_lines, claims_miss
    from space_ti.sweep.db import Store
    from space_ti.sweep.report import as_readings, latest_runs, left_out_text, paper_comparison, write_report

    out_dir = Path(out)
    if out_dir.exists() and not out_dir.is_dir():
        raise SpaceError(f"{out_dir}: exists and is not a folder")
    with Store(db, create=False) as store:
        rows = store.rows("ok")
        scenes = store.scenes()
        failed = store.count("failed")
    rows, older = latest_runs(rows)
    if readings is not None:
        rows = as_readings(rows, parse_list(readings, "--readings", kind="method readings"))
    if not rows:
        raise SpaceError(f"{db}: holds no finished runs to report")
    out_dir.mkdir(parents=True, exist_ok=True)
    cmp = paper_comparison(rows, *paper) if paper is not None else None
    left_out = {"failed": failed, "older": older}
    paths, claims = write_report(rows, out_dir, scenes, cmp, left_out)
    note = f" ({left_out_text(left_out)})" if left_out_text(left_out) else ""
    print(f"report of {len(rows)} runs{note}:")
    for path in paths.values():
        print(f"  {path}")
    if cmp is not None:
        print(f"against the paper's Table I ({paper[0]}): " + (cmp["error"] if "error" in cmp else
              f"RMS log-ratio {cmp['rms_log_ratio']:.2f} over {cmp['cells']} cells, {cmp['within_2x']} within 2x"))
    print(f"the paper's claims on these runs, {claims_miss(claims).text()}:")
    print("\n".join(claim_lines(claims)))
    return paths


def main(args) -> int:
    report(args.db, args.out, args.readings, paper_table_of(args.paper, args.maps_dir))
    return 0
