"""The targets of the performance issue, one row each, checked against a result of `bench.suite`."""

from __future__ import annotations

import statistics
from dataclasses import dataclass
from typing import Callable

from space_ti.bench_baseline import BASELINE_COMMIT


def first_map(res: dict) -> str | None:
    """The suite's first map (the KTH floor), where the targets are measured."""
    return res["throughput"][0]["map"] if res["throughput"] else None


def throughput_entry(res: dict, robots: int, threads: int = 1) -> dict | None:
    """The throughput entry at N = robots on the suite's first map."""
    first = first_map(res)
    return next((r for r in res["throughput"] if r["robots"] == robots and r["threads"] == threads
                 and r["map"] == first and "error" not in r), None)


def two_threads_entry(res: dict, robots: int) -> dict | None:
    """The alternating 1- and 2-thread runs at N = robots on the suite's first map."""
    first = first_map(res)
    return next((r for r in res.get("two_threads", []) if r["robots"] == robots and r["map"] == first), None)


def two_threads_ratio(res: dict, robots: int) -> float | None:
    """Median wall time of a tick on 2 threads over the median on 1 (KTH, N = robots, the same ticks): what
    a user waits for. One pair of runs judges nothing: processes of the same code differ by up to 1.5x."""
    r = two_threads_entry(res, robots)
    return statistics.median(r["two_threads_ms"]) / statistics.median(r["one_thread_ms"]) if r else None


def _small_swarms_two_threads(res: dict) -> float | None:
    """The worst two-thread ratio at N <= 256."""
    ratios = [two_threads_ratio(res, n) for n in sorted({r["robots"] for r in res["throughput"]}) if n <= 256]
    ratios = [r for r in ratios if r]
    return max(ratios) if ratios else None


def _rate_256(res: dict) -> float | None:
    r = throughput_entry(res, 256)
    return r["cpu_robot_ticks_per_s"] if r else None


def window_entry(res: dict, robots: int) -> dict | None:
    """The measurement at N = robots over the window of ticks both small-swarm figures share."""
    return next((r for r in res.get("window", []) if r["robots"] == robots and "error" not in r), None)


def small_swarm_cost(res: dict) -> float | None:
    """Per-robot cost of a tick at N = 16 over that at N = 256, over the same ticks."""
    r16, r256 = window_entry(res, 16), window_entry(res, 256)
    return r256["cpu_robot_ticks_per_s"] / r16["cpu_robot_ticks_per_s"] if r16 and r256 else None


def _ratio_4096(res: dict) -> float | None:
    r256, r4096 = throughput_entry(res, 256), throughput_entry(res, 4096)
    return r4096["cpu_ms_per_tick"] / r256["cpu_ms_per_tick"] if r256 and r4096 else None


def _over_reference(res: dict) -> float | None:
    r = throughput_entry(res, 256)
    ref = r.get("reference_robot_ticks_per_s") if r else None
    return r["cpu_robot_ticks_per_s"] / ref if ref else None


def _batch_gain(res: dict, ticks: int | None = None) -> float | None:
    b = next((b for b in res["batch"] if b["robots"] == 16 and b["threads"] == 2 and "error" not in b
              and ticks in (None, b["ticks"])), None)
    return b["sequential_s"] / b["batched_s"] if b else None


def _sweep_seconds(res: dict) -> float | None:
    return res.get("sweep", {}).get("projected_s")


def _sweep_minutes(res: dict) -> float | None:
    s = _sweep_seconds(res)
    return s / 60 if s else None


def _over_baseline(figure: Callable[[dict], float | None]) -> Callable[[dict], float | None]:
    """This run's figure over the same figure of the baseline code, run in the same bench (its results keep
    the bench's keys); None without one."""

    def ratio(res: dict) -> float | None:
        now, then = figure(res), figure(res.get("baseline", {}))
        return now / then if now and then else None

    return ratio


