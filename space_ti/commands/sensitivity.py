"""`space-ti sensitivity`: Morris screening of the plausible box (`space_ti.sweep.bounds`) over the Table-I
quantities, through the sweep machinery (resumable database, workers, Dask)."""

from __future__ import annotations

import time
from pathlib import Path

from space_ti.commands.common import positive_int

QUICK = dict(trajectories=2, maps=1, seeds=1)
ROBOTS = (16, 64, 256)


def add_box_args(p) -> None:
    p.add_argument("--params", metavar="A,B,..", help="only these parameters of the box (default: all of it)")
    p.add_argument("--bound", action="append", default=[], metavar="NAME=LO:HI",
                   help="replace one row of the box (repeatable); every point must stay a valid configuration")


def add_sample_args(p, what: str) -> None:
    p.add_argument("--preset", action="append", default=[], metavar="PRESET_OR_FILE",
                   help="presets whose maps are sampled (repeatable; default paper-houseexpo and paper-kth)")
    p.add_argument("--maps", type=positive_int, metavar="K",
                   help=f"maps per preset from its training half, at evenly spaced ranks ({what})")
    p.add_argument("--seeds", type=positive_int, metavar="S", help="the preset's first S seeds")
    p.add_argument("--quick", action="store_true", help="a tiny run: " + ", ".join(f"{k} {v}" for k, v in QUICK.items()))
    p.add_argument("-o", "--out", metavar="DIR", help="output folder: databases, tables, figures")
    p.add_argument("--maps-dir", metavar="DIR",
                   help="where preset map paths are looked up (default $SPACE_TI_MAPS, else ../shared/maps)")
    p.add_argument("--workers", type=positive_int, default=None,
                   help="worker processes, one Taichi thread each (default: one per core)")
    p.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local process pool (default) or Dask distributed")
    p.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address (default: start a LocalCluster)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def register(sub) -> None:
    p = sub.add_parser("sensitivity", help="Morris screening of the paper's unstated parameters (resumable)")
    p.add_argument("--trajectories", type=positive_int, metavar="R",
                   help="Morris trajectories (default 10; each is parameters + 1 points)")
    p.add_argument("--levels", type=positive_int, default=4, metavar="L", help="Morris grid levels (default 4)")
    p.add_argument("--seed", type=int, default=1, help="seed of the Morris design (default 1)")
    add_box_args(p)
    add_sample_args(p, "default 4")
    p.set_defaults(func=main)


def output_folder(path: str) -> Path:
    from space_ti.errors import SpaceError
    from space_ti.io import check_writable

    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SpaceError(f"{out}: cannot make the output folder ({exc.strerror})") from None
    check_writable(out / "runs.sqlite")
    return out


def sample_from(args, maps: int | None, seeds: int, robots=None):
    from space_ti.presets import PAPER_PRESETS
    from space_ti.sweep.points import Sample

    quick = QUICK if args.quick else {}
    return Sample(presets=tuple(args.preset or PAPER_PRESETS), half="train",
                  maps=args.maps or quick.get("maps", maps), seeds=args.seeds or quick.get("seeds", seeds),
                  robots=robots)


def main(args) -> int:
    from space_ti.paths import maps_dir
    from space_ti.sweep import bounds, sensitivity, table1
    from space_ti.sweep.points import Planner, point_rows, run_points
    from space_ti.sweep.runner import default_workers

    box = bounds.resolve(bounds.parse_bounds(args.bound), args.params)
    trajectories = args.trajectories or (QUICK["trajectories"] if args.quick else 10)
    x = sensitivity.design(box, trajectories, args.levels, args.seed)
    print("The box (space_ti/sweep/bounds.py):")
    print("\n".join(bounds.table_lines(box)))
    planner = Planner(sample_from(args, 4, 2, ROBOTS), maps_dir(args.maps_dir))
    names = sensitivity.point_names(len(x))
    points = []
    for name, row in zip(names, x):
        params = {b.name: float(v) for b, v in zip(box, row)}
        points.append((name, "morris", params, planner.tasks(params)))
    db = output_folder(args.out or ("sensitivity-quick" if args.quick else "sensitivity")) / "runs.sqlite"
    runs = sum(len(t.runs) for *_, tasks in points for t in tasks)
    workers = args.workers or default_workers()
    print(f"sensitivity: {trajectories} trajectories x {len(box) + 1} points, {runs} runs into {db} "
          f"with {workers} {args.executor} workers", flush=True)
    start = time.perf_counter()
    stats = run_points(db, points, sweep="sensitivity", workers=workers, executor=args.executor,
                       scheduler=args.scheduler, quiet=args.quiet)
    stored = point_rows(db, names)
    values = [table1.quantities(stored[name]) for name in names]
    effects = sensitivity.analyse(box, x, values, args.levels, args.seed)
    header = [f"{trajectories} trajectories of {len(box) + 1} points, {args.levels} levels, design seed {args.seed}; "
              f"per point {runs // len(x)} runs: {planner.sample.describe()}",
              "maps: " + "; ".join(f"{ds}: {', '.join(specs)}" for ds, specs in planner.maps().items())]
    paths = sensitivity.write_outputs(db.parent, box, effects, header)
    print(f"sensitivity: {stats.done} runs done, {stats.failed} failed, {stats.skipped} already stored; "
          f"{time.perf_counter() - start:.0f} s")
    print(f"table: {paths['sensitivity.md']}  figure: {paths['sensitivity.png']}  (database {db}; rerun to resume)")
    return 1 if stats.failed else 0
