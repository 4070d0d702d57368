"""The live window under a virtual X server: scripted slider and keys, then a screenshot of map and robots."""

import shutil
import subprocess

import cv2
import numpy as np
import pytest

from space_ti import SimConfig

ROBOTS = 32  # with max_time=40 the shape other tests compile, so the kernels are reused


@pytest.fixture(scope="module")
def display():
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb): the live window needs an X server")
    proc = subprocess.Popen(["Xvfb", "-displayfd", "1", "-screen", "0", "1600x1200x24", "-nolisten", "tcp"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        number = proc.stdout.readline().strip()
        if not number:
            pytest.skip("Xvfb did not start")
        yield f":{number}"
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_live_window_runs_a_script_and_shows_map_and_robots(display, tmp_path, monkeypatch, capsys):
    from space_ti.cli import main
    from space_ti.render import frame as F
    from space_ti.render.live import PANEL
    from space_ti.scenes import make_plan

    monkeypatch.setenv("DISPLAY", display)
    shot = tmp_path / "live.png"
    width = 480
    code = main(["live", "--procedural", "1", "--robots", str(ROBOTS), "--set", "max_time=40", "--width", str(width),
                 "--ticks-per-frame", "2", "--frames", "12", "--script", "3:w_e=0.8", "--script", "4:press=o",
                 "--script", "8:press=space", "--screenshot", str(shot)])
    out = capsys.readouterr().out
    assert code == 0
    assert "w_e=0.8 " in out, "the slider set w_e in the running simulation"
    assert f"w_rho={SimConfig().w_rho:.6g} " in out, "and left the others alone"
    assert "overlay phi_e" in out, "o switched to the next overlay"
    assert "tick 16," in out, "space paused it after 8 frames of 2 ticks"

    img = cv2.cvtColor(cv2.imread(str(shot)), cv2.COLOR_BGR2RGB)
    plan = make_plan()
    ppc = F.fit_scale(plan.occ.shape, width, 720)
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
