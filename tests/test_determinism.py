"""A run is a pure function of map, configuration, method, N and seed: repeated, on 1 or 2 CPU threads,
batched with other seeds or alone, every method gives bit-identical metrics, coverage curves and
recorded trajectories, on a real KTH floor and a real HouseExpo home.

Each new state shape (and method) compiles the tick kernel, which dominates the cost: runs are short and
small and share one batch shape per floor and method. Every method runs on the home; on the KTH floor
only SPACE runs by default, the other methods under `-m slow`. Seeds alone (a batch of one, a second
shape) are checked for SPACE on both floors.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from space_ti import runtime
from space_ti.config import SimConfig
from space_ti.methods import REGISTRY
from space_ti.scenes import Scene, make_plan
from space_ti.simulation import Simulation

MAPS = Path(os.environ.get("SPACE_TI_MAPS") or Path(__file__).resolve().parents[2] / "shared" / "maps")
FLOORS = {
    "kth": ("kth/osu_gazebo_worlds/0510030937_A_40_1_106.world", 0.5),
    "houseexpo": ("houseexpo/0004d52d1aeeb8ae6de39d6bd993e992.json", 1.0),
}
ROBOTS = 6
SEEDS = [3, 7]
# Long enough for robots to meet, turn at walls and pass many D_f recomputes, short enough to be cheap; the
# low target lets environments of a batch stop at their own T_cov (the home) or run censored (the KTH floor).
CONFIG = {"max_time": 20.0, "coverage_target": 0.4}
METHODS = sorted(REGISTRY)
MATRIX = [pytest.param(f, m, marks=[pytest.mark.slow] if f == "kth" and m != "space" else [])
          for f in sorted(FLOORS) for m in METHODS]


def floor_path(key: str) -> Path:
    p = MAPS / FLOORS[key][0]
    if not p.exists():
        pytest.skip(f"real map data not found: {p} (set SPACE_TI_MAPS to the shared maps folder)")
    return p


def canonical(metrics: dict) -> str:
    """Metrics as text: equal text is equal bits (repr of a float is exact) and NaN equals NaN."""
    return json.dumps(metrics, sort_keys=True)


def simulate(plan, method: str, seeds: list[int]) -> tuple[list[str], list[np.ndarray]]:
    sim = Simulation(Scene(plan, method, ROBOTS), SimConfig(**CONFIG), seeds=seeds, record=True)
    sim.run()
    out = [canonical(sim.metrics(e)) for e in range(len(seeds))], [sim.trajectory(e) for e in range(len(seeds))]
    sim.close()
    return out


@pytest.fixture(scope="module")
def plans():
    cache = {}

    def get(key):
        if key not in cache:
            cache[key] = make_plan(floor_path(key), map_scale=FLOORS[key][1])
        return cache[key]
    return get


# Filled by test_batch_equals_one_by_one, compared by the thread test: this process's batched runs.
BATCHED: dict[tuple[str, str], tuple[list[str], list[np.ndarray]]] = {}


@pytest.mark.parametrize("floor,method", MATRIX)
def test_seed_alone_decides_the_run(plans, floor, method):
    """A repeated batch, and the batch with its seeds swapped between environments (a pooled state, reset:
    nothing of the last run may leak), give the same run for each seed."""
    plan = plans(floor)
    metrics, traj = simulate(plan, method, SEEDS)
    BATCHED[floor, method] = metrics, traj
    again = simulate(plan, method, SEEDS)
    swapped = simulate(plan, method, SEEDS[::-1])
    for e in range(len(SEEDS)):
        assert traj[e].shape == (json.loads(metrics[e])["ticks"] + 1, ROBOTS, 3), "trajectory runs past the end"
        assert again[0][e] == metrics[e] and again[1][e].tobytes() == traj[e].tobytes(), "a repeated run differs"
        assert swapped[0][-1 - e] == metrics[e], f"seed {SEEDS[e]}: metrics depend on the environment's slot"
        assert swapped[1][-1 - e].tobytes() == traj[e].tobytes(), f"seed {SEEDS[e]}: trajectory depends on the slot"
    assert metrics[0] != metrics[1], "two seeds gave the same run: the seed is not reaching the simulation"
    assert np.ptp(traj[0][:, :, :2], axis=0).max() > 0.5, "robots did not move: nothing was tested"


@pytest.mark.parametrize("floor", sorted(FLOORS))
def test_batch_equals_one_by_one(plans, floor):
    plan = plans(floor)
    metrics, traj = BATCHED.get((floor, "space")) or simulate(plan, "space", SEEDS)
    for e, s in enumerate(SEEDS):
        m, t = simulate(plan, "space", [s])
        assert m[0] == metrics[e], f"seed {s}: metrics differ batched and alone"
        assert t[0].tobytes() == traj[e].tobytes(), f"seed {s}: trajectories differ batched and alone"


THREAD_SCRIPT = r"""
import json, sys
import numpy as np
from space_ti import runtime
threads, out, floors, pairs = int(sys.argv[1]), sys.argv[2], json.loads(sys.argv[3]), json.loads(sys.argv[4])
runtime.init(threads)
sys.path.insert(0, sys.argv[5])
import test_determinism as T
from space_ti.scenes import make_plan
arrays, texts = {}, {}
plans = {}
for floor, method in pairs:
    path, scale = floors[floor]
    plan = plans[floor] if floor in plans else plans.setdefault(floor, make_plan(path, map_scale=scale))
    m, t = T.simulate(plan, method, T.SEEDS)
    texts[f"{floor}/{method}"] = m
    for e, te in enumerate(t):
        arrays[f"{floor}/{method}/{e}"] = te
