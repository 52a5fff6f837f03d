"""The report of a results directory: Figure 2, the cooperative table, Table 2's cross-play, the multiwalker table,
paired statistics and reward recovery, generated from the cell records alone (``report.md`` and ``figure2.png`` in
the directory).

Statistics: a cell's normalized score uses the expert and random references measured on its own evaluation seed.
Mean +- std are over seeds (sample std, ``ddof=1``). "MAGAIL - BC" is the per-seed paired difference of normalized
scores (same seed, same demonstrations, same evaluation states) with its 95% t-interval
(:mod:`sb3_magail.common.stats`); the words "above" and "met" appear only when that interval excludes zero (above)
or the shortfall (met: the interval of our normalized score lies entirely above the paper's value).

Multiwalker: failure rate and team return, mean +- std over seeds; "method - BC" is the per-seed paired difference
of failure rates, so a negative difference is fewer failures than BC (better). "below" / "above" (fewer / more
failures than BC) appear only when its 95% interval excludes zero, and the paper's claim (centralized MAGAIL fails
less often than BC) is "met" only when the interval lies below zero ("not met" when it lies above).
"""

from __future__ import annotations

import bisect
import datetime
import os
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_magail.experiments import paper
from sb3_magail.experiments.grid import METHODS, is_competitive, is_control
from sb3_magail.experiments.store import ResultsDir

FIGURE = "figure2.png"
REPORT = "report.md"
_ORDER = ("bc", "magail-bc", "gail", "centralized", "decentralized", "zero-sum")
#: the baselines of the paired table: imitation's BC, and MAGAIL's own start (its actors right after BC)
_PAIRED_BASELINES = ("bc", "magail-bc")


def _rank(method: str) -> tuple[int, str]:
    return (_ORDER.index(method) if method in _ORDER else len(_ORDER), method)


# ---------------------------------------------------------------------------------------------------------
# statistics
def paired(a: Sequence[float], b: Sequence[float]) -> dict[str, float]:
    """Paired difference ``a - b`` over seeds with its 95% interval and the verdict "above", "below" or "not
    shown" (:func:`sb3_magail.common.stats.verdict`)."""
    from sb3_magail.common.stats import paired_difference, verdict

    interval = paired_difference(a, b)
    return {
        "mean": interval.mean,
        "low": interval.low,
        "high": interval.high,
        "n": interval.n,
        "verdict": verdict(interval),
    }


def met_verdict(values: Sequence[float], target: float) -> tuple[str, float, float]:
    """("met" | "not met" | "not shown", low, high): "met" only when the 95% interval of the mean of ``values``
    lies above ``target`` (it excludes the shortfall)."""
    from sb3_magail.common.stats import mean_interval, paired_difference, verdict

    interval = mean_interval(values)
    word = verdict(paired_difference(values, target), passed="met", failed="not met")
    return word, interval.low, interval.high


# ---------------------------------------------------------------------------------------------------------
# collecting the records
class Results:
    """The records of a results directory, indexed for the report."""

    def __init__(self, store: ResultsDir):
        self.store = store
        self.refs: dict[tuple[str, str, int], dict[str, Any]] = {}
        self.train: dict[tuple[str, str, int, str], dict[int, dict[str, Any]]] = defaultdict(dict)
        self.plays: dict[tuple[str, str, int, str], dict[int, dict[str, Any]]] = defaultdict(dict)
        self.failed: list[dict[str, Any]] = []
        self.records: list[dict[str, Any]] = []
        for record in store.records():
            self.records.append(record)
            if record.get("status") != "done":
                self.failed.append(record)
                continue
            c = record["config"]
            if c["kind"] == "reference":
                self.refs[(c["task"], c["expert"], c["seed"])] = record["result"]
            elif c["kind"] == "train":
                self.train[(c["task"], c["expert"], c["demos"], c["method"])][c["seed"]] = record
            elif c["kind"] == "crossplay":
                self.plays[(c["task"], c["expert"], c["demos"], c["method"])][c["seed"]] = record

    def normalized(self, task: str, expert: str, seed: int, score: float) -> float | None:
        from sb3_magail.evaluation import normalized_score

        ref = self.refs.get((task, expert, seed))
        if ref is None:
            return None
        return normalized_score(score, ref["random"]["team_mean"], ref["expert"]["team_mean"])

    def per_seed(self, key: tuple[str, str, int, str]) -> dict[int, tuple[float, float | None]]:
        """seed -> (team score, normalized score) of a (task, expert, demos, method)."""
        task, expert = key[0], key[1]
        out = {}
        for seed, record in sorted(self.train.get(key, {}).items()):
            score = record["result"]["score"]["team_mean"]
            out[seed] = (score, self.normalized(task, expert, seed, score))
        return out

    def keys(self, competitive: bool, control: bool = False) -> list[tuple[str, str, int, str]]:
        """Training keys of the particle tasks of one kind (competitive or cooperative), or of the multiwalker
        experiment with ``control``."""

        def order(k):
            return (k[0], k[1], k[2], _rank(k[3]))

        if control:
            return sorted((k for k in self.train if is_control(k[0])), key=order)
        return sorted(
            (k for k in self.train if not is_control(k[0]) and is_competitive(k[0]) == competitive), key=order
        )

    def values(self, key: tuple[str, str, int, str], field: str) -> dict[int, float]:
        """seed -> a score field (``team_mean``, ``failure_rate``) of a (task, expert, demos, method)."""
        return {s: r["result"]["score"][field] for s, r in sorted(self.train.get(key, {}).items())}


