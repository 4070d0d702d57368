"""The bench's table and targets from a hand-built result: every row is read from the result's keys, and
a figure the result lacks leaves its target unjudged rather than met."""

from __future__ import annotations

import json
import subprocess
import sys

from space_ti.bench_table import markdown
from space_ti.bench_targets import targets, two_threads_ratio


def throughput(robots, threads, ms, name="kth-50010539", **extra):
    return {"map": name, "robots": robots, "threads": threads, "ms_per_tick": ms, "cpu_ms_per_tick": ms,
            "cpu_robot_ticks_per_s": robots / ms * 1e3, "robot_ticks_per_s": robots / ms * 1e3, **extra}


def result():
    return {
        "throughput": [
            throughput(16, 1, 0.050, field_update_ms=0.3),
            throughput(256, 1, 0.500, field_update_ms=0.4, reference_robot_ticks_per_s=5000.0,
                       stages_ms={"sense": 0.2, "collide": 0.1, "launch_ms": 0.07}),
            throughput(4096, 1, 10.0),
            throughput(16, 2, 0.052),
            throughput(256, 2, 0.600),
            throughput(4096, 2, 5.0),
            throughput(16, 1, 0.030, name="houseexpo-0a1b29db"),
            {"map": "houseexpo-0a1b29db", "robots": 4096, "threads": 1,
             "error": "4096 robots do not fit in the start area of 0a1b: room for 2340"},
        ],
        "two_threads": [
            {"map": "kth-50010539", "robots": 16, "ticks": 8184, "one_thread_ms": [0.050, 0.070, 0.045],
             "two_threads_ms": [0.052, 0.049, 0.060]},
            {"map": "kth-50010539", "robots": 256, "ticks": 1016, "one_thread_ms": [0.500, 0.520, 0.400],
             "two_threads_ms": [0.600, 0.590, 0.800]},
            {"map": "kth-50010539", "robots": 4096, "ticks": 56, "one_thread_ms": [10.0, 12.0, 9.0],
             "two_threads_ms": [5.0, 6.0, 4.0]},
        ],
        "window": [{"map": "kth-50010539", "robots": n, "ticks": 8000, "cpu_robot_ticks_per_s": rate,
                    "cpu_ms_per_tick": n / rate * 1e3} for n, rate in ((16, 300_000.0), (256, 420_000.0))],
        "batch": [{"robots": 16, "envs": 20, "ticks": 1000, "threads": 2, "batched_s": 1.0, "sequential_s": 4.0,
                   "batched_step_s": 0.5, "sequential_step_s": 1.0}],
        "figure": {"preset": "fig3", "workers": 2, "cold_s": 50.0, "seconds": 30.0},
        "reproduce_quick": {"workers": 2, "cold_s": 140.0, "seconds": 100.0},
    }


def test_the_table_says_what_the_result_holds():
    figures, _ = markdown(result()).split("\n\n")
    rows = {line.split(" | ")[0].lstrip("| "): line for line in figures.splitlines()[2:]}
    assert ("320,000 / 512,000 / 409,600 robot-ticks per CPU-s (0.050 / 0.500 / 10.000 ms a tick)"
            in rows["KTH 50010539, N = 16 / 256 / 4096, 1 thread"])
    assert rows["HouseExpo 0a1b29db, N = 16, 1 thread"].endswith("N = 4096 not run (room for 2340) |")
    assert rows["2 threads against 1, wall time a tick, KTH 50010539 N = 16 / 256 / 4096"].endswith(
        "1.04 / 1.20 / 0.50x (medians of 3 runs each, over the same ticks; the runs of one N and thread count differ "
        "by up to 1.56x) |"), "medians of the alternating runs, not the first pair (0.052 / 0.050 at N = 16)"
    assert rows["a robot's share of a tick, KTH 50010539 N = 16 against N = 256, ticks 18-8017"].endswith(
        "1.40x (300,000 and 420,000 robot-ticks per CPU-s) |"), "over the window both share, not the throughput runs"
    assert "0.300 / 0.400 ms" in rows["D_f update, CPU time it adds to its tick, KTH 50010539 N = 16 / 256"]
    assert "space-ti 102.4x" in rows["NumPy reference, KTH 50010539 N = 256"]
    assert rows["stages at KTH 50010539 N = 256, CPU-ms a tick"].endswith("sense 0.200, collide 0.100 |")
    assert "4.0x (stepping alone 2.0x)" in rows["batch of 20 seeds at N = 16, 1000 ticks, 2 threads"]
    assert "50.0 s with an empty Taichi cache, 30.0 s with a warm one" in rows["space-ti figure fig3, 2 workers"]
    assert "140.0 s with an empty Taichi cache, 100.0 s with a warm one" in rows[
        "space-ti reproduce --quick, 2 workers"]
    assert not any(r.startswith("live window") or r.startswith("paper sweep") for r in rows)  # not in the result


def test_targets_are_judged_from_the_figures_and_unmeasured_ones_are_not_met():
    res = result()
    assert two_threads_ratio(res, 4096) == 0.5 and two_threads_ratio(res, 1024) is None
    got = {t["name"]: t for t in targets(res)}
    assert got["KTH N=4096: tick on 2 threads <= 0.6x the 1-thread tick (wall)"]["met"] is True
    assert got["KTH N=1024: tick on 2 threads <= 0.7x the 1-thread tick (wall)"]["met"] is None
    worst_small = got["KTH N<=256: 2 threads no slower than 1 (wall, worst N, within 5 %)"]
    assert (worst_small["value"], worst_small["met"]) == ("1.20x", False)
    small = got["KTH N=16: per-robot cost of a tick <= 1.5x N=256 (1 thread, per CPU-second, the same ticks)"]
    assert (small["value"], small["met"]) == ("1.40x", True), "the window's ratio, not the throughput runs' 1.60x"
    del res["window"]
    assert {t["name"]: t for t in targets(res)}[small["name"]]["met"] is None, "no window, no verdict"
    assert got["N=16: batch of 20 seeds, 1000 ticks, >= 5x faster than 20 sequential runs (2 threads)"]["met"] is False
    table = markdown(res)
    for name in (SWEEP, FIG3, QUICK):
        assert got[name]["met"] is None, "no baseline run here, so the figures of another machine judge nothing"
        assert f"| {name} | n/a | not measured |" in table


