"""A plain NumPy implementation of the SPACE tick: the oracle the kernels are tested against, and the
baseline of the benchmark's speed ratio.

Written for clarity, one environment at a time: evaporation is eager (phi <- gamma (phi + d), eqs. 1-2),
line of sight walks the same visibility tree (`kernels.state.sensing_disk`) ring by ring for all robots at
once, and D_f is a level-by-level BFS. `PHASES` holds, by name, the counterpart of each phase of
`kernels.step.TICK`, and `tick` runs them in that table's order: on the same input integer results agree
exactly, float results to float32 rounding. Over many ticks the two runs drift apart (different summation
order), which is why the tests compare phases and single ticks, not whole runs.
Collisions are the one sequential phase: Gauss-Seidel in the kernel's visiting order, in plain Python.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from space_ti.anatomy import ALIGNED_COS, CROSSING, ENCOUNTERS, FOLLOWING, HEAD_ON, JAM, JAM_SPEED_FRACTION
from space_ti.kernels.physics import SETTLED
from space_ti.kernels.state import COLLISION_SWEEPS, FAR, FREE, OBSTACLE, OFF_GRAPH_FAR, PROX_RAYS, UNKNOWN
from space_ti.methods.bases import FIELDS

f32 = np.float32


@dataclass
class RefState:
    """One environment: the map (flat, row-major, y up), the shared grid and fields, and the robots."""

    occ: np.ndarray      # (H*W,) uint8, 1 = wall
    cspace: np.ndarray   # (H*W,) uint8, 1 = a robot centre fits
    reach: np.ndarray    # (H*W,) uint8, 1 = reachable free cell (counts for coverage)
    height: int
    width: int
    density_free: np.ndarray  # (Hd*Wd,) uint8, 1 = a density cell holding reachable free space
    density_height: int
    density_width: int
    density_cell: float
    disk: np.ndarray     # sensing_disk rows (dy, dx, pdy, pdx, parent, qdy, qdx, second parent)
    cell: float
    radius: float
    dt: float
    wheel_base: float
    prox: float
    clearance: float
    tol: float
    bucket: float
    bucket_cols: int
    field_period: int
    params: dict         # the hot parameters by name (kernels.state.P), with the method's effective weights
    known: np.ndarray    # (H*W,) int8
    phi: np.ndarray      # (H*W,) float32, explore pheromone at the current tick
    rho: np.ndarray      # (Hd*Wd,) float32, density at the current tick, on the coarser density grid
    dist: np.ndarray     # (H*W,) int32, D_f as last computed
    covered: int
    tick: int
    pos: np.ndarray      # (N, 2) float32
    theta: np.ndarray    # (N,) float32
    vel: np.ndarray      # (N, 2) float32
    guide: np.ndarray    # (N, 2) float32
    cmd: np.ndarray      # (N, 2) float32 (linear speed, angular rate)
    prev: np.ndarray     # (N, 2) float32, positions before this tick's drive
    keeps: tuple = ("D_f", "phi_e", "rho")  # the shared fields the method keeps (Method.keeps)
    visible: list = field(default_factory=list)   # per robot, its visible free cells at its last sensing
    measured: dict = field(default_factory=dict)  # the last `measure`

    @property
    def robots(self) -> int:
        return self.pos.shape[0]


def from_simulation(sim, env: int = 0) -> RefState:
    """A copy of one environment of a `Simulation`, with its scaled fields read at the current tick."""
    from space_ti.kernels import state as S
    from space_ti.kernels.pheromone import field_now

    st = sim.state
    c = st.consts.to_numpy()
    p = st.params.to_numpy()[env]
    (H, W), (Hd, Wd) = st.map_shape, st.density_shape
    cells, dcells, n = H * W, Hd * Wd, st.robot_count  # the state's fields are sized to capacity classes
    consts, params = S.C.unpack(c), S.P.unpack(p)
    return RefState(
        occ=st.occ.to_numpy()[:cells], cspace=st.cspace.to_numpy()[:cells], reach=st.reach.to_numpy()[:cells],
        height=H, width=W, disk=st.disk.to_numpy(),
        density_free=st.density_free.to_numpy()[:dcells], density_height=Hd,
        density_width=Wd, density_cell=consts["density_cell"],
        cell=consts["cell_size"], radius=consts["robot_radius"], dt=consts["tick"],
        wheel_base=consts["wheel_base"], prox=consts["proximity_range"], clearance=consts["contact_clearance"],
        tol=consts["overlap_tolerance"], bucket=consts["bucket"], bucket_cols=int(st.dims.to_numpy()[S.D_BUCKET_COLS]),
        field_period=int(consts["field_period_ticks"]), params=params,
        known=st.known.to_numpy()[env, :cells].copy(),
        phi=field_now(st.phi_v.to_numpy()[env, :cells], st.phi_base.to_numpy()[env], st.pow_e.to_numpy()[env],
                      p[S.P.gamma_e], sim.tick_of(env)),
        rho=field_now(st.rho_v.to_numpy()[env, :dcells], st.rho_base.to_numpy()[env], st.pow_r.to_numpy()[env],
                      p[S.P.gamma_rho], sim.tick_of(env)),
        dist=st.dist.to_numpy()[env, :cells].copy(), covered=int(st.covered.to_numpy()[env]),
        tick=sim.tick_of(env),
        pos=st.pos.to_numpy()[env, :n].copy(), theta=st.theta.to_numpy()[env, :n].copy(),
        vel=st.vel.to_numpy()[env, :n].copy(), guide=st.guide.to_numpy()[env, :n].copy(),
        cmd=st.cmd.to_numpy()[env, :n].copy(), prev=st.prev.to_numpy()[env, :n].copy(),
        keeps=tuple(f for f in FIELDS if consts[f"keep_{f}"] > 0), visible=sim.visible_cells(env))


# ---------------------------------------------------------------------------------------------- sensing
def cell_of(s: RefState, pos: np.ndarray) -> np.ndarray:
    """Flat cell index of each position (rows of pos), clamped to the map."""
    inv = f32(1.0) / f32(s.cell)
    cx = np.clip(np.floor(pos[..., 0] * inv).astype(np.int64), 0, s.width - 1)
    cy = np.clip(np.floor(pos[..., 1] * inv).astype(np.int64), 0, s.height - 1)
    return cy * s.width + cx


def density_cell_of(s: RefState, pos: np.ndarray) -> np.ndarray:
    inv = f32(1.0) / f32(s.density_cell)
    cx = np.clip(np.floor(pos[..., 0] * inv).astype(np.int64), 0, s.density_width - 1)
    cy = np.clip(np.floor(pos[..., 1] * inv).astype(np.int64), 0, s.density_height - 1)
    return cy * s.density_width + cx


def visibility(occ: np.ndarray, width: int, disk: np.ndarray, centres: np.ndarray):
    """Line of sight from each centre cell over the disk: (cells, seen) arrays of shape (M, K).

    A disk cell is seen through a parent (columns dy, dx, parent: 2-4, and the optional second parent 5-7)
    when that parent is seen and free and a diagonal step is not squeezed between two walls. Parents lie
    on the previous ring (max(|dy|, |dx|) one less), so rings are processed in order.
    """
    dy, dx = disk[:, 0].astype(np.int64), disk[:, 1].astype(np.int64)
    parents = [disk[:, c: c + 3].astype(np.int64) for c in range(2, disk.shape[1] - 2, 3)]
    height = len(occ) // width
    cy, cx = (centres // width)[:, None], (centres % width)[:, None]
    # Disk cells beyond the map are never seen (the map's wall border hides them); index them safely.
    inside = (cy + dy >= 0) & (cy + dy < height) & (cx + dx >= 0) & (cx + dx < width)
    cells = np.where(inside, (cy + dy) * width + cx + dx, 0)
    seen = np.zeros(cells.shape, bool)
    ring = np.maximum(np.abs(dy), np.abs(dx))
    seen[:, ring == 0] = True

    def wall(y, x):
        return occ[np.clip(y * width + x, 0, len(occ) - 1)] == 1

    for r in range(1, int(ring.max()) + 1):
        k = np.nonzero(ring == r)[0]
        through = np.zeros((len(centres), len(k)), bool)
        for par in parents:
            pdy, pdx, p = par[k, 0], par[k, 1], par[k, 2]
            has = p >= 0
            q = np.where(has, p, 0)
            ok = has & seen[:, q] & (occ[cells[:, q]] == 0)
            diag = (dy[k] != pdy) & (dx[k] != pdx)
            squeezed = diag & wall(cy + pdy, cx + dx[k]) & wall(cy + dy[k], cx + pdx)
            through |= ok & ~squeezed
        seen[:, k] = through & inside[:, k]
    return cells, seen


def sense(s: RefState) -> list[np.ndarray]:
    """Layer 1a, reveal: update `known` and `covered`; returns each robot's visible free cells."""
    c0 = cell_of(s, s.pos)
    cells, seen = visibility(s.occ, s.width, s.disk, c0)
    revealed = np.unique(cells[seen])
    new = revealed[s.known[revealed] == UNKNOWN]
    s.known[new] = np.where(s.occ[new] == 1, OBSTACLE, FREE).astype(np.int8)
    s.covered += int(s.reach[new].sum())
    free = seen & (s.occ[cells] == 0)
    return [cells[i][free[i]] for i in range(len(c0))]


