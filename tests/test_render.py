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
    twice = d.copy()
    add_paths(twice, line, cell, ppc)
    base = np.full((h, w, 3), 255, np.uint8)
    once_img, twice_img = F.ink(base, d), F.ink(base, twice)
    r, c = 50, 50
    assert twice_img[r, c].sum() < once_img[r, c].sum() < base[r, c].sum(), "overlaps darken"
    still = np.zeros((h, w), np.float32)
    add_paths(still, np.full((50, 1, 2), 5.0), cell, ppc)
    assert still.sum() == 0, "standing still leaves no ink"


def test_overlay_colours_the_explored_space_and_draws_a_legend():
    occ, known = small_world()
    values = np.zeros(occ.shape, np.float32)
    values[2:8, 2:8] = 5.0
    img = compose(Picture(occ, 0.1, known=known, overlay="phi_e", overlay_values=values, scale_bar=False), 20)
    patch = img[(20 - 5) * 20 - 10, 5 * 20 + 10]
    assert not close(patch, F.FREE, 20), "a high value is coloured"
    assert close(img[(20 - 9) * 20 - 10, 12 * 20 + 10], F.FREE), "zero pheromone leaves white"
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


def test_runs_capture_the_map_growing_and_the_whole_path(runs):
    for run in runs:
        assert run.poses.shape == (101, ROBOTS, 2)
        explored = [int((k == 1).sum()) for k in run.known]
        assert explored[0] < explored[1] < explored[2]
        assert run.coverage[0] < run.coverage[2]


def test_rows_run_in_worker_processes_give_the_same_figure(plan, runs, tmp_path):
    from space_ti.render.trajectories import panel_images, run_methods, save_grid

    parallel = run_methods(plan, ["frontier", "space"], ROBOTS, [20, 60, 100], 1, CONFIG, progress=False,
                           workers=2)
    for a, b in zip(runs, parallel):
        assert a.method == b.method and a.coverage == b.coverage
        assert np.array_equal(a.poses, b.poses) and all(np.array_equal(x, y) for x, y in zip(a.known, b.known))
    ppc = 200 / plan.occ.shape[1]
    images = []
    for name, rows in (("serial", runs), ("parallel", parallel)):
        save_grid(panel_images(rows, plan, ppc, CONFIG.robot_radius), ["Frontier", "SPACE"],
                  ["t = 20", "t = 60", "t = 100"], tmp_path / f"{name}.png", ppc / plan.cell)
        images.append(cv2.imread(str(tmp_path / f"{name}.png")))
    assert images[0].shape == images[1].shape and np.array_equal(images[0], images[1])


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
    head = out.read_bytes()[:200]
    if suffix == ".pdf":
        assert head.startswith(b"%PDF")
        return
    if suffix == ".svg":
        assert b"<svg" in out.read_bytes()[:2000] and b"SPACE" in out.read_bytes()
        return
    img = cv2.cvtColor(cv2.imread(str(out)), cv2.COLOR_BGR2RGB)
    assert img.shape[:2] == (lay.height_px, lay.width_px)
    for r, row in enumerate(lay.boxes):
        for c, (x, y, w, h) in enumerate(row):
            crop = img[y:y + h, x:x + w].astype(int)
            # The panel sits there at native resolution (its 1-px frame line aside).
            assert np.abs(crop[2:-2, 2:-2] - panels[r][c][2:-2, 2:-2]).mean() < 2.0
    # The later instant has more ink (bluish paths), the panels differ between methods.
    def inked(p):
        p = p.astype(int)
        return int(((p[..., 2] - p[..., 0]) > 25).sum())

    assert inked(panels[0][2]) > inked(panels[0][0]) > 0
    assert np.abs(panels[0][2].astype(int) - panels[1][2]).mean() > 0.1


def test_video_decodes_with_the_expected_frames(plan, tmp_path):
    import imageio.v2 as imageio

    from space_ti.render.video import frame_ticks, write_run_video

    assert frame_ticks(45, 10) == [0, 10, 20, 30, 40, 45]
    out = tmp_path / "run.mp4"
    info = write_run_video(plan, ["frontier", "space"], ROBOTS, 1, CONFIG, out, fps=10, every=10, ticks=45,
                           overlay="D_f", panel_width=301, progress=False)
    assert info["frames"] == 6 and info["ticks"] == 45
    reader = imageio.get_reader(out)
    frames = [f for f in reader]
    reader.close()
    assert len(frames) == 6
    h, w = info["size"]
    assert frames[0].shape == (h, w, 3) and h % 2 == 0 and w % 2 == 0
    assert w >= 2 * 301, "two panels side by side"
    assert np.abs(frames[-1].astype(int) - frames[0]).mean() > 0.5, "the run moves"
    gif = tmp_path / "run.gif"
    info = write_run_video(plan, ["space"], ROBOTS, 1, CONFIG, gif, fps=10, every=20, ticks=45,
                           panel_width=200, progress=False)
    reader = imageio.get_reader(gif)
    assert len([f for f in reader]) == info["frames"] == 4
    reader.close()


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
    assert code == 2 and "increasing" in err
    code, _, err = cli(capsys, "figure", "fig3", "--maps-dir", str(tmp_path / "none"), "-o", str(tmp_path / "f.png"))
    assert code == 2 and "not found" in err
    code, _, err = cli(capsys, "live", "--script", "x:w_e=1", "--frames", "1")
    assert code == 2 and "FRAME:NAME=VALUE" in err
    code, _, err = cli(capsys, "live", "--script", "3:w_t=1", "--frames", "1")
    assert code == 2 and "not a slider" in err
    assert list(tmp_path.iterdir()) == []


def test_preset_runs_what_exists_and_checks_what_is_named(plan, tmp_path, capsys):
    from space_ti.commands.figure import preset_methods, presets
    from space_ti.config import read_toml

    assert {"fig3", "fig4"} <= set(presets())
    kept, missing = preset_methods(["frontier", "nosuch", "space"])
    assert kept == ["frontier", "space"] and missing == ["nosuch"]
    # A maps folder holding the procedural building under fig4's map name (same shape: kernels reused).
    rel = read_toml(presets()["fig4"])["figure"]["map"]
    target = tmp_path / "maps" / rel
    target.parent.mkdir(parents=True)
    cv2.imwrite(str(target.with_suffix(".png")), np.where(plan.occ[::-1] == 1, 0, 255).astype(np.uint8))
    target.write_text(f"image: {target.with_suffix('.png').name}\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\n"
                      "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    out = tmp_path / "fig4.png"
    code, stdout, err = cli(capsys, "figure", "fig4", "--maps-dir", str(tmp_path / "maps"), "--methods",
                            "frontier,space", "--robots", str(ROBOTS), "--set", "max_time=40", "--ticks", "10,20",
                            "--panel-width", "160", "-o", str(out))
    assert code == 0, err
    assert "2 x 2 panels" in stdout and cv2.imread(str(out)) is not None
