"""The live window under a virtual X server: scripted slider and keys, then a screenshot of map and robots."""

import shutil

import cv2
import numpy as np
import pytest

from space_ti import SimConfig

ROBOTS = 32  # with max_time=40 the shape other tests compile, so the kernels are reused


@pytest.fixture(scope="module")
def display():
    from space_ti.bench_live import start_xvfb

    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb): the live window needs an X server")
    server, name = start_xvfb()
    if server is None:
        pytest.skip("Xvfb did not start")
    try:
        yield name
    finally:
        server.terminate()
        server.wait(timeout=10)


def test_live_window_runs_a_script_and_shows_map_and_robots(display, tmp_path, monkeypatch, capsys):
    from space_ti.cli import main
    from space_ti.render import frame as F
    from space_ti.render.live import PANEL
    from space_ti.scenes import make_plan

    monkeypatch.setenv("DISPLAY", display)
    shot = tmp_path / "live.png"
    width = 480
    code = main(["live", "--procedural", "1", "--robots", str(ROBOTS), "--set", "max_time=40", "--width", str(width),
                 "--ticks-per-frame", "2", "--lockstep", "--frames", "12", "--script", "3:w_e=0.8", "--script", "4:press=o",
                 "--script", "8:press=space", "--screenshot", str(shot)])
    out = capsys.readouterr().out
    assert code == 0
    assert "w_e=0.8 " in out, "the slider set w_e in the running simulation"
    assert f"w_rho={SimConfig().w_rho:.6g} " in out, "and left the others alone"
    assert "overlay phi_e" in out, "o switched to the next overlay"
    assert "tick 16," in out, "space paused it after 8 frames of 2 ticks"

    img = cv2.cvtColor(cv2.imread(str(shot)), cv2.COLOR_BGR2RGB)
    plan = make_plan()
    ppc = F.block_fit(plan.occ.shape, width, 720)
    mw, mh = int(round(plan.occ.shape[1] * ppc)), int(round(plan.occ.shape[0] * ppc))
    assert img.shape[1] == mw + PANEL and img.shape[0] >= mh
    area = img[:mh, :mw].astype(int)
    walls = cv2.resize(F.wall_cells(plan.occ)[::-1].astype(np.uint8), (mw, mh), interpolation=cv2.INTER_NEAREST) == 1
    dark = np.all(np.abs(area - F.WALL) < 40, axis=-1)
    assert dark[walls].mean() > 0.8, "the map's walls are in the window"
    assert dark[~walls].mean() < 0.1
    red = (area[..., 0] > 150) & (area[..., 1] < 110) & (area[..., 2] < 110)
    n, _ = cv2.connectedComponents(red.astype(np.uint8))
    assert n - 1 >= ROBOTS // 2, "the robots are drawn"


def test_live_without_a_display_is_a_one_line_error(monkeypatch, capsys):
    from space_ti.cli import main

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["live", "--robots", str(ROBOTS), "--set", "max_time=40", "--frames", "1"]) == 2
    assert "no display" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------------ no window
@pytest.fixture
def app():
    from space_ti.methods import method_names
    from space_ti.render.live import LiveApp
    from space_ti.scenes import make_plan

    # A crowd, so that the contact rate is put to a test (up to 256 robots share the kernels of 32).
    app = LiveApp(make_plan(), method_names(), "space", 256, 1, SimConfig(max_time=40), width=320,
                  ticks_per_frame=2)
    app._new_sim()
    yield app
    app.sim.close()


def expected_map_area(app):
    """What `render` draws for the app's simulation now, with the app's text lines."""
    from space_ti.render.frame import render

    m = app.sim.metrics(0)
    rate = "-" if m["contact_rate"] != m["contact_rate"] else f"{m['contact_rate']:.3f}"
    lines = (app.method + ("  (paused)" if app.paused else ""), f"coverage {m['coverage']:.1%}   contact rate {rate}")
    return render(app.sim, 0, app.ppc, overlay=app.overlay, lines=lines)


def assert_frame_is_the_renderers(app):
    want = expected_map_area(app)
    got = app.window_image()[: want.shape[0], : want.shape[1]]
    assert np.array_equal(got, want), f"{np.count_nonzero(np.any(got != want, axis=-1))} pixels differ"


def test_kept_map_layer_draws_what_a_fresh_render_draws_through_reset_method_overlay_and_map(app):
    from space_ti.scenes import make_plan

    app.sim.step(60)
    assert_frame_is_the_renderers(app)
    layer = app.layer
    app.sim.step(30)
    assert_frame_is_the_renderers(app)
    assert app.layer is layer, "the layer is kept while the run explores"
    app._press("reset", None)
    assert_frame_is_the_renderers(app)
    app.sim.step(70)
    app._press("method", None)
    assert app.method != "space"
    assert_frame_is_the_renderers(app)
    app.sim.step(40)
    for _ in app.overlays:
        app._press("overlay", None)
        assert_frame_is_the_renderers(app)
    app.plan = make_plan(procedural=2)
    app._new_sim()
    assert_frame_is_the_renderers(app)


