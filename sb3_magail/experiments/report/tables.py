"""The report's tables, each a list of markdown lines drawn from :class:`~.results.Results`."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from typing import Any

import numpy as np

from sb3_magail.common.stats import paired_difference, verdict
from sb3_magail.experiments import paper
from sb3_magail.experiments.grid import METHODS, is_competitive, is_control
from sb3_magail.experiments.report.results import (
    PAIRED_BASELINES,
    Results,
    fmt_interval,
    fmt_num,
    fmt_pm,
    met_verdict,
    method_label,
    method_rank,
    paired,
)
from sb3_magail.experiments.report.sessions import stamp_minute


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
            f"| {task} | {expert} | {demos} | {method_label(method)} | {len(seeds)} | {fmt_pm(scores, 2)} | "
            f"{fmt_pm(norms)} | "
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
            f"| {task} | {expert} | {len(refs)} | {fmt_pm([r['expert']['team_mean'] for r in refs], 2)} | "
            f"{fmt_pm([r['random']['team_mean'] for r in refs], 2)} |"
        )
    return lines


def paired_table(results: Results) -> list[str]:
    rows = []
    for key in results.keys(competitive=False):
        task, expert, demos, method = key
        if method in PAIRED_BASELINES or not METHODS.get(method, METHODS["centralized"]).is_magail:
            continue
        ours = results.per_seed(key)
        for baseline in PAIRED_BASELINES:
            base = results.per_seed((task, expert, demos, baseline))
            seeds = sorted(s for s in ours if s in base and ours[s][1] is not None and base[s][1] is not None)
            if not seeds:
                continue
            stat = paired([ours[s][1] for s in seeds], [base[s][1] for s in seeds])
            rows.append(
                f"| {task} | {expert} | {demos} | {method_label(method)} - {method_label(baseline)} | {len(seeds)} | "
                f"{fmt_interval(stat)} | {stat['verdict']} |"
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
    from sb3_magail.envs.sides import declared_sides

    roles = get_task(task).roles
    agent_roles = declared_sides(task)[1]  # (adversary, agent)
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
    keys = sorted(results.plays, key=lambda k: (k[0], k[1], k[2], method_rank(k[3])))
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
            diff = f"{fmt_interval(stat, 2)}: {stat['verdict']}"
        lines.append(
            f"| {task} | {demos} | {method_label(method)} | {len(plays)} | {fmt_pm(a, 2)} | "
            f"{fmt_num(ref[0])} | {fmt_pm(b, 2)} | {fmt_num(ref[1])} | {diff} |"
        )
    refs = sorted({(t, e) for t, e, _ in results.refs if is_competitive(t)})
    for task, expert in refs:
        seeds = [s for t, e, s in results.refs if (t, e) == (task, expert)]
        ex = [_agent_return(task, results.refs[(task, expert, s)]["expert"]["per_agent"]) for s in seeds]
        rn = [_agent_return(task, results.refs[(task, expert, s)]["random"]["per_agent"]) for s in seeds]
        lines.append(f"| {task} | - | expert vs expert | {len(seeds)} | {fmt_pm(ex, 2)} | - | - | - | - |")
        lines.append(f"| {task} | - | random vs random | {len(seeds)} | {fmt_pm(rn, 2)} | - | - | - | - |")
    return lines


def _count(items: list, one: str, many: str) -> str:
    return f"{len(items)} {one if len(items) == 1 else many}"


def paper_orderings(task: str, cells: dict[Any, dict[str, float]], seeds: Sequence[Any]) -> list[str]:
    """The paper's Table 2 orderings on one task, each checked with its paired 95% interval over seeds.

    ``cells[seed]`` holds, for every method ``m`` the paper ranks (``"bc"`` included), ``"m|BC"`` (its agent
    against BC's adversary) and ``"BC|m"`` (BC's agent against its adversary): agent-side episode returns, as the
    grid's cross-play cells record them. A method without them is left out. An ordering "holds" only when the
    interval, oriented so that positive is the paper's claim, excludes 0.
    """
    claimed = paper.CROSS_PLAY[task]
    methods = [m for m in claimed if all(f"{m}|BC" in cells[s] and f"BC|{m}" in cells[s] for s in seeds)]

    def column_of(method: str, column: str) -> list[float]:
        return [cells[s][f"{method}|BC" if column == "agent" else f"BC|{method}"] for s in seeds]

    rows, tally = [], {"holds": [], "reversed": [], "not shown": []}
    for column, index, sign in (("agent", 1, 1), ("adversary", 0, -1)):
        ranked = sorted(methods, key=lambda m: -sign * claimed[m][index])  # the paper's best first
        here = sorted(ranked, key=lambda m: -sign * float(np.mean(column_of(m, column))))
        plural = {"agent": "agents", "adversary": "adversaries"}[column]
        rows.append(
            f"- as {plural} (best first), paper: {' > '.join(method_label(m) for m in ranked)}; "
            f"here (means): {' > '.join(method_label(m) for m in here)}"
        )
        for i, better in enumerate(ranked):
            for worse in ranked[i + 1 :]:
                # positive: the paper's claim (a better agent scores more; a better adversary leaves BC's agent less)
                a, b = column_of(better, column), column_of(worse, column)
                diff = paired_difference(a, b) if column == "agent" else paired_difference(b, a)
                shown = verdict(diff, passed="holds", failed="reversed") if diff.n > 1 else "not shown"
                tally[shown].append(
                    f"{method_label(better)} over {method_label(worse)} as {column} "
                    f"({diff.mean:+.2f} [{diff.low:+.2f}, {diff.high:+.2f}])"
                )
    n = sum(len(v) for v in tally.values())
    lines = [
        *rows,
        "",
        f"Of the paper's {n} orderings, {_count(tally['holds'], 'holds', 'hold')} here, "
        f"{_count(tally['reversed'], 'is reversed', 'are reversed')} and "
        f"{_count(tally['not shown'], 'is not shown', 'are not shown')} on {len(seeds)} seed(s).",
    ]
    for key in ("holds", "reversed"):
        if tally[key]:
            lines.append(f"{key.capitalize()}: " + "; ".join(tally[key]) + ".")
    return lines


def crossplay_orderings(results: Results) -> list[str]:
    """:func:`paper_orderings` of every cross-played (task, expert, demonstrations) of the grid."""
    lines: list[str] = []
    groups = sorted({k[:3] for k in results.plays if k[0] in paper.CROSS_PLAY and (*k[:3], "bc") in results.plays})
    for task, expert, demos in groups:
        plays = {
            m: results.plays[(task, expert, demos, m)]
            for m in paper.CROSS_PLAY[task]
            if (task, expert, demos, m) in results.plays
        }
        seeds = sorted(set.intersection(*(set(p) for p in plays.values())))
        if not seeds:
            continue
        cells: dict[Any, dict[str, float]] = {}
        for s in seeds:
            row = {}
            for m, records in plays.items():
                result = records[s]["result"]
                row[f"{m}|BC"] = result["method_agent_vs_bc_adversary"]["agent_return"]
                row[f"BC|{m}"] = result["bc_agent_vs_method_adversary"]["agent_return"]
            cells[s] = row
        lines += [
            f"**{task}** ({expert} experts, {demos} demonstrations):",
            "",
            *paper_orderings(task, cells, seeds),
            "",
        ]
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
                f"| {task} | - | {label} | {len(scores)} | {fmt_pm([s.get('failure_rate') for s in scores])} | "
                f"{fmt_pm([s['team_mean'] for s in scores], 2)} | - |"
            )
    for key in keys:
        task, _, demos, method = key
        fail, ret = results.values(key, "failure_rate"), results.values(key, "team_mean")
        ref = paper.MULTIWALKER.get(method)
        lines.append(
            f"| {task} | {demos} | {method_label(method)} | {len(fail)} | {fmt_pm(list(fail.values()))} | "
            f"{fmt_pm(list(ret.values()), 2)} | {'-' if ref is None else f'{ref[0]:.3f}, {ref[1]:.2f}'} |"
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
            f"| {task} | {demos} | {method_label(method)} - BC | {len(seeds)} | {fmt_interval(stat)} | "
            f"{words.get(stat['verdict'], stat['verdict'])} | {fmt_interval(gain, 2)} | {claim} |"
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
                    cells.append(fmt_pm([r[source]["episode"][stat] for r in recs], 2))
                cells.append(fmt_pm([r[source]["step"]["pearson"] for r in recs], 2))
                # records written before the return-to-go level existed show "-"
                cells.append(fmt_pm([r[source].get("return_to_go", {}).get("pearson") for r in recs], 2))
            task, expert, demos, method = key
            rows.append(
                f"| {task} | {expert} | {demos} | {method_label(method)} | {len(recs)} | " + " | ".join(cells) + " |"
            )
    if not rows:
        return []
    return [
        "| task | expert | demos | method | seeds | expert: episode Pearson | Spearman | step Pearson | "
        "return-to-go Pearson | policy: episode Pearson | Spearman | step Pearson | return-to-go Pearson |",
        "| --- | --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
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
            f"| {task} | {expert} | {method_label(method)} | {len(recs)} | {np.mean(wall):.0f} s | "
            f"{min(wall):.0f} - {max(wall):.0f} s | {np.mean([r.get('env_steps', 0) for r in recs]):,.0f} | "
            f"{f'{np.mean(sps):,.0f}' if sps else '-'} | {_by_day(recs)} |"
        )
    return lines


def _by_day(records: Sequence[dict[str, Any]]) -> str:
    """``2026-12-17: 1226 s (3); 2026-12-21: 690 s (9)``: the mean wall time of the cells started on each day."""
    days: dict[str, list[float]] = defaultdict(list)
    for record in records:
        if minute := stamp_minute(record.get("started")):
            days[minute[:10]].append(record["wall_seconds"])
    return "; ".join(f"{day}: {np.mean(wall):.0f} s ({len(wall)})" for day, wall in sorted(days.items())) or "-"
