"""Taichi start-up, once per process, on the CPU backend."""

from __future__ import annotations

import contextlib
import io
import os

_threads: int | None = None


def init(threads: int | None = None) -> None:
    """Initialise Taichi with `threads` CPU threads (default: all cores). A process keeps its first choice:
    asking for another thread count later is an error, since kernels are compiled for the first."""
    global _threads
    import taichi as ti

    want = threads or os.cpu_count() or 1
    if _threads is not None:
        if threads is not None and want != _threads:
            raise RuntimeError(f"Taichi already runs with {_threads} threads in this process, not {want}")
        return
    # Taichi's CFG passes (store forwarding, dead-store elimination) take two thirds of the fused tick's
    # compile and buy little tick time (docs/performance.md).
    # fast_math off: with it, LLVM may reassociate and contract float arithmetic wherever the surrounding
    # code lets it, so a change that keeps every sum and its order (a new loop structure, say) still changed
    # results. Without it a result depends only on the arithmetic as written, and the golden-results test
    # (tests/test_golden.py) can tell a refactor from a change of the model.
    # ti.init prints the arch it starts on to stdout, which is a command's own output; it is always the CPU.
    with contextlib.redirect_stdout(io.StringIO()):
        ti.init(arch=ti.cpu, cpu_max_num_threads=want, offline_cache=True, log_level=ti.WARN,
                default_fp=ti.f32, default_ip=ti.i32, random_seed=0, cfg_optimization=False, fast_math=False)
    _threads = want


def threads() -> int | None:
    return _threads
