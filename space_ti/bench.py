"""The benchmark: throughput, per-stage times, the NumPy ratio, batching, start-up, memory, the paper
sweep projected from a sample of it, and the live window's frame rate (`bench_live`).

Every measurement runs in its own subprocess (`python -m space_ti.bench SPEC`), because Taichi's thread
count is fixed per process and a process's peak memory (ru_maxrss) only grows. The setting is fixed here,
whatever the defaults: 0.1 m cells, 2 m sensing radius, the SPACE method, no stop at the coverage target.
The machine may be shared, so the figures worth comparing are the ratios taken within one run.
"""

from __future__ import annotations

import json
import os
import resource
import sqlite3
import subprocess
import sys
import tempfile
import time
from contextlib import closing
from dataclasses import replace

from space_ti.paths import maps_dir

MAPS_DIR = maps_dir()
MAPS = {
    "kth-50010539": ("kth/osu_gazebo_worlds/50010539.world", 0.5),
    "houseexpo-0a1b29db": ("houseexpo/0a1b29dba355df2ab02630133187bfab.json", 1.0),
}
SETTING = dict(cell_size=0.1, sensing_radius=2.0)


def _scene(map_name: str, robots: int):
    from space_ti.maps import load_map
    from space_ti.scenes import Scene

    rel, scale = MAPS[map_name]
    return Scene(load_map(MAPS_DIR / rel, cell=SETTING["cell_size"], scale=scale), "space", robots)


def _config():
    from space_ti.config import SimConfig

    return SimConfig(**SETTING)


def _timed_steps(sim, seconds: float, first: int = 8) -> tuple[int, float, float]:
    """Step in doubling chunks until `seconds` have passed; (ticks, wall seconds, CPU seconds).

    CPU time (all threads of this process) is the steadier figure on a shared machine: with one thread it
    is the time on one core, whatever else runs."""
    import taichi as ti

    ticks, chunk, start, cpu = 0, first, time.perf_counter(), time.process_time()
    while True:
        sim.step(chunk)
        ti.sync()
        ticks += chunk
        elapsed = time.perf_counter() - start
        if elapsed >= seconds or ticks + 2 * chunk > sim.max_ticks - 64:
            return ticks, elapsed, time.process_time() - cpu
        chunk *= 2


