"""Where cells run: a local process pool or a Ray cluster, behind one scheduler.

The scheduler (:func:`run_cells`) hands each unfinished cell whose dependencies are done to a backend,
``jobs`` at a time, and stores what comes back. A cell that reuses another's BC (``Cell.bc_from``) waits until
that one has ended, done or failed. Both backends run :func:`~sb3_magail.experiments.cells.execute`
and return the same record, so a grid may be run partly on one and partly on the other.

- ``local``: a pool of ``jobs`` spawned processes, one cell at a time each; a worker that dies (killed, out of
  memory) takes only its own cell with it and is replaced. Workers write their records into the results directory.
- ``ray``: every cell is a Ray task (one CPU) on an existing cluster (``address``) or a local one started here;
  its record and model come back to the driver, which writes them, so workers need no shared filesystem.

A cell whose worker dies is rerun up to ``max_retries`` times, then recorded as failed; a cell that raises is
recorded as failed at once (its error is deterministic). Either way the grid goes on.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from sb3_magail.common.scoped import environment_defaults
from sb3_magail.errors import UsageError
from sb3_magail.experiments.cells import execute
from sb3_magail.experiments.grid import Cell, Method
from sb3_magail.experiments.provenance import git_commit, versions
from sb3_magail.experiments.store import ResultsDir

#: environment of every worker: one BLAS/OpenMP thread (the machine's cores are the pool's)
WORKER_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
BACKENDS = ("local", "ray")


def default_jobs() -> int:
    """Worker processes of the local pool: one per core available to this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


# ---------------------------------------------------------------------------------------------------------
# local
def _exit_with_parent(parent: int) -> None:
    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(1.0)

    threading.Thread(target=watch, daemon=True).start()


def _local_worker(conn, root: str, registry: Mapping[str, Method] | None, parent: int, run: str | None) -> None:
    """A pool process: runs the cells it receives, writes their records, and reports each key back."""
    _exit_with_parent(parent)
    store = ResultsDir(root)
    while True:
        cell = conn.recv()
        if cell is None:
            return
        record, artifacts = execute(cell, store.inputs(cell), dict(registry) if registry else None, run)
        store.write(record, artifacts)
        conn.send(cell.key)


class LocalBackend:
    """A pool of ``jobs`` spawned processes, each running one cell at a time; a process that dies is replaced, and
    only the cell it was running is lost.

    :param store: the results directory (the workers write their records there)
    :param jobs: processes
    :param registry: the methods (pickled by reference into the workers)
    :param run: the run id the records keep (``"run"``), or ``None``
    """

    name = "local"

    def __init__(
        self, store: ResultsDir, jobs: int, registry: Mapping[str, Method] | None = None, run: str | None = None
    ):
        self.store = store
        self.jobs = jobs
        self.registry = registry
        self.run = run
        self._context = multiprocessing.get_context("spawn")
        self._idle: list[tuple[Any, Any]] = []
        self._busy: dict[Any, tuple[Any, Cell]] = {}  # connection -> (process, cell)

    @property
    def _running(self) -> dict[Any, Cell]:
        return {conn: cell for conn, (_, cell) in self._busy.items()}

    def free(self) -> int:
        return self.jobs - len(self._busy)

    def submit(self, cell: Cell) -> None:
        if self._idle:
            process, conn = self._idle.pop()
        else:
            conn, child = self._context.Pipe()
            process = self._context.Process(
                target=_local_worker,
                args=(child, str(self.store.root), self.registry, os.getpid(), self.run),
                daemon=True,
            )
            with environment_defaults(WORKER_ENV):  # the workers' environment, not the driver's
                process.start()
            child.close()
        conn.send(cell)
        self._busy[conn] = (process, cell)

    def wait(self, timeout: float) -> list[tuple[Cell, dict[str, Any] | None, dict[str, bytes], str]]:
        """Cells that ended: ``(cell, {"written": True} or None, artifacts, reason)``; ``None`` when the worker died."""
        if not self._busy:
            return []
        from multiprocessing.connection import wait

        sentinels = {process.sentinel: conn for conn, (process, _) in self._busy.items()}
        ready = wait([*self._busy, *sentinels], timeout=timeout)
        ended = []
        for conn in {sentinels.get(r, r) for r in ready}:
            process, cell = self._busy.pop(conn)
            try:
                if not conn.poll():
                    raise EOFError
                key = conn.recv()
                if key != cell.key:
                    raise RuntimeError(f"worker reported {key!r} while running {cell.key!r}")
                self._idle.append((process, conn))
                ended.append((cell, {"written": True}, {}, ""))
            except (EOFError, OSError):
                process.join(5)
                conn.close()
                ended.append((cell, None, {}, f"worker process {process.pid} died (exit code {process.exitcode})"))
        return ended

    def close(self) -> None:
        for _, conn in self._idle:
            try:
                conn.send(None)
            except OSError:
                pass
        for process, _ in self._busy.values():
            process.terminate()
        for process, _ in [*self._idle, *self._busy.values()]:
            process.join(5)
        self._idle.clear()
        self._busy.clear()


