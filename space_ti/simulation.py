"""`Simulation`: the Python side of a run. It converts SI parameters to cells and ticks (the one unit
boundary), owns a `SwarmState`, and orchestrates the fused tick kernel; kernels do all the computing.
"""

from __future__ import annotations

import math
import weakref

import numpy as np

from space_ti import capacity, runtime
from space_ti.config import SimConfig
from space_ti.errors import SpaceError
from space_ti.layout import bucket_size, density_grid, layout_of
from space_ti.maps import place_robots
from space_ti.methods import configured, method_class
from space_ti.methods.bases import FIELDS
from space_ti.scenes import Scene

class Simulation:
    """B environments (one per seed) of one scene, stepping in lockstep; each stops at its own T_cov.

    ``Simulation(scene, config, seed)`` is one run; ``seeds=[...]`` batches several seeds of the same scene.
    ``min_cells=(grid, density grid)`` sizes the state for a larger map, as a sweep does so that its maps
    share a state and its compiled kernels; the run is the same.
    """

    def __init__(self, scene: Scene, config: SimConfig | None = None, seed: int = 1, *,
                 seeds: list[int] | None = None, record: bool = False, threads: int | None = None,
                 stop_at_target: bool = True, min_cells: tuple[int, int] = (0, 0)):
        self.config = configured(scene.method, config or SimConfig())  # a contradiction fails before ti.init
        runtime.init(threads)
        import taichi as ti  # noqa: F401  (after init)
        from space_ti.kernels import state as S

        self.scene = scene
        self.seeds = [int(s) for s in (seeds if seeds is not None else [seed])]
        if not self.seeds:
            raise SpaceError("seeds: need at least one seed")
        for s in self.seeds:
            if not 0 <= s < 2**31:
                raise SpaceError(f"seed {s}: must be in [0, 2^31)")
        cfg, plan = self.config, scene.plan
        if abs(plan.cell - cfg.cell_size) > 1e-9:
            raise SpaceError(f"{plan.name}: map has {plan.cell} m cells but cell_size is {cfg.cell_size} m")
        H, W = plan.occ.shape
        B, N = len(self.seeds), scene.robots
        disk = S.sensing_disk(cfg.sensing_radius / plan.cell)
        self.max_ticks = cfg.max_ticks
        self.record_chunk = capacity.RECORD_CHUNK if record else 0
        self.method_cls = method_class(scene.method)
        key = capacity.state_key(B, N, (H, W), cfg, self.method_cls.name, record, min_cells)
        robot_cap, cells, density_cells = key[1:4]
        own = self.method_cls.field_bytes(B, robot_cap, cells)
        need = capacity.field_bytes(B, robot_cap, cells, disk.shape[0], self.max_ticks, self.record_chunk,
                                    key[-1]) + own
        limit = capacity.memory_limit()
        if need > limit:
            mine = f" ({own / 2**30:.1f} GiB of them {scene.method}'s own)" if own else ""
            raise SpaceError(f"{plan.name}: {W} x {H} cells, {N} robots, {self.max_ticks} ticks x {B} environments "
                             f"need {need / 2**30:.1f} GiB of fields{mine}, more than the {limit / 2**30:.1f} GiB "
                             f"this machine allows")
        self.layout = layout_of(plan, cfg.robot_radius)
        self.start_xy = place_robots(plan.occ, plan.cell, cfg.robot_radius, N, self.layout.start,
                                     gap=cfg.start_gap, name=plan.name)

        # SI -> cells and ticks, here and nowhere else.
        bucket = bucket_size(cfg)
        bucket_cols = int(math.ceil(W * plan.cell / bucket)) + 1
        self.density_free = density_grid(self.layout.reach, plan.cell, cfg.density_cell)
        reused = capacity.pool.take(key)
        # A new state allocates fields and compiles (or loads from Taichi's cache) its kernels: most of
        # a sweep task's set-up when it happens; the sweep counts them.
        self.new_state = reused is None
        if reused is not None:
            self.state, self.method = reused
        else:
            self.state = S.SwarmState(B, robot_cap, cells, density_cells, disk, self.max_ticks, self.record_chunk,
                                      key[-1])
            self.method = self.method_cls(self.state)
        self.state.load_scene(plan.occ, self.layout.cspace, self.layout.reach, self.density_free, disk, bucket_cols, N)
        self._places: np.ndarray | None = None
        self._finalizer = weakref.finalize(self, capacity.pool.release, key, (self.state, self.method))

        self.target_cells = int(math.ceil(cfg.coverage_target * self.layout.reach_cells))
        self.keeps = self.method.keeps(cfg)
        consts = S.C.pack({**cfg.to_dict(), "cell_size": plan.cell, "bucket": bucket,
                           "field_period_ticks": cfg.field_period_ticks, "startup_ticks": cfg.startup_ticks,
                           "target_cells": self.target_cells,
                           "stop_at_target": 1.0 if stop_at_target else 0.0,
                           **{f"keep_{f}": 1.0 if f in self.keeps else 0.0 for f in FIELDS}})
        self.state.consts.from_numpy(consts)
        self.listing = "phi_e" in self.keeps
        if self.listing:
            from space_ti.kernels.sensing import start_table

            start_table(self.state, plan.occ)
        self._reset()

    # ----------------------------------------------------------------------------------------------
    def _reset(self) -> None:
        from space_ti.kernels import step

        st = self.state
        step.clear(st)
        st.seed.from_numpy(np.array(self.seeds, np.int32))
        pos = np.zeros((st.envs, st.robot_capacity, 2), np.float32)
        pos[:, : st.robot_count] = self.start_xy
        st.pos.from_numpy(pos)
        self._push_params()
        self.method.reset(self.config, self.seeds)
        step.advance(st, self.method, 2, 1, bool(self.record_chunk))  # ticks -1 and 0: placement, first fields
        n = st.robot_count
        pose = np.concatenate([st.pos.to_numpy()[:, :n], st.theta.to_numpy()[:, :n, None]], axis=-1)
        self._start_poses = pose.astype(np.float32)
        self.ticks_done = 0
        self._records: list[np.ndarray] = []

    def _push_params(self) -> None:
        from space_ti.kernels import state as S

        cfg = self.config
        row = S.P.pack({**cfg.to_dict(), **self.method.weights(cfg)})
        self.state.params.from_numpy(np.tile(row, (self.state.envs, 1)))
        k = np.arange(S.POW_TABLE, dtype=np.float64)
        self.state.pow_e.from_numpy(np.tile(np.power(cfg.gamma_e, k).astype(np.float32), (self.state.envs, 1)))
        self.state.pow_r.from_numpy(np.tile(np.power(cfg.gamma_rho, k).astype(np.float32), (self.state.envs, 1)))

    def set_params(self, **changes: float) -> None:
        """Change hot parameters (sliders); they take effect on the next tick, without recompiling."""
        from space_ti.config import hot_names

        cold = sorted(set(changes) - set(hot_names()))
        if cold:
            raise SpaceError(f"parameter {cold[0]} cannot change during a run")
        if {"gamma_e", "gamma_rho"} & set(changes):
            from space_ti.kernels import step

            step.rebase_fields(self.state)  # with the old decays, before the new tables replace them
        self.config = self.config.replace(**changes)
        self._push_params()

    def set_poses(self, positions: np.ndarray, headings: np.ndarray, env: int = 0) -> None:
        """Put environment env's robots at (N, 2) positions in metres with (N,) headings in radians, as of
        the next tick (to stage an encounter, say); nothing checks that they are free of walls."""
        from space_ti.kernels import step

        st, n = self.state, self.state.robot_count
        pos, theta = st.pos.to_numpy(), st.theta.to_numpy()
        pos[env, :n], theta[env, :n] = positions, headings
        st.pos.from_numpy(pos)
        st.theta.from_numpy(theta)
        step.rehash(st)

    # ----------------------------------------------------------------------------------------------
    def step(self, ticks: int = 1) -> None:
        """Advance every environment that is not done by up to `ticks` ticks."""
        from space_ti.kernels import step

        left = min(int(ticks), self.max_ticks - self.ticks_done)
        while left > 0:
            chunk = min(left, self.record_chunk) if self.record_chunk else left
            if self.listing:
                chunk = min(chunk, self._publish_noted())
            step.advance(self.state, self.method, chunk, self.ticks_done + 1, bool(self.record_chunk))
            if self.record_chunk:
                self._records.append(self.state.record.to_numpy()[:, :chunk, : self.state.robot_count].copy())
            self.ticks_done += chunk
            left -= chunk

    def _publish_noted(self) -> int:
        """Publish the runs robots copied into the visibility table, at each step after the first tick (which
        then launches no kernel of the table's) and every TABLE_PERIOD ticks within a long one; the ticks
        until the next publication."""
        from space_ti.kernels.sensing import TABLE_PERIOD, publish_noted

        if self.ticks_done > 0:
            publish_noted(self.state)
        return TABLE_PERIOD - self.ticks_done % TABLE_PERIOD

    def run(self, check_every: int = 100) -> None:
        """Step until every environment reached the coverage target or max ticks."""
        while self.ticks_done < self.max_ticks and not self.finished():
            self.step(check_every)

    def finished(self) -> bool:
        return bool(self.state.done.to_numpy().all())

    def close(self) -> None:
        """Give the fields back for reuse by the next simulation of the same shape."""
        self._finalizer()
        capacity.pool.settle()

    # ---------------------------------------------------------------------------------------------- views
    @property
    def envs(self) -> int:
        return self.state.envs

    def tick_of(self, env: int = 0) -> int:
        return int(self.state.tick.to_numpy()[env])

    def positions(self, env: int = 0) -> np.ndarray:
        return self.state.pos.to_numpy()[env, : self.state.robot_count]

    def headings(self, env: int = 0) -> np.ndarray:
        return self.state.theta.to_numpy()[env, : self.state.robot_count]

    def _grids(self, field) -> np.ndarray:
        """(B, H, W) of a per-cell field from one copy of it, which spans the whole batch and the state's
        capacity (a sweep's state may be sized for a larger map than this one)."""
        shape = self.scene.plan.occ.shape
        return field.to_numpy()[:, : shape[0] * shape[1]].reshape(-1, *shape)

    def _grid(self, field, env: int) -> np.ndarray:
        return self._grids(field)[env]

    def known_map(self, env: int = 0) -> np.ndarray:
        """(H, W) int8: 0 unknown, 1 free, 2 obstacle."""
        return self._grid(self.state.known, env)

    def frontier_distance(self, env: int = 0) -> np.ndarray:
        """D_f in cells as last computed, or of the known map now for a method that keeps no D_f; -1 where
        no frontier is reachable."""
        from space_ti.kernels import step
        from space_ti.kernels.state import FAR

        if "D_f" not in self.keeps:
            step.frontier_distance_now(self.state)
        d = self._grid(self.state.dist, env)
        return np.where(d >= FAR, -1, d)

    def explore_field(self, env: int = 0) -> np.ndarray:
        """phi_e on the map grid (H, W); zero for a method that keeps none (`keeps`)."""
        from space_ti.kernels.pheromone import field_now

        st = self.state
        return field_now(self._grid(st.phi_v, env), st.phi_base.to_numpy()[env], st.pow_e.to_numpy()[env],
                         self.config.gamma_e, self.tick_of(env))

    def density_field(self, env: int = 0) -> np.ndarray:
        """rho on its own grid (Hd, Wd) of `density_cell` metres, zero for a method that keeps none; see
        `density_on_map` for the map grid."""
        from space_ti.kernels.pheromone import field_now

        st = self.state
        val = st.rho_v.to_numpy()[env, : self.density_free.size].reshape(self.density_free.shape)
        return field_now(val, st.rho_base.to_numpy()[env], st.pow_r.to_numpy()[env], self.config.gamma_rho,
                         self.tick_of(env))

    def visible_cells(self, env: int = 0) -> list[np.ndarray]:
        """Per robot, the free cells it saw at its last sensing (flat indices, increasing): as the tick listed
        them, or, for a method that keeps no phi_e and so lists none, from the NumPy reference's line of sight
        from the same cells."""
        if "phi_e" not in self.keeps:
            from space_ti.reference import visibility

            occ = self.scene.plan.occ.reshape(-1)
            centres = self.state.vis_cell.to_numpy()[env, : self.state.robot_count]
            cells, seen = visibility(occ, self.scene.plan.occ.shape[1], self.state.disk.to_numpy(), centres)
            free = seen & (occ[cells] == 0)
            return [np.sort(cells[i][free[i]]) for i in range(len(centres))]
        counts = self.state.vis_n.to_numpy()[env, : self.state.robot_count]
        firsts = self.state.vis_first.to_numpy()[env, : self.state.robot_count]
        pool = self.state.vis_pool.to_numpy()
        return [np.concatenate([np.arange(s, s + length) for s, length in pool[f: f + n]] or [np.zeros(0, int)])
                for f, n in zip(firsts, counts)]

    def density_on_map(self, env: int = 0) -> np.ndarray:
        """rho sampled at every occupancy cell's centre, (H, W)."""
        H, W = self.scene.plan.occ.shape
        r = self.scene.plan.cell / self.config.density_cell
        rho = self.density_field(env)
        iy = np.minimum(((np.arange(H) + 0.5) * r).astype(int), rho.shape[0] - 1)
        ix = np.minimum(((np.arange(W) + 0.5) * r).astype(int), rho.shape[1] - 1)
        return rho[np.ix_(iy, ix)]

    def contact_heat(self, env: int = 0) -> np.ndarray:
        """(H, W) counted contact pair-ticks per cell of the pair's midpoint (the anatomy's heat map)."""
        return self._grid(self.state.heat, env).astype(np.int64)

    def contact_heats(self) -> list[np.ndarray]:
        """`contact_heat` of every environment from one copy of the field."""
        return list(self._grids(self.state.heat).astype(np.int64))

    def place_classes(self) -> np.ndarray:
        """(H, W) place class of every cell (space_ti.anatomy.PLACES), computed once per scene."""
        from space_ti.anatomy import place_classes

        if self._places is None:
            self._places = place_classes(self.scene.plan.occ, self.scene.plan.cell, self.start_xy, self.config)
        return self._places

    def coverage(self, env: int = 0) -> float:
        return int(self.state.covered.to_numpy()[env]) / self.layout.reach_cells

    def trajectory(self, env: int = 0) -> np.ndarray:
        """Recorded poses (T + 1, N, 3) of x, y, theta from tick 0 to this environment's last tick T
        (needs record=True); the buffer beyond T holds stale frames of earlier chunks."""
        if not self.record_chunk:
            raise SpaceError("this simulation was not created with record=True")
        poses = np.concatenate([self.start_pose(env)[None]] + [r[env] for r in self._records], axis=0)
        return poses[: self.tick_of(env) + 1]

    def start_pose(self, env: int = 0) -> np.ndarray:
        return self._start_poses[env]

    # ---------------------------------------------------------------------------------------------- metrics
    def metrics(self, env: int = 0) -> dict:
        """Metrics of one environment, all in ticks and SI units, derived from the per-tick curves; `anatomy`
        splits the counted contacts by place, encounter and phase of the run (space_ti/anatomy.py)."""
        return self._metrics(env, self.contact_heat(env))

    def all_metrics(self) -> list[dict]:
        return [self._metrics(b, heat) for b, heat in enumerate(self.contact_heats())]

    def _metrics(self, env: int, heat: np.ndarray) -> dict:
        from space_ti.anatomy import encounter_split, when_split, where_split

        st, cfg = self.state, self.config
        last = self.tick_of(env)
        cover = st.cover_curve.to_numpy()[env, : last + 1].astype(np.int64)
        frac = cover / self.layout.reach_cells
        hit = np.nonzero(cover >= self.target_cells)[0]
        t_cov = int(hit[0]) if hit.size else None
        end = t_cov if t_cov is not None else last
        lo = min(cfg.startup_ticks, end)
        counted = end - lo
        n = st.robot_count
        counted_curve = st.contact_curve.to_numpy()[env, lo + 1: end + 1].astype(np.int64)
        pairs = int(counted_curve.sum())
        walls = int(st.wall_curve.to_numpy()[env, lo + 1: end + 1].astype(np.int64).sum())
        path = float(st.path_curve.to_numpy()[env, 1: end + 1].astype(np.float64).sum())
        area = float(cover[end]) * self.scene.plan.cell ** 2
        per = (100.0 / (n * counted)) if counted > 0 else float("nan")
        return {
            "seed": self.seeds[env],
            "t_cov": t_cov,
            "censored": t_cov is None,
            "ticks": end,
            "coverage": float(frac[end]),
            "contact_rate": pairs * per,
            "wall_contact_rate": walls * per,
            "contacts": pairs,
            "wall_contacts": walls,
            "path_length": path,
            "path_per_area": path / area if area > 0 else float("nan"),
            "coverage_curve": [round(float(x), 6) for x in frac[: end + 1]],
            "anatomy": {"where": where_split(heat, self.place_classes()),
                        "encounter": encounter_split(st.encounters.to_numpy()[env]),
                        "when": when_split(counted_curve)},
        }
