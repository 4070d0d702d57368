"""`space-ti methods`: the registry, with each method's description, parameters and readings."""

from space_ti.config import SimConfig


def register(sub) -> None:
    p = sub.add_parser("methods", help="list the exploration methods")
    p.set_defaults(func=main)


def _shown(value) -> str:
    return value if isinstance(value, str) else f"{value:g}"


def main(args) -> int:
    from space_ti.methods import REGISTRY, readings

    defaults = SimConfig()
    for name, cls in REGISTRY.items():
        params = ", ".join(f"{k}={_shown(getattr(defaults, k))}" for k in cls.parameters) or "-"
        print(f"{name:9s} {cls.description}\n{'':9s} parameters: {params}")
        if readings(name):
            print(f"{'':9s} readings: {', '.join(f'{name}+{r}' for r in readings(name))}")
    return 0
