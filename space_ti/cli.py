"""`space-ti` command line. Each subcommand lives in `space_ti.commands.<name>` with a `register` function.

User errors (SpaceError) print one line and exit 2; Ctrl-C exits 130; anything else is a bug and keeps
its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# Stdout is the command's own output (`space-ti maps info F | ...`): Taichi's banner, printed when it is
# first imported, stays out of it unless the user asks for it.
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")

from space_ti.errors import SpaceError  # noqa: E402

COMMANDS = ["run", "maps", "methods", "params", "sweep", "report", "reproduce", "sensitivity",
            "calibrate", "claims_map", "point_config", "figure", "video", "live", "bench"]


class Parser(argparse.ArgumentParser):
    """A usage mistake is bad input like any other: one line and status 2, not argparse's usage block.
    Subcommand parsers inherit this class."""

    def error(self, message: str):
        self.exit(2, f"space-ti: error: {message} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    from space_ti import __version__

    parser = Parser(prog="space-ti", description="Swarm exploration of floorplans with SPACE.")
    parser.add_argument("--version", action="version", version=f"space-ti {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        importlib.import_module(f"space_ti.commands.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except SpaceError as exc:
        print(f"space-ti: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("space-ti: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
