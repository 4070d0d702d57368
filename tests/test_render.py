"""The renderer draws what the state says, the trajectory grid has its panels, the video decodes."""

import cv2
import numpy as np
import pytest

from space_ti import SimConfig
from space_ti.errors import SpaceError
from space_ti.render import frame as F
from space_ti.render.frame import Picture, compose
from space_ti.render.trails import add_paths

ROBOTS = 32
CONFIG = SimConfig(max_time=40.0)  # the shape test_simulation also uses: compiled kernels are shared


def close(px, rgb, tol=12):
    return np.all(np.abs(np.asarray(px, int) - np.asarray(rgb, int)) <= tol, axis=-1)


# --------------------------------------------------------------------------------------------- pure drawing
def small_world():
    occ = np.zeros((20, 30), np.uint8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 1
    occ[15, 5:12] = 1  # a wall high up (large y), left
    occ[2:11, 17:26] = 1  # a solid block
    known = np.zeros_like(occ, np.int8)
    known[1:10, 1:15] = 1  # explored: bottom-left
    return occ, known


def test_walls_explored_unexplored_and_a_robot_where_they_are():
    occ, known = small_world()
    ppc, cell = 8, 0.1
    img = compose(Picture(occ, cell, known=known, positions=np.array([[1.05, 0.55]]), headings=np.array([0.0]),
                          robot_radius=0.2, scale_bar=False), ppc)
    assert img.shape == (20 * ppc, 30 * ppc, 3)

    def at(ix, iy):  # centre pixel of cell (ix, iy), y up
        return img[(20 - iy) * ppc - ppc // 2, ix * ppc + ppc // 2]

    assert close(at(8, 15), F.WALL).all(), "the high wall is drawn near the top of the image"
    assert close(at(0, 10), F.WALL).all(), "the outer wall too"
    assert close(at(8, 4), F.FREE).all() and not close(at(8, 14), F.WALL).all()
    assert close(at(5, 5), F.FREE).all(), "explored free space is white"
    assert close(at(27, 5), F.UNKNOWN).all(), "unexplored space is grey"
    assert close(at(21, 6), F.SOLID).all() and close(at(18, 5), F.WALL).all(), "a block is outlined, not filled"
    assert close(at(20, 15), F.UNKNOWN).all()
    # The robot at (1.05 m, 0.55 m) is a red disk of 0.2 m there, with a white heading mark pointing +x.
    cx, cy = int(1.05 / cell * ppc), int(20 * ppc - 0.55 / cell * ppc)
    assert close(img[cy, cx - 8], F.ROBOT, 30).all()
    assert close(img[cy + 8, cx], F.ROBOT, 30).all()
    assert close(img[cy, cx + 8], F.HEADING, 60).all(), "heading mark along +x"
    assert not close(img[cy, cx + 24], F.ROBOT, 60).all(), "the disk ends at its radius"
    red = close(img, F.ROBOT, 40)
    assert red.sum() < np.pi * (0.2 / cell * ppc) ** 2 * 1.2


def test_scale_bar_is_a_round_length_at_the_map_scale():
    assert F.nice_length(7.3) == 5 and F.nice_length(0.31) == pytest.approx(0.2) and F.nice_length(19) == 10
    img = np.full((200, 600, 3), 255, np.uint8)
    L = F.draw_scale_bar(img, px_per_m=20.0)
    assert L == 5  # 20 % of 600 px is 6 m at 20 px/m
    dark = close(img, F.TEXT, 30)
    rows = np.flatnonzero(dark.sum(axis=1) >= 90)
    assert rows.size, "a bar is drawn"
    assert dark[rows[-1]].sum() == pytest.approx(100, abs=2), "5 m at 20 px/m is 100 px"


def test_paths_are_ink_that_adds_up_where_they_overlap():
    h, w, ppc, cell = 100, 100, 1.0, 0.1
    line = np.stack([np.linspace(1, 9, 400), np.full(400, 5.0)], axis=1)[:, None, :]  # (T, 1, 2) metres
    d = np.zeros((h, w), np.float32)
    add_paths(d, line, cell, ppc)
    assert d.sum() == pytest.approx(80, rel=0.02), "path length in pixels"
    assert np.count_nonzero(d.sum(axis=1) > 1) <= 2, "a thin line"
    assert np.count_nonzero(d.sum(axis=0) > 0.5) == pytest.approx(80, abs=2), "from 1 m to 9 m, nowhere else"
    still = np.zeros((h, w), np.float32)
    add_paths(still, np.full((50, 1, 2), 5.0), cell, ppc)
    assert still.sum() == 0, "standing still leaves no ink"


def test_ink_darkens_monotonically_with_path_length_towards_the_ink_colour():
    h, w, cell, ppc = 40, 120, 0.1, 1.0
    base = np.full((h, w, 3), 255, np.uint8)
    shades = []
    for passes in range(7):  # the same 10 m line driven back and forth `passes` times
        d = np.zeros((h, w), np.float32)
        for k in range(passes):
            xs = np.linspace(1, 11, 300) if k % 2 == 0 else np.linspace(11, 1, 300)
            add_paths(d, np.stack([xs, np.full(300, 2.05)], axis=1)[:, None, :], cell, ppc)
        assert d.sum() == pytest.approx(100 * passes, rel=0.02)
        shades.append(F.ink(base, d, per_pass=0.4)[19, 60].astype(int))  # y = 2.05 m is pixel row 19's centre
    assert all((a >= b).all() and (a > b).any() for a, b in zip(shades, shades[1:])), shades
    # 1 - 0.6^n of the way from white to the ink colour, for a line through the middle of a pixel row.
    want = 255 - (1 - 0.6 ** 6) * (255 - np.asarray(F.INK))
    assert np.abs(shades[-1] - want).max() <= 6


def test_overlay_colours_the_explored_space_and_draws_a_legend():
    occ, known = small_world()
    values = np.zeros(occ.shape, np.float32)
    values[2:8, 2:8] = 5.0
    values[5, 27] = 5.0  # unexplored: no colour there
    img = compose(Picture(occ, 0.1, known=known, overlay="phi_e", overlay_values=values, scale_bar=False), 20)

    def at(ix, iy):
        return img[(20 - iy) * 20 - 10, ix * 20 + 10].astype(int)

    def colormap(name, t):
        rgb = cv2.applyColorMap(np.array([[int(t * 255)]], np.uint8), F.OVERLAYS[name].colormap)
        return cv2.cvtColor(rgb, cv2.COLOR_BGR2RGB)[0, 0].astype(int)

    # The top value (the 99th percentile of the explored cells) is the colour map's end at 85 % opacity.
    want = 0.15 * np.asarray(F.FREE) + 0.85 * colormap("phi_e", 1.0)
    assert np.abs(at(5, 5) - want).max() <= 1
    assert np.array_equal(at(12, 9), F.FREE), "zero pheromone leaves white"
    assert np.array_equal(at(27, 5), F.UNKNOWN), "unexplored cells are not coloured"
    # Distances are opaque at 70 %, scaled to their maximum, and 0 is the colour map's start.
    dist = np.full(occ.shape, np.nan, np.float32)
    dist[known == 1] = 2.0
    dist[5, 5] = 4.0
    img = compose(Picture(occ, 0.1, known=known, overlay="D_f", overlay_values=dist, scale_bar=False), 20)
    assert np.abs(at(5, 5) - (0.3 * np.asarray(F.FREE) + 0.7 * colormap("D_f", 1.0))).max() <= 1
    assert np.abs(at(3, 3) - (0.3 * np.asarray(F.FREE) + 0.7 * colormap("D_f", 0.5))).max() <= 1
    # The legend: a vertical bar from the colour map's end at the top to its start, top right.
    right = img[:, img.shape[1] * 3 // 4:].astype(int)
    top = np.all(np.abs(right - colormap("D_f", 0.98)) <= 4, axis=-1)
    low = np.all(np.abs(right - colormap("D_f", 0.02)) <= 4, axis=-1)
    assert top.any() and low.any(), "both ends of the colour map are in the legend"
    assert np.nonzero(top)[0].max() < np.nonzero(low)[0].min(), "the high end above the low end"
    assert np.nonzero(low)[0].max() < img.shape[0] // 2, "in the top half"
    with pytest.raises(SpaceError, match="unknown overlay"):
        F.check_overlay("heat")


# --------------------------------------------------------------------------------------------- with a simulation
@pytest.fixture(scope="module")
def plan():
    from space_ti.scenes import make_plan

    return make_plan()


@pytest.fixture(scope="module")
def runs(plan):
    from space_ti.render.trajectories import run_methods

    return run_methods(plan, ["frontier", "space"], ROBOTS, [20, 60, 100], 1, CONFIG, progress=False)


def test_snapshot_shows_the_robots_where_the_simulation_has_them(plan, tmp_path):
    from space_ti.render import save_snapshot
    from space_ti.scenes import Scene
    from space_ti.simulation import Simulation

    sim = Simulation(Scene(plan, "space", ROBOTS), CONFIG, seed=1)
    try:
        sim.step(30)
        save_snapshot(sim, tmp_path / "s.png")
        img = cv2.cvtColor(cv2.imread(str(tmp_path / "s.png")), cv2.COLOR_BGR2RGB)
        H = plan.occ.shape[0] * 4
        for x, y in sim.positions():
            px, py = int(x / plan.cell * 4), int(H - y / plan.cell * 4)
            assert close(img[py - 2:py + 3, px - 2:px + 3], F.ROBOT, 40).any(), "a red disk at each robot"
        far = cv2.dilate(close(img, F.ROBOT, 40).astype(np.uint8), np.ones((3, 3), np.uint8))
        assert far.sum() < ROBOTS * 80, "and red nowhere else"
        walls = F.wall_cells(plan.occ)[::-1].astype(np.uint8)
        walls = cv2.resize(walls, (img.shape[1], img.shape[0]), interpolation=cv2.INTER_NEAREST) == 1
        assert walls.any() and close(img[walls], F.WALL, 40).mean() > 0.9, "walls where the map has walls"
        plain = F.render(sim, px_per_cell=2)
        for name in F.overlay_names():
            shown = F.render(sim, px_per_cell=2, overlay=name)
            assert shown.shape == plain.shape and np.abs(shown.astype(int) - plain).mean() > 0.5, name
    finally:
        sim.close()


def test_a_pheromone_overlay_of_a_method_that_lays_none_says_so(plan):
    from space_ti.scenes import Scene
    from space_ti.simulation import Simulation

    sim = Simulation(Scene(plan, "frontier", ROBOTS), CONFIG, seed=1)
    try:
        sim.step(30)
        for name in ("phi_e", "rho"):
            p = F.picture_of(sim, 0, name)
            assert p.overlay_values is None and f"{F.OVERLAYS[name].label}: frontier lays none" in p.lines
        assert F.picture_of(sim, 0, "D_f").overlay_values is not None, "frontier keeps D_f"
    finally:
        sim.close()


def test_runs_capture_the_map_growing_and_the_whole_path(plan, runs):
    from space_ti.scenes import Scene
    from space_ti.simulation import Simulation

    for run in runs:
        assert run.poses.shape == (101, ROBOTS, 2)
        sim = Simulation(Scene(plan, run.method, ROBOTS), CONFIG, seed=1, stop_at_target=False)
        try:
            for t in (1, 60):
                sim.step(t - sim.ticks_done)
                assert np.array_equal(run.poses[t], sim.positions()), "the recorded poses are the run's"
        finally:
            sim.close()
        explored = [int((k == 1).sum()) for k in run.known]
        assert explored[0] < explored[1] < explored[2]
        assert run.coverage[0] < run.coverage[2]


def test_rows_run_in_worker_processes_give_the_same_figure(plan, runs, tmp_path):
    from space_ti.render.trajectories import panel_images, path_densities, run_methods, save_grid

    ppc = 200 / plan.occ.shape[1]
    inked: dict = {}  # the figure command inks each row as it arrives, while the other rows run
    parallel = run_methods(plan, ["frontier", "space"], ROBOTS, [20, 60, 100], 1, CONFIG, progress=False,
                           workers=2, arrived=lambda k, run: inked.setdefault(k, path_densities(run, plan, ppc)))
    assert sorted(inked) == [0, 1]
    for a, b in zip(runs, parallel):
        assert a.method == b.method and a.coverage == b.coverage
        assert np.array_equal(a.poses, b.poses) and all(np.array_equal(x, y) for x, y in zip(a.known, b.known))
    images = []
    for name, rows, densities in (("serial", runs, None), ("parallel", parallel, [inked[0], inked[1]])):
        save_grid(panel_images(rows, plan, ppc, CONFIG.robot_radius, densities), ["Frontier", "SPACE"],
                  ["t = 20", "t = 60", "t = 100"], tmp_path / f"{name}.png", ppc / plan.cell)
        images.append(cv2.imread(str(tmp_path / f"{name}.png")))
    assert images[0].shape == images[1].shape and np.array_equal(images[0], images[1])


def test_rows_that_keep_more_fields_start_first_and_ties_keep_their_order():
    from space_ti.config import SimConfig
    from space_ti.render.trajectories import start_order

    methods = ["frontier", "mmpf", "alloc", "lane", "space", "random"]
    assert start_order(methods, SimConfig()) == [3, 4, 1, 2, 0, 5]
    assert start_order(["lane+density", "space", "frontier"], SimConfig()) == [1, 0, 2], "lane on MMPF's terms"


@pytest.mark.parametrize("suffix", [".png", ".pdf", ".svg"])
def test_grid_figure_has_rows_by_columns_equal_panels(plan, runs, tmp_path, suffix):
    from space_ti.render.trajectories import panel_images, save_grid

    ppc = 300 / plan.occ.shape[1]
    panels = panel_images(runs, plan, ppc, CONFIG.robot_radius)
    assert [len(r) for r in panels] == [3, 3]
    out = tmp_path / f"grid{suffix}"
    lay = save_grid(panels, ["Frontier", "SPACE"], ["t = 20", "t = 60", "t = 100"], out, ppc / plan.cell, 7.0)
    boxes = [b for row in lay.boxes for b in row]
    assert len(boxes) == 6 and len({b[2:] for b in boxes}) == 1
    assert boxes[0][2:] == (panels[0][0].shape[1], panels[0][0].shape[0])
    data = out.read_bytes()
    size_pt = (7.0 * 72, lay.height_px / lay.dpi * 72)
    if suffix == ".pdf":
        import re

        assert data.startswith(b"%PDF")
        box = [float(v) for v in re.search(rb"/MediaBox \[ *([\d. ]+)\]", data).group(1).split()]
        assert box[2:] == pytest.approx(size_pt, abs=0.5), "7 in wide, as tall as the layout"
        assert data.count(b"/Subtype /Image") == 6, "one raster image per panel"
        return
    if suffix == ".svg":
        import base64
        import xml.etree.ElementTree as ET

        root = ET.fromstring(data)
        assert root.tag.endswith("svg")
        assert [float(root.get(k).removesuffix("pt")) for k in ("width", "height")] == pytest.approx(size_pt, abs=0.5)
        images = [e for e in root.iter() if e.tag.endswith("image")]
        assert len(images) == 6, "one raster image per panel"
        href = next(v for k, v in images[0].attrib.items() if k.endswith("href"))
        png = cv2.imdecode(np.frombuffer(base64.b64decode(href.split(",", 1)[1]), np.uint8), cv2.IMREAD_COLOR)
        assert np.array_equal(cv2.cvtColor(png, cv2.COLOR_BGR2RGB), panels[0][0]), "embedded at native resolution"
        return
    img = cv2.cvtColor(cv2.imread(str(out)), cv2.COLOR_BGR2RGB)
    assert img.shape[:2] == (lay.height_px, lay.width_px)
    for r, row in enumerate(lay.boxes):
        for c, (x, y, w, h) in enumerate(row):
            crop = img[y:y + h, x:x + w].astype(int)
            # The panel sits there at native resolution (its 1-px frame line aside).
            assert np.abs(crop[2:-2, 2:-2] - panels[r][c][2:-2, 2:-2]).max() <= 1
    # The later instant has more ink (bluish paths), the panels differ between methods.
    def inked(p):
        p = p.astype(int)
        return int(((p[..., 2] - p[..., 0]) > 25).sum())

    assert inked(panels[0][2]) > inked(panels[0][0]) > 0
    assert np.abs(panels[0][2].astype(int) - panels[1][2]).mean() > 0.1


def test_video_decodes_with_the_expected_frames(plan, tmp_path):
    import imageio.v2 as imageio

    from space_ti.render.video import SEPARATOR, write_run_video

    out = tmp_path / "run.mp4"
    info = write_run_video(plan, ["frontier", "space"], ROBOTS, 1, CONFIG, out, fps=10, every=10, ticks=45,
                           overlay="D_f", panel_width=301, progress=False)
    assert info["frames"] == 6 and info["ticks"] == 45  # ticks 0, 10, 20, 30, 40 and the last, 45
    reader = imageio.get_reader(out)
    frames = [f for f in reader]
    reader.close()
    assert len(frames) == 6
    panel_h = round(plan.occ.shape[0] * 301 / plan.occ.shape[1])
    width = 2 * 301 + SEPARATOR  # two panels and the gap
    want = (panel_h + panel_h % 2, width + width % 2)  # padded to even sides for H.264
    assert info["size"] == want and all(f.shape == want + (3,) for f in frames)
    gap = frames[0][:, 301:301 + SEPARATOR].astype(int)
    assert np.abs(gap - 255).max() <= 16, "a white gap between the panels"
    assert np.abs(frames[-1].astype(int) - frames[0]).mean() > 0.5, "the run moves"
    gif = tmp_path / "run.gif"
    info = write_run_video(plan, ["space"], ROBOTS, 1, CONFIG, gif, fps=10, every=20, ticks=45,
                           panel_width=200, progress=False)
    reader = imageio.get_reader(gif)
    assert len([f for f in reader]) == info["frames"] == 4
    reader.close()


def test_video_progress_ends_at_its_last_tick_when_the_runs_cover_early(plan, tmp_path, capsys):
    from space_ti.render.video import write_run_video

    early = CONFIG.replace(coverage_target=0.1)
    info = write_run_video(plan, ["space"], ROBOTS, 1, early, tmp_path / "early.gif", every=10, panel_width=200)
    assert 0 < info["ticks"] < early.max_ticks, "the run reached its target before max_time"
    last = capsys.readouterr().err.split("\r")[-1]
    assert "100%" in last and f"{info['ticks']}/{info['ticks']}" in last, last


def test_video_writer_failing_to_close_leaves_no_video(tmp_path):
    from space_ti.render.video import VideoWriter

    out = tmp_path / "v.gif"

    with pytest.raises(OSError, match="disk full"):
        with VideoWriter(out, fps=10) as w:
            w.add(np.zeros((8, 8, 3), np.uint8))
            real_close = w._w.close

            def broken_close():
                w._w.close = real_close  # fails once; the writer's own clean-up may close it later
                raise OSError("disk full while finishing the file")

            w._w.close = broken_close
    assert list(tmp_path.iterdir()) == [], "neither the truncated video nor its temporary"


def test_side_by_side_video_from_worker_processes_has_the_same_frames(plan, tmp_path):
    import imageio.v2 as imageio

    from space_ti.render.video import write_run_video

    videos = []
    for workers in (1, 2):
        out = tmp_path / f"w{workers}.gif"
        info = write_run_video(plan, ["frontier", "space"], ROBOTS, 1, CONFIG, out, fps=10, every=15, ticks=45,
                               overlay="rho", panel_width=200, progress=False, workers=workers)
        reader = imageio.get_reader(out)
        videos.append((info, [f for f in reader]))
        reader.close()
    (a, fa), (b, fb) = videos
    assert a == b and len(fa) == len(fb) == 4
    assert all(np.array_equal(x, y) for x, y in zip(fa, fb))


# --------------------------------------------------------------------------------------------- CLI
def cli(capsys, *argv):
    """The CLI in this process, so its simulations reuse the kernels compiled above."""
    from space_ti.cli import main

    try:
        code = main(list(argv))
    except SystemExit as e:  # argparse
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err


def test_bad_input_is_one_line_and_leaves_no_file(tmp_path, capsys):
    out = tmp_path / "v.avi"
    code, _, err = cli(capsys, "video", "--robots", "4", "-o", str(out))
    assert code == 2 and err.startswith("space-ti: error:") and err.count("\n") == 1
    code, _, err = cli(capsys, "figure", "trajectories", "--methods", "frontier,nosuch", "--robots", "4",
                       "--ticks", "10", "-o", str(tmp_path / "f.png"))
    assert code == 2 and "unknown method 'nosuch'" in err and err.count("\n") == 1
    code, _, err = cli(capsys, "figure", "trajectories", "--ticks", "30,10", "-o", str(tmp_path / "f.png"))
    assert (code, err) == (2, "space-ti: error: ticks 30,10: need increasing positive tick numbers\n")
    code, _, err = cli(capsys, "figure", "fig3", "--maps-dir", str(tmp_path / "none"), "-o", str(tmp_path / "f.png"))
    assert (code, err) == (2, f"space-ti: error: map data folder {tmp_path / 'none'} not found "
                              "(give --maps-dir or set SPACE_TI_MAPS)\n")
    code, _, err = cli(capsys, "live", "--script", "x:w_e=1", "--frames", "1")
    assert (code, err) == (2, "space-ti: error: --script 'x:w_e=1': expected FRAME:NAME=VALUE or FRAME:press=KEY\n")
    code, _, err = cli(capsys, "live", "--script", "3:w_t=1", "--frames", "1")
    assert code == 2 and err.startswith("space-ti: error: --script '3:w_t=1': 'w_t' is not a slider (one of w_f, ")
    assert list(tmp_path.iterdir()) == []


def test_preset_runs_what_exists_and_checks_what_is_named(plan, tmp_path, capsys):
    from space_ti.commands.figure import preset_methods
    from space_ti.config import read_toml
    from space_ti.presets import presets

    assert {"fig3", "fig4"} == set(presets("figure"))
    kept, missing = preset_methods(["frontier", "nosuch", "lane+space", "space"])
    assert kept == ["frontier", "lane+space", "space"] and missing == ["nosuch"]
    # A maps folder holding the procedural building under fig4's map name (same shape: kernels reused).
    rel = read_toml(presets("figure")["fig4"])["figure"]["map"]
    target = tmp_path / "maps" / rel
    target.parent.mkdir(parents=True)
    cv2.imwrite(str(target.with_suffix(".png")), np.where(plan.occ[::-1] == 1, 0, 255).astype(np.uint8))
    target.write_text(f"image: {target.with_suffix('.png').name}\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\n"
                      "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    out = tmp_path / "fig4.png"
    code, stdout, err = cli(capsys, "figure", "fig4", "--maps-dir", str(tmp_path / "maps"), "--methods",
                            "frontier,space", "--robots", str(ROBOTS), "--set", "max_time=40", "--ticks", "10,20",
                            "--panel-width", "160", "--workers", "1", "-o", str(out))
    assert code == 0, err
    from space_ti.render.trajectories import grid_layout
    from space_ti.scenes import make_plan

    occ = make_plan(target).occ
    lay = grid_layout(2, 2, 160, round(occ.shape[0] * 160 / occ.shape[1]), 3.5)
    img = cv2.cvtColor(cv2.imread(str(out)), cv2.COLOR_BGR2RGB)
    assert img.shape == (lay.height_px, lay.width_px, 3), "2 x 2 panels of 160 px across, the preset's 3.5 in"
    walls = F.wall_cells(occ)[::-1].astype(np.uint8)
    for x, y, w, h in [b for row in lay.boxes for b in row]:
        want = cv2.resize(walls, (w, h), interpolation=cv2.INTER_NEAREST) == 1
        assert close(img[y:y + h, x:x + w][want], F.WALL, 60).mean() > 0.7, "each panel shows the map's walls"
