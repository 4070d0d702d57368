"""`space-ti live`: a window that runs a simulation as it draws it, with sliders on the hot parameters.

Keys: space pause, r reset, m next method, o next overlay, s screenshot, q quit. `--frames`, `--script`
and `--screenshot` drive it without a user and exit on their own (tests, demos under xvfb-run).
"""

from __future__ import annotations

from space_ti.commands.common import add_config_args, add_map_args, config_from, plan_from, positive_int


def register(sub) -> None:
    from space_ti.render.frame import overlay_names

    p = sub.add_parser("live", help="watch a run in a window, with parameter sliders")
    add_map_args(p)
    p.add_argument("--method", default="space", help="the method to start with (m cycles through all)")
    p.add_argument("--robots", type=positive_int, default=64, help="swarm size N (default 64)")
    p.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    p.add_argument("--overlay", choices=["none"] + overlay_names(), default="none", help="field shown at start (o cycles)")
    p.add_argument("--width", type=positive_int, default=960, metavar="PX",
                   help="map area width in pixels, at most: a cell is k/m pixels for small whole k, m (default 960)")
    p.add_argument("--ticks-per-frame", type=positive_int, default=4, metavar="K",
                   help="ticks between frames, at most (default 4): fewer when the next frame is due")
    p.add_argument("--lockstep", action="store_true",
                   help="exactly K ticks between frames, however long they take, so a script replays the same run")
    add_config_args(p)
    p.add_argument("--frames", type=positive_int, help="exit after this many frames")
    p.add_argument("--script", action="append", default=[], metavar="FRAME:NAME=VALUE",
                   help="at FRAME set a slider (w_e=0.8) or press a key (press=o); repeatable")
    p.add_argument("--screenshot", metavar="shot.png", help="where s saves the window (and the last frame, with --frames)")
    p.set_defaults(func=main)


def main(args) -> int:
    from space_ti.io import check_output
    from space_ti.methods import method_names
    from space_ti.render.frame import check_overlay
    from space_ti.render.live import LiveApp, parse_script, slider_specs

    if args.screenshot:
        check_output(args.screenshot, (".png",), "screenshots")
    config = config_from(args)
    script = parse_script(args.script, [s[0] for s in slider_specs(config)])
    plan = plan_from(args, config)
    app = LiveApp(plan, method_names(), args.method, args.robots, args.seed, config, width=args.width,
                  ticks_per_frame=args.ticks_per_frame, lockstep=args.lockstep, overlay=check_overlay(args.overlay),
                  threads=args.threads)
    info = app.run(frames=args.frames, script=script, screenshot=args.screenshot)
    params = " ".join(f"{k}={v:.6g}" for k, v in info["params"].items())
    print(f"live: {info['frames']} frames ({info['fps']:.1f} per second, {info['ticks_per_second']:.0f} ticks per second), tick {info['tick']}, method {info['method']}, overlay {info['overlay']}, "
          f"coverage {info['coverage']:.3f}, contact rate {info['contact_rate']:.3f}, {params}")
    return 0
