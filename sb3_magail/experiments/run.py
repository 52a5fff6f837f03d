"""Running the grid: :func:`reproduce` (``sb3-magail reproduce``) and the time estimates it plans with, on a process
pool or a Ray cluster.

::

    sb3-magail reproduce --quick                       # reduced grid, small budgets (<= 15 min on 2 cores)
    sb3-magail reproduce --tasks coop-nav coop-comm    # the cooperative grid at the zoo budgets
    sb3-magail reproduce --tasks multiwalker-hard      # the multiwalker experiment (10 demonstrations)
    sb3-magail reproduce --tasks multiwalker-bumpy     # the same on the calibrated bumpy ground
    sb3-magail reproduce --runner ray --address ray://head:10001 --out runs/full
    sb3-magail reproduce --report-only --out runs/full # regenerate report.md and figure2.png

The grid (:mod:`~sb3_magail.experiments.grid`) is tasks x expert protocols x demonstrations x methods x seeds,
plus the expert/random references of every (task, protocol, seed) and the cross-play of the competitive tasks;
the multiwalker experiment (``multiwalker-hard``, ``multiwalker-bumpy``) is one more task with its own protocol.
Each cell's JSON lands under ``--out`` (:mod:`~sb3_magail.experiments.store`); a rerun skips finished cells,
refuses cells recorded with another configuration, and reruns failed or interrupted ones. The report
(:mod:`~sb3_magail.experiments.report`) is regenerated from the directory after every run.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Mapping, Sequence
from typing import Any

from sb3_magail.errors import UsageError
from sb3_magail.experiments.backends import BACKENDS, default_jobs, expected_seconds, make_backend, run_cells
from sb3_magail.experiments.grid import (
    COOPERATIVE_TASKS,
    EXPERTS,
    MAGAIL_BC,
    METHODS,
    QUICK,
    SEEDS,
    Cell,
    Method,
    build_grid,
)
from sb3_magail.experiments.provenance import load_average, machine
from sb3_magail.experiments.report import cell_count, day_span, write_report
from sb3_magail.experiments.store import ConfigMismatchError, ResultsDir

#: seconds per unit of budget when no finished cell of the same (task, method) says better: per environment step of
#: MAGAIL's ``learn()`` and GAIL's generators (all agents; GAIL's BC folded in), per BC step (MAGAIL's pretraining,
#: BC's batches), plus a fixed overhead per cell (demonstrations, evaluation, reward recovery). Measured by the quick
#: grid in docs/reproduction/quick (2026-12-15 16:27 UTC) on this 2-core machine at load average ~5, where each of
#: its 2 workers got about a third of a core (docs/reproduction.md, "Status"); an idle machine is about 3 times
#: faster, and the finished cells of a results directory replace these as soon as there are some.
DEFAULT_RATES = {
    "magail": {"step": 1 / 540, "bc": 1 / 100, "overhead": 2.0},
    "bc": {"step": 0.0, "bc": 1 / 53, "overhead": 1.0},
    "gail": {"step": 1 / 260, "bc": 0.0, "overhead": 1.0},
    "reference": {"step": 0.0, "bc": 0.0, "overhead": 3.0},
    "crossplay": {"step": 0.0, "bc": 0.0, "overhead": 3.0},
}
#: the same for the tasks whose cells cost differently. Multiwalker runs on the PettingZoo games (no batched
#: simulator), evaluates 100 episodes of up to 500 steps, and its references also play the expert on flat ground.
#: Measured on this 2-core machine at load average ~3 (2026-12-16): the step rates (MAGAIL's learn(), MAGAIL's
#: BC steps, GAIL's steps and its BC's batches) in a reduced run of the multiwalker grid (2 seeds, 4000 joint steps
#: after 500 BC steps, GAIL one 2048-step round per walker, 2 workers); a reference cell at the grid's 100
#: episodes took 57 s on 1 worker; the other overheads (demonstrations, 100 evaluation episodes, reward recovery)
#: are scaled from that reference's steps per second
_MULTIWALKER_RATES = {
    "magail": {"step": 1 / 400, "bc": 1 / 170, "overhead": 40.0},
    "bc": {"step": 0.0, "bc": 1 / 170, "overhead": 25.0},
    "gail": {"step": 1 / 300, "bc": 1 / 200, "overhead": 25.0},
    "reference": {"step": 0.0, "bc": 0.0, "overhead": 60.0},
}
DEFAULT_TASK_RATES = {"multiwalker-hard": _MULTIWALKER_RATES, "multiwalker-bumpy": _MULTIWALKER_RATES}


def budgets(cell: Cell) -> tuple[float, float]:
    """(environment steps, BC steps) a cell trains for: MAGAIL's ``n_timesteps`` and ``bc_pretrain_steps``, GAIL's
    steps over all agents and its BC's batches, BC's batches; (0, 0) for the other kinds."""
    hp = cell.config.get("hyperparams", {}) if cell.kind == "train" else {}
    if "n_timesteps" in hp:
        return float(hp["n_timesteps"]), float(hp.get("bc_pretrain_steps", 10_000))
    if cell.config.get("trainer") == MAGAIL_BC:  # MAGAIL's pretraining alone (magail-bc; multiwalker's BC)
        return 0.0, float(hp.get("bc_pretrain_steps", 10_000))
    if "total_timesteps" in hp:
        from sb3_magail.envs import get_task

        n_agents = len(get_task(cell.task).roles)
        return float(hp["total_timesteps"]) * n_agents, float(hp.get("bc_kwargs", {}).get("n_batches", 10_000))
    return 0.0, float(hp.get("n_batches", 0))


def _kind(cell: Cell) -> str:
    if cell.kind != "train":
        return cell.kind
    method = METHODS.get(cell.method)
    return method.kind if method is not None else "bc"


def estimator(store: ResultsDir):
    """``estimate(cell) -> seconds``: the cell's budgets times the rates measured on the finished cells of the same
    kind, task, expert protocol and method in ``store``, or of the same kind, task and method under any protocol when
    its own has none, else :data:`DEFAULT_RATES`. The rates pool the days the cells ran on. A cell that starts from
    another's BC (``Cell.bc_from``) is charged no BC steps, and the BC rate is measured on the cells that ran their
    own."""
    measured: dict[tuple, list[dict[str, float | None]]] = {}
    for record in store.records():
        if record.get("status") != "done":
            continue
        c = record["config"]
        cell = Cell(c["kind"], c["task"], c["expert"], c["seed"], c.get("demos"), c.get("method"), config=c)
        steps, bc = budgets(cell)
        result = record.get("result", {})
        learn, bc_seconds = float(result.get("learn_seconds", 0.0)), float(result.get("bc_seconds", 0.0))
        if _kind(cell) == "bc" and "bc_seconds" not in result:  # the baseline BC's learn() is all BC steps
            learn, bc_seconds = 0.0, learn
        overhead = max(0.0, float(record.get("wall_seconds", 0.0)) - learn - bc_seconds)
        own_bc = bc and not result.get("bc_reused_from")
        rate = {
            "step": learn / steps if steps else 0.0,
            "bc": bc_seconds / bc if own_bc else None,
            "overhead": overhead,
        }
        measured.setdefault((c["kind"], c["task"], c.get("method")), []).append(rate)
        measured.setdefault((c["kind"], c["task"], c.get("method"), c["expert"]), []).append(rate)

    def mean(past: list[dict[str, float | None]], name: str, default: float) -> float:
        values = [p[name] for p in past if p[name] is not None]
        return sum(values) / len(values) if values else default

    def estimate(cell: Cell) -> float:
        defaults = {**DEFAULT_RATES, **DEFAULT_TASK_RATES.get(cell.task, {})}[_kind(cell)]
        past = measured.get((cell.kind, cell.task, cell.method, cell.expert)) or measured.get(
            (cell.kind, cell.task, cell.method)
        )
        rates = {k: mean(past, k, defaults[k]) for k in ("step", "bc", "overhead")} if past else defaults
        steps, bc = budgets(cell)
        if cell.bc_from is not None:  # it starts from its donor's actors (when the donor left them)
            bc = 0.0
        return rates["overhead"] + rates["step"] * steps + rates["bc"] * bc

    return estimate


def time_by_method(cells: Sequence[Cell], estimate) -> list[str]:
    """The expected time of ``cells`` by (task, expert protocol, method), in hours of one worker, longest first."""
    groups: dict[tuple[str, str, str], list[float]] = {}
    for cell in cells:
        groups.setdefault((cell.task, cell.expert, cell.method or cell.kind), []).append(estimate(cell))
    rows = sorted(groups.items(), key=lambda item: -sum(item[1]))
    return [
        f"  {task} {expert} {name}: {cell_count(len(times))}, {sum(times) / 3600:.1f} h of one worker"
        for (task, expert, name), times in rows
    ]


def time_finished(cells: Sequence[Cell], store: ResultsDir) -> list[str]:
    """What the finished cells of ``cells`` took, by expert protocol: how many, the sum of their wall times in hours
    of one worker, and the days they started on."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for cell in cells:
        record = store.record(cell.key)
        if record is not None and record.get("status") == "done":
            groups.setdefault(cell.expert, []).append(record)
    lines = []
    for expert, records in sorted(groups.items()):
        stamps = [r["started"] for r in records if r.get("started")]
        span = f" ({day_span(stamps)})" if stamps else ""
        hours = sum(float(r.get("wall_seconds", 0.0)) for r in records) / 3600
        lines.append(f"  finished, {expert} experts: {cell_count(len(records))}, {hours:.1f} h of one worker{span}")
    return lines


