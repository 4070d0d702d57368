"""Sweeps: presets, resumability under SIGKILL, batched = unbatched, failures, the Dask executor."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from space_ti.errors import SpaceError
from space_ti.sweep.preset import expand, load_preset, parse_where, run_key

MAPS = Path(os.environ.get("SPACE_TI_MAPS") or Path(__file__).resolve().parents[2] / "shared" / "maps")
# The paper presets name real maps; their tests skip on a machine without them, as the README says.
needs_real_maps = pytest.mark.skipif(not MAPS.is_dir(), reason=f"real maps not found at {MAPS} (set SPACE_TI_MAPS)")
METRICS = ("t_cov", "censored", "ticks", "coverage", "contact_rate", "wall_contact_rate", "contacts", "wall_contacts",
           "path_length", "path_per_area")

# Runs of the tiny presets below take a second or two once their kernels are compiled (and cached).
TINY = """
maps = ["procedural:1"]
methods = {methods}
robots = {robots}
seeds = {seeds}
batch_seeds = {batch}
[sim]
coverage_target = 0.3
max_time = 120.0
"""


def cli(*args, timeout=900, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "space_ti.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, **kw)


def tiny(tmp_path: Path, name: str, methods=("space",), robots=(16,), seeds=2, batch=2) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(TINY.format(methods=json.dumps(list(methods)), robots=list(robots), seeds=seeds, batch=batch))
    return path


def rows(db: Path) -> dict[str, dict]:
    con = sqlite3.connect(db)
    con.row_factory = sqlite3.Row
    try:
        return {r["key"]: dict(r) for r in con.execute("SELECT * FROM runs")}
    finally:
        con.close()


# ---------------------------------------------------------------------------------------------- presets
def test_workers_keep_to_one_state_key_while_it_lasts():
    """Each worker takes more of its last key (fields and kernels reused), else the largest group no other
    worker is on, else shares the largest group."""
    from types import SimpleNamespace

    from space_ti.sweep.runner import _Groups

    tasks = [SimpleNamespace(state_key=k, n=i) for i, k in enumerate("aabbbbc")]
    groups = _Groups(tasks)
    first = groups.take(None, set())
    assert first.state_key == "b"
    second = groups.take(None, {"b"})
    assert second.state_key == "a"
    assert groups.take("a", {"b"}).state_key == "a"
    assert groups.take("a", {"b"}).state_key == "c", "a is done: a group no other worker is on"
    assert groups.take("c", {"b"}).state_key == "b", "all left is another worker's: share it"
    assert [groups.take("b", {"b"}).state_key for _ in range(2)] == ["b", "b"]
    assert not groups



def test_a_worker_that_moves_to_another_state_key_is_a_fresh_process(monkeypatch):
    """Each state a worker builds is the first of its process, the one Taichi's offline cache can serve;
    tasks of one key stay on one worker process, which reuses their state."""
    from concurrent.futures import ThreadPoolExecutor
    from types import SimpleNamespace

    from space_ti.sweep import runner

    made, ran = [], []

    def lane():
        made.append(ThreadPoolExecutor(max_workers=1))
        return made[-1]

    def run(task):
        ran.append((task["key"], len(made)))
        return {"results": []}

    monkeypatch.setattr(runner, "new_lane", lane)
    monkeypatch.setattr(runner, "run_task", run)
    tasks = [SimpleNamespace(state_key=k, to_dict=lambda k=k: {"key": k}) for k in "aabbb"]
    done = []
    runner._local(tasks, 1, lambda task, out: done.append(task.state_key))
    assert ran == [("b", 1), ("b", 1), ("b", 1), ("a", 2), ("a", 2)]
    assert done == list("bbbaa") and len(made) == 2


def test_each_call_in_fresh_workers_has_a_worker_process_of_its_own(monkeypatch):
    """A figure's rows each make a state of their own, so each must be the first state of its process."""
    from concurrent.futures import ThreadPoolExecutor

    from space_ti.sweep import runner

    class Lane(ThreadPoolExecutor):
        def __init__(self):
            super().__init__(max_workers=1)
            self.calls = 0

        def submit(self, *args, **kwargs):
            self.calls += 1
            return super().submit(*args, **kwargs)

    made = []
    monkeypatch.setattr(runner, "new_lane", lambda: made.append(Lane()) or made[-1])
    assert dict(runner.each_in_fresh_worker(pow, [(k, 2) for k in range(5)], 2)) == {k: k * k for k in range(5)}
    assert len(made) == 5 and all(lane.calls == 1 for lane in made)


