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
    _plain_source_positions()
    _threads = want


def _plain_source_positions() -> None:
    """Taichi builds every kernel's IR from its Python AST in each process, also when its offline cache then
    finds the compiled kernel, and for every AST node renders a position message, the source lines wrapped
    and underlined by textwrap, in case a compile error needs it: about half a second of a warm start-up here
    (docs/performance.md). The message keeps the file, line and source line; only the rendering goes. The
    position is not part of the offline cache's key, so cached kernels are found as before."""
    try:
        from taichi.lang.ast.ast_transformer_utils import ASTTransformerContext
    except ImportError:  # pragma: no cover - another Taichi layout keeps its own rendering
        return
    if not hasattr(ASTTransformerContext, "get_pos_info"):  # pragma: no cover
        return

    def get_pos_info(self, node) -> str:
        return (f'File "{self.file}", line {node.lineno + self.lineno_offset}, in {self.func.func.__name__}:\n'
                f"{self.src[node.lineno - 1]}\n")

    ASTTransformerContext.get_pos_info = get_pos_info


def threads() -> int | None:
    return _threads