# ---------------------------------------------------------------------------------------------------------
# ray
def ray_runtime_env(address: str | None = None) -> dict[str, Any]:
    """The runtime environment of the Ray workers: one BLAS thread and this very ``sb3_magail`` package. A local
    cluster imports it from where the driver does (``PYTHONPATH``); a remote one gets it uploaded
    (``py_modules``, about 12 MB with the bundled demonstrations and experts)."""
    import sb3_magail

    package = Path(sb3_magail.__file__).resolve().parent
    env_vars = dict(WORKER_ENV)
    if address is None:
        env_vars["PYTHONPATH"] = os.pathsep.join(p for p in (str(package.parent), os.environ.get("PYTHONPATH")) if p)
        return {"env_vars": env_vars}
    return {"env_vars": env_vars, "py_modules": [str(package)]}


def _ray_execute(cell: Cell, inputs: dict[str, bytes], registry: Mapping[str, Method] | None, run: str | None):
    for key, value in WORKER_ENV.items():
        os.environ.setdefault(key, value)
    return execute(cell, inputs, dict(registry) if registry else None, run)


class RayBackend:
    """Each cell a Ray task of one CPU; records come back to the driver.

    :param store: the results directory (written by the driver)
    :param jobs: tasks in flight at once (default: the cluster's CPUs)
    :param address: a Ray cluster's address; ``None`` starts a local cluster of ``jobs`` CPUs
    :param registry: the methods
    :param run: the run id the records keep (``"run"``), or ``None``
    """

    name = "ray"

    def __init__(
        self,
        store: ResultsDir,
        jobs: int | None = None,
        address: str | None = None,
        registry: Mapping[str, Method] | None = None,
        run: str | None = None,
    ):
        from sb3_magail.common.optional import require

        self.ray = require("ray", "ray", "--backend ray")
        self.store = store
        self.registry = registry
        self.run = run
        self._started = False
        if not self.ray.is_initialized():
            kwargs: dict[str, Any] = {"runtime_env": ray_runtime_env(address), "include_dashboard": False}
            if address is None:
                kwargs["num_cpus"] = jobs or default_jobs()
            self.ray.init(address=address, log_to_driver=False, **kwargs)
            self._started = True
        self.jobs = jobs or max(1, int(self.ray.cluster_resources().get("CPU", 1)))
        self._remote = self.ray.remote(num_cpus=1, max_retries=0)(_ray_execute)
        self._running: dict[Any, Cell] = {}

    def free(self) -> int:
        return self.jobs - len(self._running)

    def submit(self, cell: Cell) -> None:
        ref = self._remote.remote(cell, self.store.inputs(cell), self.registry, self.run)
        self._running[ref] = cell

    def wait(self, timeout: float):
        if not self._running:
            return []
        ready, _ = self.ray.wait(list(self._running), num_returns=1, timeout=timeout)
        ended = []
        for ref in ready:
            cell = self._running.pop(ref)
            try:
                record, artifacts = self.ray.get(ref)
            except (self.ray.exceptions.WorkerCrashedError, self.ray.exceptions.RayTaskError) as exc:
                ended.append((cell, None, {}, f"Ray task failed: {type(exc).__name__}: {str(exc)[-2000:]}"))
                continue
            self.store.write(record, artifacts)
            ended.append((cell, {"written": True}, artifacts, ""))
        return ended

    def close(self) -> None:
        for ref in self._running:
            self.ray.cancel(ref, force=True)
        self._running.clear()
        if self._started:
            self.ray.shutdown()