def _stages(sim, ticks: int) -> dict:
    """Time per tick of each stage, from one kernel per stage run in tick order, minus an empty launch."""
    import taichi as ti

    from space_ti import bench_phases as P

    st, m = sim.state, sim.method
    period = sim.config.field_period_ticks
    total = {k: 0.0 for k in P.STAGES}

    clock = time.process_time  # one thread: CPU time is time on one core, steadier on a shared machine

    def run(name, kernel, *args):
        ti.sync()
        t = clock()
        kernel(*args)
        ti.sync()
        total[name] += clock() - t

    def one_tick(every_stage: bool):
        t = int(st.tick.to_numpy()[0]) + 1
        run("sensing", P.sensing, st)
        run("deposit", P.deposit, st)
        if every_stage or t % period == 0:
            run("bfs", P.bfs, st)
            run("fields", P.fields, st, m)
        run("control", P.control, st, m)
        run("neighbours", P.neighbours, st)
        run("collisions", P.collisions, st)
        run("neighbours", P.neighbours, st)
        run("metrics", P.metrics, st)

    one_tick(True)  # compiles every stage kernel
    P.empty(st)
    for k in total:
        total[k] = 0.0
    for _ in range(ticks):
        one_tick(False)
    # The launch overhead, as the median of many empty launches (the machine may be shared).
    empties = []
    for _ in range(200):
        ti.sync()
        t0 = clock()
        P.empty(st)
        ti.sync()
        empties.append(clock() - t0)
    launch = sorted(empties)[len(empties) // 2] * ticks
    per_launch = launch / ticks
    launches = {k: 1.0 for k in P.STAGES}
    launches["neighbours"] = 2.0
    launches["bfs"] = launches["fields"] = 1.0 / period
    out = {k: max(0.0, total[k] / ticks - launches[k] * per_launch) * 1e3 for k in P.STAGES}
    out["launch_ms"] = per_launch * 1e3
    return out


def _reference_rate(sim, seconds: float) -> float:
    from space_ti import reference as R

    ref = R.from_simulation(sim)
    ticks, start, cpu = 0, time.perf_counter(), time.process_time()
    while ticks < 2 or time.perf_counter() - start < seconds:
        R.tick(ref)
        ticks += 1
    return ref.robots * ticks / (time.process_time() - cpu)


def worker(spec: dict) -> dict:
    """One measurement in this process; returns what it measured and this process's peak memory."""
    from space_ti.errors import SpaceError

    out: dict = {}
    try:
        out.update(_measure(spec))
    except SpaceError as exc:
        out["error"] = str(exc)
    out["maxrss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def _measure(spec: dict) -> dict:
    from space_ti.simulation import Simulation

    kind, seconds = spec["kind"], spec["seconds"]
    if kind == "throughput":
        sim = Simulation(_scene(spec["map"], spec["robots"]), _config(), seed=1, threads=spec["threads"],
                         stop_at_target=False)
        sim.step(1)
        first = time.time()  # wall clock: the parent started its clock before this process existed
        sim.step(16)  # past the start-up cluster's first BFS and visibility refreshes
        ticks, elapsed, cpu = _timed_steps(sim, seconds)
        out = {"first_tick_at": first, "robot_ticks_per_s": spec["robots"] * ticks / elapsed,
               "ms_per_tick": elapsed / ticks * 1e3, "ticks": ticks,
               "cpu_robot_ticks_per_s": spec["robots"] * ticks / cpu, "cpu_ms_per_tick": cpu / ticks * 1e3}
        if spec.get("stages"):
            out["stages_ms"] = _stages(sim, spec["stage_ticks"])
        if spec.get("reference"):
            out["reference_robot_ticks_per_s"] = _reference_rate(sim, seconds)
        return out
    if kind == "batch":
        scene, config, B, T = _scene(spec["map"], spec["robots"]), _config(), spec["envs"], spec["ticks"]
        warm = Simulation(scene, config, seeds=list(range(1, B + 1)), threads=spec["threads"], stop_at_target=False)
        warm.step(2)
        warm.close()
        warm = Simulation(scene, config, seed=1, threads=spec["threads"], stop_at_target=False)
        warm.step(2)
        warm.close()
        t0 = time.perf_counter()
        sim = Simulation(scene, config, seeds=list(range(1, B + 1)), threads=spec["threads"], stop_at_target=False)
        t1 = time.perf_counter()
        sim.step(T)
        t2 = time.perf_counter()
        sim.close()
        seq_total = seq_step = 0.0
        for seed in range(1, B + 1):
            s0 = time.perf_counter()
            one = Simulation(scene, config, seed=seed, threads=spec["threads"], stop_at_target=False)
            s1 = time.perf_counter()
            one.step(T)
            s2 = time.perf_counter()
            one.close()
            seq_total += s2 - s0
            seq_step += s2 - s1
        return {"batched_s": t2 - t0, "batched_step_s": t2 - t1, "sequential_s": seq_total,
                "sequential_step_s": seq_step}
    if kind == "startup":
        Simulation(_scene(spec["map"], spec["robots"]), _config(), seed=1, threads=1).step(1)
        return {"first_tick_at": time.time()}
    raise ValueError(kind)


def spawn(spec: dict, env: dict | None = None) -> dict:
    """Run one measurement in a fresh interpreter; adds `startup_s`, process start to the first tick."""
    start = time.time()
    proc = subprocess.run([sys.executable, "-m", "space_ti.bench", json.dumps(spec)], capture_output=True,
                          text=True, env={**os.environ, **(env or {})})
    if proc.returncode != 0:
        return {"error": (proc.stderr.strip().splitlines() or ["no output"])[-1]}
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    if "first_tick_at" in out:
        out["startup_s"] = out.pop("first_tick_at") - start
    return out


# ---------------------------------------------------------------------------------------------- suite
def suite(quick: bool, log=print) -> dict:
    seconds = 0.5 if quick else 2.0
    sizes = (16, 256, 4096) if quick else (16, 64, 256, 1024, 4096)
    maps = list(MAPS)
    res: dict = {"setting": {**SETTING, "method": "space"}, "quick": quick, "throughput": [], "batch": []}

    log("throughput: full SPACE tick, robot-ticks per second")
    for name in maps:
        for n in sizes:
            for threads in (1, 2):
                spec = dict(kind="throughput", map=name, robots=n, threads=threads, seconds=seconds)
                if threads == 1 and name == maps[0] and n in (256, max(sizes)):
                    spec.update(stages=True, stage_ticks=20 if quick else 50)
                if threads == 1 and name == maps[0] and n == 256:
                    spec["reference"] = True
                r = spawn(spec)
                r.update(map=name, robots=n, threads=threads)
                res["throughput"].append(r)
                log("  " + _fmt_throughput(r))

    log("batched environments vs the same seeds one after another")
    for n, envs, ticks in ((16, 20, 300 if quick else 1000), (256, 4 if quick else 8, 40 if quick else 100)):
        for threads in ((2,) if quick else (1, 2)):
            r = spawn(dict(kind="batch", map=maps[0], robots=n, envs=envs, ticks=ticks, threads=threads,
                           seconds=seconds))
            r.update(map=maps[0], robots=n, envs=envs, ticks=ticks, threads=threads)
            res["batch"].append(r)
            log("  " + _fmt_batch(r))

    log("start-up: process start to the end of the first tick (KTH, N = 256)")
    with tempfile.TemporaryDirectory(prefix="space-ti-cache-") as cache:
        env = {"TI_OFFLINE_CACHE_FILE_PATH": cache}
        spec = dict(kind="startup", map=maps[0], robots=256, seconds=seconds)
        res["startup"] = {"cold": spawn(spec, env), "warm": spawn(spec, env)}
    for k, r in res["startup"].items():
        log(f"  {k:5s} {r.get('startup_s', float('nan')):6.2f} s   peak {r.get('maxrss_mb', float('nan')):6.0f} MB"
            + (f"   {r['error']}" if "error" in r else ""))
    log("sweep: a sample of the paper sweep run by `run_sweep` with 2 workers, and the full sweep projected")
    res["sweep"] = sweep_projection(quick)
    log("  " + _fmt_sweep(res["sweep"]))
    from space_ti import bench_live

    log("live window: frames per second of LiveApp with a fixed script under Xvfb (KTH)")
    res["live"] = bench_live.live_fps(quick, maps[0])
    for r in res["live"]:
        log("  " + bench_live.fmt(r))
    res["targets"] = targets(res)
    log("targets")
    for t in res["targets"]:
        log(f"  {'met ' if t['met'] else 'MISS' if t['met'] is False else 'n/a '} {t['name']}: {t['value']}")
    return res


PAPER_PRESETS = ("paper-houseexpo", "paper-kth")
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


def sweep_projection(quick: bool) -> dict:
    """Run a sample of both paper presets (`projection_sample`, 2 seeds a task when quick) as a sweep, and
    project the full sweep from it (`project`): the sample's stepping per run of each (dataset, N, method)
    times that stratum's runs in the full presets, plus set-up, split into a cost per task and a cost per
    state built (fields and kernel compiles), the full presets building as many states per distinct state
    key as the sample did; all shared by the workers. Not counted: a worker idle at the end while the
    other finishes."""
    from space_ti.sweep.preset import expand, load_preset
    from space_ti.sweep.runner import run_sweep

    full, sample = [], []
    for name in PAPER_PRESETS:
        tasks = expand(load_preset(name), MAPS_DIR)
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


def _fmt_sweep(r: dict) -> str:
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


def _fmt_throughput(r: dict) -> str:
    head = f"{r['map']:20s} N={r['robots']:5d} threads={r['threads']}"
    if "error" in r:
        return f"{head}  {r['error']}"
    line = (f"{head}  {r['robot_ticks_per_s']:10,.0f} robot-ticks/s wall {r['ms_per_tick']:8.3f} ms/tick | "
            f"{r['cpu_robot_ticks_per_s']:10,.0f} per CPU-s {r['cpu_ms_per_tick']:8.3f} CPU-ms/tick | "
            f"start-up {r['startup_s']:5.1f} s  peak {r['maxrss_mb']:6.0f} MB")
    if "reference_robot_ticks_per_s" in r:
        ref = r["reference_robot_ticks_per_s"]
        line += (f"\n{'':24s}NumPy reference {ref:,.0f} robot-ticks per CPU-s: space-ti is "
                 f"{r['cpu_robot_ticks_per_s'] / ref:.1f}x")
    if "stages_ms" in r:
        s = r["stages_ms"]
        parts = "  ".join(f"{k} {v:.3f}" for k, v in s.items() if k != "launch_ms")
        line += f"\n{'':24s}stages, CPU-ms per tick (launch {s['launch_ms']:.3f} ms subtracted): {parts}"
    return line


def _fmt_batch(r: dict) -> str:
    head = f"N={r['robots']:4d} B={r['envs']:2d} {r['ticks']} ticks threads={r['threads']}"
    if "error" in r:
        return f"{head}  {r['error']}"
    return (f"{head}  batched {r['batched_s']:.2f} s, sequential {r['sequential_s']:.2f} s: "
            f"{r['sequential_s'] / r['batched_s']:.1f}x (stepping only: {r['sequential_step_s'] / r['batched_step_s']:.1f}x)")


def targets(res: dict) -> list[dict]:
    def rate(n, threads=1, name=None):
        for r in res["throughput"]:
            if r["robots"] == n and r["threads"] == threads and r["map"] == (name or list(MAPS)[0]) and "error" not in r:
                return r
        return None

    out = []
    r256, r4096 = rate(256), rate(4096)
    out.append(dict(name="KTH N=256, 1 thread >= 250,000 robot-ticks/s (per CPU-second)",
                    value=f"{r256['cpu_robot_ticks_per_s']:,.0f}" if r256 else "n/a",
                    met=(r256["cpu_robot_ticks_per_s"] >= 250_000) if r256 else None))
    ratio = r4096["cpu_ms_per_tick"] / r256["cpu_ms_per_tick"] if r256 and r4096 else None
    out.append(dict(name="time per tick N=4096 <= 20x N=256", value=f"{ratio:.1f}x" if ratio else "n/a",
                    met=(ratio <= 20) if ratio else None))
    ref = r256.get("reference_robot_ticks_per_s") if r256 else None
    out.append(dict(name=">= 30x the NumPy reference at N=256",
                    value=f"{r256['cpu_robot_ticks_per_s'] / ref:.1f}x" if ref else "n/a",
                    met=(r256["cpu_robot_ticks_per_s"] / ref >= 30) if ref else None))
    b16 = next((b for b in res["batch"] if b["robots"] == 16 and b["threads"] == 2 and "error" not in b), None)
    gain = b16["sequential_s"] / b16["batched_s"] if b16 else None
    out.append(dict(name="N=16: batch of 20 seeds >= 5x faster than 20 sequential runs (2 threads)",
                    value=f"{gain:.1f}x" if gain else "n/a", met=(gain >= 5) if gain else None))
    projected = res.get("sweep", {}).get("projected_s")
    out.append(dict(name="full paper sweep projected under 90 min (2 workers)",
                    value=f"{projected / 60:.0f} min" if projected else "n/a",
                    met=(projected < 90 * 60) if projected else None))
    warm = res.get("startup", {}).get("warm", {}).get("startup_s")
    out.append(dict(name="first tick within 3 s of process start, warm cache",
                    value=f"{warm:.2f} s" if warm else "n/a", met=(warm <= 3) if warm else None))
    from space_ti.bench_live import targets as live_targets

    return out + live_targets(res.get("live", []))


if __name__ == "__main__":
    print(json.dumps(worker(json.loads(sys.argv[1]))))
