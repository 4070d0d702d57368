"""`space-ti sweep`: run a preset's cartesian product of runs into a resumable SQLite database."""

from __future__ import annotations

import argparse
from dataclasses import replace

from space_ti.commands.common import positive_int

PRESET_FORMAT = """Run every (map, method, N, seed) of a preset in worker processes and store each finished run in
an SQLite database at once. Rerunning the same command skips what is stored, so an interrupted sweep
resumes where it stopped; `space-ti report DB` then writes Table I and Fig. 1.

Presets: smoke, paper-houseexpo, paper-kth (scenes/*.toml), or your own TOML file:

    name = "my-sweep"                # default: the file name
    dataset = "HouseExpo"            # label in the report
    maps = ["houseexpo/x.json", "procedural:1"]   # relative to --maps-dir
    all_maps = ["houseexpo/*.json"]  # optional globs that --all uses instead of maps
    map_scale = 1.0                  # KTH worlds: 0.5
    methods = ["frontier", "space"]  # see `space-ti methods`
    robots = [16, 64]
    seeds = 4                        # seeds 1..4, or a list
    batch_seeds = 4                  # seeds per batched simulation
    [sim]                            # parameter overrides, see `space-ti params`
    max_time = 600.0
    [quick]                          # what --quick selects: maps, methods, robots, seeds, batch_seeds
    seeds = 2

Unknown keys are errors."""


def add_selection_args(p) -> None:
    p.add_argument("--config", metavar="F.toml",
                   help="parameters over the preset's [sim] table (a [sim] table or top-level keys, e.g. the "
                        "scenes/calibrated.toml that `space-ti calibrate` writes)")
    p.add_argument("--maps-dir", metavar="DIR",
                   help="where preset map paths are looked up (default $SPACE_TI_MAPS, else ../shared/maps)")
    p.add_argument("--workers", type=positive_int, default=None,
                   help="worker processes, one Taichi thread each (default: one per core)")
    p.add_argument("--where", action="append", default=[], metavar="FIELD=V1,V2",
                   help="only runs with these values of N, method, map or seed (repeatable)")
    p.add_argument("--methods", metavar="M1,M2",
                   help="these methods instead of the preset's: names or readings from `space-ti methods`, e.g. "
                        "alloc+frontier,lane+frontier to add the baselines' other reading to a reproduction")
    p.add_argument("--quick", action="store_true", help="the preset's [quick] selection: a few maps, seeds, sizes")
    p.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local process pool (default) or Dask distributed")
    p.add_argument("--scheduler", metavar="ADDR",
                   help="Dask scheduler address (default: start a LocalCluster); start its workers with "
                        "--nthreads 1, since each task initialises Taichi for its process")
    p.add_argument("--retry-failed", action="store_true", help="rerun runs stored as failed")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def register(sub) -> None:
    p = sub.add_parser("sweep", help="run a preset's sweep into a results database (resumable)",
                       description=PRESET_FORMAT, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("preset", metavar="PRESET_OR_FILE", help="a preset name (see scenes/) or a preset .toml file")
    p.add_argument("--db", default="results.sqlite", metavar="FILE", help="results database (default results.sqlite)")
    p.add_argument("--all", action="store_true", help="every map the preset's all_maps globs match")
    p.add_argument("--batch-seeds", type=positive_int, metavar="K",
                   help="at most K seeds per batched simulation (default: the preset's batch_seeds)")
    add_selection_args(p)
    p.set_defaults(func=main)


def selected_preset(preset_name: str, args, *, all_maps: bool = False):
    """The preset as the command line changes it: --quick, --config and --methods."""
    from space_ti.config import file_overrides, parse_list
    from space_ti.sweep.preset import load_preset

    preset = load_preset(preset_name, quick=args.quick, all_maps=all_maps)
    if args.config:
        preset = replace(preset, config=preset.config.replace(**file_overrides(args.config)))
    if args.methods:
        preset = replace(preset, methods=tuple(parse_list(args.methods, "--methods", kind="method names")))
    return preset


def planned_preset(preset_name: str, args, *, all_maps: bool = False, batch_seeds: int | None = None):
    """(the preset as the command line changes it, its tasks)."""
    from space_ti.paths import maps_dir
    from space_ti.sweep.preset import expand, parse_where

    preset = selected_preset(preset_name, args, all_maps=all_maps)
    return preset, expand(preset, maps_dir(args.maps_dir), parse_where(args.where), batch_seeds)


def sweep_preset(preset_name: str, args, db: str, *, all_maps: bool = False, batch_seeds: int | None = None):
    from space_ti.io import check_writable

    check_writable(db)
    return sweep_tasks([planned_preset(preset_name, args, all_maps=all_maps, batch_seeds=batch_seeds)], args, db)


def sweep_tasks(planned: list[tuple], args, db: str):
    """Run presets' planned tasks, [(preset, tasks), ...], into `db` as one sweep, each run stored under its
    preset's name: a worker keeps its state from one preset's tasks to the other's where their state keys
    agree, and the workers finish together rather than once per preset. Prints what each preset runs, then
    the summary."""
    from space_ti.sweep.report import counted
    from space_ti.sweep.runner import default_workers, run_sweep

    workers = args.workers or default_workers()
    preset_of: dict[str, str] = {}
    unique: dict[tuple, object] = {}  # a run two presets share runs once
    for preset, tasks in planned:
        runs = sum(len(t.runs) for t in tasks)
        maps = len({t.map_spec for t in tasks})
        print(f"{preset.name}: {counted(runs, 'run')} ({counted(maps, 'map')}, {counted(len(tasks), 'task')}) into "
              f"{db} with {counted(workers, args.executor + ' worker')}", flush=True)
        for t in tasks:
            unique.setdefault(tuple(r.key for r in t.runs), t)
            preset_of.update((r.key, preset.name) for r in t.runs)
    stats = run_sweep(list(unique.values()), db, sweep=lambda task: preset_of[task.runs[0].key], workers=workers,
                      executor=args.executor, scheduler=args.scheduler, retry_failed=args.retry_failed,
                      quiet=args.quiet)
    name = " and ".join(preset.name for preset, _ in planned)
    summary = f"{name}: {stats.done} runs done, {stats.failed} failed, {stats.skipped} already stored"
    if stats.done + stats.failed == 0:
        print(f"{summary}; nothing left to run")
        return stats
    print(f"{summary}; {stats.seconds:.0f} s, {stats.runs_per_minute:.1f} runs/min, "
          f"{stats.robot_ticks_per_second:,.0f} robot-ticks/s overall, "
          f"{stats.sim_robot_ticks_per_second:,.0f} per worker while stepping "
          f"(set-up and kernel compiles {stats.setup_seconds:.0f} s, {stats.states_built} of {stats.tasks} tasks "
          f"building a state; stepping {stats.sim_seconds:.0f} s)")
    return stats


def main(args) -> int:
    stats = sweep_preset(args.preset, args, args.db, all_maps=args.all, batch_seeds=args.batch_seeds)
    return 1 if stats.failed else 0