def deposit_and_evaporate(s: RefState, visible: list[np.ndarray]) -> None:
    """Eqs. 1-2, eager: a unit per sensed free cell (phi) and per robot in its density cell (rho), then
    one decay; a field the method does not keep stays as it is (zero)."""
    hw = s.height * s.width
    if "phi_e" in s.keeps:
        d_phi = np.bincount(np.concatenate(visible), minlength=hw) if visible else np.zeros(hw)
        s.phi = (f32(s.params["gamma_e"]) * (s.phi + d_phi.astype(f32))).astype(f32)
    if "rho" in s.keeps:
        d_rho = np.bincount(density_cell_of(s, s.pos), minlength=s.density_height * s.density_width)
        s.rho = (f32(s.params["gamma_rho"]) * (s.rho + d_rho.astype(f32))).astype(f32)


# ---------------------------------------------------------------------------------------------- fields
def frontier_distance(known: np.ndarray, cspace: np.ndarray, width: int) -> np.ndarray:
    """D_f: BFS distance over known-free c-space cells from every frontier cell (one with an unknown
    4-neighbour); FAR at those cells it does not reach, OFF_GRAPH_FAR off them. Level by level: each wave is
    the unvisited neighbours of the last."""
    walkable = (known == FREE) & (cspace == 1)
    steps = np.array([-1, 1, -width, width])
    idx = np.nonzero(walkable)[0]
    frontier = idx[(known[idx[:, None] + steps] == UNKNOWN).any(axis=1)]
    dist = np.where(walkable, FAR, OFF_GRAPH_FAR).astype(np.int32)
    dist[frontier] = 0
    wave, d = frontier, 0
    while wave.size:
        d += 1
        nb = np.unique((wave[:, None] + steps).reshape(-1))
        nb = nb[walkable[nb] & (dist[nb] == FAR)]
        dist[nb] = d
        wave = nb
    return dist


