"""The benchmark: throughput, per-stage times, the NumPy ratio, batching, start-up, memory, the paper
sweep projected from a sample of it (`bench_sweep`), one calibration trial (`bench_calib`), and the live
window's frame rate (`bench_live`), the time of a trajectory-grid figure (`bench_figure`), against the
performance targets (`bench_targets`); `bench_table` renders a result as the README's table.

Every measurement runs in its own subprocess (`python -m space_ti.bench SPEC`), because Taichi's thread
count is fixed per process and a process's peak memory (ru_maxrss) only grows. The setting is fixed here,
whatever the defaults: 0.1 m cells, 2 m sensing radius, the SPACE method, no stop at the coverage target.
The machine may be shared, so the figures worth comparing are the ratios taken within one run.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time

from space_ti.bench_calib import calibration_trial, format_trial
from space_ti.bench_figure import figure_time, format_figure, format_reproduce, reproduce_time
from space_ti.bench_sweep import format_sweep, sweep_projection
from space_ti.bench_targets import targets, throughput_entry
from space_ti.paths import maps_dir
from space_ti.presets import PAPER_PRESETS  # noqa: F401  (the CLI checks the maps of bench.PAPER_PRESETS)

MAPS_DIR = maps_dir()
MAPS = {
    "kth-50010539": ("kth/osu_gazebo_worlds/50010539.world", 0.5),
    "houseexpo-0a1b29db": ("houseexpo/0a1b29dba355df2ab02630133187bfab.json", 1.0),
}
SETTING = dict(cell_size=0.1, sensing_radius=2.0)
# The ticks over which N = 16 and N = 256 are compared per robot: the same ones for both, since a tick's cost
# changes as a run explores (N = 256 costs more a tick at ticks 1,000-8,000 than in its first 1,000).
WINDOW_TICKS = 8000


def _scene(map_name: str, robots: int):
    from space_ti.maps import load_map
    from space_ti.scenes import Scene

    rel, scale = MAPS[map_name]
    return Scene(load_map(MAPS_DIR / rel, cell=SETTING["cell_size"], scale=scale), "space", robots)


def _config():
    from space_ti.config import SimConfig

    return SimConfig(**SETTING)


def _timed_steps(sim, seconds: float, first: int = 8, ticks: int | None = None) -> tuple[int, float, float]:
    """Step in doubling chunks until `seconds` have passed, or, given `ticks`, until exactly that many ticks
    (the same chunks, so another run steps the same ticks in the same launches); (ticks, wall seconds, CPU
    seconds).

    CPU time (all threads of this process) is the steadier figure on a shared machine: with one thread it
    is the time on one core, whatever else runs."""
    import taichi as ti

    done, chunk, start, cpu = 0, first, time.perf_counter(), time.process_time()
    while True:
        if ticks is not None:
            chunk = min(chunk, ticks - done)
        sim.step(chunk)
        ti.sync()
        done += chunk
        elapsed = time.perf_counter() - start
        if ticks is not None:
            if done >= ticks:
                return done, elapsed, time.process_time() - cpu
        elif elapsed >= seconds or done + 2 * chunk > sim.max_ticks - 64:
            return done, elapsed, time.process_time() - cpu
        chunk *= 2


def _stages(sim, ticks: int) -> dict:
    """Time per tick of each phase, from one kernel per phase run in tick order, minus an empty launch."""
    import taichi as ti

    from space_ti import bench_phases as P

    st, m = sim.state, sim.method
    total = {k: 0.0 for k in P.STAGES}

    clock = time.process_time  # one thread: CPU time is time on one core, steadier on a shared machine

    def one_tick():
        for name in P.STAGES:
            ti.sync()
            t = clock()
            P.KERNELS[name](st, m)
            ti.sync()
            total[name] += clock() - t

    one_tick()  # compiles every stage kernel
    P.empty(st)
    for k in total:
        total[k] = 0.0
    for _ in range(ticks):
        one_tick()
    # The launch overhead, as the median of many empty launches (the machine may be shared).
    empties = []
    for _ in range(200):
        ti.sync()
        t0 = clock()
        P.empty(st)
        ti.sync()
        empties.append(clock() - t0)
    per_launch = sorted(empties)[len(empties) // 2]
    out = {k: max(0.0, total[k] / ticks - per_launch) * 1e3 for k in P.STAGES}
    out["launch_ms"] = per_launch * 1e3
    return out


def _field_update_ms(sim, ticks: int) -> float | None:
    """CPU milliseconds one D_f update adds to the tick it runs in: `ticks` ticks launched one by one, the
    mean of the update ticks (every T_f) less the mean of the others, so the dynamics are the real ones."""
    import taichi as ti

    period = sim.config.field_period_ticks
    updates, others = [], []
    for _ in range(min(ticks, sim.max_ticks - sim.ticks_done)):
        ti.sync()
        t = time.process_time()
        sim.step(1)
        ti.sync()
        (updates if sim.tick_of() % period == 0 else others).append(time.process_time() - t)
    if not updates or not others:
        return None
    return (sum(updates) / len(updates) - sum(others) / len(others)) * 1e3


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
        ticks, elapsed, cpu = _timed_steps(sim, seconds, ticks=spec.get("ticks"))
        out = {"first_tick_at": first, "robot_ticks_per_s": spec["robots"] * ticks / elapsed,
               "ms_per_tick": elapsed / ticks * 1e3, "ticks": ticks,
               "cpu_robot_ticks_per_s": spec["robots"] * ticks / cpu, "cpu_ms_per_tick": cpu / ticks * 1e3}
        if spec.get("field_update_ticks"):
            out["field_update_ms"] = _field_update_ms(sim, spec["field_update_ticks"])
        if spec.get("stages"):
            out["stages_ms"] = _stages(sim, spec["stage_ticks"])
        if spec.get("reference"):
            out["reference_robot_ticks_per_s"] = _reference_rate(sim, seconds)
        return out
    if kind == "window":
        import taichi as ti

        sim = Simulation(_scene(spec["map"], spec["robots"]), _config(), seed=1, threads=1, stop_at_target=False)
        sim.step(17)  # as the throughput measurement: past the start-up cluster's first BFS
        ti.sync()
        cpu = time.process_time()
        sim.step(spec["ticks"])
        ti.sync()
        cpu = time.process_time() - cpu
        return {"cpu_robot_ticks_per_s": spec["robots"] * spec["ticks"] / cpu,
                "cpu_ms_per_tick": cpu / spec["ticks"] * 1e3}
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


def two_threads(res: dict, sizes, seconds: float, rounds: int) -> list[dict]:
    """Wall milliseconds a tick on 1 and on 2 threads on the suite's first map, `rounds` processes each,
    alternating, over the ticks the 1-thread throughput run stepped (that pair is the first round). One
    process of the same code and ticks can run up to 1.5x as long as the next on this kind of machine, so
    the targets compare medians, not one pair."""
    out = []
    for n in sizes:
        pair = {t: throughput_entry(res, n, t) for t in (1, 2)}
        if not (pair[1] and pair[2]):
            continue
        ms = {t: [pair[t]["ms_per_tick"]] for t in (1, 2)}
        for _ in range(rounds - 1):
            for t in (1, 2):
                r = spawn(dict(kind="throughput", map=pair[1]["map"], robots=n, threads=t, seconds=seconds,
                               ticks=pair[1]["ticks"]))
                if "error" not in r:
                    ms[t].append(r["ms_per_tick"])
        out.append(dict(map=pair[1]["map"], robots=n, ticks=pair[1]["ticks"], one_thread_ms=ms[1],
                        two_threads_ms=ms[2]))
    return out


# ---------------------------------------------------------------------------------------------- suite
def suite(quick: bool, log=print, baseline_python: str | None = None) -> dict:
    seconds = 0.5 if quick else 2.0
    sizes = (16, 256, 1024, 4096) if quick else (16, 64, 256, 1024, 4096)
    maps = list(MAPS)
    res: dict = {"setting": {**SETTING, "method": "space"}, "quick": quick, "throughput": [], "batch": []}

    log("throughput: full SPACE tick, robot-ticks per second")
    for name in maps:
        for n in sizes:
            ticks = None  # what the 1-thread run stepped, which the 2-thread run steps: ticks differ in cost
            for threads in (1, 2):
                spec = dict(kind="throughput", map=name, robots=n, threads=threads, seconds=seconds, ticks=ticks)
                if threads == 1 and name == maps[0] and n in (256, max(sizes)):
                    spec.update(stages=True, stage_ticks=20 if quick else 50)
                if threads == 1 and name == maps[0] and n == 256:
                    spec["reference"] = True
                if threads == 1 and name == maps[0] and n in (16, 256):
                    spec["field_update_ticks"] = 2000 if quick else 6000
                r = spawn(spec)
                r.update(map=name, robots=n, threads=threads)
                ticks = r.get("ticks") if threads == 1 else ticks
                res["throughput"].append(r)
                log("  " + _fmt_throughput(r))

    rounds = 3 if quick else 5
    log(f"2 threads against 1: {maps[0]}, the ticks of the 1-thread run above, {rounds} runs each, alternating")
    res["two_threads"] = two_threads(res, sizes, seconds, rounds)
    for r in res["two_threads"]:
        log(f"  N = {r['robots']:5d}  wall ms a tick, 1 thread " + " ".join(f"{v:.3f}" for v in r["one_thread_ms"])
            + "  2 threads " + " ".join(f"{v:.3f}" for v in r["two_threads_ms"]))

    log(f"a robot's share of a tick: N = 16 and 256 over the same {WINDOW_TICKS} ticks ({maps[0]}, 1 thread)")
    res["window"] = []
    for n in (16, 256):
        r = spawn(dict(kind="window", map=maps[0], robots=n, ticks=WINDOW_TICKS, seconds=seconds))
        r.update(map=maps[0], robots=n, ticks=WINDOW_TICKS)
        res["window"].append(r)
        log(f"  N = {n:5d}  " + (r["error"] if "error" in r else f"{r['cpu_robot_ticks_per_s']:11,.0f} robot-ticks "
                                 f"per CPU-s  {r['cpu_ms_per_tick']:.4f} ms a tick"))

    log("batched environments vs the same seeds one after another")
    for n, envs, ticks in ((16, 20, 1000), (256, 4 if quick else 8, 40 if quick else 100)):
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
    if baseline_python:
        from space_ti import bench_baseline

        res["baseline"] = {"commit": bench_baseline.BASELINE_COMMIT, "python": baseline_python}
    base = f"  {res['baseline']['commit']} " if baseline_python else None
    log("sweep: a sample of the paper sweep run by `run_sweep` with 2 workers, and the full sweep projected")
    res["sweep"] = sweep_projection(quick, MAPS_DIR)
    log("  " + format_sweep(res["sweep"]))
    if base:
        s = res["baseline"]["sweep"] = bench_baseline.sweep_projection(baseline_python, quick, MAPS_DIR)
        log(base + (s["error"] if "error" in s else format_sweep(s)))
    log("calibration: one trial of `space-ti calibrate` (the defaults on its training sample), 2 workers")
    res["calibration_trial"] = calibration_trial(quick, MAPS_DIR)
    log("  " + format_trial(res["calibration_trial"]))
    log("figure: `space-ti figure fig3` with 2 workers, process start to the file written")
    res["figure"] = figure_time(MAPS_DIR)
    log("  " + format_figure(res["figure"]))
    if base:
        res["baseline"]["figure"] = bench_baseline.figure_time(baseline_python, MAPS_DIR)
        log(base + format_figure(res["baseline"]["figure"]))
    log("quick reproduction: `space-ti reproduce --quick` with 2 workers, process start to the report written")
    res["reproduce_quick"] = reproduce_time(MAPS_DIR)
    log("  " + format_reproduce(res["reproduce_quick"]))
    if base:
        res["baseline"]["reproduce_quick"] = bench_baseline.reproduce_time(baseline_python, MAPS_DIR)
        log(base + format_reproduce(res["baseline"]["reproduce_quick"]))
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
    if r.get("field_update_ms") is not None:
        line += f"\n{'':24s}D_f update (every T_f): {r['field_update_ms']:.3f} CPU-ms"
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


if __name__ == "__main__":
    print(json.dumps(worker(json.loads(sys.argv[1]))))