def _label(method: str) -> str:
    return METHODS[method].label if method in METHODS else method


def _pm(values: Sequence[float], digits: int = 3) -> str:
    values = [v for v in values if v is not None]
    if not values:
        return "-"
    if len(values) == 1:
        return f"{values[0]:.{digits}f}"
    return f"{np.mean(values):.{digits}f} +- {np.std(values, ddof=1):.{digits}f}"


def _num(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _interval(stat: dict[str, float], digits: int = 3) -> str:
    if not np.isfinite(stat["low"]):
        return f"{stat['mean']:+.{digits}f}"
    return f"{stat['mean']:+.{digits}f} [{stat['low']:+.{digits}f}, {stat['high']:+.{digits}f}]"


# ---------------------------------------------------------------------------------------------------------
# figure
def figure(results: Results, path: Path) -> bool:
    """Figure 2: normalized score against demonstrations, a line per method, error bars over seeds (std), the
    paper's values dashed. One panel per (expert protocol, cooperative task). Returns whether it was drawn."""
    panels = sorted({(k[1], k[0]) for k in results.keys(competitive=False)})
    if not panels:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    experts = sorted({e for e, _ in panels})
    tasks = sorted({t for _, t in panels})
    fig, axes = plt.subplots(len(experts), len(tasks), figsize=(5 * len(tasks), 3.6 * len(experts)), squeeze=False)
    colors = {m: f"C{i}" for i, m in enumerate(_ORDER)}
    for r, expert in enumerate(experts):
        for c, task in enumerate(tasks):
            ax = axes[r][c]
            methods = sorted({k[3] for k in results.train if k[0] == task and k[1] == expert}, key=_rank)
            for method in methods:
                xs, ys, es = [], [], []
                for key in sorted(k for k in results.train if k[:2] == (task, expert) and k[3] == method):
                    norms = [n for _, n in results.per_seed(key).values() if n is not None]
                    if norms:
                        xs.append(key[2])
                        ys.append(np.mean(norms))
                        es.append(np.std(norms, ddof=1) if len(norms) > 1 else 0.0)
                if xs:
                    ax.errorbar(xs, ys, yerr=es, marker="o", capsize=3, color=colors.get(method), label=_label(method))
                ref = paper.NORMALIZED.get(task, {}).get(method)
                if ref:
                    px = sorted(ref)
                    ax.plot(px, [ref[x] for x in px], "--", color=colors.get(method), alpha=0.6)
            ax.set_title(f"{task}, {expert} expert")
            ax.set_xlabel("demonstrations")
            ax.set_ylabel("normalized score")
            ax.grid(alpha=0.3)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7, loc="lower right")
            else:  # the panel grid is every protocol by every task; this pair has no scored training cell yet
                ax.text(0.5, 0.5, "no scores yet", ha="center", va="center", transform=ax.transAxes)
    fig.suptitle("Figure 2: ours solid (mean +- std over seeds),\nthe paper dashed", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


# ---------------------------------------------------------------------------------------------------------
# tables
def cooperative_table(results: Results) -> list[str]:
    keys = results.keys(competitive=False)
    if not keys:
        return []
    lines = [
        "| task | expert | demos | method | seeds | team score | normalized | paper | vs paper (95% interval) |",
        "| --- | --- | ---: | --- | ---: | ---: | ---: | ---: | --- |",
    ]
    for key in keys:
        task, expert, demos, method = key
        seeds = results.per_seed(key)
        scores = [s for s, _ in seeds.values()]
        norms = [n for _, n in seeds.values() if n is not None]
        target = paper.NORMALIZED.get(task, {}).get(method, {}).get(demos)
        verdict = "-"
        if target is not None and norms:
            word, low, high = met_verdict(norms, target)
            verdict = word + (f" ([{low:.3f}, {high:.3f}])" if np.isfinite(low) else "")
        lines.append(
            f"| {task} | {expert} | {demos} | {_label(method)} | {len(seeds)} | {_pm(scores, 2)} | {_pm(norms)} | "
            f"{'-' if target is None else f'{target:.2f}'} | {verdict} |"
        )
    return lines


def references_table(results: Results) -> list[str]:
    if not results.refs:
        return []
    grouped: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for (task, expert, _), ref in sorted(results.refs.items()):
        if not is_control(task):  # the multiwalker references are in its own table
            grouped[(task, expert)].append(ref)
    if not grouped:
        return []
    lines = ["| task | expert | seeds | expert team score | random team score |", "| --- | --- | ---: | ---: | ---: |"]
    for (task, expert), refs in grouped.items():
        lines.append(
            f"| {task} | {expert} | {len(refs)} | {_pm([r['expert']['team_mean'] for r in refs], 2)} | "
            f"{_pm([r['random']['team_mean'] for r in refs], 2)} |"
        )
    return lines


def paired_table(results: Results) -> list[str]:
    rows = []
    for key in results.keys(competitive=False):
        task, expert, demos, method = key
        if method in _PAIRED_BASELINES or not METHODS.get(method, METHODS["centralized"]).is_magail:
            continue
        ours = results.per_seed(key)
        for baseline in _PAIRED_BASELINES:
            base = results.per_seed((task, expert, demos, baseline))
            seeds = sorted(s for s in ours if s in base and ours[s][1] is not None and base[s][1] is not None)
            if not seeds:
                continue
            stat = paired([ours[s][1] for s in seeds], [base[s][1] for s in seeds])
            rows.append(
                f"| {task} | {expert} | {demos} | {_label(method)} - {_label(baseline)} | {len(seeds)} | "
                f"{_interval(stat)} | {stat['verdict']} |"
            )
    if not rows:
        return []
    return [
        "| task | expert | demos | difference | paired seeds | mean [95% interval] | verdict |",
        "| --- | --- | ---: | --- | ---: | --- | --- |",
        *rows,
    ]


def _agent_return(task: str, per_agent: dict[str, float]) -> float:
    from sb3_magail.envs import get_task
    from sb3_magail.experiments.recovery import agent_side

    roles = get_task(task).roles
    agent_roles = agent_side(task)[0]
    values = [v for a, v in per_agent.items() if roles.get(a, a) in agent_roles]
    return float(np.mean(values))


def crossplay_table(results: Results) -> list[str]:
    if not results.plays:
        return []
    lines = [
        "| task | demos | method | seeds | BC agent vs method's adversary | paper | method's agent vs BC adversary | "
        "paper | agent - BC agent (95% interval) |",
        "| --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    keys = sorted(results.plays, key=lambda k: (k[0], k[1], k[2], _rank(k[3])))
    for key in keys:
        task, expert, demos, method = key
        plays = results.plays[key]
        a = [r["result"]["bc_agent_vs_method_adversary"]["agent_return"] for r in plays.values()]
        b = [r["result"]["method_agent_vs_bc_adversary"]["agent_return"] for r in plays.values()]
        ref = paper.CROSS_PLAY.get(task, {}).get(method, (None, None))
        diff = "-"
        base = results.plays.get((task, expert, demos, "bc"), {})
        seeds = sorted(s for s in plays if s in base)
        if method != "bc" and seeds:
            stat = paired(
                [plays[s]["result"]["method_agent_vs_bc_adversary"]["agent_return"] for s in seeds],
                [base[s]["result"]["method_agent_vs_bc_adversary"]["agent_return"] for s in seeds],
            )
            diff = f"{_interval(stat, 2)}: {stat['verdict']}"
        lines.append(
            f"| {task} | {demos} | {_label(method)} | {len(plays)} | {_pm(a, 2)} | "
            f"{_num(ref[0])} | {_pm(b, 2)} | {_num(ref[1])} | {diff} |"
        )
    refs = sorted({(t, e) for t, e, _ in results.refs if is_competitive(t)})
    for task, expert in refs:
        seeds = [s for t, e, s in results.refs if (t, e) == (task, expert)]
        ex = [_agent_return(task, results.refs[(task, expert, s)]["expert"]["per_agent"]) for s in seeds]
        rn = [_agent_return(task, results.refs[(task, expert, s)]["random"]["per_agent"]) for s in seeds]
        lines.append(f"| {task} | - | expert vs expert | {len(seeds)} | {_pm(ex, 2)} | - | - | - | - |")
        lines.append(f"| {task} | - | random vs random | {len(seeds)} | {_pm(rn, 2)} | - | - | - | - |")
    return lines


def multiwalker_table(results: Results) -> list[str]:
    """The multiwalker experiment: references and methods (failure rate, team return), then the paired
    method - BC failure-rate differences (module docstring)."""
    keys = results.keys(competitive=False, control=True)
    ref_groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for (task, expert, _), ref in sorted(results.refs.items()):
        if is_control(task):
            ref_groups[(task, expert)].append(ref)
    if not keys and not ref_groups:
        return []
    lines = [
        "| task | demos | policy | seeds | failure rate | team return | paper (failure rate, reward) |",
        "| --- | ---: | --- | ---: | ---: | ---: | --- |",
    ]
    for (task, expert), refs in ref_groups.items():
        own = [r["expert_on_demo_task"] for r in refs if "expert_on_demo_task" in r]
        rows = [(f"expert ({expert}) on {task}", [r["expert"] for r in refs])]
        if own:
            rows.append((f"expert ({expert}) on {own[0]['task']}, its own ground", own))
        rows.append((f"random on {task}", [r["random"] for r in refs]))
        for label, scores in rows:
            lines.append(
                f"| {task} | - | {label} | {len(scores)} | {_pm([s.get('failure_rate') for s in scores])} | "
                f"{_pm([s['team_mean'] for s in scores], 2)} | - |"
            )
    for key in keys:
        task, _, demos, method = key
        fail, ret = results.values(key, "failure_rate"), results.values(key, "team_mean")
        ref = paper.MULTIWALKER.get(method)
        lines.append(
            f"| {task} | {demos} | {_label(method)} | {len(fail)} | {_pm(list(fail.values()))} | "
            f"{_pm(list(ret.values()), 2)} | {'-' if ref is None else f'{ref[0]:.3f}, {ref[1]:.2f}'} |"
        )
    rows = []
    words = {"below": "below (fewer failures than BC)", "above": "above (more failures than BC)"}
    for key in keys:
        task, expert, demos, method = key
        if method == "bc":
            continue
        bc_key = (task, expert, demos, "bc")
        fail, bc_fail = results.values(key, "failure_rate"), results.values(bc_key, "failure_rate")
        ret, bc_ret = results.values(key, "team_mean"), results.values(bc_key, "team_mean")
        seeds = sorted(set(fail) & set(bc_fail))
        if not seeds:
            continue
        stat = paired([fail[s] for s in seeds], [bc_fail[s] for s in seeds])
        gain = paired([ret[s] for s in seeds], [bc_ret[s] for s in seeds])
        claim = "-"
        if method == "centralized":
            claim = {"below": "met", "above": "not met"}.get(stat["verdict"], "not shown")
        rows.append(
            f"| {task} | {demos} | {_label(method)} - BC | {len(seeds)} | {_interval(stat)} | "
            f"{words.get(stat['verdict'], stat['verdict'])} | {_interval(gain, 2)} | {claim} |"
        )
    if rows:
        lines += [
            "",
            "| task | demos | difference | paired seeds | failure rate: mean [95% interval] | verdict | "
            "team return: mean [95% interval] | the paper's claim |",
            "| --- | ---: | --- | ---: | --- | --- | --- | --- |",
            *rows,
        ]
    return lines


def recovery_table(results: Results) -> list[str]:
    rows = []
    for competitive, control in ((False, False), (True, False), (False, True)):
        for key in results.keys(competitive, control):
            recs = [r["result"].get("reward_recovery") for r in results.train[key].values()]
            recs = [r for r in recs if r]
            if not recs:
                continue
            cells = []
            for source in ("expert", "policy"):
                for stat in ("pearson", "spearman"):
                    cells.append(_pm([r[source]["episode"][stat] for r in recs], 2))
                cells.append(_pm([r[source]["step"]["pearson"] for r in recs], 2))
            task, expert, demos, method = key
            rows.append(f"| {task} | {expert} | {demos} | {_label(method)} | {len(recs)} | " + " | ".join(cells) + " |")
    if not rows:
        return []
    return [
        "| task | expert | demos | method | seeds | expert: episode Pearson | Spearman | step Pearson | "
        "policy: episode Pearson | Spearman | step Pearson |",
        "| --- | --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        *rows,
    ]


def timing_table(results: Results) -> list[str]:
    """Wall time per training cell by task, expert protocol and method: mean and range over the cells, and the
    mean on each day the cells started (UTC), since a shared machine's speed differs from day to day."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for record in results.records:
        if record.get("status") == "done" and record["config"]["kind"] == "train":
            c = record["config"]
            groups[(c["task"], c["expert"], c["method"])].append(record)
    if not groups:
        return []
    lines = [
        "| task | expert | method | cells | wall time per cell | min - max | env steps per cell | "
        "env steps/s (training) | mean by start day (cells) |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for (task, expert, method), recs in sorted(groups.items()):
        wall = [r["wall_seconds"] for r in recs]
        sps = [r["result"].get("steps_per_second") for r in recs if r["result"].get("steps_per_second")]
        lines.append(
            f"| {task} | {expert} | {_label(method)} | {len(recs)} | {np.mean(wall):.0f} s | "
            f"{min(wall):.0f} - {max(wall):.0f} s | {np.mean([r.get('env_steps', 0) for r in recs]):,.0f} | "
            f"{f'{np.mean(sps):,.0f}' if sps else '-'} | {_by_day(recs)} |"
        )
    return lines


def _by_day(records: Sequence[dict[str, Any]]) -> str:
    """``2026-12-17: 1226 s (3); 2026-12-21: 690 s (9)``: the mean wall time of the cells started on each day."""
    days: dict[str, list[float]] = defaultdict(list)
    for record in records:
        if minute := _minute(record.get("started")):
            days[minute[:10]].append(record["wall_seconds"])
    return "; ".join(f"{day}: {np.mean(wall):.0f} s ({len(wall)})" for day, wall in sorted(days.items())) or "-"


# ---------------------------------------------------------------------------------------------------------
# the commands behind the records
def _minute(stamp: Any) -> str | None:
    """``YYYY-MM-DD HH:MM`` of a logged UTC time stamp (runs log minutes, cells seconds), or ``None``."""
    try:
        return datetime.datetime.strptime(str(stamp)[:16], "%Y-%m-%d %H:%M").strftime("%Y-%m-%d %H:%M")
    except ValueError:
        return None


def unique_runs(lines: Sequence[dict]) -> list[dict]:
    """One entry per run of ``sessions.jsonl`` (a run logs a line when it starts and one when it ends; the last wins,
    in the order the runs started). Runs are told apart by their id, or by start minute and command when they have
    none, so two runs started in the same minute stay two."""
    runs: dict[Any, dict] = {}
    for line in lines:
        runs[line.get("run") or (line.get("started"), line.get("command"))] = line
    return list(runs.values())


def cells_by_command(sessions: Sequence[dict], records: Sequence[dict]) -> tuple[list[dict[str, Any]], int]:
    """Which logged command finished each finished cell: the run whose id the cell's record keeps (``"run"``), or for
    records without one (written before runs had ids) the latest run that started at or before the cell did.
    Returns one entry per distinct command (``command``, ``cells``, ``first`` and ``last`` day of its cells), in
    the order of their first cell, and the number of finished cells no logged run precedes."""
    runs = sorted((m, s.get("command", "?")) for s in sessions if (m := _minute(s.get("started"))))
    starts = [m for m, _ in runs]
    by_id = {s["run"]: s.get("command", "?") for s in sessions if s.get("run")}
    groups: dict[str, dict[str, Any]] = {}
    orphans = 0
    for record in records:
        if record.get("status") != "done":
            continue
        minute = _minute(record.get("started"))
        at = bisect.bisect_right(starts, minute) - 1 if minute else -1
        command = by_id.get(record.get("run")) or (runs[at][1] if at >= 0 else None)
        if command is None or minute is None:
            orphans += 1
            continue
        group = groups.setdefault(command, {"command": command, "cells": 0, "first": minute, "last": minute})
        group["cells"] += 1
        group["first"], group["last"] = min(group["first"], minute), max(group["last"], minute)
    return sorted(groups.values(), key=lambda g: g["first"]), orphans


def cell_count(n: int) -> str:
    """``1 cell``, ``2 cells``."""
    return f"{n} cell" if n == 1 else f"{n} cells"


def day_span(stamps: Sequence[str]) -> str:
    """``2026-12-15`` or ``2026-12-15 to 2026-12-21``: the first and last day of logged UTC time stamps."""
    days = sorted(str(stamp)[:10] for stamp in stamps)
    return days[0] if days[0] == days[-1] else f"{days[0]} to {days[-1]}"


def command_lines(sessions: Sequence[dict], records: Sequence[dict]) -> list[str]:
    """The page's lines on the commands behind its records: every command that finished cells here, with how many
    and on which days, and the last run logged."""
    groups, orphans = cells_by_command(sessions, records)

    lines = []
    if groups:
        lines.append(
            "- cells finished by each command (a cell counts for the run whose id its record keeps; a record "
            "without one, for the latest run logged before it started), earliest first:"
        )
        lines += [
            f"  - `{g['command']}`: {cell_count(g['cells'])}, {day_span([g['first'], g['last']])}" for g in groups
        ]
        if orphans:
            lines.append(f"  - no logged run before them: {cell_count(orphans)}")
    if sessions:
        last = sessions[-1]
        lines.append(
            f"- last run logged: `{last.get('command', '?')}` ({last.get('started', '?')}, "
            f"{last.get('cells', '?')} cells, {last.get('status', '?')})"
        )
    return lines


# ---------------------------------------------------------------------------------------------------------
# the page
def render(store: ResultsDir, figure_link: str | None = None, title: str | None = None) -> str:
    """The markdown report of a results directory (the figure is written next to the records)."""
    results = Results(store)
    drawn = figure(results, store.root / FIGURE)
    sessions = unique_runs(store.sessions())
    done = sum(1 for r in results.records if r.get("status") == "done")
    # The grid a directory is meant to hold is not recorded (a run may cover part of it, dry runs are not
    # logged), so the page gives the largest run logged here rather than calling it the plan.
    largest = max((s.get("cells", 0) for s in sessions), default=len(results.records))
    commits = sorted({r.get("commit", "?") for r in results.records})
    lines = [
        f"# {title or 'Reproduction of the paper: ' + store.root.name}",
        "",
        "Generated from the cell records of this directory by `sb3-magail reproduce --report-only --out "
        f"{store.root}`; do not edit by hand.",
        "",
        f"- cells finished: {done}; {len(results.failed)} failed"
        + (" (listed at the end)" if results.failed else "")
        + f"; the largest run logged here covered {largest} cells",
        *command_lines(sessions, results.records),
        f"- code: commit(s) {', '.join(commits) or '-'}; machine {(sessions or [{}])[-1].get('machine', '?')}",
        "- normalized score: `(R - R_random) / (R_expert - R_random)`, with the expert and the random policy measured "
        "on each cell's own evaluation seed in the same grid; team score: mean over agents of per-agent episode "
        "return on the true reward; mean +- std over seeds (sample std); 95% intervals are t-intervals over seeds",
        "",
    ]
    if drawn:
        link = figure_link or FIGURE
        lines += ["## Figure 2", "", f"![Figure 2]({link})", ""]
    sections = [
        ("Cooperative tasks", cooperative_table(results), _coop_note()),
        ("MAGAIL - BC, paired over seeds (normalized score)", paired_table(results), _paired_note()),
        ("References (expert and random, measured in this grid)", references_table(results), []),
        ("Table 2: competitive cross-play (agent side's episode return)", crossplay_table(results), _play_note()),
        ("Multiwalker: imitation on bumpy ground (failure rate)", multiwalker_table(results), _multiwalker_note()),
        ("Reward recovery (learned vs true reward, held-out rollouts)", recovery_table(results), _recovery_note()),
        ("Time", timing_table(results), []),
    ]
    for heading, table, note in sections:
        if table:
            lines += [f"## {heading}", "", *table, "", *note]
    if results.failed:
        lines += ["## Failed cells", "", "| cell | error |", "| --- | --- |"]
        for record in results.failed:
            error = str(record.get("error", "?")).splitlines()[0][:300].replace("|", "\\|")
            lines.append(f"| {record['key']} | {error} |")
        lines.append("")
    return "\n".join(lines)


def _coop_note() -> list[str]:
    return [
        'Paper: the normalized score from its tables. "vs paper": met when the 95% interval of our mean lies above the',
        "paper's value, not met when it lies below it, otherwise not shown (the interval holds the paper's value, or",
        "one seed gives no interval). The interval is printed after the verdict.",
        "",
    ]


def _paired_note() -> list[str]:
    return [
        "BC is imitation's behaviour cloning at its class defaults (the paper's baseline). MAGAIL's BC start is the",
        "MAGAIL cells' own actors right after their behaviour cloning (the zoo entry's `bc_pretrain_steps`, before the",
        "adversarial stage; the same actors bit for bit), so MAGAIL - MAGAIL's BC start is what the adversarial stage",
        'adds, and MAGAIL - BC also holds the difference between the two BC recipes. "above"/"below" only when the',
        '95% interval excludes zero, otherwise "not shown".',
        "",
    ]


def _play_note() -> list[str]:
    return [
        "Each row: the agent side's mean episode return (keep-away's agent, predator-prey's prey), mean +- std over",
        "seeds. The last column is the paired difference, over seeds, between this method's agent and the BC agent,",
        "both against the BC adversary. The paper's environment fork differs from mpe2, so compare directions and",
        "orderings, not raw values.",
        "",
    ]


def _multiwalker_note() -> list[str]:
    return [
        "The paper's section 5.2: the expert walks on flat ground with the heavy package (multiwalker-easy), the",
        "methods imitate its first demonstrations on bumpy ground with a lighter package (multiwalker-hard). Failure:",
        "an episode ends because a walker or the package fell. Every policy is evaluated with deterministic (mean)",
        "actions on the cell's evaluation seed; the expert and random rows are measured in this grid on the same",
        "seeds. BC is MAGAIL's own pretraining (the MAGAIL cells' actors before their adversarial stage). Mean +- std",
        "over seeds (sample std). Differences are method - BC per seed: negative is fewer failures than BC (better);",
        '"below"/"above" and "met"/"not met" only when the 95% t-interval excludes zero, otherwise "not shown". The',
        "paper's rewards come from the authors' multiwalker fork and are not on our scale.",
        "",
    ]


def _recovery_note() -> list[str]:
    return [
        "Correlation between the discriminator's reward to the generator and the true reward, per agent then averaged",
        "over agents: over episode returns (Pearson, Spearman) and over steps (Pearson), on held-out episodes of the",
        "expert and of the trained policy. MA-AIRL (Yu et al. 2019) reports this metric for MAGAIL and MA-AIRL.",
        "",
    ]


def write_report(root: str | os.PathLike) -> Path:
    """Regenerate ``report.md`` (and ``figure2.png``) in a results directory; returns the report's path."""
    store = ResultsDir(root)
    path = store.root / REPORT
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render(store) + "\n")
    return path


def utc_now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def update_doc(doc: str | os.PathLike, root: str | os.PathLike) -> Path:
    """Put a results directory's report into a markdown page, between ``<!-- reproduce: DIR -->`` and
    ``<!-- end reproduce: DIR -->`` (appended when the page has no such block; the rest of the page is kept, so a
    page can hold prose around several generated blocks). The figure link is made relative to the page."""
    doc, root = Path(doc), Path(root)
    store = ResultsDir(root)
    write_report(root)
    link = os.path.relpath(root / FIGURE, doc.parent)
    body = render(store, figure_link=link).split("\n")
    body = ["#" + line if line.startswith("#") else line for line in body]  # one level below the page's title
    name = os.path.relpath(root, doc.parent)
    begin, end = f"<!-- reproduce: {name} -->", f"<!-- end reproduce: {name} -->"
    block = "\n".join([begin, *body, end])
    text = doc.read_text() if doc.exists() else ""
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        text = head + block + rest.split(end, 1)[1]
    else:
        text = (text.rstrip("\n") + "\n\n" if text else "") + block + "\n"
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(text)
    return doc