def test_expanded_tasks_carry_their_grid_and_state_key(tmp_path):
    from space_ti.scenes import make_plan

    tasks = expand(load_preset(str(tiny(tmp_path, "k", methods=("space", "frontier")))), MAPS)
    assert {t.grid_shape for t in tasks} == {make_plan().occ.shape}
    assert len({t.state_key for t in tasks}) == 2, "one key per method"


def test_the_maps_of_a_preset_share_one_state_key_per_method(tmp_path):
    """Each grid capacity is a compile of every kernel, so a preset's tasks are sized for its largest map."""
    from space_ti.capacity import grid_cells, state_key
    from space_ti.config import SimConfig

    for name, (w, h) in {"small": (6, 5), "large": (14, 12)}.items():
        (tmp_path / f"{name}.json").write_text(json.dumps({"verts": [[0, 0], [w, 0], [w, h], [0, h]]}))
    path = tmp_path / "two.toml"
    path.write_text(TINY.format(methods='["space", "frontier"]', robots=[16, 64], seeds=1, batch=1)
                    .replace('["procedural:1"]', '["small.json", "large.json"]'))
    tasks = expand(load_preset(str(path)), tmp_path)
    cfg = SimConfig.from_dict(tasks[0].config, "task")
    assert len({state_key(1, t.robots, t.grid_shape, cfg, t.method) for t in tasks}) == 4, \
        "the two maps fall in one capacity class: nothing was tested"
    assert len({t.state_key for t in tasks}) == 2, "one key per method"
    large = max(t.grid_shape[0] * t.grid_shape[1] for t in tasks)
    assert {t.min_cells for t in tasks} == {max(grid_cells(t.grid_shape, cfg) for t in tasks)}
    assert {t.min_cells[0] for t in tasks} == {large}


def test_the_presets_of_one_study_share_one_room(tmp_path):
    """`space-ti reproduce` (and a sensitivity or calibration sample) sizes both presets' tasks together."""
    from space_ti.sweep.preset import share_room

    presets = []
    for name, (w, h) in {"small": (6, 5), "large": (14, 12)}.items():
        (tmp_path / f"{name}.json").write_text(json.dumps({"verts": [[0, 0], [w, 0], [w, h], [0, h]]}))
        path = tmp_path / f"{name}.toml"
        path.write_text(TINY.format(methods='["space"]', robots=[16], seeds=1, batch=1)
                        .replace('["procedural:1"]', f'["{name}.json"]'))
        presets.append(expand(load_preset(str(path)), tmp_path))
    assert presets[0][0].state_key != presets[1][0].state_key, "one capacity class: nothing was tested"
    small_room, large_room = presets[0][0].min_cells, presets[1][0].min_cells
    shared = share_room(presets[0] + presets[1])
    assert len({t.state_key for t in shared}) == 1
    assert {t.min_cells for t in shared} == {large_room} != {small_room}


