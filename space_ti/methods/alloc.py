"""MinPos frontier allocation (Bautin et al. 2012) added to the field.

Every T_f ticks, right after the D_f wavefront:
1. frontier cells (D_f = 0) are grouped into clusters, the 8-connected components of frontier cells;
2. the `alloc_clusters` largest are kept (ties: the one met first in row-major order) and every smaller
   one is merged into the kept cluster nearest to it by path, through one multi-source wavefront labelled
   by kept cluster; a small cluster no kept one can reach is dropped (D_f still covers it);
3. each kept cluster gets its own wavefront distance field over known traversable cells;
4. robot i ranks cluster f by the number of other robots strictly closer to f (path distance) and takes
   the lowest rank, then its own smaller distance, then the lower cluster id.
Between updates a robot descends its cluster's field, w_f unit(-grad D_cluster), in place of D_f; with no
reachable cluster it falls back to D_f. To either it adds the explore and density terms that `alloc_base`
keeps (by default the density term, MMPF's: w_e = 0).

All of it runs inside the tick kernel, serially per environment like D_f itself: one environment's
update costs (1 + K) wavefronts over the known map plus an N^2 K rank count.
"""

import numpy as np
import taichi as ti

from space_ti.config import SimConfig
from space_ti.kernels.control import distance_gradient, field_guidance, repellent_terms, rim_distance, unit
from space_ti.kernels.frontier import flood
from space_ti.kernels.sensing import cell_of
from space_ti.kernels.state import D_H, D_ROBOTS, D_W, FAR, NEIGHBOURS4, P
from space_ti.methods.alloc_params import PARAMETERS
from space_ti.methods.base import Method
from space_ti.methods.bases import BASES, FIELDS

# Distance fields allocated per environment: as many as `alloc_clusters` may ask for, which then picks how
# many are used, so its value can change between runs (the state pool keys on shape, not configuration).
MAX_CLUSTERS = int(PARAMETERS["alloc_clusters"].metadata["hi"])
# Bytes per map cell per environment: K_MAX distance fields, the cluster labels, the queue and the frontier.
BYTES_PER_CELL = 4 * (MAX_CLUSTERS + 3)

_NEIGHBOURS8 = NEIGHBOURS4 + ((1, 1), (-1, 1), (1, -1), (-1, -1))
# Labels of cells outside the kept clusters. Like D_f's waves (kernels/frontier.py), the waves of an update
# find the known traversable cells by their marks: UNLABELLED for the label wave, FAR for the distance
# waves, and OFF_GRAPH and D_f's OFF_GRAPH_FAR off the graph.
UNLABELLED, OFF_GRAPH = -1, -2


