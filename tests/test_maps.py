"""Tests of space_ti.maps: readers on hand-written and real files, layout post-processing, map geometry."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from space_ti.errors import SpaceError
from space_ti.maps import (cspace_mask, describe, load_map, place_robots, procedural_map, reachable_mask,
                           render_map_image, start_point)
from space_ti.maps import readers

MAPS = Path(os.environ.get("SPACE_TI_MAPS") or Path(__file__).resolve().parents[2] / "shared" / "maps")


def real(rel: str) -> Path:
    p = MAPS / rel
    if not p.exists():
        pytest.skip(f"real map data not found: {p} (set SPACE_TI_MAPS to the shared maps folder)")
    return p


def n_components(occ: np.ndarray) -> int:
    return cv2.connectedComponents((occ == 0).astype(np.uint8), connectivity=4)[0] - 1


def write_ros(tmp_path: Path, img: np.ndarray, res=0.01, name="m", extra="") -> Path:
    cv2.imwrite(str(tmp_path / f"{name}.png"), img)
    y = tmp_path / f"{name}.yaml"
    y.write_text(f"image: {name}.png\nresolution: {res}\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
                 f"occupied_thresh: 0.65\nfree_thresh: 0.196\n{extra}")
    return y


def two_rooms_image(door_m: float | None) -> np.ndarray:
    """Two 3 x 3 m rooms at 1 cm/px separated by a 1-pixel wall, optionally with a door of door_m."""
    img = np.zeros((320, 620), np.uint8)
    img[10:310, 10:610] = 255
    img[:, 310] = 0
    if door_m:
        img[100:100 + int(round(door_m * 100)), 310] = 255
    return img


# ---------------------------------------------------------------- HouseExpo JSON

TWO_ROOMS_POLY = [[0, 0], [3, 0], [3, 1.0], [3.1, 1.0], [3.1, 0], [6.1, 0], [6.1, 3], [3.1, 3], [3.1, 1.9],
                  [3, 1.9], [3, 3], [0, 3]]


def test_json_square(tmp_path):
    f = tmp_path / "sq.json"
    f.write_text(json.dumps({"verts": [[1, 1], [5, 1], [5, 4], [1, 4]]}))
    p = load_map(f)
    assert p.name == "sq" and p.occ.dtype == np.uint8 and p.doors_carved == 0
    assert abs(p.width_m - 4.0) < 0.25 and abs(p.height_m - 3.0) < 0.25
    assert 10.0 < (p.occ == 0).sum() * p.cell ** 2 <= 12.0
    assert p.occ[0].all() and p.occ[-1].all() and p.occ[:, 0].all() and p.occ[:, -1].all()


def test_json_y_up(tmp_path):
    """An L whose wide part is at small y: grid row 0 (smallest y) side must be the wide one."""
    f = tmp_path / "l.json"
    f.write_text(json.dumps({"verts": [[0, 0], [4, 0], [4, 1], [1, 1], [1, 4], [0, 4]]}))
    occ = load_map(f).occ
    assert (occ[5] == 0).sum() > 3 * (occ[-6] == 0).sum()


def test_json_wall_and_door(tmp_path):
    f = tmp_path / "two.json"
    f.write_text(json.dumps({"verts": TWO_ROOMS_POLY}))
    p = load_map(f)
    assert p.doors_carved == 0 and n_components(p.occ) == 1
    # The 0.1 m wall slit stays a wall beside the door (y = 0.5 m) and is open at the door (y = 1.45 m).
    def free_runs(row):
        f = np.concatenate([[0], (row == 0).astype(int), [0]])
        return int((np.diff(f) == 1).sum())
    assert free_runs(p.occ[6]) == 2 and free_runs(p.occ[15]) == 1


@pytest.mark.parametrize("content, msg", [
    ('{"verts": [[0, 0], [1, 0]', "not valid JSON"),
    ('{"id": "x"}', "without 'verts'"),
    ('[1, 2]', "without 'verts'"),
    ('{"verts": [[0, 0], [1, 0]]}', "fewer than 3"),
    ('{"verts": [[0, 0], [1, 1], [2, 2]]}', "zero area"),
    ('{"verts": [[0, 0], [2, 2], [2, 0], [0, 2]]}', "self-intersects"),
    ('{"verts": [[0, 0], [1, "a"], [2, 2]]}', "not a list"),
    ('{"verts": [[0, 0], [1, 0], [1, NaN]]}', "non-finite"),
    ('{"verts": [[0, 0], [1e6, 0], [1e6, 1e6], [0, 1e6]]}', "cells"),
])
def test_json_broken(tmp_path, content, msg):
    f = tmp_path / "bad.json"
    f.write_text(content)
    with pytest.raises(SpaceError, match=msg) as e:
        load_map(f)
    assert "bad.json" in str(e.value) and "\n" not in str(e.value)


# (W, H) in metres and polygon area from SOURCES.md section 1.
JSONS = {"0004d52d1aeeb8ae6de39d6bd993e992": (10.07, 8.06, 57.3), "0a1b29dba355df2ab02630133187bfab": (11.28, 10.75, 116.6),
         "0e91907cda3c5a42ee44d2672ba2cad8": (5.91, 12.14, 69.7), "3a977bda0c177c31c8c64e8076562d5a": (12.36, 9.49, 73.4),
         "75555d2f4a69546c4c811f85bac572d9": (6.24, 10.75, 67.1)}


@pytest.mark.parametrize("stem", sorted(JSONS))
def test_real_houseexpo_json(stem):
    w, h, area = JSONS[stem]
    p = load_map(real(f"houseexpo/{stem}.json"))
    # The crop adds one obstacle cell on each side.
    assert abs(p.width_m - 2 * p.cell - w) < 0.03 * w + p.cell
    assert abs(p.height_m - 2 * p.cell - h) < 0.03 * h + p.cell
    free = (p.occ == 0).sum() * p.cell ** 2
    assert 0.8 * area < free <= area
    assert n_components(p.occ) == 1 and p.doors_carved == 0


# ---------------------------------------------------------------- ROS map_server YAML + image

def test_ros_thin_wall_closed(tmp_path):
    y = write_ros(tmp_path, two_rooms_image(None))
    raw = readers.read_ros_yaml(y.name, y.read_bytes(), y, 0.1, 1.0)
    assert n_components(raw.occ) == 2
    p = load_map(y)
    assert p.doors_carved == 1 and n_components(p.occ) == 1


@pytest.mark.parametrize("cell", [0.1, 0.07, 0.15])
def test_ros_door_stays_open(tmp_path, cell):
    y = write_ros(tmp_path, two_rooms_image(0.9))
    p = load_map(y, cell=cell)
    assert p.doors_carved == 0 and n_components(p.occ) == 1
    assert abs(p.width_m - 2 * cell - 6.0) < 2 * cell


def slit_rooms_image(slit_px: int) -> np.ndarray:
    """Two 3 x 3 m rooms at 1 cm/px behind a 0.2 m wall with a slit of slit_px pixels: at 0.1 m cells a
    25-pixel slit leaves two free cells, one free component but too narrow for the robot's 0.17 m body."""
    img = np.zeros((320, 640), np.uint8)
    img[10:310, 10:630] = 255
    img[:, 310:330] = 0
    img[100:100 + slit_px, 310:330] = 255
    return img


