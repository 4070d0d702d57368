"""Result files are written atomically: to a temporary file beside the target, then renamed, so a crash
or a bad input never leaves a half-written result."""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

from space_ti.errors import SpaceError


def check_writable(path: str | Path) -> Path:
    """Fail before any work if `path` cannot be written (missing folder, no permission, a directory)."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise SpaceError(f"{path}: is a directory, not a file")
    if not parent.is_dir():
        raise SpaceError(f"{path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise SpaceError(f"{path}: folder {parent} is not writable")
    return path


@contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path with the same suffix; on success it replaces `path`, on error it is removed."""
    path = check_writable(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix or ".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json(path: str | Path, data) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "w") as fh:
            json.dump(data, fh, indent=1, allow_nan=True)
            fh.flush()
            os.fsync(fh.fileno())
