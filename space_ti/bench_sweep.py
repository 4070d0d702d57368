"""The benchmark's sweep projection: a sample of the paper sweep run as a sweep, and the full sweep's cost
projected from it."""

from __future__ import annotations

import sqlite3
import tempfile
from contextlib import closing
from dataclasses import replace
from pathlib import Path

from space_ti.presets import PAPER_PRESETS

WORKERS = 2


def projection_sample(full: list, seeds: int | None) -> list:
    """One task of each (N, method) of a preset's tasks, its maps taken in rotation, so every map serves
    about equally many of them; `seeds` shortens each task's batch (None keeps the preset's)."""
    maps = list(dict.fromkeys(t.map_spec for t in full))
    sizes = sorted({t.robots for t in full})
    methods = list(dict.fromkeys(t.method for t in full))
    first = {}
    for t in full:
        first.setdefault((t.map_spec, t.robots, t.method), t)
    sample = []
    for a, n in enumerate(sizes):
        for m, method in enumerate(methods):
            task = first[(maps[(a * len(methods) + m) % len(maps)], n, method)]
            sample.append(replace(task, runs=task.runs[:seeds]) if seeds else task)
    return sample


def sweep_projection(quick: bool, maps_dir: Path) -> dict:
    """Run a sample of both paper presets (`projection_sample`, 2 seeds a task when quick) as a sweep, and
    project the full sweep from it (`project`): the sample's stepping per run of each (dataset, N, method)
    times that stratum's runs in the full presets, plus set-up, split into a cost per task and a cost per
    state built (fields and kernel compiles), the full presets building as many states per distinct state
    key as the sample did; all shared by the workers. Not counted: a worker idle at the end while the
    other finishes."""
    from space_ti.sweep.preset import expand, load_preset, share_room
    from space_ti.sweep.runner import run_sweep

    # Sized as `space-ti reproduce` sizes the two presets' tasks, before the sample copies some of them.
    by_preset = [expand(load_preset(name), maps_dir) for name in PAPER_PRESETS]
    share_room([t for tasks in by_preset for t in tasks])
    full, sample = [], []
    for tasks in by_preset:
        full += tasks
        sample += projection_sample(tasks, 2 if quick else None)
    with tempfile.TemporaryDirectory(prefix="space-ti-bench-") as tmp:
        db = f"{tmp}/sample.sqlite"
        stats = run_sweep(sample, db, sweep="bench-sample", workers=WORKERS, quiet=True)
        with closing(sqlite3.connect(db)) as con:
            stepping = dict(con.execute("SELECT key, run_seconds FROM runs WHERE status = 'ok'"))
    out = {"sample_tasks": len(sample), "sample_runs": stats.done + stats.failed, "failed": stats.failed,
           "seconds": stats.seconds, "runs_per_minute": stats.runs_per_minute,
           "robot_ticks_per_s": stats.robot_ticks_per_second,
           "per_worker_stepping_robot_ticks_per_s": stats.sim_robot_ticks_per_second,
           "full_tasks": len(full), "full_runs": sum(len(t.runs) for t in full)}
    if not stats.failed:
        out.update(project(full, sample, stepping, stats))
    return out


def project(full: list, sample: list, stepping: dict, stats) -> dict:
    """The full sweep's cost from a sample's: `stepping` maps a sample run's key to its task's stepping
    seconds, `stats` is the sample's `SweepStats`. Projecting a sweep from itself gives its own sums."""

    def per_stratum(tasks, value) -> dict:
        out: dict = {}
        for t in tasks:
            stratum = (t.dataset, t.robots, t.method)
            out[stratum] = out.get(stratum, 0.0) + value(t)
        return out

    runs_full = per_stratum(full, lambda t: len(t.runs))
    runs_sample = per_stratum(sample, lambda t: len(t.runs))
    step_sample = per_stratum(sample, lambda t: stepping[t.runs[0].key])
    step = sum(runs_full[s] * step_sample[s] / runs_sample[s] for s in step_sample)
    reused = stats.tasks - stats.states_built
    per_task = (stats.setup_seconds - stats.built_setup_seconds) / reused if reused else 0.0
    per_build = stats.built_setup_seconds / stats.states_built - per_task if stats.states_built else 0.0
    keys_sample, keys_full = len({t.state_key for t in sample}), len({t.state_key for t in full})
    builds = keys_full * stats.states_built / keys_sample
    setup = len(full) * per_task + builds * per_build
    return {"states_built": stats.states_built, "full_state_keys": keys_full, "projected_stepping_s": step,
            "projected_setup_s": setup, "projected_s": (step + setup) / WORKERS}


def format_sweep(r: dict) -> str:
    head = (f"sample: {r['sample_runs']} runs ({r['sample_tasks']} tasks: one per dataset x N x method, maps in "
            f"rotation), {r['seconds']:.0f} s, {r['runs_per_minute']:.1f} runs/min, "
            f"{r['robot_ticks_per_s']:,.0f} robot-ticks/s overall, "
            f"{r['per_worker_stepping_robot_ticks_per_s']:,.0f} per worker while stepping")
    if r["failed"]:
        return f"{head}; {r['failed']} runs failed, so no projection"
    return (f"{head}\n  projected full paper sweep ({r['full_runs']:,} runs, {r['full_tasks']} tasks, "
            f"{r['full_state_keys']} state keys), {WORKERS} workers: {r['projected_s'] / 60:.0f} min "
            f"(stepping {r['projected_stepping_s']:,.0f} s + set-up {r['projected_setup_s']:,.0f} s, "
            f"summed over workers)")
