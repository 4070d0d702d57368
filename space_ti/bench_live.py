"""The bench's live-window figures: frames per second of `LiveApp` with a fixed script, under Xvfb.

Each swarm size runs in its own interpreter (`python -m space_ti.bench_live SPEC`), on a virtual X server
this module starts, with the window's defaults: the swarm at its own pace, up to 4 ticks a frame. The
script switches overlays and moves a slider, so the frames include what a user sees change. Frames per
second count from the first frame on, after the kernels are compiled.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

SIZES = (256, 4096)
TARGETS = {256: 30.0, 4096: 20.0}  # frames per second the live window must keep up under Xvfb


def script(frames: int) -> list[str]:
    """A slider move and the three overlays in turn, spread over the run, then back to no overlay."""
    step = frames // 5
    return [f"{step}:press=o", f"{2 * step}:w_e=0.8", f"{2 * step}:press=o", f"{3 * step}:press=o",
            f"{4 * step}:press=o"]


def measure(spec: dict) -> dict:
    """One LiveApp run of `spec` (map, robots, frames), in this process, on $DISPLAY."""
    from space_ti.bench import MAPS, MAPS_DIR, SETTING
    from space_ti.config import SimConfig
    from space_ti.methods import method_names
    from space_ti.render.live import LiveApp, parse_script, slider_specs
    from space_ti.scenes import make_plan

    rel, scale = MAPS[spec["map"]]
    config = SimConfig(**SETTING)
    plan = make_plan(MAPS_DIR / rel, map_scale=scale, config=config)
    actions = parse_script(script(spec["frames"]), [s[0] for s in slider_specs(config)])
    app = LiveApp(plan, method_names(), "space", spec["robots"], 1, config)
    info = app.run(frames=spec["frames"], script=actions)
    return {k: info[k] for k in ("frames", "fps", "ticks_per_second", "tick")}


def start_xvfb():
    """A virtual X server on a free display, and its display name."""
    proc = subprocess.Popen(["Xvfb", "-displayfd", "1", "-screen", "0", "1600x1200x24", "-nolisten", "tcp"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    number = proc.stdout.readline().strip()
    if not number:
        proc.terminate()
        proc.wait()
        return None, None
    return proc, f":{number}"


def live_fps(quick: bool, map_name: str) -> list[dict]:
    """Frames per second of the live window at each of SIZES on `map_name`; an entry says `error` when
    there is no X server to run it on."""
    frames = 90 if quick else 300
    if shutil.which("Xvfb") is None:
        return [{"robots": n, "error": "Xvfb is not installed (apt-get install xvfb)"} for n in SIZES]
    server, display = start_xvfb()
    if server is None:
        return [{"robots": n, "error": "Xvfb did not start"} for n in SIZES]
    out = []
    try:
        for n in SIZES:
            spec = dict(map=map_name, robots=n, frames=frames)
            proc = subprocess.run([sys.executable, "-m", "space_ti.bench_live", json.dumps(spec)],
                                  capture_output=True, text=True, env={**os.environ, "DISPLAY": display})
            r = {"robots": n, "map": map_name}
            if proc.returncode != 0:
                r["error"] = (proc.stderr.strip().splitlines() or ["no output"])[-1]
            else:
                r.update(json.loads(proc.stdout.strip().splitlines()[-1]))
            out.append(r)
    finally:
        server.terminate()
        server.wait()
    return out


def fmt(r: dict) -> str:
    head = f"{r.get('map', '')} N={r['robots']:5d}"
    if "error" in r:
        return f"{head}  {r['error']}"
    return (f"{head}  {r['fps']:5.1f} frames per second, the swarm at {r['ticks_per_second']:5.0f} ticks per "
            f"second ({r['frames']} frames, to tick {r['tick']})")


def targets(live: list[dict]) -> list[dict]:
    out = []
    for n, want in TARGETS.items():
        r = next((r for r in live if r["robots"] == n and "error" not in r), None)
        out.append(dict(name=f"live window under Xvfb, N={n}: >= {want:g} frames per second",
                        value=f"{r['fps']:.1f}" if r else "n/a", met=(r["fps"] >= want) if r else None))
    return out


if __name__ == "__main__":
    print(json.dumps(measure(json.loads(sys.argv[1]))))
