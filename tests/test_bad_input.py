"""A corpus of broken inputs, each through the real CLI in its own process: one line naming the file or
parameter and what is wrong, exit status 2, no traceback, and no output file left behind.

The processes run concurrently (a module fixture) because each costs about a second of interpreter and
import start-up; the per-case tests then only look at the results.
"""

from __future__ import annotations

import importlib.util
import json
import os
import resource
import subprocess
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pytest

ROS_META = "resolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
ROOM = json.dumps({"verts": [[0, 0], [4, 0], [4, 3], [0, 3]]})
# A process that tries to allocate far more than this fails inside the allocator instead of swapping
# out the shared machine; the size check must refuse such a run before it gets there.
ADDRESS_SPACE_LIMIT = 6 << 30


def png_bytes(img: np.ndarray) -> bytes:
    return cv2.imencode(".png", img)[1].tobytes()


@dataclass
class Case:
    id: str
    args: list[str]                       # after `space-ti`; {d} is the case's folder
    says: list[str]                       # substrings the one error line must contain
    files: dict[str, str | bytes] = field(default_factory=dict)
    out: str | None = "out.json"          # the result file that must not appear
    initialises_taichi: bool = False      # only checks that need the map's layout may run after ti.init


def run_args(mapfile: str, *extra: str) -> list[str]:
    return ["run", "--map", "{d}/" + mapfile, "--robots", "4", "--set", "max_time=5", *extra, "--out", "{d}/out.json"]