def test_reproduce_runs_both_presets_as_one_sweep_each_run_under_its_preset(tmp_path, monkeypatch, capsys):
    from space_ti.cli import main
    from space_ti.commands import reproduce

    homes = tiny(tmp_path, "homes", seeds=1, batch=1)
    floors = tmp_path / "floors.toml"
    floors.write_text('dataset = "KTH"\n' + homes.read_text().replace('"procedural:1"', '"procedural:2"'))
    monkeypatch.setattr(reproduce, "PAPER_PRESETS", (str(homes), str(floors)))
    assert main(["reproduce", "-o", str(tmp_path / "rep"), "--workers", "2", "--quiet"]) == 0
    stored = rows(tmp_path / "rep" / "results.sqlite")
    assert sorted((r["map_spec"], r["sweep"]) for r in stored.values()) == [("procedural:1", "homes"),
                                                                           ("procedural:2", "floors")]
    summaries = [line for line in capsys.readouterr().out.splitlines() if "runs done" in line]
    assert len(summaries) == 1 and summaries[0].startswith("homes and floors: 2 runs done, 0 failed"), summaries

    other = tmp_path / "other-floors.toml"
    other.write_text(floors.read_text().replace('"procedural:2"', '"procedural:3"'))
    assert main(["reproduce", "--floors", str(other), "-o", str(tmp_path / "rep2"), "--workers", "1", "--quiet"]) == 0
    stored = rows(tmp_path / "rep2" / "results.sqlite")
    assert sorted((r["map_spec"], r["sweep"]) for r in stored.values()) == [("procedural:1", "homes"),
                                                                           ("procedural:3", "other-floors")], \
        "--floors replaces the floors' preset and keeps the homes'"


def test_unknown_keys_are_errors_naming_the_key(tmp_path):
    base = tiny(tmp_path, "ok").read_text()
    for extra, key in (("colour = 1\n", "colour"), ("[quick]\nmapz = []\n", "mapz")):
        bad = tmp_path / f"bad-{key}.toml"
        bad.write_text(extra + base)
        with pytest.raises(SpaceError, match=key):
            load_preset(str(bad))
    bad = tmp_path / "bad-sim.toml"
    bad.write_text(base + "wheel_sped = 0.3\n")
    with pytest.raises(SpaceError, match="wheel_sped"):
        load_preset(str(bad))


def test_one_registry_tells_sweep_presets_from_figure_scenes():
    from space_ti.presets import PAPER_PRESETS, presets

    sweeps, figures = presets("sweep"), presets("figure")
    assert {"fig3", "fig4"} <= set(figures) and set(PAPER_PRESETS) | {"smoke"} <= set(sweeps)
    assert not set(sweeps) & set(figures)
    with pytest.raises(SpaceError, match=r"unknown preset 'fig3' \(choose from [^)]*smoke") as err:
        load_preset("fig3")
    assert "fig4" not in str(err.value)


def test_bad_preset_values_are_one_line_cli_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(tiny(tmp_path, "x").read_text().replace("seeds = 2", "seeds = 0"))
    for args, needle in (((bad,), "seeds"), (("no-such-preset",), "unknown preset 'no-such-preset'"),
                         ((tmp_path / "x.toml", "--where", "colour=red"), "--where")):
        res = cli("sweep", *args, "--db", tmp_path / "r.sqlite")
        assert res.returncode == 2, res.stderr
        assert res.stderr.strip().startswith("space-ti: error:") and needle in res.stderr
        assert len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert not (tmp_path / "r.sqlite").exists()


def test_unregistered_method_fails_before_any_run(tmp_path):
    preset = load_preset(str(tiny(tmp_path, "m", methods=("space", "teleport"))))
    with pytest.raises(SpaceError, match="teleport"):
        expand(preset, MAPS)
    assert len(expand(preset, MAPS, parse_where(["method=space"]))) == 1


