"""The README's first two commands are what CI runs, and its examples leave nothing for git to track."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def first_commands() -> list[str]:
    block = re.search(r"```bash\n(.*?)```", README, re.S).group(1)
    return [line.split("#")[0].strip() for line in block.strip().splitlines()]


def test_readme_opens_with_install_and_run_then_the_test_command_ci_runs():
    install, tests = first_commands()
    assert install.startswith('pip install -e ".[test,cluster,calib]"'), \
        "the tests' extras, Dask, Optuna and SALib included, are installed"
    ci = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()
          if line.strip() and not line.lstrip().startswith("#")]
    assert ci[-1] == tests, "CI's last step is the README's test command"
    assert any('pip install -q -e ".[test,cluster,calib]"' in line for line in ci)
    assert any("apt-get install" in line and "xvfb" in line for line in ci), "CI installs the live test's X server"


def test_example_outputs_of_the_readme_are_ignored_by_git():
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    commands = "\n".join(re.findall(r"```bash\n(.*?)```", README, re.S))
    outputs = re.findall(r"(?:-o|--out|--snapshot|--record|--screenshot|--json|--db)\s+([^\s\]]+)", commands)
    assert {"run.json", "end.png", "kth.png"} <= set(outputs)
    res = subprocess.run(["git", "check-ignore", "--no-index", *outputs], cwd=ROOT, capture_output=True, text=True)
    ignored = set(res.stdout.split())
    assert not set(outputs) - ignored, f"would land untracked in the repository: {sorted(set(outputs) - ignored)}"
