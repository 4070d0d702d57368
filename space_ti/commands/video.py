"""`space-ti video`: a headless MP4 or GIF of a run, or of several methods side by side."""

from __future__ import annotations

import time

from space_ti.commands.common import add_config_args, add_map_args, config_from, plan_from, positive_int
from space_ti.config import parse_list


def register(sub) -> None:
    from space_ti.render.frame import overlay_names

    p = sub.add_parser("video", help="write an MP4 or GIF of a run (no display needed)")
    add_map_args(p)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--method", default="space", help="the method to film (default space)")
    g.add_argument("--methods", metavar="A,B,..", help="several methods side by side, same seed, same ticks")
    p.add_argument("--robots", type=positive_int, default=128, help="swarm size N (default 128)")
    p.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    p.add_argument("--ticks", type=positive_int, help="film exactly this many ticks (default: until the coverage target)")
    p.add_argument("--every", type=positive_int, default=10, metavar="K", help="one frame every K ticks (default 10)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second (default 30)")
    p.add_argument("--overlay", choices=["none"] + overlay_names(), default="none", help="colour-map a field over the map")
    p.add_argument("--width", type=positive_int, default=960, metavar="PX", help="width of each panel in pixels (default 960)")
    p.add_argument("--workers", type=positive_int, default=None, metavar="K",
                   help="with --methods: panels simulated at once, each in its own process (default: one per core)")
    add_config_args(p)
    p.add_argument("-o", "--out", required=True, metavar="run.mp4", help=".mp4 (H.264) or .gif")
    p.set_defaults(func=main)


def main(args) -> int:
    from space_ti.render.video import check_video_path, write_run_video
    from space_ti.sweep.runner import default_workers

    check_video_path(args.out)
    config = config_from(args)
    plan = plan_from(args, config)
    methods = parse_list(args.methods, "--methods", kind="method names") if args.methods else [args.method]
    t0 = time.perf_counter()
    info = write_run_video(plan, methods, args.robots, args.seed, config, args.out, fps=args.fps,
                           every=args.every, ticks=args.ticks, overlay=args.overlay, panel_width=args.width,
                           threads=args.threads, workers=args.workers or default_workers())
    h, w = info["size"]
    print(f"wrote {args.out}: {info['frames']} frames of {w} x {h} px, {info['ticks']} ticks, "
          f"{time.perf_counter() - t0:.1f} s")
    return 0
