"""Offscreen renderers (numpy + OpenCV): one image composer shared by snapshots, figures, video and the
live window."""

from space_ti.render.frame import Picture, compose, render
from space_ti.render.snapshot import save_snapshot, write_image

__all__ = ["Picture", "compose", "render", "save_snapshot", "write_image"]
