"""A picture of a simulation's current state: walls dark, explored free space white, unexplored grey,
robots as red disks. The full renderer (overlays, scale bar, trajectories) builds on the same layers."""

from __future__ import annotations

import cv2
import numpy as np

from space_ti.io import atomic_path


def state_image(sim, env: int = 0, px_per_cell: int = 4) -> np.ndarray:
    occ = sim.scene.plan.occ
    known = sim.known_map(env)
    img = np.full(occ.shape + (3,), 170, np.uint8)
    img[known == 1] = 255
    img[occ == 1] = 40
    img = cv2.resize(img, None, fx=px_per_cell, fy=px_per_cell, interpolation=cv2.INTER_NEAREST)
    scale = px_per_cell / sim.scene.plan.cell
    r = max(1, int(round(sim.config.robot_radius * scale)))
    for x, y in sim.positions(env):
        cv2.circle(img, (int(x * scale), int(y * scale)), r, (40, 40, 220), -1, cv2.LINE_AA)
    return img[::-1]


def save_snapshot(sim, path, env: int = 0) -> None:
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), state_image(sim, env)):
            raise OSError(f"could not encode {path}")
