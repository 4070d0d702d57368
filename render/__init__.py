"""Offscreen renderers (numpy + OpenCV)."""

from space_ti.render.snapshot import save_snapshot

__all__ = ["save_snapshot"]
