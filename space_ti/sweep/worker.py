"""What a worker process does with one task: build the map, run the batched simulation, return metrics.

Workers never touch the database; they return plain dicts (picklable, for both multiprocessing and
Dask) and the driver stores them. Any exception becomes a 'failed' result for every seed of the task, so
the sweep goes on.
"""

from __future__ import annotations

import os
import platform
import signal
import time
import traceback

ERROR_CHARS = 4000


def _die_with_parent() -> None:
    """Linux: SIGKILL this worker when the driver dies, so a killed sweep leaves no orphans computing
    results nobody will store."""
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
    except OSError:  # not Linux/glibc: orphans finish their task and exit when the queue closes
        return
    PR_SET_PDEATHSIG = 1
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() == 1:  # the driver died before prctl took effect
        os._exit(1)


def init_worker() -> None:
    """Process-pool initializer: one Taichi CPU thread per worker (the pool supplies the parallelism), and
    Ctrl-C left to the driver, which stops the pool itself."""
    from space_ti import runtime

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent()
    runtime.init(1)


def versions() -> dict:
    import numpy as np

    from space_ti import __version__

    out = {"space_ti": __version__, "python": platform.python_version(), "numpy": np.__version__}
    try:
        import taichi as ti

        out["taichi"] = ".".join(map(str, ti.__version__))
    except ImportError:  # pragma: no cover - taichi is a hard dependency
        pass
    return out


def run_task(task: dict) -> dict:
    from space_ti import runtime

    runtime.init(1)
    t0 = time.perf_counter()
    try:
        from space_ti.config import SimConfig
        from space_ti.provenance import scene_hash
        from space_ti.scenes import Scene, make_plan
        from space_ti.simulation import Simulation
        from space_ti.sweep.db import encode_grid

        config = SimConfig.from_dict(task["config"], "task")
        proc = int(task["map_spec"].split(":", 1)[1]) if task["map_path"] is None else None
        plan = make_plan(task["map_path"], proc, map_scale=task["map_scale"], config=config)
        if plan.content_hash != task["map_hash"]:
            raise RuntimeError(f"map {task['map_spec']} changed since the sweep started")
        seeds = [seed for _, seed in task["runs"]]
        sim = Simulation(Scene(plan, task["method"], task["robots"]), config, seeds=seeds, threads=1,
                         min_cells=tuple(task["min_cells"]))
        new_state = sim.new_state
        if scene_hash(plan, sim.layout, sim.start_xy) != task["scene_hash"]:
            sim.close()
            raise RuntimeError(f"the scene of map {task['map_spec']} (processed grid, ground truth or placement) "
                               f"differs from the one the sweep was planned with")
        t1 = time.perf_counter()
        try:
            sim.run()
            metrics = sim.all_metrics()
            heat = [encode_grid(h) for h in sim.contact_heats()]
            scene = {"scene_hash": task["scene_hash"], "map": task["map_name"], "cell": plan.cell,
                     "occ": encode_grid(plan.occ), "places": encode_grid(sim.place_classes())}
        finally:
            sim.close()
        t2 = time.perf_counter()
    except Exception as exc:
        # The exception's own line first (what the sweep summary shows), then where it came from.
        text = f"{type(exc).__name__}: {exc}".strip()
        error = f"{text}\n{traceback.format_exc(limit=-3)}"[:ERROR_CHARS]
        results = [{"key": key, "seed": seed, "status": "failed", "error": error}
                   for key, seed in task["runs"]]
        return {"results": results, "versions": versions(), "wall_seconds": time.perf_counter() - t0}
    results = []
    for (key, seed), m, h in zip(task["runs"], metrics, heat):
        results.append({"key": key, "seed": seed, "status": "ok", "metrics": m, "contact_heat": h,
                        "setup_seconds": t1 - t0, "run_seconds": t2 - t1, "robot_ticks": int(m["ticks"]) * task["robots"]})
    return {"results": results, "scene": scene, "versions": versions(), "wall_seconds": t2 - t0,
            "new_state": new_state}