np.savez(out, texts=json.dumps(texts), **arrays)
"""


def test_one_and_two_threads_agree(plans, tmp_path):
    """The runs of this module (every method, both floors) in a process with another thread count."""
    floors = {k: (str(floor_path(k)), FLOORS[k][1]) for k in sorted(FLOORS)}
    pairs = [(f, m) for f, m in BATCHED] or [("houseexpo", "space")]
    runtime.init()
    here = runtime.threads()
    other = 1 if here != 1 else 2
    out = tmp_path / "other.npz"
    proc = subprocess.run([sys.executable, "-c", THREAD_SCRIPT, str(other), str(out), json.dumps(floors),
                           json.dumps(pairs), str(Path(__file__).parent)], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with np.load(out) as z:
        texts = json.loads(str(z["texts"]))
        for floor, method in pairs:
            mine = BATCHED.get((floor, method)) or simulate(plans(floor), method, SEEDS)
            key = f"{floor}/{method}"
            assert texts[key] == mine[0], f"{key}: metrics differ on {here} and {other} threads"
            for e, t in enumerate(mine[1]):
                assert z[f"{key}/{e}"].tobytes() == t.tobytes(), f"{key}: trajectories differ on {here} and {other} threads"


def test_cli_threads_flag_gives_identical_files(tmp_path):
    """`space-ti run --threads 1` and `--threads 2`: the same JSON (but for wall time) and the same npz."""
    path, scale = floor_path("houseexpo"), FLOORS["houseexpo"][1]
    docs, recs = [], []
    for k in (1, 2):
        out, rec = tmp_path / f"t{k}.json", tmp_path / f"t{k}.npz"
        proc = subprocess.run([sys.executable, "-m", "space_ti.cli", "run", "--map", str(path), "--map-scale", str(scale),
                               "--method", "space", "--robots", str(ROBOTS), "--seeds", ",".join(map(str, SEEDS)),
                               "--set", f"max_time={CONFIG['max_time']}", "--threads", str(k), "--out", str(out),
                               "--record", str(rec)], capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
        doc = json.loads(out.read_text())
        for d in doc:
            d.pop("wall_seconds")
        docs.append(doc)
        with np.load(rec) as z:
            recs.append({name: z[name].tobytes() for name in z.files})
    assert docs[0] == docs[1]
    assert recs[0] == recs[1]
    assert [d["metrics"]["seed"] for d in docs[0]] == SEEDS