def reproduce(
    out: str | os.PathLike,
    tasks: Sequence[str] | None = None,
    demos: Sequence[int] | None = None,
    methods: Sequence[str] | None = None,
    seeds: Sequence[int] | None = None,
    experts: Sequence[str] | None = None,
    quick: bool = False,
    backend: str = "local",
    address: str | None = None,
    jobs: int | None = None,
    max_retries: int = 2,
    registry: Mapping[str, Method] | None = None,
    progress: bool = True,
    command: str | None = None,
    dry_run: bool = False,
    time_limit: float | None = None,
    method_kwargs: Mapping[str, Mapping[str, Any]] | None = None,
    demo_subsample: int = 1,
) -> dict[str, Any]:
    """Run (or resume) a grid into ``out`` and regenerate its report.

    Arguments left ``None`` take the full grid's values, or the quick grid's with ``quick``; ``demos=None`` gives each
    task its own default counts (the particle tasks 100-400, multiwalker the paper's 10). With ``time_limit``
    (seconds), only the cells expected to end within it are started; the rest are left for a rerun (see
    :func:`~sb3_magail.experiments.backends.run_cells`).

    ``method_kwargs`` (``{method: {keyword: value}}``) is laid over the methods' zoo hyperparameters
    (:func:`~sb3_magail.experiments.grid.build_grid`), and ``demo_subsample`` (every ``K``-th demonstrated
    transition) applies to every training cell (the same function).

    :return: ``{"done", "failed", "skipped", "deferred", "expected_seconds", "report"}``
    """
    registry = dict(METHODS if registry is None else registry)
    if quick:
        tasks = QUICK["tasks"] if tasks is None else tasks
        demos = QUICK["demos"] if demos is None else demos
        seeds = QUICK["seeds"] if seeds is None else seeds
        experts = QUICK["experts"] if experts is None else experts
    cells = build_grid(
        tasks=COOPERATIVE_TASKS if tasks is None else tasks,
        demos=demos,
        methods=list(registry) if methods is None else methods,
        seeds=SEEDS if seeds is None else seeds,
        experts=EXPERTS if experts is None else experts,
        quick=quick,
        registry=registry,
        method_kwargs=method_kwargs,
        demo_subsample=demo_subsample,
    )
    if backend not in BACKENDS:
        raise UsageError(f"unknown runner {backend!r}; expected one of {BACKENDS}")
    if time_limit is not None and time_limit <= 0:
        raise UsageError(f"time_limit must be > 0 seconds, got {time_limit}")
    store = ResultsDir(out)
    try:
        store.check(cells)
    except ConfigMismatchError as exc:
        if not dry_run:
            raise
        # a dry run still estimates from the directory's cells (their rates), counting the mismatched ones as to do
        print(f"reproduce: a run here would be refused: {exc}", flush=True)
    estimate = estimator(store)
    todo = [c for c in cells if not store.finished(c)]
    n_jobs = jobs or default_jobs()
    expected = expected_seconds(todo, estimate, n_jobs)
    print(
        f"reproduce: {len(cells)} cells, {len(cells) - len(todo)} already finished in {store.root}; expected time of "
        f"the other {len(todo)}: {expected / 3600:.1f} h ({expected / 60:.0f} min) on {n_jobs} worker(s)",
        flush=True,
    )
    summary: dict[str, Any] = {
        "expected_seconds": expected,
        "done": 0,
        "failed": 0,
        "skipped": len(cells) - len(todo),
        "deferred": 0,
    }
    if dry_run:
        for line in time_finished(cells, store) + time_by_method(todo, estimate):
            print(line)
        return summary
    now = time.time()
    session = {
        "command": command or "sb3_magail.experiments.reproduce(...)",
        "started": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime(now)),
        "run": f"{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime(now))}-{socket.gethostname()}-{os.getpid()}",
        "cells": len(cells),
        "backend": backend,
        "jobs": n_jobs,
        "machine": machine(),
        "load_average": load_average(),
    }
    store.log_session({**session, "status": "running"})  # so that a report drawn mid-run names its command
    start = time.perf_counter()
    try:
        runner = make_backend(backend, store, jobs, address, registry, session["run"])
        counts = run_cells(
            cells, store, runner, max_retries=max_retries, estimate=estimate, progress=progress, time_limit=time_limit
        )
        summary.update(counts)
    finally:
        session["seconds"] = round(time.perf_counter() - start, 1)
        session.update({k: summary.get(k) for k in ("done", "failed", "deferred")}, status="finished")
        store.log_session(session)
        summary["report"] = str(write_report(store.root))
    return summary


__all__ = ["budgets", "estimator", "reproduce", "time_by_method", "time_finished"]
