"""`space-ti methods`: the registry, with each method's description and parameters."""

from space_ti.config import SimConfig


def register(sub) -> None:
    p = sub.add_parser("methods", help="list the exploration methods")
    p.set_defaults(func=main)


def main(args) -> int:
    from space_ti.methods import REGISTRY

    defaults = SimConfig()
    for name, cls in REGISTRY.items():
        params = ", ".join(f"{k}={getattr(defaults, k):g}" for k in cls.parameters) or "-"
        print(f"{name:9s} {cls.description}\n{'':9s} parameters: {params}")
    return 0
