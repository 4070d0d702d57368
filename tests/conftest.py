"""Shared pytest set-up: the `slow` marker, for runs of minutes that a quick check skips, and a way to run
the CLI in its own process and learn whether it imported or started Taichi."""

import sys

import pytest
from hypothesis import HealthCheck, settings

# Tests assert behaviour, not speed: Hypothesis's per-example deadline and its too-slow check measure
# wall-clock time, which a machine half as fast (or shared) would exceed.
settings.register_profile("any-machine", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("any-machine")

# Runs `space-ti ARGS...` like the console script; at exit it adds a line to stdout saying how far
# Taichi got, which the banner no longer tells (stdout is kept for the command's own output).
PROBE = """
import atexit, sys

def report():
    runtime = sys.modules.get("space_ti.runtime")
    started = runtime is not None and runtime.threads() is not None
    imported = "taichi" in sys.modules
    print("probe: taichi " + ("started" if started else "imported" if imported else "absent"), flush=True)

atexit.register(report)
sys.argv[0] = "space-ti"
from space_ti.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.fixture(scope="session")
def cli_probe() -> list[str]:
    """The command line that runs `space-ti` with the Taichi probe; append the arguments."""
    return [sys.executable, "-c", PROBE]


def pytest_addoption(parser):
    parser.addoption("--slow", action="store_true", help="also run tests marked slow (minutes each)")


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: a run of minutes (long simulations, every method on every floor); "
                                       "skipped unless --slow")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--slow"):
        return
    skip = pytest.mark.skip(reason="slow: run with --slow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
