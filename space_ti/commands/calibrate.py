"""`space-ti calibrate`: fit the plausible box to the paper's Table I, or search it for the point nearest to
the paper's claims, with Optuna (resumable); score the best set on the test half of the maps and write it as
a `--config` file."""

from __future__ import annotations

import time
from pathlib import Path

from space_ti.commands.common import positive_int, positive_ints
from space_ti.commands.sensitivity import add_box_args, add_sample_args, output_folder, sample_from

QUICK_TRIALS = 4
QUICK_ROBOTS = (16, 64, 256)
DEFAULT_OUT = Path("scenes") / "calibrated.toml"
CLAIMS_OUT = "best.toml"   # of a claims search: in its output folder, not among the shipped scenes


def register(sub) -> None:
    p = sub.add_parser("calibrate", help="fit the paper's unstated parameters to its Table I or its claims "
                                         "(resumable)")
    p.add_argument("--target", choices=("table1", "claims"), default="table1",
                   help="table1: the cells of Table I (default); claims: the seven claims' deciding numbers, a "
                        "search for a point where they hold together")
    p.add_argument("--trials", type=positive_int, metavar="T",
                   help=f"trials in all, those stored included (default 100; --quick {QUICK_TRIALS})")
    p.add_argument("--seed", type=int, default=1, help="seed of the TPE sampler (default 1)")
    p.add_argument("--paper", metavar="table1.csv",
                   help="the paper's Table I (default: paper/table1.csv beside the maps folder)")
    p.add_argument("--config-out", metavar="F.toml",
                   help=f"where the calibrated parameters go (default {DEFAULT_OUT}; --target claims: "
                        f"{CLAIMS_OUT} in the output folder)")
    p.add_argument("--claims", metavar="ID,ID,..",
                   help="with --target claims: the claims whose miss is the loss (default all seven), e.g. 7 to "
                        "ask whether claim 7 can hold anywhere in the box")
    p.add_argument("--start", action="append", default=[], metavar="F.toml",
                   help="a --config file whose parameters are asked as a trial after the defaults, e.g. a point "
                        "of a screen (`space-ti point-config`) found near the target (repeatable; a new study only)")
    p.add_argument("--robots", type=positive_ints, metavar="N,N,..",
                   help="the swarm sizes of the sample (default: every size of the presets; --quick "
                        + ",".join(map(str, QUICK_ROBOTS)) + ")")
    p.add_argument("--fit-half", choices=("train", "test"), default="train",
                   help="the half of each preset's maps the fit runs on; the other half scores it (default train: "
                        "the maps at even positions by area; test, the second fold of a two-fold cross-validation)")
    add_box_args(p)
    add_sample_args(p, "default: all of it")
    p.set_defaults(func=main)


def main(args) -> int:
    from space_ti.errors import SpaceError
    from space_ti.io import check_output
    from space_ti.paths import maps_dir, paper_table
    from space_ti.sweep import bounds
    from space_ti.sweep.calibrate import Calibration, start_point, summary_comments, write_calibrated
    from space_ti.sweep.claims import ALL_CLAIMS, claim_ids
    from space_ti.sweep.points import Planner, other_half
    from space_ti.sweep.runner import default_workers
    from space_ti.sweep.table1 import read_paper

    if args.claims is not None and args.target != "claims":
        raise SpaceError("--claims goes with --target claims")
    claims = None if args.claims is None else claim_ids(args.claims)
    if claims == ALL_CLAIMS:   # all seven listed is the plain search, and resumes it
        claims = None
    kind = (("-claims" if args.target == "claims" else "") + ("" if claims is None else "-" + "-".join(claims))
            + ("" if args.fit_half == "train" else "-fit-" + args.fit_half))
    out_name = args.out or "calibrate" + kind + ("-quick" if args.quick else "")
    in_out = args.config_out is None and args.target == "claims"   # written into the output folder, made below
    config_out = None if in_out else check_output(args.config_out or str(DEFAULT_OUT), (".toml",),
                                                  "calibrated parameters")
    box = bounds.resolve(bounds.parse_bounds(args.bound), args.params)
    start = [start_point(f, box) for f in args.start]
    folder = maps_dir(args.maps_dir)
    paper_path = paper_table(args.paper, folder)
    paper = read_paper(paper_path)
    sample = sample_from(args, None, 2, args.robots or (QUICK_ROBOTS if args.quick else None))
    train = Planner(sample.for_half(args.fit_half), folder)
    test = Planner(sample.for_half(other_half(args.fit_half)), folder)
    trials = args.trials or (QUICK_TRIALS if args.quick else 100)
    out = output_folder(out_name)
    if in_out:
        config_out = check_output(str(out / CLAIMS_OUT), (".toml",), "calibrated parameters")
    print("The box (space_ti/sweep/bounds.py):")
    print("\n".join(bounds.table_lines(box)))
    workers = args.workers or default_workers()
    print(f"calibrate: {trials} trials of {sum(len(t.runs) for t in train.tasks({}))} runs on the training maps "
          f"into {out} with {workers} {args.executor} workers", flush=True)
    began = time.perf_counter()
    cal = Calibration(out, box, paper, train, test, seed=args.seed, workers=workers, target=args.target, start=start,
                      claims=claims, executor=args.executor, scheduler=args.scheduler, quiet=args.quiet,
                      log=lambda line: print(line, flush=True))
    cal.run(trials)
    best = cal.best()
    test_best = cal.evaluate(test, best.params, "test-best", "test")
    defaults = cal.defaults_trial()
    test_defaults = (test_best if defaults is None or defaults.number == best.number
                     else cal.evaluate(test, defaults.params, "test-defaults", "test"))
    comments = summary_comments(cal, best, test_best, test_defaults if defaults else None, paper_path)
    write_calibrated(config_out, {b.name: float(best.params[b.name]) for b in box}, comments)
    print("\n".join(comments[3:6]))
    print(f"wrote {config_out} ({time.perf_counter() - began:.0f} s; studies in {out}, rerun to resume or to add "
          f"trials with a larger --trials)")
    return 0