# ---------------------------------------------------------------------------------------------- control
def unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 1e-12, v / np.where(n > 0, n, 1), 0).astype(f32)


def distance_gradient(s: RefState, c: np.ndarray) -> np.ndarray:
    W = s.width
    e, w, n, so = (s.dist[c + k].astype(np.int64) for k in (1, -1, W, -W))
    d0 = s.dist[c].astype(np.int64)
    rim = np.minimum(np.minimum(e, w), np.minimum(n, so))
    d0 = np.where(d0 >= FAR, np.where(rim < FAR, rim + 1, rim), d0)
    flat = [np.where(x < FAR, x, d0).astype(f32) for x in (e, w, n, so)]
    g = np.stack([flat[0] - flat[1], flat[2] - flat[3]], axis=-1) * f32(0.5)
    return np.where((d0 < FAR)[:, None], g, 0).astype(f32)


def explore_gradient(s: RefState, c: np.ndarray) -> np.ndarray:
    """Four-neighbour difference of phi_e; neighbours not known free read the centre (flat)."""
    W = s.width
    v0 = s.phi[c]
    e, w, n, so = (np.where(s.known[c + k] == FREE, s.phi[c + k], v0) for k in (1, -1, W, -W))
    return (np.stack([e - w, n - so], axis=-1) * f32(0.5)).astype(f32)


def density_gradient(s: RefState, pos: np.ndarray) -> np.ndarray:
    """Four-neighbour difference of rho on the density grid; off-map or space-free cells are flat."""
    Wd, Hd = s.density_width, s.density_height
    c = density_cell_of(s, pos)
    cy, cx = c // Wd, c % Wd
    v0 = s.rho[c]
    nb = []
    for ox, oy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        nx, ny = cx + ox, cy + oy
        inside = (nx >= 0) & (nx < Wd) & (ny >= 0) & (ny < Hd)
        n = np.where(inside, ny * Wd + nx, 0)
        nb.append(np.where(inside & (s.density_free[n] == 1), s.rho[n], v0))
    return (np.stack([nb[0] - nb[1], nb[2] - nb[3]], axis=-1) * f32(0.5)).astype(f32)