CASES = [
    # Map files.
    Case("truncated-json", run_args("home.json"), ["home.json", "not valid JSON"],
         {"home.json": '{"verts": [[0, 0], [4, 0], [4'}),
    Case("invalid-json", run_args("home.json"), ["home.json", "not valid JSON"], {"home.json": "verts = [[0, 0]]"}),
    Case("json-without-verts", run_args("home.json"), ["home.json", "'verts'"], {"home.json": '{"rooms": []}'}),
    Case("two-point-polygon", run_args("home.json"), ["home.json", "fewer than 3"],
         {"home.json": '{"verts": [[0, 0], [3, 0], [3, 0]]}'}),
    Case("zero-area-polygon", run_args("home.json"), ["home.json", "zero area"],
         {"home.json": '{"verts": [[0, 0], [1, 0], [2, 0]]}'}),
    Case("self-intersecting-polygon", run_args("home.json"), ["home.json", "self-intersects"],
         {"home.json": '{"verts": [[0, 0], [3, 3], [3, 0], [0, 3]]}'}),
    Case("image-without-free-cells", run_args("map.yaml"), ["black.png", "no free cells"],
         {"map.yaml": "image: black.png\n" + ROS_META, "black.png": png_bytes(np.zeros((40, 40), np.uint8))}),
    Case("yaml-missing-image", run_args("map.yaml"), ["map.yaml", "nothere.png", "not found"],
         {"map.yaml": "image: nothere.png\n" + ROS_META}),
    Case("pgm-broken-header", run_args("map.yaml"), ["broken.pgm", "cannot decode"],
         {"map.yaml": "image: broken.pgm\n" + ROS_META, "broken.pgm": b"P5\n# a comment\n40 abc\n255\n" + bytes(64)}),
    Case("world-without-walls", run_args("floor.world"), ["floor.world", "no wall"],
         {"floor.world": '<?xml version="1.0"?><sdf version="1.6"><world name="w"><model name="m">'
                         "<pose>0 0 0 0 0 0</pose></model></world></sdf>"}),
    Case("malformed-world-xml", run_args("floor.world"), ["floor.world", "malformed XML"],
         {"floor.world": '<?xml version="1.0"?><sdf version="1.6"><world name="w"><model name="m">'}),
    Case("malformed-kth-xml", run_args("floor.xml"), ["floor.xml", "malformed XML"],
         {"floor.xml": '<floor><Scale RealDistance="1" PixelDistance="10"/><linesegment x1="0"'}),
    Case("missing-map-file", run_args("absent.json"), ["{d}/absent.json", "cannot read"]),
    Case("map-is-a-folder", ["run", "--map", "{d}", "--out", "{d}/out.json"], ["{d}: is a directory, not a map file"]),
    Case("negative-procedural-seed", ["run", "--procedural", "-1", "--out", "{d}/out.json"],
         ["procedural map", "non-negative", "-1"]),
    Case("negative-procedural-seed-video", ["video", "--procedural", "-1", "-o", "{d}/out.mp4"],
         ["procedural map", "non-negative", "-1"], out="out.mp4"),
    Case("unknown-map-format", run_args("plan.txt"), ["plan.txt", "unknown map format"], {"plan.txt": ROOM}),
    Case("huge-map", run_args("campus.json"), ["campus.json", "cells", "over the limit"],
         {"campus.json": json.dumps({"verts": [[0, 0], [10000, 0], [10000, 10000], [0, 10000]]})}),
    Case("start-region-too-small", ["run", "--map", "{d}/closet.json", "--robots", "50", "--out", "{d}/out.json"],
         ["closet", "50 robots do not fit"], {"closet.json": json.dumps({"verts": [[0, 0], [1, 0], [1, 1], [0, 1]]})},
         initialises_taichi=True),
    # The fields of a run (a grid per environment, per-tick curves) would exceed memory: refused up front.
    Case("fields-exceed-memory", ["run", "--map", "{d}/room.json", "--robots", "4", "--set", "max_time=1e7",
                                  "--seeds", "1,2,3,4,5,6,7,8", "--out", "{d}/out.json"],
         ["GiB"], {"room.json": ROOM}, initialises_taichi=True),
    Case("tick-counter-overflow", run_args("room.json", "--set", "max_time=1e7", "--set", "tick=0.001"),
         ["max_time", "ticks"], {"room.json": ROOM}),
    # Parameters.
    Case("negative-weight", run_args("room.json", "--set", "w_n=-1"), ["w_n", "outside"], {"room.json": ROOM}),
    Case("nan-parameter", run_args("room.json", "--set", "gamma_e=nan"), ["gamma_e", "finite"], {"room.json": ROOM}),
    Case("gamma-zero", run_args("room.json", "--set", "gamma_e=0"), ["gamma_e", "outside (0.0, 1.0]"],
         {"room.json": ROOM}),
    Case("gamma-above-one", run_args("room.json", "--set", "gamma_rho=1.5"), ["gamma_rho", "outside (0.0, 1.0]"],
         {"room.json": ROOM}),
    Case("not-a-number", run_args("room.json", "--set", "w_n=abc"), ["w_n", "not a number"], {"room.json": ROOM}),
    Case("zero-robots", ["run", "--map", "{d}/room.json", "--robots", "0", "--out", "{d}/out.json"],
         ["--robots", "must be positive"], {"room.json": ROOM}),
    Case("zero-threads", run_args("room.json", "--threads", "0"), ["--threads", "must be positive"], {"room.json": ROOM}),
    Case("bad-seed-list", run_args("room.json", "--seeds", "1,x"), ["--seeds", "whole numbers"], {"room.json": ROOM}),
    Case("empty-seed-list", run_args("room.json", "--seeds", ""), ["--seeds", "an empty item"], {"room.json": ROOM}),
    Case("seed-list-trailing-comma", run_args("room.json", "--seeds", "1,2,"), ["--seeds", "an empty item"],
         {"room.json": ROOM}),
    Case("seed-listed-twice", run_args("room.json", "--seeds", "1,1"), ["--seeds", "1 is listed twice"],
         {"room.json": ROOM}),
    Case("method-listed-twice", ["video", "--methods", "space,space", "-o", "{d}/out.mp4"],
         ["--methods", "space is listed twice"], out="out.mp4"),
    Case("empty-method-item", ["figure", "trajectories", "--methods", "space,,frontier", "-o", "{d}/out.png"],
         ["--methods", "an empty item"], out="out.png"),
    Case("unknown-method", run_args("room.json", "--method", "bogus"), ["unknown method 'bogus'"], {"room.json": ROOM}),
    Case("unknown-reading", run_args("room.json", "--method", "lane+sideways"),
         ["unknown method 'lane+sideways'", "frontier, density, space"], {"room.json": ROOM}),
    Case("reading-of-a-field-method", run_args("room.json", "--method", "frontier+space"),
         ["unknown method 'frontier+space'", "only alloc, lane"], {"room.json": ROOM}),
    Case("unknown-set-choice", run_args("room.json", "--set", "lane_base=sideways"),
         ["lane_base", "'sideways' is not one of frontier, density, space"], {"room.json": ROOM}),
    Case("toml-choice-not-a-name", run_args("room.json", "--config", "{d}/sim.toml"),
         ["alloc_base", "0.5 is not one of"], {"room.json": ROOM, "sim.toml": "[sim]\nalloc_base = 0.5\n"}),
    Case("variant-against-its-config", run_args("room.json", "--method", "lane+space", "--set", "lane_base=density"),
         ["lane+space", "sets lane_base = space", "says density"], {"room.json": ROOM}),
    Case("unknown-set-key", run_args("room.json", "--set", "bogus=1"), ["bogus", "unknown configuration key"],
         {"room.json": ROOM}),
    Case("unknown-toml-key", run_args("room.json", "--config", "{d}/sim.toml"), ["sim.toml", "unknown configuration key 'bogus'"],
         {"room.json": ROOM, "sim.toml": "[sim]\nw_n = 1.0\nbogus = 2\n"}),
    Case("truncated-toml", run_args("room.json", "--config", "{d}/sim.toml"), ["sim.toml", "invalid TOML"],
         {"room.json": ROOM, "sim.toml": "[sim]\nw_n = "}),
    Case("unknown-command", ["bogus"], ["invalid choice: 'bogus'"], out=None),
    # Outputs.
    Case("out-folder-missing", ["run", "--map", "{d}/room.json", "--out", "{d}/nowhere/out.json"],
         ["nowhere/out.json", "does not exist"], {"room.json": ROOM}, out="nowhere/out.json"),
    Case("out-is-a-folder", ["run", "--map", "{d}/room.json", "--record", "{d}"], ["is a directory"],
         {"room.json": ROOM}, out=None),
    # Output suffixes, checked against what each writer makes, before any work.
    *[Case(f"snapshot-{name or 'no-suffix'}", run_args("room.json", "--snapshot", f"{{d}}/end{suffix}"),
           [f"end{suffix}", "OpenCV cannot write images"], {"room.json": ROOM})
      for name, suffix in (("pdf", ".pdf"), ("svg", ".svg"), ("bmpx", ".bmpx"), ("", ""))],
    Case("out-not-json", ["run", "--map", "{d}/room.json", "--out", "{d}/out.txt"],
         ["out.txt", "results are written as .json"], {"room.json": ROOM}, out="out.txt"),
    Case("record-not-npz", run_args("room.json", "--record", "{d}/traj.json"),
         ["traj.json", "trajectories are written as .npz"], {"room.json": ROOM}),
    Case("maps-show-bmpx", ["maps", "show", "--procedural", "1", "-o", "{d}/map.bmpx"],
         ["map.bmpx", "OpenCV cannot write images"], out="map.bmpx"),
    Case("figure-jpg", ["figure", "trajectories", "-o", "{d}/fig.jpg"],
         ["fig.jpg", "figures are written as .png, .pdf or .svg"], out="fig.jpg"),
    Case("video-avi", ["video", "-o", "{d}/run.avi"], ["run.avi", "videos are written as .mp4 or .gif"],
         out="run.avi"),
    Case("bench-json-txt", ["bench", "--json", "{d}/bench.txt"], ["bench.txt", "written as .json"],
         out="bench.txt"),
    Case("bench-table-missing", ["bench", "--table", "{d}/bench.json"], ["bench.json", "cannot read"], out=None),
    Case("bench-table-truncated", ["bench", "--table", "{d}/bench.json"], ["bench.json", "is not JSON"],
         {"bench.json": '{"throughput": [{"map": "kth-'}, out=None),
    Case("bench-table-not-bench", ["bench", "--table", "{d}/bench.json"], ["bench.json", "no throughput list"],
         {"bench.json": '{"runs": []}'}, out=None),
    Case("bench-table-entry-broken", ["bench", "--table", "{d}/bench.json"], ["bench.json", "'robots'"],
         {"bench.json": '{"throughput": [{"map": "kth-50010539", "threads": 1}]}'}, out=None),
    Case("live-screenshot-jpg", ["live", "--frames", "1", "--screenshot", "{d}/shot.jpg"],
         ["shot.jpg", "screenshots are written as .png"], out="shot.jpg"),
    Case("maps-show-broken", ["maps", "show", "{d}/home.json", "-o", "{d}/out.png"], ["home.json", "not valid JSON"],
         {"home.json": "{"}, out="out.png"),
]
if importlib.util.find_spec("space_ti.commands.sweep") is not None:
    CASES.append(Case("unknown-preset", ["sweep", "no-such-preset", "--db", "{d}/out.sqlite"], ["no-such-preset"],
                      out="out.sqlite"))
    CASES.append(Case("where-empty-value", ["sweep", "smoke", "--where", "N=16,,32", "--db", "{d}/out.sqlite"],
                      ["--where N", "an empty item"], out="out.sqlite"))
    CASES.append(Case("report-paper-missing", ["report", "{d}/r.sqlite", "--paper", "{d}/table1.csv", "-o", "{d}/rep"],
                      ["table1.csv", "no such file"], out="rep"))
    CASES.append(Case("report-paper-not-table-one", ["report", "{d}/r.sqlite", "--paper", "{d}/t.csv", "-o", "{d}/rep"],
                      ["t.csv", "not the paper's Table I"], {"t.csv": "a,b\n1,2\n"}, out="rep"))
    CASES.append(Case("reproduce-maps-missing", ["reproduce", "--quick", "--maps-dir", "{d}/maps", "-o", "{d}/rep"],
                      ["houseexpo/", "not found under"], out="rep"))
    CASES.append(Case("reproduce-homes-unknown", ["reproduce", "--homes", "no-such-homes", "-o", "{d}/rep"],
                      ["no-such-homes", "unknown preset"], out="rep"))
    CASES.append(Case("reproduce-floors-unknown", ["reproduce", "--floors", "no-such-floors", "-o", "{d}/rep"],
                      ["no-such-floors", "unknown preset"], out="rep"))
    CASES.append(Case("methods-unknown", ["sweep", "smoke", "--methods", "space,teleport", "--db", "{d}/out.sqlite"],
                      ["teleport", "not available"], out="out.sqlite"))


