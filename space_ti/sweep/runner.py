"""The sweep driver: skip what the database already holds, farm the rest out to worker processes (local
'spawn' pool or Dask), and store every finished run the moment it comes back."""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import time
from contextlib import contextmanager
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Callable

from space_ti.errors import SpaceError
from space_ti.sweep.db import Store, result_row
from space_ti.sweep.preset import Task
from space_ti.sweep.worker import init_worker, run_task


@dataclass
class SweepStats:
    planned: int = 0
    skipped: int = 0
    done: int = 0
    failed: int = 0
    robot_ticks: int = 0
    seconds: float = 0.0
    setup_seconds: float = 0.0  # summed over tasks: map loading and kernel compiles
    sim_seconds: float = 0.0    # summed over tasks: stepping only
    tasks: int = 0
    states_built: int = 0       # tasks that built a state (fields, kernels) rather than reusing one
    built_setup_seconds: float = 0.0  # the set-up of those tasks

    @property
    def runs_per_minute(self) -> float:
        return 60.0 * (self.done + self.failed) / self.seconds if self.seconds > 0 else 0.0

    @property
    def robot_ticks_per_second(self) -> float:
        return self.robot_ticks / self.seconds if self.seconds > 0 else 0.0

    @property
    def sim_robot_ticks_per_second(self) -> float:
        """Per worker, while stepping: the rate that does not depend on compile caching."""
        return self.robot_ticks / self.sim_seconds if self.sim_seconds > 0 else 0.0


def pending(tasks: list[Task], store: Store, retry_failed: bool) -> tuple[list[Task], int]:
    """Tasks trimmed to the runs still to do, and how many runs were skipped as already stored."""
    statuses = store.statuses()
    todo, skipped = [], 0
    for task in tasks:
        keep = [r for r in task.runs if statuses.get(r.key) is None or (retry_failed and statuses[r.key] == "failed")]
        skipped += len(task.runs) - len(keep)
        if keep:
            todo.append(Task(**{**task.__dict__, "runs": keep}))
    return todo, skipped


def _raise_on_sigterm(signum, frame):
    raise KeyboardInterrupt


class _Progress:
    def __init__(self, total: int, quiet: bool):
        from tqdm import tqdm

        self.bar = tqdm(total=total, unit="run", desc="sweep", disable=quiet or total == 0, mininterval=0.5,
                        dynamic_ncols=True, file=sys.stderr)

    def update(self, stats: SweepStats, n: int) -> None:
        self.bar.set_postfix(failed=stats.failed, refresh=False)
        self.bar.update(n)

    def close(self) -> None:
        self.bar.close()


def _store_result(store: Store, task: Task, sweep: str, out: dict, stats: SweepStats) -> None:
    doc = task.to_dict()
    first = out["results"][0]
    setup = first.get("setup_seconds") or 0.0
    stats.setup_seconds += setup
    stats.sim_seconds += first.get("run_seconds") or 0.0
    stats.tasks += 1
    if out.get("new_state"):
        stats.states_built += 1
        stats.built_setup_seconds += setup
    if out.get("scene"):
        store.put_scene(out["scene"])
    for result in out["results"]:
        store.put(result_row(doc, sweep, result, out["versions"]))
        if result["status"] == "ok":
            stats.done += 1
            stats.robot_ticks += result["robot_ticks"]
        else:
            stats.failed += 1


class _Groups:
    """Tasks grouped by state key, handed out so that each worker keeps to one key while it lasts: a
    worker reuses the fields and compiled kernels of its last task when the next has the same key, and a
    compile of the fused tick costs more than most runs."""

    def __init__(self, tasks: list[Task]):
        self.left: dict[tuple, list[Task]] = {}
        for task in tasks:
            self.left.setdefault(task.state_key, []).append(task)

    def __bool__(self) -> bool:
        return bool(self.left)

    def take(self, last_key, busy_keys: set) -> Task:
        """The next task for a worker whose last task had `last_key`: more of the same key, else the largest
        group no other worker is on, else the largest group."""
        if last_key not in self.left:
            idle = [k for k in self.left if k not in busy_keys]
            last_key = max(idle or self.left, key=lambda k: len(self.left[k]))
        group = self.left[last_key]
        task = group.pop(0)
        if not group:
            del self.left[last_key]
        return task


def new_lane() -> ProcessPoolExecutor:
    """A single-process pool of one spawned worker with one Taichi thread."""
    ctx = multiprocessing.get_context("spawn")  # Taichi hangs in a child forked after ti.init
    return ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=init_worker)