def guidance(s: RefState) -> np.ndarray:
    """Eq. 3 at each robot's own cell, with the method's effective weights."""
    p = s.params
    c = cell_of(s, s.pos)
    g = f32(p["w_f"]) * unit(-distance_gradient(s, c))
    if p["w_e"] > 0:
        g = g + f32(p["w_e"]) * unit(-explore_gradient(s, c))
    if p["w_rho"] > 0:
        g = g + f32(p["w_rho"]) * unit(-density_gradient(s, s.pos))
    return g.astype(f32)


def proximity(s: RefState) -> np.ndarray:
    """r_i from PROX_RAYS rays in the robot frame: away from the nearest hits, magnitude the strongest."""
    a = 2 * np.pi * np.arange(PROX_RAYS) / PROX_RAYS
    ax, ay = np.cos(a).astype(f32), np.sin(a).astype(f32)
    ct, sn = np.cos(s.theta)[:, None], np.sin(s.theta)[:, None]
    d = np.stack([ct * ax - sn * ay, sn * ax + ct * ay], axis=-1)            # (N, R, 2) world frame
    step = f32(0.5) * f32(s.cell)
    gaps = np.minimum((np.arange(math.ceil(f32(s.prox) / step)) + 1) * step, f32(s.prox)).astype(f32)
    pts = s.pos[:, None, None, :] + d[:, :, None, :] * (f32(s.radius) + gaps)[None, None, :, None]
    hit = s.occ[cell_of(s, pts)] == 1                                          # (N, R, steps)
    first = np.argmax(hit, axis=-1)
    reading = np.where(hit.any(axis=-1), f32(1) - gaps[first] / f32(s.prox), f32(0)).astype(f32)
    acc = np.stack([reading @ ax, reading @ ay], axis=-1)
    total = reading.sum(axis=-1, keepdims=True)
    strongest = reading.max(axis=-1, keepdims=True)
    return np.where(total > 0, -acc / np.where(total > 0, total, 1) * strongest, 0).astype(f32)


def reactive(s: RefState) -> np.ndarray:
    """Eq. 4 and the paper's wheel mapping: (linear speed, angular rate) per robot."""
    p = s.params
    ct, sn = np.cos(s.theta), np.sin(s.theta)
    g = s.guide
    u = np.stack([ct * g[:, 0] + sn * g[:, 1], -sn * g[:, 0] + ct * g[:, 1]], axis=-1)
    rel = s.pos[None, :, :] - s.pos[:, None, :]                                 # rel[i, j] = p_j - p_i
    d = np.linalg.norm(rel, axis=-1)
    near = (d < p["d_n"]) & (d > 1e-9)
    a = np.where(near, 1 - d / f32(p["d_n"]), 0)
    bw = rel / np.where(near, d, 1)[..., None]
    br = np.stack([ct[:, None] * bw[..., 0] + sn[:, None] * bw[..., 1],
                   -sn[:, None] * bw[..., 0] + ct[:, None] * bw[..., 1]], axis=-1)
    push = -(a[..., None] * br).sum(axis=1)
    side = np.zeros_like(push)
    if p["w_t"] > 0:
        closing = ((s.vel[None, :, :] - s.vel[:, None, :]) * bw).sum(axis=-1) < 0
        ahead = near & (br[..., 0] > 0) & closing
        side = (np.where(ahead, a, 0)[..., None] * np.stack([br[..., 1], -br[..., 0]], axis=-1)).sum(axis=1)
    u = u + f32(p["w_n"]) * push + f32(p["w_t"]) * side + f32(p["w_o"]) * proximity(s)
    e = np.where(np.linalg.norm(u, axis=-1) > 1e-12, np.arctan2(u[:, 1], u[:, 0]), 0)
    v = f32(p["wheel_speed"])
    forward = v * np.maximum(0, np.cos(e))
    turn = v * np.tanh(2 * e)
    left, right = np.clip(forward - turn, -v, v), np.clip(forward + turn, -v, v)
    return np.stack([0.5 * (left + right), (right - left) / f32(s.wheel_base)], axis=-1).astype(f32)


