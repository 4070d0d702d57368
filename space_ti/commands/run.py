"""`space-ti run`: one simulation (or a batch of seeds), a one-line summary, and result files."""

from __future__ import annotations

import sys
import time

import numpy as np

from space_ti.commands.common import add_config_args, add_map_args, config_from, plan_from, positive_int
from space_ti.config import parse_list
from space_ti.io import atomic_path, check_image_output, check_output, write_json


def register(sub) -> None:
    p = sub.add_parser("run", help="run one exploration and print its figures")
    add_map_args(p)
    p.add_argument("--method", default="space", help="space, frontier, mmpf, ... (see `space-ti methods`)")
    p.add_argument("--robots", type=positive_int, default=128, help="swarm size N (default 128)")
    p.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    p.add_argument("--seeds", metavar="A,B,..", help="several seeds as one batched simulation (overrides --seed)")
    add_config_args(p)
    p.add_argument("--out", metavar="run.json", help="metrics, coverage curve and the resolved configuration")
    p.add_argument("--record", metavar="traj.npz", help="per-tick poses (x, y, theta) for the renderers")
    p.add_argument("--snapshot", metavar="end.png", help="a picture of the final state")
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


def result_document(sim, plan, env: int, wall_seconds: float) -> dict:
    from space_ti import __version__
    import taichi as ti

    return {
        "space_ti_version": __version__,
        "taichi_version": ".".join(map(str, ti.__version__)),
        "map": {"name": plan.name, "source": plan.source, "content_hash": plan.content_hash,
                "cell": plan.cell, "size_m": [plan.occ.shape[1] * plan.cell, plan.occ.shape[0] * plan.cell],
                "doors_carved": plan.doors_carved, "reachable_cells": sim.layout.reach_cells},
        "method": sim.scene.method,
        "robots": sim.scene.robots,
        "config": sim.config.to_dict(),
        "metrics": sim.metrics(env),
        "wall_seconds": wall_seconds,
    }


def main(args) -> int:
    from space_ti.scenes import Scene
    from space_ti.simulation import Simulation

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
        docs = [result_document(sim, plan, env, t2 - t0) for env in range(len(seeds))]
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