def test_expansion_keys_and_where(tmp_path):
    preset = load_preset(str(tiny(tmp_path, "k", methods=("frontier", "space"), robots=(8, 16), seeds=5, batch=2)))
    tasks = expand(preset, MAPS)
    # (map, N, method) order, seeds chunked by batch_seeds: 2 sizes x 2 methods x ceil(5 / 2) chunks.
    assert [(t.robots, t.method, t.seeds) for t in tasks[:3]] == [(8, "frontier", [1, 2]), (8, "frontier", [3, 4]),
                                                                 (8, "frontier", [5])]
    keys = [r.key for t in tasks for r in t.runs]
    assert len(keys) == len(set(keys)) == 20
    picked = expand(preset, MAPS, parse_where(["N=16", "method=space", "seed=2,5"]))
    assert [(t.robots, t.method, t.seeds) for t in picked] == [(16, "space", [2, 5])]
    task, run = picked[0], picked[0].runs[0]
    assert run.key == run_key(task.map_hash, task.scene_hash, "space", 16, 2, preset.config.to_dict())
    changed = preset.config.replace(w_e=0.5).to_dict()
    assert run_key(task.map_hash, task.scene_hash, "space", 16, 2, changed) != run.key
    assert len({t.scene_hash for t in tasks if t.robots == 8} | {t.scene_hash for t in tasks if t.robots == 16}) == 2


def test_a_reading_is_its_own_method_with_its_own_key_and_config(tmp_path):
    preset = load_preset(str(tiny(tmp_path, "r", methods=("lane+frontier", "lane+space", "alloc+density"), seeds=1,
                                  batch=1)))
    tasks = {t.method: t for t in expand(preset, MAPS)}
    assert tasks["lane+frontier"].config["lane_base"] == "frontier" and tasks["lane+space"].config["lane_base"] == "space"
    assert tasks["alloc+density"].config["alloc_base"] == "density"
    assert len({t.runs[0].key for t in tasks.values()}) == 3
    # A reading shares its method's state and compiled kernels.
    assert tasks["lane+frontier"].state_key == tasks["lane+space"].state_key


@needs_real_maps
def test_methods_option_replaces_the_presets_methods(tmp_path):
    from argparse import Namespace

    from space_ti.commands.sweep import selected_preset

    args = Namespace(quick=False, config=None, methods="alloc+frontier,lane+frontier")
    preset = selected_preset("paper-houseexpo", args)
    assert preset.methods == ("alloc+frontier", "lane+frontier")
    assert preset.maps == load_preset("paper-houseexpo").maps
    tasks = expand(preset, MAPS, parse_where(["N=16", "seed=1"]))
    assert {t.method for t in tasks} == {"alloc+frontier", "lane+frontier"}
    assert {t.config["alloc_base"] for t in tasks if t.method == "alloc+frontier"} == {"frontier"}


def test_a_method_listed_twice_is_an_error():
    from argparse import Namespace

    from space_ti.commands.sweep import selected_preset

    with pytest.raises(SpaceError, match="listed twice"):
        selected_preset("smoke", Namespace(quick=False, config=None, methods="space,space"))


@needs_real_maps
def test_readings_presets_take_the_maps_of_the_paper_presets():
    for paper, readings in (("paper-houseexpo", "readings-houseexpo"), ("paper-kth", "readings-kth")):
        p, r = load_preset(paper), load_preset(readings)
        assert (r.maps, r.map_scale, r.config) == (p.maps, p.map_scale, p.config)
        expand(r, MAPS, parse_where(["map=" + Path(r.maps[0]).stem, "N=64", "seed=1"]))  # every method is known


