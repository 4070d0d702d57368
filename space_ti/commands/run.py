"""`space-ti run`: one simulation (or a batch of seeds), a one-line summary, and result files."""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from space_ti.commands.common import add_config_args, add_map_args, config_from, plan_from, positive_int
from space_ti.config import parse_list
from space_ti.errors import SpaceError
from space_ti.io import atomic_path, check_image_output, check_output, write_json

DEFAULT_ROBOTS = 128
# What a replay compares, in this order: the scene first (a changed map processing explains any metric).
REPLAYED = ("scene_hash", "t_cov", "censored", "ticks", "coverage", "contacts", "wall_contacts", "contact_rate",
            "wall_contact_rate", "path_length", "path_per_area", "coverage_curve")


def register(sub) -> None:
    p = sub.add_parser("run", help="run one exploration and print its figures")
    add_map_args(p)
    p.add_argument("--method", help="space, frontier, mmpf, ... (see `space-ti methods`; default space)")
    p.add_argument("--robots", type=positive_int, help=f"swarm size N (default {DEFAULT_ROBOTS})")
    p.add_argument("--seed", type=int, help="random seed (default 1)")
    p.add_argument("--seeds", metavar="A,B,..", help="several seeds as one batched simulation (overrides --seed)")
    add_config_args(p)
    p.add_argument("--out", metavar="run.json", help="metrics, coverage curve and everything needed to rerun it")
    p.add_argument("--record", metavar="traj.npz", help="per-tick poses (x, y, theta) for the renderers")
    p.add_argument("--snapshot", metavar="end.png", help="a picture of the final state")
    p.add_argument("--replay", metavar="run.json", help="rerun the run(s) a result file describes and compare: exit 0 "
                                                         "when every metric is identical, 1 naming the first that differs")
    p.set_defaults(func=main)


def parse_seeds(args) -> list[int]:
    if args.seeds is None:
        return [args.seed]
    return parse_list(args.seeds, "--seeds", int, "whole numbers")


def run_with_progress(sim, label: str, check_every: int = 100) -> None:
    """`Simulation.run`, with a progress bar on stderr when someone watches it there (a terminal)."""
    from tqdm import tqdm

    with tqdm(total=sim.max_ticks, unit="tick", desc=label, file=sys.stderr, disable=not sys.stderr.isatty(),
              leave=False) as bar:
        while sim.ticks_done < sim.max_ticks and not sim.finished():
            before = sim.ticks_done
            sim.step(check_every)
            bar.update(sim.ticks_done - before)


def result_document(sim, plan, env: int, wall_seconds: float, map_scale: float, procedural: int | None) -> dict:
    """One run's result file: its metrics and everything `--replay` needs to make it again."""
    from space_ti import __version__
    from space_ti.provenance import model_fingerprint, scene_hash
    import taichi as ti

    path = None if procedural is not None else str(Path(plan.source).resolve())
    return {
        "space_ti_version": __version__,
        "taichi_version": ".".join(map(str, ti.__version__)),
        "model_fingerprint": model_fingerprint(),
        "map": {"name": plan.name, "source": plan.source, "path": path, "procedural": procedural,
                "scale": map_scale, "content_hash": plan.content_hash,
                "scene_hash": scene_hash(plan, sim.layout, sim.start_xy), "cell": plan.cell,
                "size_m": [plan.occ.shape[1] * plan.cell, plan.occ.shape[0] * plan.cell],
                "doors_carved": plan.doors_carved, "gap_doors_carved": plan.gap_doors_carved,
                "reachable_cells": sim.layout.reach_cells},
        "method": sim.scene.method,
        "robots": sim.scene.robots,
        "config": sim.config.to_dict(),
        "metrics": sim.metrics(env),
        "wall_seconds": wall_seconds,
    }


def main(args) -> int:
    from space_ti.scenes import Scene
    from space_ti.simulation import Simulation

    if args.replay:
        return replay(args)
    args.method = args.method or "space"
    args.robots = args.robots or DEFAULT_ROBOTS
    args.seed = 1 if args.seed is None else args.seed
    if args.out:
        check_output(args.out, (".json",), "results")
    if args.record:
        check_output(args.record, (".npz",), "trajectories")
    if args.snapshot:
        check_image_output(args.snapshot)
    config = config_from(args)
    seeds = parse_seeds(args)
    plan = plan_from(args, config)
    scene = Scene(plan, args.method, args.robots)
    t0 = time.perf_counter()
    sim = Simulation(scene, config, seeds=seeds, record=bool(args.record), threads=args.threads)
    t1 = time.perf_counter()
    run_with_progress(sim, plan.name)
    t2 = time.perf_counter()
    ticks = sim.ticks_done
    rate = ticks * args.robots * len(seeds) / max(t2 - t1, 1e-9)
    for env, seed in enumerate(seeds):
        m = sim.metrics(env)
        t_cov = m["t_cov"] if m["t_cov"] is not None else f">{m['ticks']} (censored)"
        print(f"{plan.name} {args.method} N={args.robots} seed={seed}: T_cov={t_cov} ticks, "
              f"coverage={m['coverage']:.3f}, contact rate={m['contact_rate']:.3f}, "
              f"wall contact rate={m['wall_contact_rate']:.3f}, path/area={m['path_per_area']:.3f} m/m2, "
              f"{rate:,.0f} robot-ticks/s (start-up {t1 - t0:.1f} s)")
    if args.out:
        procedural = None if args.map else (1 if args.procedural is None else args.procedural)
        docs = [result_document(sim, plan, env, t2 - t0, args.map_scale if args.map else 1.0, procedural)
                for env in range(len(seeds))]
        write_json(args.out, docs[0] if len(docs) == 1 else docs)
    if args.record:
        trajs = [sim.trajectory(e) for e in range(len(seeds))]
        longest = max(len(t) for t in trajs)
        # An environment that reached its target before the others stands still for the rest of the batch.
        poses = np.stack([np.concatenate([t, np.repeat(t[-1:], longest - len(t), axis=0)]) for t in trajs])
        with atomic_path(args.record) as tmp:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, poses=poses, ticks=np.array([len(t) - 1 for t in trajs]),
                                    seeds=np.array(seeds), cell=plan.cell, occ=plan.occ,
                                    dt=config.tick, robot_radius=config.robot_radius)
    if args.snapshot:
        from space_ti.render import save_snapshot

        save_snapshot(sim, args.snapshot)
    return 0


