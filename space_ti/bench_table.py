"""A result of `bench.suite` (the JSON of `space-ti bench --json`) as the README's benchmark table: every row
is read from the result's keys, so the table can be regenerated from a saved run (`space-ti bench --table`)
and says only what that run measured. A figure the run lacks (a quick run has no 1000-tick batch) is left
out of its row, and a target it lacks reads n/a. The targets are judged afresh from the figures, so a saved
run is read against the targets of this version."""

from __future__ import annotations

from space_ti.bench_targets import (first_map, small_swarm_cost, targets, throughput_entry, two_threads_ratio,
                                    window_entry)

DATASETS = {"kth": "KTH", "houseexpo": "HouseExpo"}


def _map_label(name: str) -> str:
    prefix, _, rest = name.partition("-")
    return f"{DATASETS.get(prefix, prefix)} {rest}"


def _thread_word(threads: int) -> str:
    return "1 thread" if threads == 1 else f"{threads} threads"


def _throughput_rows(res: dict) -> list[tuple[str, str]]:
    rows = []
    maps = list(dict.fromkeys(r["map"] for r in res["throughput"]))
    for name in maps:
        for threads in sorted({r["threads"] for r in res["throughput"] if r["map"] == name}):
            entries = [r for r in res["throughput"] if r["map"] == name and r["threads"] == threads]
            ok = [r for r in entries if "error" not in r]
            refused = [r for r in entries if "error" in r]
            if not ok:
                continue
            sizes = " / ".join(str(r["robots"]) for r in ok)
            rates = " / ".join(f"{r['cpu_robot_ticks_per_s']:,.0f}" for r in ok)
            ms = " / ".join(f"{r['cpu_ms_per_tick']:.3f}" for r in ok)
            figure = f"{rates} robot-ticks per CPU-s ({ms} ms a tick)"
            for r in refused:
                figure += f"; N = {r['robots']} not run ({r['error'].rsplit(': ', 1)[-1]})"
            rows.append((f"{_map_label(name)}, N = {sizes}, {_thread_word(threads)}", figure))
    first = first_map(res)
    entries = [r for r in res.get("two_threads", []) if r["map"] == first]
    if entries:
        counts = sorted({len(v) for r in entries for v in (r["one_thread_ms"], r["two_threads_ms"])})
        runs = str(counts[0]) if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
        spread = max(max(v) / min(v) for r in entries for v in (r["one_thread_ms"], r["two_threads_ms"]))
        rows.append((f"2 threads against 1, wall time a tick, {_map_label(first)} N = "
                     + " / ".join(str(r["robots"]) for r in entries),
                     " / ".join(f"{two_threads_ratio(res, r['robots']):.2f}" for r in entries)
                     + f"x (medians of {runs} runs each, over the same ticks; the runs of one N and thread "
                     f"count differ by up to {spread:.2f}x)"))
    return rows


def _detail_rows(res: dict) -> list[tuple[str, str]]:
    rows = []
    label = _map_label(first_map(res) or "")
    r16, r256, r4096 = (throughput_entry(res, n) for n in (16, 256, 4096))
    share = small_swarm_cost(res)
    if share:
        w16, w256 = window_entry(res, 16), window_entry(res, 256)
        rows.append((f"a robot's share of a tick, {label} N = 16 against N = 256, ticks 18-{17 + w16['ticks']}",
                     f"{share:.2f}x ({w16['cpu_robot_ticks_per_s']:,.0f} and {w256['cpu_robot_ticks_per_s']:,.0f} "
                     "robot-ticks per CPU-s)"))
    updates = [r for r in (r16, r256) if r and r.get("field_update_ms") is not None]
    if updates:
        rows.append((f"D_f update, CPU time it adds to its tick, {label} N = "
                     + " / ".join(str(r["robots"]) for r in updates),
                     " / ".join(f"{r['field_update_ms']:.3f}" for r in updates) + " ms"))
    if r256 and r4096:
        rows.append(("N = 4096 tick against N = 256", f"{r4096['cpu_ms_per_tick'] / r256['cpu_ms_per_tick']:.1f}x"))
    if r256 and r256.get("reference_robot_ticks_per_s"):
        ref = r256["reference_robot_ticks_per_s"]
        rows.append((f"NumPy reference, {label} N = 256", f"{ref:,.0f} robot-ticks per CPU-s: space-ti "
                     f"{r256['cpu_robot_ticks_per_s'] / ref:.1f}x"))
    for r in (r256, r4096):
        if r and "stages_ms" in r:
            stages = ", ".join(f"{k} {v:.3f}" for k, v in r["stages_ms"].items() if k != "launch_ms")
            rows.append((f"stages at {label} N = {r['robots']}, CPU-ms a tick", stages))
    return rows