SWEEP = "full paper sweep projected (2 workers) at most 0.5x 3d9c5a8's on this machine"
FIG3 = "space-ti figure fig3 (2 workers, warm Taichi cache) at most 0.5x 3d9c5a8's on this machine"
QUICK = "space-ti reproduce --quick (2 workers, warm Taichi cache) at most 0.5x 3d9c5a8's on this machine"


def with_baseline():
    res = result()
    res["sweep"] = {"sample_runs": 120, "seconds": 60.0, "per_worker_stepping_robot_ticks_per_s": 5e5,
                    "projected_s": 1500.0}
    res["baseline"] = {"commit": "3d9c5a8", "sweep": {"sample_runs": 120, "seconds": 90.0, "projected_s": 2000.0},
                       "figure": {"preset": "fig3", "workers": 1, "cold_s": 90.0, "seconds": 61.0},
                       "reproduce_quick": {"workers": 2, "cold_s": 500.0, "seconds": 200.0}}
    return res


def test_the_study_targets_are_ratios_to_the_baseline_run_in_the_same_bench():
    got = {t["name"]: t for t in targets(with_baseline())}
    assert (got[SWEEP]["value"], got[SWEEP]["met"]) == ("0.750x", False)
    assert (got[FIG3]["value"], got[FIG3]["met"]) == ("0.492x", True)
    assert (got[QUICK]["value"], got[QUICK]["met"]) == ("0.500x", True), "judged on the warm runs"
    # Three decimals, so a miss by a hair does not read as the threshold itself.
    near = with_baseline()
    near["sweep"]["projected_s"] = 1004.0
    assert {t["name"]: t for t in targets(near)}[SWEEP] == {"name": SWEEP, "value": "0.502x", "met": False}


def test_the_table_gives_the_baseline_figures_beside_the_runs_own():
    figures, _ = markdown(with_baseline()).split("\n\n")
    rows = {line.split(" | ")[0].lstrip("| "): line for line in figures.splitlines()[2:]}
    assert rows["3d9c5a8 on this machine, paper sweep"].endswith("the full sweep projected at 33 min |")
    assert rows["3d9c5a8 on this machine, space-ti figure fig3, rows in one process"].endswith(
        "90.0 s with an empty Taichi cache, 61.0 s with a warm one |")
    assert "500.0 s with an empty Taichi cache, 200.0 s" in rows[
        "3d9c5a8 on this machine, space-ti reproduce --quick, 2 workers"]
    res = with_baseline()
    res["baseline"]["figure"] = {"preset": "fig3", "workers": 1, "error": "fig3: map not found"}
    figures, _ = markdown(res).split("\n\n")
    assert "| 3d9c5a8 on this machine, space-ti figure fig3, rows in one process | fig3: map not found |" in figures
    assert {t["name"]: t for t in targets(res)}[FIG3]["met"] is None


def test_a_baseline_python_that_is_not_the_baseline_is_refused_in_one_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "space_ti.cli", "bench", "--quick", "--baseline-python",
                           str(tmp_path / "python")], capture_output=True, text=True)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1].endswith("not an executable file")
    proc = subprocess.run([sys.executable, "-m", "space_ti.cli", "bench", "--quick", "--baseline-python",
                           sys.executable], capture_output=True, text=True)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    assert "its space_ti is at" in proc.stderr or "is not in a git checkout" in proc.stderr, proc.stderr


def test_bench_table_prints_the_tables_of_a_saved_run(tmp_path):
    path = tmp_path / "bench.json"
    path.write_text(json.dumps(result()))
    proc = subprocess.run([sys.executable, "-m", "space_ti.cli", "bench", "--table", str(path)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == markdown(result())


def test_the_figure_timing_reports_a_figure_that_could_not_be_made(tmp_path):
    from space_ti.bench_figure import figure_time

    r = figure_time(tmp_path)  # a maps folder without the preset's floor
    assert "seconds" not in r and "50010539.world" in r["error"] and "not found" in r["error"]


def test_the_quick_reproduction_timing_reports_a_reproduction_that_could_not_run(tmp_path):
    from space_ti.bench_figure import reproduce_time

    r = reproduce_time(tmp_path)  # a maps folder without the presets' maps
    assert "seconds" not in r and "cold_s" not in r and "not found" in r["error"]


class CountingSim:
    """What `_timed_steps` needs of a simulation: the chunks it was stepped in."""

    max_ticks = 10_000

    def __init__(self):
        self.chunks = []

    def step(self, ticks):
        self.chunks.append(ticks)


def test_a_run_given_ticks_steps_exactly_those_in_the_chunks_of_the_run_it_repeats():
    from space_ti import runtime
    from space_ti.bench import _timed_steps

    runtime.init()
    timed = CountingSim()
    ticks, _, _ = _timed_steps(timed, seconds=0.0)
    assert (ticks, timed.chunks) == (8, [8])
    repeat = CountingSim()
    assert _timed_steps(repeat, seconds=0.0, ticks=8 + 16 + 32)[0] == 56 and repeat.chunks == [8, 16, 32]
    odd = CountingSim()
    assert _timed_steps(odd, seconds=0.0, ticks=30)[0] == 30 and odd.chunks == [8, 16, 6]