def drive(s: RefState) -> None:
    """Differential-drive integration over one tick, midpoint heading."""
    v, w = s.cmd[:, 0], s.cmd[:, 1]
    dt = f32(s.dt)
    mid = s.theta + f32(0.5) * w * dt
    s.pos = (s.pos + (v * dt)[:, None] * np.stack([np.cos(mid), np.sin(mid)], axis=-1)).astype(f32)
    th = s.theta + w * dt
    s.theta = np.where(th > np.pi, th - 2 * np.pi, np.where(th < -np.pi, th + 2 * np.pi, th)).astype(f32)


# ---------------------------------------------------------------------------------------------- physics
def buckets(s: RefState, pos: np.ndarray):
    bx = np.maximum(np.floor(pos[:, 0] / f32(s.bucket)).astype(np.int64), 0)
    by = np.maximum(np.floor(pos[:, 1] / f32(s.bucket)).astype(np.int64), 0)
    return bx, by


def push_out_of_walls(s: RefState, p: list) -> float:
    """Move the disk at p (a [x, y] list, updated in place) clear of every wall cell; the deepest overlap."""
    cell, radius = s.cell, s.radius
    span = math.ceil(radius / cell)
    cx, cy = math.floor(p[0] / cell), math.floor(p[1] / cell)
    deepest = 0.0
    for oy in range(-span, span + 1):
        for ox in range(-span, span + 1):
            x = min(max(cx + ox, 0), s.width - 1)
            y = min(max(cy + oy, 0), s.height - 1)
            if s.occ[y * s.width + x] != 1:
                continue
            lo = (x * cell, y * cell)
            q = (min(max(p[0], lo[0]), lo[0] + cell), min(max(p[1], lo[1]), lo[1] + cell))
            rx, ry = p[0] - q[0], p[1] - q[1]
            d = math.hypot(rx, ry)
            if d < radius:
                deepest = max(deepest, radius - d)
                if d > 1e-7:
                    p[0] += rx / d * (radius - d)
                    p[1] += ry / d * (radius - d)
                else:
                    centre = (lo[0] + 0.5 * cell, lo[1] + 0.5 * cell)
                    away = (p[0] - centre[0], p[1] - centre[1])
                    if abs(away[0]) >= abs(away[1]):
                        p[0] = centre[0] + math.copysign(1.0, away[0] + 1e-12) * (0.5 * cell + radius)
                    else:
                        p[1] = centre[1] + math.copysign(1.0, away[1] + 1e-12) * (0.5 * cell + radius)
    return deepest


def resolve_collisions(s: RefState) -> None:
    """Gauss-Seidel projection of robot pairs and walls in the kernel's order: robots by id, a turn only for
    a robot moved since its last one, its neighbours (in both directions) bucket row by bucket row, in id
    order within a bucket (buckets fixed at the start, as the kernel's hash is)."""
    contact = 2 * s.radius
    pos = s.pos.astype(np.float64).tolist()
    bx, by = buckets(s, s.pos)
    reach = math.ceil(contact / s.bucket)
    order = np.lexsort((np.arange(s.robots), bx, by))
    key = list(zip(by[order].tolist(), bx[order].tolist(), order.tolist()))
    unsettled = [True] * s.robots
    for _ in range(COLLISION_SWEEPS):
        worst = 0.0
        for i in range(s.robots):
            if not unsettled[i]:
                continue
            unsettled[i] = moved = False
            px, py = pos[i]
            ix = max(math.floor(px / s.bucket), 0)
            iy = max(math.floor(py / s.bucket), 0)
            x0, x1 = max(ix - reach, 0), min(ix + reach, s.bucket_cols - 1)
            y0, y1 = max(iy - reach, 0), iy + reach
            for ky, kx, j in key:
                if j != i and y0 <= ky <= y1 and x0 <= kx <= x1:
                    rx, ry = pos[j][0] - pos[i][0], pos[j][1] - pos[i][1]
                    d = math.hypot(rx, ry)
                    if d < contact - SETTLED:
                        worst = max(worst, contact - d)
                        nx, ny = (rx / d, ry / d) if d > 1e-9 else (1.0, 0.0)
                        half = 0.5 * (contact - d)
                        pos[i][0] -= half * nx
                        pos[i][1] -= half * ny
                        pos[j][0] += half * nx
                        pos[j][1] += half * ny
                        unsettled[j] = moved = True
            deepest = push_out_of_walls(s, pos[i])
            worst = max(worst, deepest)
            if moved or deepest > SETTLED:
                unsettled[i] = True
        if worst <= s.tol:
            break
    s.pos = np.array(pos, f32).reshape(-1, 2)