def make_backend(
    name: str,
    store: ResultsDir,
    jobs: int | None = None,
    address: str | None = None,
    registry: Mapping[str, Method] | None = None,
    run: str | None = None,
):
    if name == "local":
        if address is not None:
            raise UsageError("--address is for --runner ray")
        return LocalBackend(store, jobs or default_jobs(), registry, run)
    if name == "ray":
        return RayBackend(store, jobs, address, registry, run)
    raise UsageError(f"unknown runner {name!r}; expected one of {BACKENDS}")


# ---------------------------------------------------------------------------------------------------------
# the scheduler
def _failed_record(cell: Cell, reason: str, run: str | None) -> dict[str, Any]:
    record = {
        "key": cell.key,
        "config": cell.full_config(),
        "config_hash": cell.config_hash(),
        "versions": versions(),
        "commit": git_commit(),
        "status": "failed",
        "error": reason,
        "wall_seconds": 0.0,
    }
    if run is not None:
        record["run"] = run
    return record


#: expected seconds of finished cells before the remaining-time display scales by the run's pace
PACE_AFTER_SECONDS = 300.0


def run_cells(
    cells: Sequence[Cell],
    store: ResultsDir,
    backend: Any,
    max_retries: int = 2,
    estimate: Callable[[Cell], float] | None = None,
    progress: bool = True,
    on_finish: Callable[[Cell, dict[str, Any]], None] | None = None,
    time_limit: float | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> dict[str, int]:
    """Run every cell of ``cells`` not finished in ``store`` (failed ones again), dependencies first.

    :param cells: the grid
    :param store: the results directory
    :param backend: a :class:`LocalBackend` or :class:`RayBackend`
    :param max_retries: reruns of a cell whose worker died
    :param estimate: expected seconds of a cell, for the remaining-time display. Once cells of this run have
        finished, the display scales what is left by their pace: the wall seconds they took over the seconds they
        were expected to take (so a slower day than the one the rates were measured on shows in the estimate).
        The pace is applied only once the finished cells were expected to take :data:`PACE_AFTER_SECONDS` in all:
        a cell of a few seconds is mostly process start-up, and its ratio says nothing about the hours left
    :param progress: show a progress bar over cells
    :param on_finish: called with each cell and its stored record
    :param time_limit: seconds from the start after which no cell should still be running. A cell is started only
        if it is expected to end by then (its estimate, scaled by the run's pace once that is known); the others,
        and the cells that need them, are left unstarted and unrecorded, for a later run to pick up. Running cells
        are never stopped, so an estimate that is too low can overrun the limit by part of a cell
    :param clock: seconds, for the time limit and the display (a fake in tests)
    :return: counts ``{"done", "failed", "skipped", "deferred"}`` (deferred: left for a later run by ``time_limit``)
    """
    store.check(cells)
    pending = [c for c in cells if store.status(c.key) != "done"]
    counts = {"done": 0, "failed": 0, "skipped": len(cells) - len(pending), "deferred": 0}
    attempts: dict[str, int] = {}
    estimate = estimate or (lambda cell: 1.0)
    left_seconds = sum(estimate(c) for c in pending)
    bar = None
    if progress and sys.stderr.isatty():
        try:
            from tqdm.auto import tqdm

            bar = tqdm(total=len(pending), unit="cell", desc="reproduce", dynamic_ncols=True)
        except ImportError:  # tqdm comes with the baselines extra; without it, one line per cell
            pass
    n_total, start = len(pending), clock()
    took = {"wall": 0.0, "expected": 0.0}  # over this run's finished cells
    deferred: set[str] = set()

    def pace() -> float | None:
        """Wall over expected seconds of this run's finished cells, once there is enough of them to say."""
        if took["wall"] > 0 and took["expected"] >= PACE_AFTER_SECONDS:
            return took["wall"] / took["expected"]
        return None

    def fits(cell: Cell) -> bool:
        """Whether ``cell``, started now, is expected to end within the time limit."""
        if time_limit is None:
            return True
        return clock() - start + estimate(cell) * (pace() or 1.0) <= time_limit

    def finish(cell: Cell, record: dict[str, Any]) -> None:
        nonlocal left_seconds
        counts["done" if record.get("status") == "done" else "failed"] += 1
        expected = estimate(cell)
        left_seconds = max(0.0, left_seconds - expected)
        if record.get("status") == "done" and expected > 0:
            took["wall"] += float(record.get("wall_seconds", 0.0))
            took["expected"] += expected
        left = f"~{left_seconds / 60 / backend.jobs:.0f} min left (expected)"
        if (ratio := pace()) is not None:
            minutes = left_seconds * ratio / 60 / backend.jobs
            left = f"~{minutes:.0f} min left (expected, at this run's {ratio:.2f}x pace)"
        if bar is not None:
            bar.set_postfix_str(f"{record.get('status')} {cell.key}; {left}")
            bar.update(1)
        elif progress:
            n = counts["done"] + counts["failed"]
            print(
                f"[{(clock() - start) / 60:6.1f} min] {n}/{n_total} {record.get('status')} {cell.key} "
                f"({record.get('wall_seconds', 0):.0f} s); {left}",
                flush=True,
            )
        if on_finish is not None:
            on_finish(cell, record)

    running: set[str] = set()
    run = getattr(backend, "run", None)
    try:
        while pending or running:
            waiting = {c.key for c in pending} | running
            for cell in list(pending):
                if backend.free() <= 0:
                    break
                if cell.bc_from is not None and cell.bc_from in waiting:
                    continue  # a soft dependency: run after the cell whose BC it reuses, whatever that one's fate
                dep_status = [store.status(d) for d in cell.deps]
                if any(d in deferred for d in cell.deps) or (all(s == "done" for s in dep_status) and not fits(cell)):
                    pending.remove(cell)  # left for a later run: it would not end within the time limit
                    deferred.add(cell.key)
                    counts["deferred"] += 1
                    left_seconds = max(0.0, left_seconds - estimate(cell))
                elif all(s == "done" for s in dep_status):
                    pending.remove(cell)
                    backend.submit(cell)
                    running.add(cell.key)
                elif any(s == "failed" or (s is None and d not in waiting) for s, d in zip(dep_status, cell.deps)):
                    pending.remove(cell)
                    record = _failed_record(cell, f"a cell it needs did not finish: {list(cell.deps)}", run)
                    store.write(record)
                    finish(cell, record)
            for cell, written, _, reason in backend.wait(timeout=1.0):
                running.discard(cell.key)
                if written is None:
                    attempts[cell.key] = attempts.get(cell.key, 0) + 1
                    if attempts[cell.key] <= max_retries:
                        pending.insert(0, cell)
                        continue
                    record = _failed_record(cell, f"{reason}; gave up after {attempts[cell.key]} attempt(s)", run)
                    store.write(record)
                else:
                    record = store.record(cell.key) or {}
                finish(cell, record)
    finally:
        backend.close()
        if bar is not None:
            bar.close()
    return counts


def expected_seconds(cells: Sequence[Cell], estimate: Callable[[Cell], float], jobs: int) -> float:
    """Wall time of ``cells`` on ``jobs`` workers (longest-first greedy packing of the estimates)."""
    loads = [0.0] * max(1, jobs)
    for seconds in sorted((estimate(c) for c in cells), reverse=True):
        loads[loads.index(min(loads))] += seconds
    return max(loads) if cells else 0.0


__all__ = ["BACKENDS", "LocalBackend", "RayBackend", "default_jobs", "expected_seconds", "make_backend", "run_cells"]
