"""The benchmark's calibration figure: one trial of `space-ti calibrate` (the defaults, on its training
sample) run by the sweep's workers, its cost, and a study of many trials projected from it."""

from __future__ import annotations

import tempfile
from pathlib import Path

from space_ti.presets import PAPER_PRESETS

WORKERS = 2
TRIALS = 100   # calibrate's default --trials


def calibration_trial(quick: bool, maps_dir: Path) -> dict:
    """Quick: the sample of `calibrate --quick` (one map of each training half, one seed, N = 16, 64, 256);
    else calibrate's default sample (every training map, two seeds, every N of the presets)."""
    from space_ti.commands.calibrate import QUICK_ROBOTS
    from space_ti.sweep.db import Store
    from space_ti.sweep.points import Planner, Sample, rows_of, run_points
    from space_ti.sweep.table1 import loss, read_paper

    sample = Sample(PAPER_PRESETS, "train", maps=1 if quick else None, seeds=1 if quick else 2,
                    robots=QUICK_ROBOTS if quick else None)
    tasks = Planner(sample, maps_dir).tasks({})
    with tempfile.TemporaryDirectory(prefix="space-ti-bench-calib-") as tmp:
        db = Path(tmp) / "runs.sqlite"
        stats = run_points(db, [("trial-0000", "trial", {}, tasks)], sweep="bench-trial", workers=WORKERS, quiet=True)
        with Store(db) as store:
            rows = rows_of(store.rows(), tasks)
    paper = maps_dir.parent / "paper" / "table1.csv"
    out = {"sample": sample.describe(), "runs": stats.done + stats.failed, "failed": stats.failed,
           "seconds": stats.seconds, "states_built": stats.states_built, "workers": WORKERS,
           "projected_study_s": TRIALS * stats.seconds, "projected_trials": TRIALS}
    if paper.is_file() and not stats.failed:
        out["loss"] = loss(rows, read_paper(paper)).value
    return out


def format_trial(r: dict) -> str:
    loss = f", loss of the defaults {r['loss']:.3f}" if "loss" in r else ""
    return (f"one trial: {r['runs']} runs ({r['failed']} failed), {r['seconds']:.0f} s on {r['workers']} workers, "
            f"{r['states_built']} states built{loss}; {r['projected_trials']} trials of it: "
            f"{r['projected_study_s'] / 3600:.1f} h")
