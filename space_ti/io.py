"""Result files are written atomically: to a temporary file beside the target, then renamed, so a crash
or a bad input never leaves a half-written result."""

from __future__ import annotations

import csv
import json
import math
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


def check_output(path: str | Path, suffixes: tuple[str, ...], what: str) -> Path:
    """Fail before any work if `path` cannot be written or its writer does not make files of its suffix."""
    path = check_writable(path)
    if path.suffix.lower() not in suffixes:
        listed = ", ".join(suffixes[:-1]) + " or " + suffixes[-1] if len(suffixes) > 1 else suffixes[0]
        raise SpaceError(f"{path}: {what} are written as {listed}")
    return path


def check_image_output(path: str | Path) -> Path:
    """An output that OpenCV writes: its suffix picks the format, so it must be one OpenCV can encode."""
    import cv2

    path = check_writable(path)
    if not cv2.haveImageWriter(str(path)):
        raise SpaceError(f"{path}: OpenCV cannot write images of suffix {path.suffix or '(none)'!r} "
                         "(use .png, .jpg, .bmp, .tif or .webp)")
    return path


def _umask() -> int:
    # The only way to read the umask is to set it; nothing else in this process creates files meanwhile.
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path with the same suffix; on success it replaces `path`, on error it is removed."""
    path = check_writable(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix or ".tmp", dir=path.parent)
    os.close(fd)
    try:
        # mkstemp makes the file private (0600); a result file gets the mode any new file of the user gets.
        os.chmod(tmp, 0o666 & ~_umask())
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def json_safe(x):
    """NaN and infinity become null, so the JSON parses in strict readers (jq, browsers) too."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    return x


def write_json(path: str | Path, data) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "w") as fh:
            json.dump(json_safe(data), fh, indent=1, allow_nan=False)
            fh.flush()
            os.fsync(fh.fileno())


def write_csv(path: str | Path, rows) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            csv.writer(fh).writerows(rows)


def save_figure(fig, *paths: str | Path, dpi: int = 150) -> None:
    """A matplotlib figure to each path (its suffix picks the format), then closed."""
    import matplotlib.pyplot as plt

    try:
        for path in paths:
            with atomic_path(path) as tmp:
                fig.savefig(tmp, dpi=dpi)
    finally:
        plt.close(fig)
