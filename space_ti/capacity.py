"""What a simulation's fields cost and how they are reused: the memory budget, the capacity key a state and
its compiled kernels are made for, and the pool of released states."""

from __future__ import annotations

import math
import os

from space_ti.config import SimConfig
from space_ti.layout import density_shape

# Bytes per grid cell and environment: known, sensed from, phi, D_f, BFS queue, contact heat map, cells
# revealed since the last D_f update.
BYTES_PER_CELL = 1 + 1 + 4 + 4 + 4 + 4 + 4
BYTES_PER_TICK = 4 * 4  # the four per-tick curves
RECORD_CHUNK = 256  # ticks of poses a recording simulation copies out per launch


def memory_limit() -> int:
    """Field memory a simulation may ask for: 60% of physical memory, or of the address-space limit."""
    import resource

    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        total = min(total, soft)
    return int(0.6 * total)


def field_bytes(B: int, N: int, cells: int, disk: int, ticks: int, record_chunk: int, table: bool = False) -> int:
    from space_ti.kernels.state import POW_TABLE, RADIX_BITS, table_runs

    # A robot's own runs are at most (disk + rows) / 2 pairs of int32, with rows <= 2 sqrt(disk) + 1. The
    # visibility table, shared by the environments: its runs, and per cell its span, mark and copy record.
    table_bytes = table_runs(cells, table) * 8 + cells * 24
    return (B * cells * BYTES_PER_CELL + B * (ticks + 1) * BYTES_PER_TICK
            + B * N * (disk + 2 * math.isqrt(disk) + 2) * 4 + B * max(1, record_chunk) * N * 12
            + B * (2 * POW_TABLE + (1 << RADIX_BITS)) * 4 + table_bytes)


def grid_cells(map_shape: tuple[int, int], cfg: SimConfig) -> tuple[int, int]:
    """Cells of a map's grid and of its density grid."""
    Hd, Wd = density_shape(map_shape, cfg.cell_size, cfg.density_cell)
    return map_shape[0] * map_shape[1], Hd * Wd


def state_key(envs: int, robots: int, map_shape: tuple[int, int], cfg: SimConfig, method: str,
              record: bool = False, min_cells: tuple[int, int] = (0, 0)) -> tuple:
    """What a `SwarmState` and its compiled kernels are made for: (B, robot capacity, grid capacity,
    density capacity, disk size, max ticks, record chunk, method, whether it has a visibility table).
    Simulations with equal keys can share one state, which saves the seconds a compile of the fused tick
    costs; a sweep keeps tasks of one key on one worker. `min_cells` (grid, density grid) makes room for a
    larger map than this one, so that every map of a sweep gets one key. Only a method that may keep phi_e
    lists what its robots see, so only its state has a table (kernels/sensing.py)."""
    from space_ti.kernels import state as S
    from space_ti.methods import method_class

    cells, density_cells = grid_cells(map_shape, cfg)
    disk = S.sensing_disk(cfg.sensing_radius / cfg.cell_size)
    return (envs, S.robot_capacity(robots), S.cell_capacity(max(cells, min_cells[0])),
            S.cell_capacity(max(density_cells, min_cells[1])), disk.shape[0], cfg.max_ticks,
            RECORD_CHUNK if record else 0, method, method_class(method).may_list())


class StatePool:
    """Released states by shape, so a sweep's next run on the same map reuses fields and compiled kernels.

    A simulation's finalizer may run inside the garbage collector, at any allocation: in the middle of
    compiling a kernel or of building another state's fields. Freeing fields there is not safe, so a
    release only queues the state; the queue is settled (states pooled, the oldest beyond `keep` freed)
    when a simulation takes a state or one is closed, at points of the program's own choosing."""

    def __init__(self, keep: int = 2):
        self.keep = keep
        self.free: dict[tuple, list] = {}
        self.released: list = []

    def release(self, key, item) -> None:
        self.released.append((key, item))

    def settle(self) -> None:
        while self.released:
            key, item = self.released.pop(0)
            self.free.setdefault(key, []).append(item)
        while sum(len(v) for v in self.free.values()) > self.keep:
            oldest = next(k for k, v in self.free.items() if v)
            state, method = self.free[oldest].pop(0)
            method.destroy()
            state.destroy()
            if not self.free[oldest]:
                del self.free[oldest]

    def take(self, key):
        self.settle()
        items = self.free.get(key)
        return items.pop() if items else None


pool = StatePool()