@contextmanager
def worker_lanes(count: int):
    """`count` single-process pools (`new_lane`), so the caller decides which worker runs which task and
    may replace a lane's worker between tasks. Leaving the block by an exception terminates the tasks in
    flight."""
    lanes = [new_lane() for _ in range(max(1, count))]
    clean = False
    try:
        yield lanes
        clean = True
    finally:
        for pool in lanes:
            if not clean:
                # An interrupted caller must not wait for the tasks in flight: their results would be
                # dropped anyway. ProcessPoolExecutor has no public terminate (before Python 3.14).
                for proc in list(getattr(pool, "_processes", {}).values()):
                    proc.terminate()
            pool.shutdown(wait=True, cancel_futures=True)


def each_in_fresh_worker(fn, calls: list[tuple], workers: int):
    """Yield (k, fn(*calls[k])) as each call finishes, `workers` at a time, every call in a worker process of
    its own: a process finds in Taichi's offline cache only the kernels of the first state it makes (see
    `_local`), so a call that makes a state of its own loads in seconds what a used worker compiles again."""
    with worker_lanes(min(workers, len(calls))) as lanes:
        used = [False] * len(lanes)
        running: dict = {}  # future -> (lane, k)
        k = 0
        while k < len(calls) or running:
            for lane in range(len(lanes)):
                if k < len(calls) and lane not in {ln for ln, _ in running.values()}:
                    if used[lane]:
                        lanes[lane].shutdown(wait=True)
                        lanes[lane] = new_lane()
                    used[lane] = True
                    running[lanes[lane].submit(fn, *calls[k])] = (lane, k)
                    k += 1
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                _, done = running.pop(fut)
                yield done, fut.result()


def _local(todo: list[Task], workers: int, consume) -> None:
    with worker_lanes(min(workers, len(todo))) as lanes:
        groups = _Groups(todo)
        last_key: list = [None] * len(lanes)
        running: dict = {}  # future -> lane
        running_tasks: dict[int, Task] = {}
        # Each worker holds one task at a time, so an interrupt leaves nothing half-submitted behind.
        while groups or running:
            for lane in range(len(lanes)):
                if groups and lane not in running.values():
                    busy = {last_key[i] for i in running.values()}
                    task = groups.take(last_key[lane], busy)
                    if last_key[lane] not in (None, task.state_key):
                        # A new state key means a new state and its kernels. Taichi's offline cache finds
                        # a kernel compiled for the first state a process makes, but not for a later one
                        # (its fields have other ids), so a fresh worker loads in seconds what the old one
                        # would compile again (docs/performance.md).
                        lanes[lane].shutdown(wait=True)
                        lanes[lane] = new_lane()
                    last_key[lane] = task.state_key
                    running[lanes[lane].submit(run_task, task.to_dict())] = lane
                    running_tasks[lane] = task
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                lane = running.pop(fut)
                try:
                    out = fut.result()
                except BrokenProcessPool:
                    raise SpaceError("a worker process died (out of memory?); finished runs are stored, "
                                     "rerun the same command to resume") from None
                consume(running_tasks.pop(lane), out)


def _dask(todo: list[Task], workers: int, scheduler: str | None, consume) -> None:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise SpaceError("--executor dask needs Dask: pip install 'space-ti[cluster]'") from None
    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except OSError as exc:
            raise SpaceError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        # One thread per Dask worker process is what keeps Taichi's single-threaded init safe; each task
        # initialises Taichi with one CPU thread itself (run_task).
        futures = {client.submit(run_task, t.to_dict(), pure=False): t for t in todo}
        for fut in as_completed(futures):
            consume(futures[fut], fut.result())
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


EXECUTORS = ("local", "dask")


def run_sweep(tasks: list[Task], db_path, *, sweep: str | Callable[[Task], str], workers: int,
              executor: str = "local", scheduler: str | None = None, retry_failed: bool = False,
              quiet: bool = False) -> SweepStats:
    """Run the tasks' runs not yet stored into the database; `sweep` names the sweep each run is stored
    under, one name for all or a function of the task."""
    if executor not in EXECUTORS:
        raise SpaceError(f"unknown executor {executor!r} (choose from {', '.join(EXECUTORS)})")
    store = Store(db_path)
    stats = SweepStats()
    previous = signal.signal(signal.SIGTERM, _raise_on_sigterm)
    try:
        todo, stats.skipped = pending(tasks, store, retry_failed)
        stats.planned = sum(len(t.runs) for t in todo)
        progress = _Progress(stats.planned, quiet)
        start = time.perf_counter()

        def consume(task: Task, out: dict) -> None:
            _store_result(store, task, sweep if isinstance(sweep, str) else sweep(task), out, stats)
            stats.seconds = time.perf_counter() - start
            progress.update(stats, len(out["results"]))

        try:
            if todo and executor == "dask":
                _dask(todo, workers, scheduler, consume)
            elif todo:
                _local(todo, workers, consume)
        finally:
            progress.close()
            stats.seconds = time.perf_counter() - start
    finally:
        signal.signal(signal.SIGTERM, previous)
        store.close()
    return stats


def default_workers() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