def test_panel_contact_rate_follows_the_run_without_its_curves(app):
    assert app.contact_rate() != app.contact_rate(), "no rate in the start-up window"
    for ticks in (45, 1, 30, 7, 100):
        app.sim.step(ticks)
        assert app.contact_rate() == pytest.approx(app.sim.metrics(0)["contact_rate"], rel=1e-12, nan_ok=True)
    assert app.sim.metrics(0)["contacts"] > 0, "the swarm touched, so the rate was put to a test"


def test_a_slider_follows_the_left_button_from_press_to_release(app):
    from types import SimpleNamespace

    from space_ti.render.live import PANEL, WIDGET_H

    frame = app.window_image()
    size, map_width = (frame.shape[1], frame.shape[0]), frame.shape[1] - PANEL
    k = [s[0] for s in app.specs].index("w_e")
    _, lo, hi, _ = app.specs[k]
    a, b = app._bar_span(map_width)

    def event(kind, x, y):
        return SimpleNamespace(type=kind, key="LMB" if kind != "move" else "Motion",
                               pos=(x / size[0], 1 - y / size[1]))

    app._mouse(event("press", a + 0.5 * (b - a), k * WIDGET_H + 20), size, map_width, "press", "release")
    assert app.values["w_e"] == pytest.approx(lo + 0.5 * (hi - lo))
    app._mouse(event("move", b + 50, (k + 3) * WIDGET_H), size, map_width, "press", "release")
    assert app.values["w_e"] == pytest.approx(hi), "dragging past the end holds the maximum, on the same slider"
    assert app.values["w_n"] == app.sim.config.w_n
    app._mouse(event("release", a, k * WIDGET_H), size, map_width, "press", "release")
    app._mouse(event("move", a, k * WIDGET_H + 20), size, map_width, "press", "release")
    assert app.values["w_e"] == pytest.approx(hi), "released, it no longer follows"
    app._sync_sliders()
    assert app.sim.config.w_e == pytest.approx(hi)


@pytest.mark.parametrize("ppc", [4.0, 1.5, 4 / 3, 0.75, 0.5, 1.37])
def test_map_layer_painted_in_as_cells_become_known_is_the_whole_map_redrawn(ppc):
    from space_ti.render.frame import map_layer
    from space_ti.render.live import MapLayer
    from space_ti.scenes import make_plan

    plan = make_plan()
    layer = MapLayer(plan, ppc)
    known = np.zeros(plan.occ.shape, np.int8)
    rng = np.random.default_rng(3)
    H, W = known.shape
    for y, x, r in [(H // 2, W // 3, 9), (3, W - 4, 5), (H - 2, 1, 4), (H - 1, W - 1, 7), (0, 0, 2)]:
        known[max(0, y - r): y + r + 1, max(0, x - r): x + r + 1] = 1
        known[rng.random(known.shape) < 0.002] = 1
        assert layer.update(known)
        assert np.array_equal(layer.image, map_layer(plan.occ, known, ppc))
    assert not layer.update(np.zeros_like(known)), "a map that lost cells needs a new layer"


def test_bench_measures_the_window_through_its_script(display, monkeypatch):
    from space_ti import bench, bench_live

    rel, _ = bench.MAPS["kth-50010539"]
    if not (bench.MAPS_DIR / rel).is_file():
        pytest.skip(f"the bench's map {rel} is not in {bench.MAPS_DIR}")
    monkeypatch.setenv("DISPLAY", display)
    r = bench_live.measure(dict(map="kth-50010539", robots=ROBOTS, frames=10))
    assert r["frames"] == 10 and r["fps"] > 0
    assert 10 <= r["tick"] <= 40 and r["ticks_per_second"] > 0, "one to four ticks a frame"
    met = bench_live.targets([{"robots": 256, **r, "fps": 30.0}, {"robots": 4096, **r, "fps": 19.9}])
    assert [t["met"] for t in met] == [True, False]


def test_bench_without_xvfb_says_so_for_each_size(monkeypatch):
    from space_ti import bench_live

    monkeypatch.setattr(bench_live.shutil, "which", lambda name: None)
    out = bench_live.live_fps(True, "kth-50010539")
    assert out == [{"robots": n, "error": "Xvfb is not installed (apt-get install xvfb)"} for n in bench_live.SIZES]
    assert [t["met"] for t in bench_live.targets(out)] == [None, None]
