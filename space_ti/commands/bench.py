"""`space-ti bench`: the benchmark suite (`space_ti.bench`), printed as it runs, optionally saved as JSON."""

from __future__ import annotations

from space_ti.errors import SpaceError
from space_ti.io import check_output, write_json


def register(sub) -> None:
    p = sub.add_parser("bench", help="measure throughput, stage times, batching, start-up, memory and the "
                                     "projected paper sweep")
    p.add_argument("--quick", action="store_true",
                   help="fewer swarm sizes, shorter timings, 2 seeds a sample task (about 5 minutes)")
    p.add_argument("--json", metavar="out.json", help="write every figure to this file")
    p.add_argument("--table", metavar="bench.json",
                   help="measure nothing: print the README's tables from the figures of a saved --json run")
    p.add_argument("--baseline-python", metavar="PYTHON",
                   help="also time the code the second performance issue was filed against (3d9c5a8) on this "
                        "machine: the interpreter of an environment with a checkout of it installed; its study "
                        "targets are ratios to it (the README's Benchmarks section says how to set it up)")
    p.set_defaults(func=main)


def print_table(path: str) -> int:
    import json

    from space_ti.bench_table import markdown

    try:
        with open(path) as f:
            res = json.load(f)
    except OSError as exc:
        raise SpaceError(f"cannot read {path}: {exc.strerror}") from None
    except ValueError as exc:
        raise SpaceError(f"{path} is not JSON: {exc}") from None
    if not isinstance(res, dict) or not isinstance(res.get("throughput"), list):
        raise SpaceError(f"{path} is not the JSON of `space-ti bench --json`: it has no throughput list")
    try:
        text = markdown(res)
    except (KeyError, TypeError, ValueError) as exc:
        raise SpaceError(f"{path} is not the JSON of `space-ti bench --json`: {exc!r} is missing or "
                         "malformed") from None
    print(text, end="")
    return 0


def main(args) -> int:
    from space_ti import bench
    from space_ti.sweep.preset import load_preset, map_specs

    if args.table:
        if args.json or args.quick or args.baseline_python:
            raise SpaceError("--table measures nothing: it takes neither --quick, --json nor --baseline-python")
        return print_table(args.table)
    if args.json:
        check_output(args.json, (".json",), "benchmark figures")
    if args.baseline_python:
        from space_ti.bench_baseline import baseline_checkout

        baseline_checkout(args.baseline_python)
    needed = [rel for rel, _ in bench.MAPS.values()]
    needed += [spec for name in bench.PAPER_PRESETS for spec in map_specs(load_preset(name), bench.MAPS_DIR)]
    missing = [rel for rel in needed if not (bench.MAPS_DIR / rel).is_file()]
    if missing:
        raise SpaceError(f"bench needs the real maps under {bench.MAPS_DIR}; missing {missing[0]}")
    res = bench.suite(args.quick, log=lambda line: print(line, flush=True), baseline_python=args.baseline_python)
    if args.json:
        write_json(args.json, res)
        print(f"wrote {args.json}")
    return 0
