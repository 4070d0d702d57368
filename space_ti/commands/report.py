"""`space-ti report`: Table I and the contact anatomy (Markdown, LaTeX, CSV), Fig. 1 (PNG, PDF), the contact
heat maps (PNG) and their numbers (JSON)."""

from __future__ import annotations

from pathlib import Path

from space_ti.errors import SpaceError


def register(sub) -> None:
    p = sub.add_parser("report", help="Table I, Fig. 1 and the contact anatomy from a sweep's results database")
    p.add_argument("db", metavar="results.sqlite", help="database written by `space-ti sweep`")
    p.add_argument("-o", "--out", default="report", metavar="DIR", help="output folder (default ./report)")
    p.set_defaults(func=main)


def report(db: str, out: str) -> dict[str, Path]:
    from space_ti.sweep.claims import claim_lines
    from space_ti.sweep.db import Store
    from space_ti.sweep.report import write_report

    out_dir = Path(out)
    if out_dir.exists() and not out_dir.is_dir():
        raise SpaceError(f"{out_dir}: exists and is not a folder")
    with Store(db, create=False) as store:
        rows = store.rows("ok")
        scenes = store.scenes()
        failed = store.count("failed")
    if not rows:
        raise SpaceError(f"{db}: holds no finished runs to report")
    out_dir.mkdir(parents=True, exist_ok=True)
    paths, claims = write_report(rows, out_dir, scenes)
    note = f" ({failed} failed runs left out; `space-ti sweep ... --retry-failed` reruns them)" if failed else ""
    print(f"report of {len(rows)} runs{note}:")
    for path in paths.values():
        print(f"  {path}")
    print("the paper's claims on these runs:")
    print("\n".join(claim_lines(claims)))
    return paths


def main(args) -> int:
    report(args.db, args.out)
    return 0