def test_keys_follow_the_processed_scene_not_only_the_map_file(tmp_path, monkeypatch):
    """Door carving, the start cell and placement are code, not file content: a change to any of them must
    change every key it touches, although the map file, its hash and the parameters stay the same."""
    import space_ti.layout as layout
    import space_ti.maps as maps
    import space_ti.scenes as scenes

    preset = load_preset(str(tiny(tmp_path, "s", methods=("space",), robots=(8,), seeds=1, batch=1)))
    (base,) = expand(preset, MAPS)
    real_place, real_finish = maps.place_robots, maps.procedural_map

    def shifted_placement(*args, **kwargs):
        return real_place(*args, **kwargs) + np.float32(0.01)

    def one_more_wall(*args, **kwargs):
        plan = real_finish(*args, **kwargs)
        occ = plan.occ.copy()
        ys, xs = np.nonzero(occ == 0)
        occ[ys[0], xs[0]] = 1
        return dataclasses.replace(plan, occ=occ)

    def other_start(occ, cspace):
        ys, xs = np.nonzero(cspace)
        return int(ys[len(ys) // 2]), int(xs[len(xs) // 2])

    for module, name, patch in ((maps, "place_robots", shifted_placement), (scenes, "procedural_map", one_more_wall),
                                (layout, "start_point", other_start)):
        with monkeypatch.context() as m:
            m.setattr(module, name, patch)
            (task,) = expand(preset, MAPS)
        assert task.map_hash == base.map_hash, name
        assert task.scene_hash != base.scene_hash and task.runs[0].key != base.runs[0].key, name


def test_model_fingerprint_covers_map_processing_and_configuration():
    from space_ti.provenance import _model_files

    names = {f"{f.parent.name}/{f.name}" for f in _model_files()}
    for needed in ("space_ti/config.py", "space_ti/simulation.py", "space_ti/runtime.py", "maps/layout.py",
                   "maps/readers.py", "scenes/__init__.py", "kernels/step.py", "methods/alloc.py"):
        assert needed in names, needed
    assert not {"space_ti/cli.py", "space_ti/io.py", "space_ti/reference.py", "scenes/selection.py"} & names


@needs_real_maps
def test_paper_presets_select_the_declared_maps():
    he, kth = load_preset("paper-houseexpo"), load_preset("paper-kth")
    assert len(he.maps) == 16 and len(kth.maps) == 8
    assert "kth/osu_gazebo_worlds/50010539.world" in kth.maps and kth.map_scale == 0.5
    for p in (he, kth):
        assert p.methods == ("frontier", "mmpf", "alloc", "lane", "space", "random")
        assert p.robots == (16, 32, 64, 128, 256)
        assert all((MAPS / m).is_file() for m in p.maps)
        quick = load_preset(p.name, quick=True)
        assert set(quick.maps) <= set(p.maps) and len(quick.seeds) == 2
    assert he.seeds == tuple(range(1, 21)) and kth.seeds == tuple(range(1, 9))
    assert len(load_preset("paper-houseexpo", all_maps=True).map_globs) == 2


@needs_real_maps
def test_the_bench_sample_takes_each_n_and_method_once_and_every_map_as_often():
    from collections import Counter

    from space_ti.bench_sweep import projection_sample
    from space_ti.presets import PAPER_PRESETS

    for name in PAPER_PRESETS:
        full = expand(load_preset(name), MAPS)
        sample = projection_sample(full, 2)
        strata = [(t.robots, t.method) for t in sample]
        assert len(strata) == len(set(strata)) and set(strata) == {(t.robots, t.method) for t in full}
        uses = Counter(t.map_spec for t in sample)
        assert set(uses) == {t.map_spec for t in full} and max(uses.values()) - min(uses.values()) <= 1
        by_stratum = {(t.map_spec, t.robots, t.method): t for t in reversed(full)}
        for t in sample:
            assert t.runs == by_stratum[(t.map_spec, t.robots, t.method)].runs[:2]
        assert projection_sample(full, None)[0].runs == by_stratum[(sample[0].map_spec, 16, sample[0].method)].runs


def test_a_sweep_projected_from_itself_is_its_own_cost(tmp_path):
    from space_ti.bench_sweep import WORKERS, project
    from space_ti.sweep.runner import SweepStats

    tasks = expand(load_preset(tiny(tmp_path, "own", methods=("frontier", "space"), robots=(16, 32), seeds=4,
                                    batch=2)), MAPS)
    stepping = {t.runs[0].key: 1.0 + i for i, t in enumerate(tasks)}
    stats = SweepStats(tasks=len(tasks), states_built=4, setup_seconds=50.0, built_setup_seconds=44.0)
    got = project(tasks, tasks, stepping, stats)
    assert got["projected_stepping_s"] == pytest.approx(sum(stepping.values()))
    assert got["projected_setup_s"] == pytest.approx(50.0)
    assert got["projected_s"] == pytest.approx((sum(stepping.values()) + 50.0) / WORKERS)
    half = [t for t in tasks if t.seeds[0] == 1]  # one task of each (N, method): stands for two
    got = project(tasks, half, stepping, stats)
    assert got["projected_stepping_s"] == pytest.approx(2 * sum(stepping[t.runs[0].key] for t in half))


# ---------------------------------------------------------------------------------------------- sweeping
@pytest.fixture(scope="module")
def smoke_db(tmp_path_factory):
    """The smoke preset through the CLI, seeds batched into one simulation per (map, method, N)."""
    db = tmp_path_factory.mktemp("smoke") / "batched.sqlite"
    res = cli("sweep", "smoke", "--db", db, "--workers", "2")
    assert res.returncode == 0, res.stderr
    assert "4 runs done, 0 failed, 0 already stored" in res.stdout
    assert "2 of 2 tasks building a state" in res.stdout  # one method each, so no state to reuse
    return db


def test_smoke_sweep_stores_every_run_once_and_resumes(smoke_db):
    got = rows(smoke_db)
    assert len(got) == 4
    assert {(r["method"], r["robots"], r["seed"], r["status"]) for r in got.values()} == {
        (m, 16, s, "ok") for m in ("frontier", "space") for s in (1, 2)}
    for r in got.values():
        assert r["batch_size"] == 2 and json.loads(r["versions"])["taichi"]
        curve = np.frombuffer(zlib.decompress(r["coverage_curve"]), dtype="<f4")  # as db.encode_curve stores it
        assert len(curve) == r["ticks"] + 1 and curve[-1] == pytest.approx(r["coverage"], abs=1e-6)
        assert r["coverage"] >= 0.3 and not r["censored"]
    again = cli("sweep", "smoke", "--db", smoke_db, "--workers", "2")
    assert again.returncode == 0 and "0 runs done, 0 failed, 4 already stored; nothing left to run" in again.stdout
    assert "runs/min" not in again.stdout, "no statistics of nothing"
    assert "4 runs (1 map, " in again.stdout
    assert rows(smoke_db) == got


def test_batched_and_unbatched_runs_are_identical(smoke_db, tmp_path):
    single = tmp_path / "single.sqlite"
    res = cli("sweep", "smoke", "--db", single, "--workers", "2", "--batch-seeds", "1")
    assert res.returncode == 0, res.stderr
    a, b = rows(smoke_db), rows(single)
    assert set(a) == set(b)
    for key in a:
        assert b[key]["batch_size"] == 1
        assert {m: a[key][m] for m in METRICS} == {m: b[key][m] for m in METRICS}
        assert a[key]["coverage_curve"] == b[key]["coverage_curve"]


def test_sigkill_mid_sweep_then_resume_loses_and_duplicates_nothing(tmp_path):
    # Same kernel shapes as the unbatched smoke runs (N = 16, one seed per simulation): cached compiles.
    preset = tiny(tmp_path, "kill", robots=(16,), seeds=8, batch=1)
    db = tmp_path / "kill.sqlite"
    cmd = [sys.executable, "-m", "space_ti.cli", "sweep", str(preset), "--db", str(db), "--workers", "1", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    stored = 0
    try:
        deadline = time.monotonic() + 900
        while time.monotonic() < deadline and proc.poll() is None:
            if db.exists():
                con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
                try:
                    stored = con.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
                except sqlite3.OperationalError:  # schema not created yet
                    stored = 0
                finally:
                    con.close()
                if stored >= 1:
                    break
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert 1 <= stored < 8, f"the kill did not land mid-sweep ({stored} runs stored)"
    res = cli("sweep", preset, "--db", db, "--workers", "1")
    assert res.returncode == 0, res.stderr
    con = sqlite3.connect(db)
    try:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        keys = [k for (k,) in con.execute("SELECT key FROM runs WHERE status = 'ok'")]
        assert con.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 8
    finally:
        con.close()
    expected = {r.key for t in expand(load_preset(str(preset)), MAPS) for r in t.runs}
    assert sorted(keys) == sorted(expected)


def test_robots_that_do_not_fit_stop_the_sweep_before_any_run(tmp_path):
    # Placement is part of planning (it is hashed into every key), so a size that cannot be placed is a
    # one-line error before any worker starts, not hours later.
    res = cli("sweep", tiny(tmp_path, "crowd", robots=(20000,), seeds=1, batch=1), "--db", tmp_path / "c.sqlite")
    assert res.returncode == 2 and "20000 robots do not fit" in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and not (tmp_path / "c.sqlite").exists()


def test_failing_run_is_stored_and_retried_on_request(tmp_path):
    # 2.1e9 ticks of per-tick curves (34 GB) pass planning but not the simulation's memory check, which
    # raises in the worker before any kernel compiles.
    preset = tmp_path / "fail.toml"
    preset.write_text(tiny(tmp_path, "x", robots=(4,), seeds=1, batch=1).read_text()
                      .replace("max_time = 120.0", "max_time = 2.1e6\ntick = 0.001"))
    db = tmp_path / "fail.sqlite"
    res = cli("sweep", preset, "--db", db, "--workers", "1", "--quiet")
    assert res.returncode == 1 and "0 runs done, 1 failed" in res.stdout, res.stdout + res.stderr
    (row,) = rows(db).values()
    assert row["status"] == "failed" and "GiB of fields" in row["error"] and row["contact_rate"] is None
    again = cli("sweep", preset, "--db", db, "--workers", "1", "--quiet")
    assert "0 runs done, 0 failed, 1 already stored" in again.stdout
    retry = cli("sweep", preset, "--db", db, "--workers", "1", "--quiet", "--retry-failed")
    assert "0 runs done, 1 failed, 0 already stored" in retry.stdout
    assert len(rows(db)) == 1 and rows(db)[row["key"]]["finished_at"] >= row["finished_at"]


def test_dask_executor_matches_local(smoke_db, tmp_path):
    distributed = pytest.importorskip("dask.distributed", reason="Dask is the optional 'cluster' extra")
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None)
    try:
        db = tmp_path / "dask.sqlite"
        res = cli("sweep", "smoke", "--db", db, "--executor", "dask", "--scheduler", cluster.scheduler_address,
                  "--quiet")
        assert res.returncode == 0, res.stderr
    finally:
        cluster.close()
    a, b = rows(smoke_db), rows(db)
    assert set(a) == set(b)
    for key in a:
        assert {m: a[key][m] for m in METRICS} == {m: b[key][m] for m in METRICS}


def test_a_worker_refuses_a_task_whose_scene_changed_since_planning(tmp_path):
    preset = load_preset(str(tiny(tmp_path, "w", methods=("space",), robots=(8,), seeds=1, batch=1)))
    (task,) = expand(preset, MAPS)
    stale = dict(task.to_dict(), scene_hash="0" * 64)
    # A worker process of its own: run_task initialises Taichi with one thread, which this process may not have.
    # The heat map is bytes, which JSON does not carry; the test needs only status and error.
    code = ("import json, sys; from space_ti.sweep.worker import run_task; "
            "print(json.dumps([{k: v for k, v in run_task(t)['results'][0].items() if k != 'contact_heat'} "
            "for t in json.load(sys.stdin)]))")
    res = subprocess.run([sys.executable, "-c", code], input=json.dumps([stale, task.to_dict()]), capture_output=True,
                         text=True, timeout=900)
    assert res.returncode == 0, res.stderr
    refused, ran = json.loads(res.stdout.strip().splitlines()[-1])
    assert refused["status"] == "failed" and "differs from the one the sweep was planned with" in refused["error"]
    assert ran["status"] == "ok"