def test_ros_slit_narrower_than_the_robot_gets_a_door(tmp_path):
    y = write_ros(tmp_path, slit_rooms_image(25))
    p = load_map(y)
    assert (p.doors_carved, p.gap_doors_carved) == (0, 1) and n_components(p.occ) == 1
    d = describe(p)
    assert (d["doors_carved"], d["gap_doors_carved"]) == (0, 1)
    # Both rooms are ground truth now; without the door the far room (half the free space) was dropped.
    assert d["reachable_m2"] > 0.95 * d["free_m2"] and d["free_m2"] > 17.0
    # A body small enough for the slit needs no door, and the map keeps the hash it had before gap doors.
    thin = load_map(y, robot_radius=0.04)
    assert thin.gap_doors_carved == 0 and thin.content_hash != p.content_hash
    assert load_map(y, robot_radius=0.03).content_hash == thin.content_hash


def test_ros_small_pocket_behind_a_slit_stays_closed(tmp_path):
    img = slit_rooms_image(25)
    img[10:310, 330:630] = 0
    img[60:150, 330:420] = 255            # 0.9 x 0.9 m behind the slit: under MIN_ROOM_M2, no door
    p = load_map(write_ros(tmp_path, img))
    assert p.gap_doors_carved == 0


def test_maps_info_counts_doors_by_rule(tmp_path):
    y = write_ros(tmp_path, slit_rooms_image(25))
    res = subprocess.run([sys.executable, "-m", "space_ti.cli", "maps", "info", str(y)], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "doors_carved: 0\n" in res.stdout and "gap_doors_carved: 1\n" in res.stdout


def test_real_kth_floor_behind_slits_regained():
    """0510034691_Layout1: before gap doors 84 % of its free space was cut off behind slits (94 of 600 m^2
    reachable)."""
    p = load_map(real("kth/osu_gazebo_worlds/0510034691_Layout1.world"), scale=0.5)
    d = describe(p)
    assert p.gap_doors_carved >= 1 and d["reachable_m2"] > 0.95 * d["free_m2"]


def test_paper_presets_follow_their_selection_rule(capsys):
    """The presets' map lists are what their rules choose from the maps as loading carves them today, as
    `python -m space_ti.scenes.selection` prints them."""
    import re

    from space_ti.scenes.selection import main
    from space_ti.sweep.preset import load_preset

    real("kth/osu_gazebo_worlds/50010539.world")
    assert main(["--maps-dir", str(MAPS)]) == 0
    chosen: dict[str, list[str]] = {}
    for line in capsys.readouterr().out.splitlines():
        head = re.fullmatch(r"(\S+): (\d+) maps pass, chosen:", line)
        if head:
            name = head.group(1)
            chosen[name] = []
        elif line.startswith('    "'):
            chosen[name].append(line.split('"')[1])
    assert set(chosen) == {"paper-houseexpo", "largest-houseexpo", "paper-kth", "heldout-houseexpo", "heldout-kth"}
    for name, maps in chosen.items():
        assert list(load_preset(name).maps) == maps, name
    houseexpo = load_preset("paper-houseexpo").maps
    assert chosen["largest-houseexpo"][-1] == houseexpo[-1], "the largest home is in both samples"
    seen = set(houseexpo) | set(chosen["largest-houseexpo"]) | set(chosen["paper-kth"])
    for name in ("heldout-houseexpo", "heldout-kth"):
        assert len(chosen[name]) == len(set(chosen[name])) > 0 and not seen & set(chosen[name]), name


def test_selection_rules_on_measured_maps():
    """What each rule keeps and chooses, on maps measured by hand: a home must be 95 % reachable and large
    enough for 256 robots to start on a third of it; a floor must be 95 % reachable, 25-70 m across and not
    flagged by OSU."""
    from space_ti.scenes.selection import (Measured, evenly_ranked, houseexpo_candidates, kth_candidates,
                                           largest, left_out, min_home_m2)

    floor = min_home_m2()
    ok = Measured("houseexpo/ok.yaml", 20, 20, 2 * floor, 1.95 * floor)
    leaky = Measured("houseexpo/leaky.yaml", 20, 20, 2 * floor, 1.8 * floor)
    small = Measured("houseexpo/small.yaml", 5, 5, 0.9 * floor, 0.9 * floor)
    assert houseexpo_candidates([ok, leaky, small]) == [ok]

    wide = Measured("kth/osu_gazebo_worlds/wide.world", 71, 10, 500, 500)
    flagged = Measured("kth/osu_gazebo_worlds/50037764_PLAN2.world", 40, 10, 300, 300)
    floor_ok = Measured("kth/osu_gazebo_worlds/fine.world", 10, 30, 250, 240)
    short = Measured("kth/osu_gazebo_worlds/short.world", 24, 10, 200, 200)
    assert kth_candidates([wide, flagged, floor_ok, short]) == [floor_ok]

    homes = [Measured(f"houseexpo/{i}.yaml", 10, 10, a, a) for i, a in enumerate([300, 100, 500, 200, 400])]
    assert [m.reachable_m2 for m in largest(homes, 2)] == [400, 500]
    assert [m.reachable_m2 for m in evenly_ranked(homes, 3)] == [100, 300, 500]
    assert largest(homes, 0) == [] and evenly_ranked([], 3) == []
    assert [m.reachable_m2 for m in left_out(homes, largest(homes, 2), evenly_ranked(homes, 3))] == [200]


def test_ros_orientation_and_unknown(tmp_path):
    img = np.zeros((300, 300), np.uint8)
    img[10:150, 10:290] = 255            # top of the image: large y
    img[200:290, 10:100] = 255
    img[200:290, 100:290] = 205          # p = 0.196: not below free_thresh, so unknown -> obstacle
    y = write_ros(tmp_path, img, res=0.02)
    raw = readers.read_ros_yaml(y.name, y.read_bytes(), y, 0.1, 1.0)
    occ = raw.occ
    rows = np.nonzero((occ == 0).any(axis=1))[0]
    top_free = (occ[rows.max() - 2] == 0).sum()
    bottom_free = (occ[rows.min() + 2] == 0).sum()
    assert top_free > 2 * bottom_free
    assert raw.close_m == 0.0


def test_ros_negate_and_comments(tmp_path):
    img = np.full((200, 200), 255, np.uint8)
    img[10:190, 10:190] = 0
    cv2.imwrite(str(tmp_path / "n.pgm"), img)
    y = tmp_path / "n.yaml"
    y.write_text("# a map\nimage: 'n.pgm'  # comment\nresolution: 0.05\norigin: [1.0, 2.0, 0.0]\nnegate: 1\n"
                 "occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n")
    p = load_map(y)
    assert abs(p.width_m - 2 * p.cell - 9.0) < 0.25


@pytest.mark.parametrize("meta", [
    # A '#' inside quotes is part of the value, not a comment.
    "image: 'room #2.png'   # the scan of room 2\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n",
    # The whole document as one flow map, as some map savers write it.
    "{image: 'room #2.png', resolution: 0.05, origin: [0.0, 0.0, 0.0], negate: 0, free_thresh: 0.196}\n",
    # Block lists and YAML's other number forms.
    "image: \"room #2.png\"\nresolution: 5.0e-2\norigin:\n  - 0.0\n  - 0.0\n  - 0.0\nnegate: false\n",
])
def test_ros_yaml_syntax(tmp_path, meta):
    img = np.zeros((200, 200), np.uint8)
    img[10:190, 10:190] = 255
    cv2.imwrite(str(tmp_path / "room #2.png"), img)
    y = tmp_path / "m.yaml"
    y.write_text(meta)
    p = load_map(y)
    assert abs(p.width_m - 2 * p.cell - 9.0) < 0.25


def test_ros_outside_free_is_removed(tmp_path):
    img = np.full((400, 400), 254, np.uint8)
    cv2.rectangle(img, (100, 100), (300, 300), 0, 2)
    y = write_ros(tmp_path, img, res=0.05)
    p = load_map(y)
    assert abs(p.width_m - 10.0) < 0.5 and n_components(p.occ) == 1


@pytest.mark.parametrize("case, msg", [
    ("missing", "image 'nope.png' not found"),
    ("nofree", "image has no free cells"),
    ("badpgm", "cannot decode image"),
    ("noimage", "without 'image'"),
    ("badres", "'resolution'"),
    ("notkv", "not 'key: value'"),
    ("badyaml", "not valid YAML at line 3: expected ',' or ']'"),
])
def test_ros_broken(tmp_path, case, msg):
    y = tmp_path / "map.yaml"
    head = "resolution: 0.05\n"
    if case == "missing":
        y.write_text("image: nope.png\n" + head)
    elif case == "nofree":
        cv2.imwrite(str(tmp_path / "x.png"), np.zeros((20, 20), np.uint8))
        y.write_text("image: x.png\n" + head)
    elif case == "badpgm":
        (tmp_path / "x.pgm").write_bytes(b"P5\n20 zz\n255\n" + bytes(10))
        y.write_text("image: x.pgm\n" + head)
    elif case == "noimage":
        y.write_text(head)
    elif case == "badres":
        cv2.imwrite(str(tmp_path / "x.png"), np.full((20, 20), 255, np.uint8))
        y.write_text("image: x.png\nresolution: abc\n")
    elif case == "badyaml":
        y.write_text("image: x.png\nresolution: [0.05\n")
    else:
        y.write_text("image x.png\n")
    with pytest.raises(SpaceError, match=msg) as e:
        load_map(y)
    assert "\n" not in str(e.value)


# (id, W, H) free-space extents from SOURCES.md section 5.
HOMES = [("4244ce9026a4eb5e1dff61d805612849", 36.97, 10.08), ("c4513f5dfd084681ed2d0c24e85b9cf7", 33.17, 26.07),
         ("2b2708ca22bd10a1ed478e325fe4d817", 24.79, 12.19), ("1605d7514052573d77a7381044dbbf1d", 14.96, 5.48),
         ("a24e5d6b82e244357f688ca1a57b5806", 3.73, 2.69)]


@pytest.mark.parametrize("stem, w, h", HOMES)
def test_real_houseexpo_png(stem, w, h):
    p = load_map(real(f"houseexpo/{stem}.yaml"))
    assert abs(p.width_m - 2 * p.cell - w) < 0.03 * w + p.cell
    assert abs(p.height_m - 2 * p.cell - h) < 0.03 * h + p.cell
    assert n_components(p.occ) == 1
    # Any-obstacle downsampling keeps HouseExpo's real doorways open: no carving needed.
    assert p.doors_carved == 0
    d = describe(p)
    assert d["reachable_m2"] > 0.9 * d["free_m2"]


def test_real_mapex():
    p = load_map(real("kth/mapex_occupancy/50052748.yaml"), scale=0.5)
    assert abs(p.width_m - 42.9) < 0.03 * 42.9 and abs(p.height_m - 21.8) < 0.03 * 21.8
    assert n_components(p.occ) == 1
    assert 0.4 * p.width_m * p.height_m < (p.occ == 0).sum() * p.cell ** 2 < 0.9 * p.width_m * p.height_m


# ---------------------------------------------------------------- Gazebo world

def world_xml(walls, model_pose="0 0 0 0 0 0", frame=True) -> str:
    """walls: (x, y, yaw, length) in the model frame, OSU style (box offset by L/2 along the link x)."""
    if frame:
        xs = [w[0] for w in walls]
        ys = [w[1] for w in walls]
        x0, y0, x1, y1 = min(xs) - 1, min(ys) - 1, max(xs) + 5, max(ys) + 5
        walls = list(walls) + [(x0, y0, 0, x1 - x0), (x1, y0, 1.5707963, y1 - y0), (x1, y1, 3.1415926, x1 - x0),
                               (x0, y1, -1.5707963, y1 - y0)]
    links = "".join(
        f'<link name="Wall_{i}"><collision name="c"><geometry><box><size>{L} 0.1 2.5</size></box></geometry>'
        f'<pose frame="">{L / 2} 0 1.25 0 0 0</pose></collision><pose frame="">{x} {y} 0 0 0 {yaw}</pose></link>'
        for i, (x, y, yaw, L) in enumerate(walls))
    return (f'<sdf version="1.6"><world name="default"><model name="ground_plane"><link name="link"/></model>'
            f'<model name="f"><static>1</static>{links}<pose frame="">{model_pose}</pose></model></world></sdf>')


SQUARE = [(0, 0, 0, 4.0), (4, 0, 1.5707963, 4.0), (4, 4, 3.1415926, 4.0), (0, 4, -1.5707963, 4.0)]


def test_world_square_room(tmp_path):
    f = tmp_path / "w.world"
    f.write_text(world_xml(SQUARE, model_pose="-10 3 0 0 0 0.3"))
    p = load_map(f)
    free = (p.occ == 0).sum() * p.cell ** 2
    assert 13.0 < free < 16.0                       # the frame and its exterior are gone
    assert n_components(p.occ) == 1


def test_world_scale_and_door(tmp_path):
    # Bottom wall in two pieces with a 1.8 m gap, which at scale 0.5 is a 0.9 m door.
    walls = [(0, 0, 0, 3.0), (4.8, 0, 0, 3.2), (8, 0, 1.5707963, 8), (8, 8, 3.1415926, 8), (0, 8, -1.5707963, 8),
             (4, 0, 1.5707963, 3.0), (4, 4.8, 1.5707963, 3.2)]
    f = tmp_path / "d.world"
    f.write_text(world_xml(walls))
    p = load_map(f, scale=0.5)
    assert abs(p.width_m - 4.0) < 0.3 and abs(p.height_m - 4.0) < 0.3
    assert n_components(p.occ) == 1 and p.doors_carved == 0


@pytest.mark.parametrize("content, msg", [
    ('<sdf><world><model name="m"><link name="x"/></model></world></sdf>', "no wall boxes found"),
    ('<sdf><world><model', "malformed XML"),
    ('<sdf><model><link name="Wall_0"><collision><geometry><box><size>1 x 2</size></box></geometry></collision>'
     '</link></model></sdf>', "size"),
])
def test_world_broken(tmp_path, content, msg):
    f = tmp_path / "w.world"
    f.write_text(content)
    with pytest.raises(SpaceError, match=msg) as e:
        load_map(f)
    assert "w.world" in str(e.value)


def test_real_world_50010539():
    p = load_map(real("kth/osu_gazebo_worlds/50010539.world"), scale=0.5)
    assert abs(p.width_m - 62.8) < 0.03 * 62.8 and abs(p.height_m - 22.8) < 0.03 * 22.8
    assert n_components(p.occ) == 1
    free = (p.occ == 0).sum() * p.cell ** 2
    assert 0.5 * p.width_m * p.height_m < free < 0.95 * p.width_m * p.height_m


# ---------------------------------------------------------------- KTH XML

def kth_xml(portal="Portal") -> str:
    # Two 4 x 3 m rooms at 0.02 m/px (declared scale), joined by a 1 m portal in the shared wall.
    def seg(x1, y1, x2, y2, t="Wall"):
        return f'<linesegment x1="{x1}" y1="{y1}" x2="{x2}" y2="{y2}" type="{t}" target=""/>'
    a = [seg(0, 0, 200, 0), seg(200, 0, 200, 50), seg(200, 50, 200, 100, portal), seg(200, 100, 200, 150),
         seg(200, 150, 0, 150, "Window"), seg(0, 150, 0, 0)]
    b = [seg(200, 0, 400, 0), seg(400, 0, 400, 150), seg(400, 150, 200, 150), seg(200, 0, 200, 50),
         seg(200, 50, 200, 100, portal), seg(200, 100, 200, 150)]
    spaces = "".join(f'<space name="{n}" type="KONTOR"><contour><centroid x="0" y="0"/>'
                     f'<extent minx="0" miny="0" maxx="1" maxy="1"/>{"".join(s)}</contour></space>'
                     for n, s in (("A", a), ("B", b)))
    return (f'<floor BuildingName="B" FloorName="F"><Scale PixelDistance="50" RealDistance="1"/>{spaces}'
            f'<portal/></floor>')


def test_kth_xml_portal(tmp_path):
    f = tmp_path / "f.xml"
    f.write_text(kth_xml())
    p = load_map(f)
    assert abs(p.width_m - 8.0) < 0.4 and abs(p.height_m - 3.0) < 0.4
    assert n_components(p.occ) == 1 and p.doors_carved == 0
    assert 20.0 < (p.occ == 0).sum() * p.cell ** 2 < 24.0


def test_kth_xml_wall_instead_of_portal(tmp_path):
    f = tmp_path / "f.xml"
    f.write_text(kth_xml(portal="Wall"))
    p = load_map(f)
    assert p.doors_carved == 1 and n_components(p.occ) == 1


@pytest.mark.parametrize("content, msg", [
    ("<floor><space></floor>", "malformed XML"),
    ('<floor><space/></floor>', "without <Scale"),
    ('<floor><Scale PixelDistance="0" RealDistance="1"/></floor>', "metres per pixel"),
    ('<floor><Scale PixelDistance="1" RealDistance="1"/></floor>', "no Wall"),
    ('<floor><Scale PixelDistance="1" RealDistance="1"/><linesegment x1="a"/></floor>', "linesegment"),
])
def test_kth_xml_broken(tmp_path, content, msg):
    f = tmp_path / "k.xml"
    f.write_text(content)
    with pytest.raises(SpaceError, match=msg):
        load_map(f)


# ---------------------------------------------------------------- dispatch, options, hashing

def test_dispatch_and_options(tmp_path):
    f = tmp_path / "a.txt"
    f.write_text("x")
    with pytest.raises(SpaceError, match="unknown map format"):
        load_map(f)
    with pytest.raises(SpaceError, match="cannot read"):
        load_map(tmp_path / "missing.json")
    g = tmp_path / "sq.json"
    g.write_text(json.dumps({"verts": [[0, 0], [4, 0], [4, 3], [0, 3]]}))
    with pytest.raises(SpaceError, match="cell"):
        load_map(g, cell=0)
    a, b, c = load_map(g), load_map(g), load_map(g, scale=2.0)
    assert a.content_hash == b.content_hash != c.content_hash
    assert abs(c.width_m - 2 * c.cell - 8.0) < 0.25


# ---------------------------------------------------------------- procedural

def test_procedural_deterministic():
    a, b, c = procedural_map(seed=1), procedural_map(seed=1), procedural_map(seed=2)
    assert np.array_equal(a.occ, b.occ) and a.content_hash == b.content_hash
    assert not np.array_equal(a.occ, c.occ) and a.content_hash != c.content_hash
    assert a.name == "procedural-s1" and a.source.startswith("procedural:seed=1")
    assert abs(a.width_m - 24.0) < 0.5 and abs(a.height_m - 16.0) < 0.5


@pytest.mark.parametrize("seed", range(8))
def test_procedural_connected(seed):
    p = procedural_map(seed=seed, rooms=3 + seed)
    assert n_components(p.occ) == 1 and p.doors_carved == 0
    free = (p.occ == 0).sum() * p.cell ** 2
    assert 0.8 * p.width_m * p.height_m < free < 0.97 * p.width_m * p.height_m
    d = describe(p)
    assert d["reachable_m2"] > 0.95 * d["free_m2"]


def test_procedural_bad_params():
    with pytest.raises(SpaceError, match="rooms"):
        procedural_map(rooms=0)
    with pytest.raises(SpaceError, match="need at least"):
        procedural_map(rooms=30, width=10)


# ---------------------------------------------------------------- geometry

def test_cspace_exact():
    occ = np.zeros((21, 21), np.uint8)
    occ[10, 10] = 1
    cs = cspace_mask(occ, 0.1, 0.15)
    # Centre of (10, 12) is 0.15 m from the obstacle square's edge: exactly allowed.
    assert cs[10, 12] and not cs[10, 11]
    # Diagonal (11, 11): gap (0.05, 0.05) -> 0.071 m < 0.15.
    assert not cs[11, 11] and cs[12, 12]
    assert cs.sum() < (occ == 0).sum()


def test_start_reachable_place():
    p = procedural_map(seed=3)
    r = 0.085
    cs = cspace_mask(p.occ, p.cell, r)
    s = start_point(p.occ, cs)
    assert cs[s] and p.occ[s] == 0
    reach = reachable_mask(p.occ, p.cell, r, s)
    assert reach[s] and not (reach & (p.occ == 1)).any()
    pos = place_robots(p.occ, p.cell, r, 100, s, name=p.name)
    assert pos.shape == (100, 2)
    d = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
    assert d[np.triu_indices(100, 1)].min() >= 2 * r - 1e-9
    cx, cy = (pos[:, 0] / p.cell).astype(int), (pos[:, 1] / p.cell).astype(int)
    assert cs[cy, cx].all()
    # Every disk clears every obstacle square.
    oy, ox = np.nonzero(p.occ)
    for x, y in pos[:20]:
        gx = np.maximum(np.maximum(ox * p.cell - x, x - (ox + 1) * p.cell), 0)
        gy = np.maximum(np.maximum(oy * p.cell - y, y - (oy + 1) * p.cell), 0)
        assert np.hypot(gx, gy).min() >= r - 1e-9
    # The first robot sits on the start cell centre.
    assert np.allclose(pos[0], ((s[1] + 0.5) * p.cell, (s[0] + 0.5) * p.cell))
    assert np.array_equal(pos, place_robots(p.occ, p.cell, r, 100, s))


def _placed_by_full_order(occ, cell, radius, start, gap):
    """place_robots by its definition: every lattice point of the start's component that clears the walls,
    ordered by (BFS steps over the whole component, distance, y, x)."""
    from space_ti.maps.layout import geodesic_steps

    comp = cspace_mask(occ, cell, radius)
    _, labels = cv2.connectedComponents(comp.astype(np.uint8), connectivity=4)
    comp = labels == labels[start]
    steps = geodesic_steps(comp, start)
    s = 2 * radius + gap
    x0, y0 = (start[1] + 0.5) * cell, (start[0] + 0.5) * cell
    j, i = np.mgrid[-400:401, -400:401]
    px = (x0 + s * (i + 0.5 * (j % 2))).ravel()
    py = (y0 + s * j * np.sqrt(3) / 2).ravel()
    cx, cy = np.floor(px / cell).astype(int), np.floor(py / cell).astype(int)
    h, w = occ.shape
    ok = (cx >= 0) & (cx < w) & (cy >= 0) & (cy < h)
    px, py, cx, cy = px[ok], py[ok], cx[ok], cy[ok]
    ok = comp[cy, cx]
    px, py, cx, cy = px[ok], py[ok], cx[ok], cy[ok]
    ok = np.ones(len(px), bool)
    k = int(np.ceil(radius / cell)) + 1  # obstacle squares farther off cannot reach the disk
    for oy in range(-k, k + 1):
        for ox in range(-k, k + 1):
            wx, wy = np.clip(cx + ox, 0, w - 1), np.clip(cy + oy, 0, h - 1)
            gx = np.maximum(np.maximum(wx * cell - px, px - (wx + 1) * cell), 0)
            gy = np.maximum(np.maximum(wy * cell - py, py - (wy + 1) * cell), 0)
            ok &= ~((occ[wy, wx] == 1) & (np.hypot(gx, gy) < radius))
    px, py, cx, cy = px[ok], py[ok], cx[ok], cy[ok]
    order = np.lexsort((px, py, np.hypot(px - x0, py - y0), steps[cy, cx]))
    return np.stack([px[order], py[order]], axis=1)


@pytest.mark.parametrize("cell, gap", [(0.1, 0.05), (0.1, 0.2), (0.3, 0.0), (0.6, 0.0)])
def test_place_robots_is_the_full_order_cut_at_n(cell, gap):
    """The wave that stops once enough points are found picks what ordering every point would: also where a
    coarse cell holds several lattice points, and for every count up to all that fit."""
    p = procedural_map(seed=1, cell=cell)
    r = 0.085
    s = start_point(p.occ, cspace_mask(p.occ, p.cell, r))
    full = _placed_by_full_order(p.occ, p.cell, r, s, gap)
    for n in sorted({1, 2, 7, 16, 64, 256, len(full) // 2, len(full)}):
        assert np.array_equal(place_robots(p.occ, p.cell, r, n, s, gap=gap), full[:n]), n
    with pytest.raises(SpaceError, match=f"room for {len(full)}"):
        place_robots(p.occ, p.cell, r, len(full) + 1, s, gap=gap)


def test_place_robots_in_a_corridor_whose_lattice_points_mostly_touch_its_walls():
    """Every count up to all that fit, and one more: the last BFS levels may find too few clear points, and
    the wave then ends on a check already made."""
    occ = np.ones((7, 11), np.uint8)
    occ[3, 1:10] = 0
    occ[1:6, 5] = 0
    start, r, gap = (3, 5), 0.4, 0.05
    full = _placed_by_full_order(occ, 1.0, r, start, gap)
    assert 0 < len(full) < 40
    for n in range(1, len(full) + 1):
        assert np.array_equal(place_robots(occ, 1.0, r, n, start, gap=gap), full[:n]), n
    for n in range(len(full) + 1, 3 * len(full)):
        with pytest.raises(SpaceError, match=f"room for {len(full)}$"):
            place_robots(occ, 1.0, r, n, start, gap=gap)


def test_place_robots_too_many(tmp_path):
    f = tmp_path / "small.json"
    f.write_text(json.dumps({"verts": [[0, 0], [1, 0], [1, 1], [0, 1]]}))
    p = load_map(f)
    cs = cspace_mask(p.occ, p.cell, 0.085)
    s = start_point(p.occ, cs)
    with pytest.raises(SpaceError, match=r"500 robots do not fit in the start area of small: room for \d+"):
        place_robots(p.occ, p.cell, 0.085, 500, s, name=p.name)
    with pytest.raises(SpaceError):
        place_robots(p.occ, p.cell, 0.085, 0, s)


def test_describe_and_render(tmp_path):
    p = procedural_map()
    d = describe(p)
    assert d["cells"] == [p.occ.shape[1], p.occ.shape[0]]
    assert 0 < d["reachable_m2"] <= d["free_m2"] < p.width_m * p.height_m
    out = tmp_path / "m.png"
    render_map_image(p, out, scale_px=2)
    img = cv2.imread(str(out))
    assert img.shape[:2] == (p.occ.shape[0] * 2, p.occ.shape[1] * 2)
    assert list(tmp_path.iterdir()) == [out]


# ---------------------------------------------------------------- fuzz

@pytest.mark.parametrize("suffix", [".json", ".world", ".yaml", ".xml"])
def test_fuzz_any_bytes(tmp_path, suffix):
    target = tmp_path / f"f{suffix}"
    prefixes = {".json": [b"", b'{"verts": ['], ".world": [b"", b"<sdf><model>"], ".yaml": [b"", b"image: f.yaml\n"],
                ".xml": [b"", b'<floor><Scale PixelDistance="1" RealDistance="1"/>']}[suffix]

    @settings(max_examples=60, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(st.sampled_from(prefixes), st.binary(max_size=300))
    def run(prefix, data):
        target.write_bytes(prefix + data)
        try:
            load_map(target)
        except SpaceError as e:
            assert "\n" not in str(e)

    run()


def test_maps_info_prints_only_the_description_and_needs_no_taichi(cli_probe):
    proc = subprocess.run([*cli_probe, "maps", "info", "--procedural", "2"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == "name: procedural-s2", "the description comes first: no Taichi banner"
    assert lines[-1] == "probe: taichi absent", "describing a map does not import Taichi"


def test_equally_open_cells_give_the_start_to_the_smallest_index_despite_last_bit_noise(monkeypatch):
    """Once Taichi has started, OpenCV's distance transform can differ in the last bit between two equally
    open cells; the start must not move across the map with it."""
    import space_ti.maps.layout as layout_mod

    occ = np.ones((5, 9), np.uint8)
    occ[1:4, 1:8] = 0
    cspace = occ == 0
    real = layout_mod.cv2.distanceTransform

    def noisy(*args, **kwargs):
        dt = real(*args, **kwargs)
        dt[2, 6] = np.nextafter(dt[2, 2], np.float32(np.inf))  # the later cell a last bit more open
        return dt

    monkeypatch.setattr(layout_mod.cv2, "distanceTransform", noisy)
    assert layout_mod.start_point(occ, cspace) == (2, 2)


def _two_equal_rooms(open_side: str) -> np.ndarray:
    """Two 10 x 10 cell rooms side by side, joined by a door one cell wide, each as open as the other; the
    one on `open_side` also opens fully onto a hall three cells deep below it."""
    occ = np.ones((17, 25), np.uint8)
    occ[1:11, 1:11] = 0
    occ[1:11, 14:24] = 0
    occ[5, 11:14] = 0
    cols = slice(1, 11) if open_side == "left" else slice(14, 24)
    occ[11:16, cols] = 0
    occ[13:16, 1:24] = 0
    return occ


def test_of_places_equally_open_the_start_takes_the_one_with_the_most_room_around_it():
    """A floorplan's equal rooms tie for the greatest clearance; which one the swarm starts in decides how
    it leaves (a room with one narrow door jams). The start goes to the room that opens onto the hall,
    whichever side it is on, and with nothing to choose between them to the smallest (iy, ix)."""
    for side in ("left", "right"):
        occ = _two_equal_rooms(side)
        cspace = occ == 0
        dt = cv2.distanceTransform(cspace.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        left, right = dt[1:11, 1:11].max(), dt[1:11, 14:24].max()
        assert left == right == dt.max(), "the two rooms are equally open"
        iy, ix = start_point(occ, cspace)
        assert iy <= 10 and (ix <= 10 if side == "left" else ix >= 14), (side, iy, ix)
    occ = np.ones((12, 25), np.uint8)
    occ[1:11, 1:11] = 0
    occ[1:11, 14:24] = 0
    assert start_point(occ, occ == 0) == (5, 5)