# ---------------------------------------------------------------------------------------------- metrics
def contact_anatomy(s: RefState, i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Of contact pairs (i, j): the counts per encounter (space_ti.anatomy.ENCOUNTERS) and the map cell of
    every pair's midpoint, in increasing order."""
    slow = np.linalg.norm(s.vel, axis=-1) < f32(JAM_SPEED_FRACTION) * f32(s.params["wheel_speed"])
    aligned = np.cos(s.theta[i] - s.theta[j])
    kind = np.where(aligned < -f32(ALIGNED_COS), HEAD_ON, np.where(aligned > f32(ALIGNED_COS), FOLLOWING, CROSSING))
    kind = np.where(slow[i] & slow[j], JAM, kind)
    mid = (f32(0.5) * (s.pos[i] + s.pos[j])).astype(f32)
    inv = f32(1.0) / f32(s.cell)
    cx = np.clip(np.floor(mid[:, 0] * inv).astype(int), 0, s.width - 1)
    cy = np.clip(np.floor(mid[:, 1] * inv).astype(int), 0, s.height - 1)
    return np.bincount(kind, minlength=len(ENCOUNTERS)), np.sort(cy * s.width + cx)


def measure(s: RefState) -> dict:
    """This tick's velocities (displacement since `drive`), contacts (pairs closer than 2r + clearance) and
    their anatomy (were they counted), robots near a wall, path and coverage."""
    s.vel = ((s.pos - s.prev) / f32(s.dt)).astype(f32)
    contact = 2 * s.radius + s.clearance
    d = np.linalg.norm(s.pos[None, :, :] - s.pos[:, None, :], axis=-1)
    i, j = np.nonzero(np.triu(d < contact, k=1))
    pairs = int(i.size)
    encounters, contact_cells = contact_anatomy(s, i, j)
    reach = s.radius + s.clearance
    span = math.ceil(reach / s.cell)
    walls = 0
    for x, y in s.pos.astype(np.float64):
        cx, cy = math.floor(x / s.cell), math.floor(y / s.cell)
        hit = False
        for oy in range(-span, span + 1):
            for ox in range(-span, span + 1):
                gx, gy = min(max(cx + ox, 0), s.width - 1), min(max(cy + oy, 0), s.height - 1)
                if s.occ[gy * s.width + gx] == 1:
                    qx = min(max(x, gx * s.cell), (gx + 1) * s.cell)
                    qy = min(max(y, gy * s.cell), (gy + 1) * s.cell)
                    hit |= math.hypot(x - qx, y - qy) < reach
        walls += hit
    path = float(np.linalg.norm(s.vel, axis=-1).sum() * s.dt)
    return {"contacts": pairs, "encounters": encounters, "contact_cells": contact_cells, "wall_contacts": walls,
            "path": path, "covered": s.covered}


# ---------------------------------------------------------------------------------------------- the tick
def _sense(s: RefState) -> None:
    s.visible = sense(s)


def _deposit(s: RefState) -> None:
    deposit_and_evaporate(s, s.visible)


def _fields(s: RefState) -> None:
    if s.tick % s.field_period == 0 and "D_f" in s.keeps:
        s.dist = frontier_distance(s.known, s.cspace, s.width)


def _guidance(s: RefState) -> None:
    s.guide = guidance(s)


def _react(s: RefState) -> None:
    s.cmd = reactive(s)


def _drive(s: RefState) -> None:
    s.prev = s.pos.copy()
    drive(s)


def _measure(s: RefState) -> None:
    s.measured = measure(s)


# The phases of `kernels.step.TICK` by name, each run on the state of tick `s.tick`.
PHASES = {"sense": _sense, "deposit": _deposit, "fields": _fields, "guidance": _guidance, "react": _react,
          "drive": _drive, "collide": resolve_collisions, "measure": _measure}


def tick(s: RefState) -> dict:
    """One tick in the kernel's phase order; returns its measurements."""
    from space_ti.kernels.step import TICK

    s.tick += 1
    for name in TICK:
        PHASES[name](s)
    return s.measured