def _warm_startup(res: dict) -> float | None:
    return res.get("startup", {}).get("warm", {}).get("startup_s") or None


def _warm_seconds(key: str) -> Callable[[dict], float | None]:
    return lambda res: res.get(key, {}).get("seconds")


@dataclass(frozen=True)
class Target:
    name: str
    figure: Callable[[dict], float | None]  # from a suite result; None when it was not measured
    met: Callable[[float], bool]
    shown: str  # format of the figure


TARGETS = (
    Target("KTH N=256, 1 thread >= 250,000 robot-ticks/s (per CPU-second)", _rate_256, lambda v: v >= 250_000,
           "{:,.0f}"),
    Target("KTH N=16: per-robot cost of a tick <= 1.5x N=256 (1 thread, per CPU-second, the same ticks)",
           small_swarm_cost, lambda v: v <= 1.5, "{:.2f}x"),
    Target("time per tick N=4096 <= 20x N=256", _ratio_4096, lambda v: v <= 20, "{:.1f}x"),
    Target(">= 30x the NumPy reference at N=256", _over_reference, lambda v: v >= 30, "{:.1f}x"),
    Target("N=16: batch of 20 seeds >= 5x faster than 20 sequential runs (2 threads)", _batch_gain,
           lambda v: v >= 5, "{:.1f}x"),
    Target("full paper sweep projected under 90 min (2 workers)", _sweep_minutes, lambda v: v < 90, "{:.0f} min"),
    Target("first tick within 3 s of process start, warm cache", _warm_startup, lambda v: v <= 3, "{:.2f} s"),
    # The second performance issue's: the batch, one swarm on both cores, and the study commands at half of the
    # code it was filed against "on the same machine" (it quoted 61 min, 45 s and 3 min 35 s of another one).
    Target("N=16: batch of 20 seeds, 1000 ticks, >= 5x faster than 20 sequential runs (2 threads)",
           lambda res: _batch_gain(res, 1000), lambda v: v >= 5, "{:.1f}x"),
    Target("KTH N=4096: tick on 2 threads <= 0.6x the 1-thread tick (wall)",
           lambda res: two_threads_ratio(res, 4096), lambda v: v <= 0.6, "{:.2f}x"),
    Target("KTH N=1024: tick on 2 threads <= 0.7x the 1-thread tick (wall)",
           lambda res: two_threads_ratio(res, 1024), lambda v: v <= 0.7, "{:.2f}x"),
    Target("KTH N<=256: 2 threads no slower than 1 (wall, worst N, within 5 %)", _small_swarms_two_threads,
           lambda v: v <= 1.05, "{:.2f}x"),
    # Each against the baseline's figure measured in the same run (`space_ti.bench_baseline`).
    Target(f"full paper sweep projected (2 workers) at most 0.5x {BASELINE_COMMIT}'s on this machine",
           _over_baseline(_sweep_seconds), lambda v: v <= 0.5, "{:.3f}x"),
    Target(f"space-ti figure fig3 (2 workers, warm Taichi cache) at most 0.5x {BASELINE_COMMIT}'s on this machine",
           _over_baseline(_warm_seconds("figure")), lambda v: v <= 0.5, "{:.3f}x"),
    Target(f"space-ti reproduce --quick (2 workers, warm Taichi cache) at most 0.5x {BASELINE_COMMIT}'s on this "
           "machine", _over_baseline(_warm_seconds("reproduce_quick")),
           lambda v: v <= 0.5, "{:.3f}x"),
)


def targets(res: dict) -> list[dict]:
    """The rows of TARGETS, then the live window's (`bench_live.targets`)."""
    from space_ti.bench_live import targets as live_targets

    out = []
    for t in TARGETS:
        v = t.figure(res)
        out.append(dict(name=t.name, value=t.shown.format(v) if v else "n/a", met=t.met(v) if v else None))
    return out + live_targets(res.get("live", []))