def _read_run_documents(path: str) -> list[dict]:
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise SpaceError(f"--replay {path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SpaceError(f"--replay {path}: cannot read ({getattr(exc, 'strerror', None) or exc})") from None
    except json.JSONDecodeError as exc:
        raise SpaceError(f"--replay {path}: not JSON ({exc.msg} at line {exc.lineno})") from None
    docs = data if isinstance(data, list) else [data]
    for doc in docs:
        if not (isinstance(doc, dict) and isinstance(doc.get("map"), dict) and "metrics" in doc and "config" in doc):
            raise SpaceError(f"--replay {path}: not a space-ti run result")
        if "scale" not in doc["map"] or "scene_hash" not in doc["map"]:
            raise SpaceError(f"--replay {path}: written by a space-ti that did not record the map scale and scene; "
                             f"it cannot be replayed")
    scenes = {json.dumps([d["map"], d["method"], d["robots"], d["config"]], sort_keys=True) for d in docs}
    if len(scenes) != 1:
        raise SpaceError(f"--replay {path}: its runs are of different scenes")
    return docs


def _same(recorded, now) -> bool:
    """Exact equality, where a JSON null stands for a metric that is not a number (NaN)."""
    if isinstance(now, float) and math.isnan(now):
        return recorded is None or (isinstance(recorded, float) and math.isnan(recorded))
    return recorded == now


def replay(args) -> int:
    from space_ti.config import SimConfig
    from space_ti.provenance import scene_hash
    from space_ti.scenes import Scene, make_plan
    from space_ti.simulation import Simulation

    given = [flag for flag, value in (("--map", args.map), ("--procedural", args.procedural), ("--method", args.method),
                                      ("--robots", args.robots), ("--seed", args.seed), ("--seeds", args.seeds),
                                      ("--config", args.config), ("--set", args.set), ("--out", args.out),
                                      ("--record", args.record), ("--snapshot", args.snapshot)) if value not in (None, [])]
    if given or args.map_scale != 1.0:
        raise SpaceError(f"--replay takes the run from its file; {(given or ['--map-scale'])[0]} cannot go with it")
    docs = _read_run_documents(args.replay)
    first = docs[0]
    where = first["map"]
    config = SimConfig.from_dict(first["config"], args.replay)
    if where.get("procedural") is None and not Path(where["path"]).is_file():
        raise SpaceError(f"--replay {args.replay}: its map {where['path']} is not there")
    plan = make_plan(where.get("path"), where.get("procedural"), map_scale=where["scale"], config=config)
    if plan.content_hash != where["content_hash"]:
        print(f"replay {args.replay}: differs: the map file {where['path']} changed since the run")
        return 1
    seeds = [d["metrics"]["seed"] for d in docs]
    sim = Simulation(Scene(plan, first["method"], first["robots"]), config, seeds=seeds, threads=args.threads)
    sim.run()
    now_scene = scene_hash(plan, sim.layout, sim.start_xy)
    status = 0
    for env, doc in enumerate(docs):
        now = dict(sim.metrics(env), scene_hash=now_scene)
        recorded = dict(doc["metrics"], scene_hash=where["scene_hash"])
        label = f"{plan.name} {first['method']} N={first['robots']} seed={seeds[env]}"
        differing = [k for k in REPLAYED if not _same(recorded.get(k), now[k])]
        if not differing:
            print(f"replay {args.replay}: {label}: identical (T_cov={now['t_cov']}, contacts={now['contacts']}, "
                  f"path={now['path_length']:.6g} m)")
            continue
        status = 1
        k = differing[0]
        if k == "coverage_curve":
            rec, cur = recorded[k], now[k]
            t = next((i for i, (a, b) in enumerate(zip(rec, cur)) if a != b), min(len(rec), len(cur)))
            detail = f"first at tick {t}"
        elif k == "scene_hash":
            detail = "the processed map, ground truth or start placement changed"
        else:
            detail = f"recorded {recorded[k]!r}, now {now[k]!r}"
        print(f"replay {args.replay}: {label}: differs first in {k} ({detail}); "
              f"{len(differing)} of {len(REPLAYED)} items differ")
    sim.close()
    return status