@ti.data_oriented
class Alloc(Method):
    name = "alloc"
    description = ("MinPos allocation: descend the distance field of the frontier cluster where the robot ranks best, "
                   "with the other field terms of alloc_base")
    parameters = ("w_f", "alloc_clusters", "alloc_base")

    @classmethod
    def terms(cls, config: SimConfig) -> tuple[str, ...]:
        return BASES[config.alloc_base]

    @classmethod
    def keeps(cls, config: SimConfig) -> tuple[str, ...]:
        # The clusters are components of D_f's frontier cells (distance 0), whatever the terms.
        read = super().keeps(config)
        return tuple(f for f in FIELDS if f == "D_f" or f in read)

    @classmethod
    def field_bytes(cls, envs: int, robots: int, cells: int) -> int:
        return envs * cells * BYTES_PER_CELL + envs * robots * (MAX_CLUSTERS + 1) * 4

    def __init__(self, state):
        super().__init__(state)
        B, N, HW = state.envs, state.robot_capacity, state.cells
        fb = ti.FieldsBuilder()

        def place(shape):
            f = ti.field(ti.i32)
            fb.dense(ti.axes(*range(len(shape))), shape).place(f)
            return f

        self.kmax = place((B,))  # clusters allowed, from the configuration
        self.count = place((B,))  # clusters kept at the last update
        self.label = place((B, HW))  # a frontier cell's component (its first cell), then a cell's kept cluster
        self.queue = place((B, HW))
        self.front = place((B, HW))  # the frontier cells (D_f = 0), in row-major order
        self.front_n = place((B,))
        self.cdist = place((B * MAX_CLUSTERS, HW))  # row b * MAX_CLUSTERS + k: cluster k's distance field
        self.top_size = place((B, MAX_CLUSTERS))
        self.top_seed = place((B, MAX_CLUSTERS))
        self.rdist = place((B, N, MAX_CLUSTERS))  # robot i's path distance to cluster k
        self.assign = place((B, N))
        self._tree = fb.finalize()

    def destroy(self) -> None:
        self._tree.destroy()

    def reset(self, config: SimConfig, seeds: list) -> None:
        self.kmax.fill(int(config.alloc_clusters))
        self.count.fill(0)
        self.assign.fill(-1)

    # ------------------------------------------------------------------------------------------ views
    def assignment(self, env: int = 0):
        """(N,) cluster index of each robot as of the last update; -1 where it follows D_f."""
        return self.assign.to_numpy()[env, : self.state.robot_count]

    def cluster_distance(self, env: int = 0):
        """(count, H*W) path distance in cells to each kept cluster; -1 where it cannot be reached."""
        k = int(self.count.to_numpy()[env])
        H, W = self.state.map_shape
        d = self.cdist.to_numpy().reshape(self.state.envs, MAX_CLUSTERS, -1)[env, :k, : H * W]
        return np.where(d >= FAR, -1, d)

    # ------------------------------------------------------------------------------------------ kernels
    @ti.func
    def update_fields(self, st: ti.template(), b: ti.i32, t: ti.i32):
        m = self.cluster_frontier(st, b)
        self.merge_small(st, b, m)
        for k in range(m):
            self.cluster_bfs(st, b, k)
        self.allocate(st, b, m)

    @ti.func
    def cluster_frontier(self, st: ti.template(), b: ti.i32) -> ti.i32:
        """Label 8-connected components of frontier cells by their first cell; keep the kmax largest."""
        W = st.dims[D_W]
        kmax = self.kmax[b]
        for k in range(MAX_CLUSTERS):
            self.top_size[b, k] = 0
            self.top_seed[b, k] = -1
        for c in range(st.dims[D_W] * st.dims[D_H]):
            self.label[b, c] = UNLABELLED
        front = 0
        for c in range(st.dims[D_W] * st.dims[D_H]):
            if st.dist[b, c] == 0:
                self.front[b, front] = c
                front += 1
        self.front_n[b] = front
        for f in range(front):
            c = self.front[b, f]
            if self.label[b, c] == UNLABELLED:
                self.label[b, c] = c
                self.queue[b, 0] = c
                head, tail = 0, 1
                while head < tail:
                    x = self.queue[b, head]
                    head += 1
                    for k in ti.static(range(8)):
                        n = x + ti.static(_NEIGHBOURS8[k][0]) + ti.static(_NEIGHBOURS8[k][1]) * W
                        if st.dist[b, n] == 0 and self.label[b, n] == UNLABELLED:
                            self.label[b, n] = c
                            self.queue[b, tail] = n
                            tail += 1
                # Insertion into the sorted top list; a later component of equal size stays behind.
                if tail > self.top_size[b, kmax - 1]:
                    j = kmax - 1
                    while j > 0:
                        if self.top_size[b, j - 1] >= tail:
                            break
                        self.top_size[b, j] = self.top_size[b, j - 1]
                        self.top_seed[b, j] = self.top_seed[b, j - 1]
                        j -= 1
                    self.top_size[b, j] = tail
                    self.top_seed[b, j] = c
        m = 0
        for k in range(kmax):
            if self.top_size[b, k] > 0:
                m += 1
        self.count[b] = m
        return m

    @ti.func
    def merge_small(self, st: ti.template(), b: ti.i32, m: ti.i32):
        """Relabel every traversable cell by its nearest kept cluster (one multi-source wavefront), so the
        frontier cells of dropped components join the kept cluster that reaches them first."""
        for c in range(st.dims[D_W] * st.dims[D_H]):
            if st.dist[b, c] != 0:  # a frontier cell keeps its component until its cluster is known
                self.label[b, c] = UNLABELLED if st.dist[b, c] <= FAR else OFF_GRAPH
        tail = 0
        for j in range(self.front_n[b]):
            c = self.front[b, j]
            own = UNLABELLED
            for k in range(m):
                if self.top_seed[b, k] == self.label[b, c]:
                    own = k
            self.label[b, c] = own
            if own >= 0:
                self.queue[b, tail] = c
                tail += 1
        flood(st, b, self.queue, tail, self.label, b, UNLABELLED, 0)

    @ti.func
    def cluster_bfs(self, st: ti.template(), b: ti.i32, k: ti.i32):
        """Wavefront distance from the frontier cells of cluster k, over known traversable cells (FAR where it
        cannot reach)."""
        row = b * MAX_CLUSTERS + k
        for c in range(st.dims[D_W] * st.dims[D_H]):
            self.cdist[row, c] = ti.max(st.dist[b, c], FAR)  # FAR on the graph, OFF_GRAPH_FAR off it
        tail = 0
        for j in range(self.front_n[b]):
            c = self.front[b, j]
            if self.label[b, c] == k:
                self.cdist[row, c] = 0
                self.queue[b, tail] = c
                tail += 1
        flood(st, b, self.queue, tail, self.cdist, row, FAR, 1)

    @ti.func
    def allocate(self, st: ti.template(), b: ti.i32, m: ti.i32):
        N = st.dims[D_ROBOTS]
        for i in range(N):
            c = cell_of(st, st.pos[b, i])
            for k in range(m):
                self.rdist[b, i, k] = rim_distance(self.cdist, b * MAX_CLUSTERS + k, c, st.dims[D_W])
        for i in range(N):
            best, best_rank, best_d = -1, N, FAR
            for k in range(m):
                d = self.rdist[b, i, k]
                if d < FAR:
                    rank = 0
                    for j in range(N):
                        if self.rdist[b, j, k] < d:
                            rank += 1
                    if rank < best_rank or (rank == best_rank and d < best_d):
                        best, best_rank, best_d = k, rank, d
            self.assign[b, i] = best

    @ti.func
    def guidance(self, st: ti.template(), b: ti.i32, i: ti.i32, t: ti.i32) -> ti.math.vec2:
        k = self.assign[b, i]
        g = ti.math.vec2(0.0, 0.0)
        follow = 0
        if k >= 0:
            c = cell_of(st, st.pos[b, i])
            grad, d0 = distance_gradient(self.cdist, b * MAX_CLUSTERS + k, c, st.dims[D_W])
            if d0 < FAR:
                g = repellent_terms(st, b, i, c, t, st.params[b, P.w_f] * unit(-grad))
                follow = 1
        if follow == 0:
            g = field_guidance(st, b, i, t)
        return g