def _run_rows(res: dict) -> list[tuple[str, str]]:
    rows = []
    for b in res.get("batch", []):
        if "error" in b:
            continue
        what = f"batch of {b['envs']} seeds at N = {b['robots']}, {b['ticks']} ticks, {_thread_word(b['threads'])}"
        rows.append((what,
                     f"{b['batched_s']:.2f} s against {b['sequential_s']:.2f} s one after another: "
                     f"{b['sequential_s'] / b['batched_s']:.1f}x (stepping alone "
                     f"{b['sequential_step_s'] / b['batched_step_s']:.1f}x)"))
    start = res.get("startup", {})
    if "startup_s" in start.get("cold", {}) and "startup_s" in start.get("warm", {}):
        rows.append((f"start-up to the first tick, {_map_label(first_map(res) or '')} N = 256",
                     f"{start['cold']['startup_s']:.2f} s cold, {start['warm']['startup_s']:.2f} s with a warm "
                     f"Taichi cache"))
    s = res.get("sweep")
    if s and s.get("projected_s"):
        rows.append((f"paper sweep sample ({s['sample_runs']} runs, 2 workers)",
                     f"{s['seconds']:.0f} s, {s['per_worker_stepping_robot_ticks_per_s']:,.0f} robot-ticks/s per "
                     f"worker while stepping; the full sweep projected at {s['projected_s'] / 60:.0f} min"))
    c = res.get("calibration_trial")
    if c and not c.get("failed"):
        rows.append((f"one calibration trial ({c['runs']} runs, {c['workers']} workers)",
                     f"{c['seconds']:.0f} s; {c['projected_trials']} trials of it projected at "
                     f"{c['projected_study_s'] / 3600:.1f} h"))
    for key, what in (("figure", "space-ti figure {preset}, {workers} workers"),
                      ("reproduce_quick", "space-ti reproduce --quick, {workers} workers")):
        f = res.get(key)
        if f and "seconds" in f:
            rows.append((what.format(**f), _cold_and_warm(f)))
    base = res.get("baseline")
    if base:
        head = f"{base['commit']} on this machine"
        s = base.get("sweep", {})
        if "projected_s" in s:
            rows.append((f"{head}, paper sweep", f"sample of {s['sample_runs']} runs {s['seconds']:.0f} s; the full "
                                                 f"sweep projected at {s['projected_s'] / 60:.0f} min"))
        else:
            rows.append((f"{head}, paper sweep", s.get("error") or f"{s.get('failed')} sample runs failed"))
        for key, what in (("figure", "space-ti figure {preset}, rows in one process"),
                          ("reproduce_quick", "space-ti reproduce --quick, {workers} workers")):
            f = base[key]
            rows.append((f"{head}, {what.format(**f)}", f["error"] if "error" in f else _cold_and_warm(f)))
    live = [r for r in res.get("live", []) if "error" not in r]
    if live:
        rows.append((f"live window under Xvfb, {_map_label(live[0]['map']).split()[0]}",
                     ", ".join(f"{r['fps']:.1f} frames/s at N = {r['robots']}" for r in live)))
    return rows


def _cold_and_warm(f: dict) -> str:
    cold = f"{f['cold_s']:.1f} s with an empty Taichi cache, " if "cold_s" in f else ""
    return f"{cold}{f['seconds']:.1f} s with a warm one"


def markdown(res: dict) -> str:
    """The figures table, then the targets table, as Markdown."""
    rows = _throughput_rows(res) + _detail_rows(res) + _run_rows(res)
    lines = ["| what | figure |", "|---|---|"] + [f"| {what} | {figure} |" for what, figure in rows]
    lines += ["", "| target | this run | |", "|---|---|---|"]
    for t in targets(res):
        state = "met" if t["met"] else "missed" if t["met"] is False else "not measured"
        lines.append(f"| {t['name']} | {t['value']} | {state} |")
    return "\n".join(lines) + "\n"
