"""``reproduce``: the paper's experiments as one resumable grid (:mod:`sb3_magail.experiments`)."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from sb3_magail.cli.common import Command
from sb3_magail.errors import InputNotFoundError, UsageError
from sb3_magail.experiments.backends import BACKENDS
from sb3_magail.experiments.grid import (
    COOPERATIVE_TASKS,
    DEMOS,
    EXPERTS,
    GRID_ALIASES,
    LOW_DEMOS,
    METHODS,
    MULTIWALKER,
    SEEDS,
    TASKS,
)


def _method_kwargs(text: str) -> dict[str, dict]:
    """``--method-kwargs``: a JSON object of JSON objects, ``{method: {keyword: value}}``."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not valid JSON ({exc}): {text!r}") from None
    if not isinstance(value, dict) or not all(isinstance(v, dict) for v in value.values()):
        raise argparse.ArgumentTypeError(f"expected {{method: {{keyword: value}}}}, got {text!r}")
    return value


def _reproduce_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--quick",
        action="store_true",
        help="reduced grid (one cooperative and one competitive task, "
        "2 demonstration counts, every method, 2 seeds, small budgets)",
    )
    p.add_argument(
        "--tasks",
        nargs="+",
        default=None,
        help=f"task ids (default: {' '.join(COOPERATIVE_TASKS)}; all: {' '.join(TASKS)}; "
        + ", ".join(f"{a} = {t}" for a, t in GRID_ALIASES.items())
        + ")",
    )
    p.add_argument(
        "--demos",
        nargs="+",
        type=int,
        default=None,
        help=f"demonstration counts (default: each task's own, {' '.join(map(str, DEMOS))} for the particle tasks "
        f"and the paper's {' '.join(map(str, MULTIWALKER['demos']))} for the multiwalker tasks, whose bundled set "
        f"holds 50 episodes; the low counts where BC is not saturated: {' '.join(map(str, LOW_DEMOS))})",
    )
    p.add_argument(
        "--demo-subsample",
        type=int,
        default=1,
        metavar="K",
        help="keep every K-th transition of each demonstration episode (Ho & Ermon 2016: 20; default 1: all; "
        "recorded in the cells: use a results directory of its own)",
    )
    p.add_argument("--methods", nargs="+", default=None, choices=sorted(METHODS), help="methods (default: all)")
    p.add_argument("--seeds", nargs="+", type=int, default=None, help=f"seeds (default {SEEDS})")
    p.add_argument(
        "--experts",
        nargs="+",
        default=None,
        choices=EXPERTS,
        help="expert protocols of the cooperative tasks (default: both)",
    )
    p.add_argument(
        "--out", default=None, help="results directory (default: reproduce-results, or reproduce-quick with --quick)"
    )
    runner = p.add_mutually_exclusive_group()
    runner.add_argument(
        "--runner", default="local", choices=BACKENDS, help="where the cells run: local processes or Ray"
    )
    runner.add_argument(
        "--backend",
        dest="backend_runner",
        default=None,
        choices=BACKENDS,
        help="deprecated name of --runner (elsewhere --backend names the simulator)",
    )
    p.add_argument("--address", default=None, help="Ray cluster address (--runner ray; default: a local cluster)")
    p.add_argument("--jobs", type=int, default=None, help="cells at once (default: the CPUs available)")
    p.add_argument("--max-retries", type=int, default=2, help="reruns of a cell whose worker died")
    p.add_argument(
        "--time-limit",
        type=float,
        default=None,
        metavar="MINUTES",
        help="start only the cells expected to end within this many minutes; a rerun does the rest",
    )
    p.add_argument(
        "--method-kwargs",
        type=_method_kwargs,
        default=None,
        metavar="JSON",
        help='keywords laid over methods\' zoo hyperparameters in every cell, e.g. \'{"centralized": {"n_timesteps": '
        '50000}, "bc": {"n_batches": 5000}}\' (recorded in the cells: use a results directory of their own)',
    )
    p.add_argument("--dry-run", action="store_true", help="print the grid's size and expected time, run nothing")
    p.add_argument("--report-only", action="store_true", help="only regenerate report.md and figure2.png")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--doc", default=None, help="also put the report into this markdown page (its block for --out)")


def reproduce_cmd(args: argparse.Namespace) -> int:
    """The paper's experiments as one resumable grid (Figure 2, Table 2, reward recovery), local or on Ray."""
    from sb3_magail.experiments import reproduce
    from sb3_magail.experiments.report import update_doc, write_report

    out = args.out or ("reproduce-quick" if args.quick else "reproduce-results")
    if args.backend_runner is not None:
        print("sb3-magail reproduce: --backend is deprecated here; write --runner", file=sys.stderr)
        args.runner = args.backend_runner
    if args.jobs is not None and args.jobs < 1:
        raise UsageError(f"--jobs must be >= 1, got {args.jobs}")
    if args.time_limit is not None and args.time_limit <= 0:
        raise UsageError(f"--time-limit must be > 0 minutes, got {args.time_limit}")
    if args.report_only:
        if not (Path(out) / "cells").exists():
            raise InputNotFoundError(f"--report-only: {out} holds no results (no cells/ folder)")
        print(write_report(out))
        if args.doc:
            print(update_doc(args.doc, out))
        return 0
    argv = sys.argv[1:]
    summary = reproduce(
        out,
        tasks=args.tasks,
        demos=args.demos,
        methods=args.methods,
        seeds=args.seeds,
        experts=args.experts,
        quick=args.quick,
        backend=args.runner,
        address=args.address,
        jobs=args.jobs,
        max_retries=args.max_retries,
        progress=not args.no_progress,
        command="sb3-magail " + " ".join(shlex.quote(a) for a in argv),
        dry_run=args.dry_run,
        time_limit=None if args.time_limit is None else args.time_limit * 60,
        method_kwargs=args.method_kwargs,
        demo_subsample=args.demo_subsample,
    )
    if args.doc and not args.dry_run:
        update_doc(args.doc, out)
    if not args.dry_run:
        print(
            f"reproduce: {summary['done']} cells done, {summary['failed']} failed, {summary['skipped']} skipped"
            + (f", {summary['deferred']} left for a rerun (--time-limit)" if summary.get("deferred") else "")
            + f"; report {summary['report']}"
        )
    return 1 if summary.get("failed") else 0


COMMANDS = [
    Command("reproduce", _reproduce_args, reproduce_cmd, "sb3-magail reproduce --quick --out reproduce-quick"),
]
