"""`space-ti params`: every parameter with its default, unit and reason."""

from space_ti.config import describe, hot_names

HEADER = ("parameter", "default", "unit", "live", "meaning and why this default")


def register(sub) -> None:
    p = sub.add_parser("params", help="list every parameter with its default and unit")
    p.set_defaults(func=main)


def main(args) -> int:
    hot = set(hot_names())
    rows = [HEADER] + [(name, default if isinstance(default, str) else f"{default:g}", unit, "yes" if name in hot else "", doc)
                       for name, default, unit, doc in describe()]
    widths = [max(len(row[i]) for row in rows) for i in range(len(HEADER) - 1)]
    for row in rows:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths)) + "  " + row[-1])
    return 0
