"""`space-ti params`: every parameter with its default, unit and reason."""

from space_ti.config import describe, hot_names


def register(sub) -> None:
    p = sub.add_parser("params", help="list every parameter with its default and unit")
    p.set_defaults(func=main)


def main(args) -> int:
    hot = set(hot_names())
    for name, default, unit, doc in describe():
        print(f"{name:18s} {default:<8g} {unit:7s} {'live ' if name in hot else '     '}{doc}")
    return 0
