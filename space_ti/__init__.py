"""space-ti: a Taichi data-parallel simulator of swarm exploration with SPACE and its baselines."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("space-ti")
except PackageNotFoundError:  # running from a source tree without an install
    __version__ = "0.0.0+local"

from space_ti.config import SimConfig, load_config  # noqa: E402
from space_ti.errors import SpaceError  # noqa: E402

__all__ = ["SimConfig", "SpaceError", "load_config", "__version__", "Simulation", "Scene"]


def __getattr__(name):
    # Taichi is imported only when a simulation is made, so `space-ti --help` and map tools stay fast.
    if name == "Simulation":
        from space_ti.simulation import Simulation
        return Simulation
    if name == "Scene":
        from space_ti.scenes import Scene
        return Scene
    raise AttributeError(name)