def limit_memory():
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE_LIMIT, ADDRESS_SPACE_LIMIT))


def launch(cli: list[str], case: Case, folder: Path) -> subprocess.CompletedProcess:
    folder.mkdir()
    for name, content in case.files.items():
        (folder / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    args = [a.replace("{d}", str(folder)) for a in case.args]
    return subprocess.run([*cli, *args], capture_output=True, text=True, preexec_fn=limit_memory,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})


@pytest.fixture(scope="module")
def results(tmp_path_factory, cli_probe):
    root = tmp_path_factory.mktemp("bad")
    with ThreadPoolExecutor(max_workers=4) as pool:
        futures = {c.id: pool.submit(launch, cli_probe, c, root / c.id) for c in CASES}
        return {cid: (f.result(), root / cid) for cid, f in futures.items()}


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input_is_one_clear_line(results, case):
    proc, folder = results[case.id]
    lines = proc.stderr.splitlines()
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("space-ti: error: ")
    for text in case.says:
        assert text.replace("{d}", str(folder)) in lines[0]
    if case.out is not None:
        assert not (folder / case.out).exists()
    assert sorted(p.name for p in folder.iterdir()) == sorted(case.files), "a stray output or temporary file"
    assert "probe: taichi" in proc.stdout, "the probe reports how far Taichi got"
    if not case.initialises_taichi:
        assert "probe: taichi started" not in proc.stdout, "refused only after the Taichi JIT was set up"
