"""The reference scores every normalized score stands on: the random policy's and the experts' (``sb3-magail
random-scores`` and ``sb3-magail experts-table`` write them as ``docs/random-scores.md`` and ``docs/experts.md``).

Each table is measured into a plain dict (its JSON copy) and rendered into markdown from that dict alone.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from sb3_magail.errors import UnknownNameError
from sb3_magail.experiments.provenance import stamp_line


def _fmt_agents(per_agent: Mapping[str, float]) -> str:
    return ", ".join(f"{a} {m:.2f}" for a, m in per_agent.items())


def random_scores(tasks: Sequence[str], episodes: int, seed: int, backend: str, echo: bool = True) -> dict[str, Any]:
    """``{task: {"team_mean", "team_std", "per_agent"}}`` of the uniform-random policy."""
    from sb3_magail.evaluation import evaluate

    data = {}
    for task in tasks:
        result = evaluate("random", task, n_episodes=episodes, seed=seed, backend=backend)
        data[task] = {"team_mean": result.team_mean, "team_std": result.team_std, "per_agent": result.per_agent_mean}
        if echo:
            print(_random_row(task, data[task]), flush=True)
    return data


def _random_row(task: str, entry: Mapping[str, Any]) -> str:
    return f"| {task} | {entry['team_mean']:.2f} +- {entry['team_std']:.2f} | {_fmt_agents(entry['per_agent'])} |"


def random_scores_page(data: Mapping[str, Any], episodes: int, command: str) -> str:
    """The markdown page of :func:`random_scores`."""
    return "\n".join(
        [
            "# Random-policy reference scores",
            "",
            "Uniform random actions over each agent's own action space; team score = mean over agents of per-agent",
            f"episode return; mean +- std over {episodes} episodes of 50 steps (the task registry's protocol).",
            "",
            "| task | team score | per-agent mean return |",
            "| --- | --- | --- |",
            *(_random_row(task, entry) for task, entry in data.items()),
            "",
            stamp_line(command),
            "",
        ]
    )


def _cross_play(task_id: str, expert: Any, rand: Mapping[str, Any], episodes: int, seed: int, backend: str):
    """Each side's expert against uniformly random opponents, next to random against random (competitive tasks)."""
    from sb3_magail.envs import get_task
    from sb3_magail.envs.sides import declared_sides
    from sb3_magail.evaluation import evaluate

    spec = get_task(task_id)
    sides = declared_sides(task_id) or ()
    roles = {r for side in sides for r in side}
    results = {}
    for side in sides:
        mapping = {r: (expert if r in side else "random") for r in roles}
        played = evaluate(mapping, task_id, n_episodes=episodes, seed=seed, backend=backend, deterministic=True)
        side_agents = [a for a in played.agent_ids if spec.role_of(a) in side]
        results["/".join(side)] = {
            "agents": side_agents,
            "expert_side_vs_random": float(np.mean([played.per_agent_mean[a] for a in side_agents])),
            "random_vs_random": float(np.mean([rand["per_agent"][a] for a in side_agents])),
        }
    return results


def _mack_true_reward(task_id: str, mack_dir: str | None, episodes: int, seed: int, backend: str):
    """A MACK policy trained on the true reward (``train-expert --out <mack_dir>/mack-<task>.zip``), if present."""
    path = os.path.join(mack_dir, f"mack-{task_id}.zip") if mack_dir else None
    if not path or not os.path.exists(path):
        return None
    from sb3_magail.evaluation import evaluate
    from sb3_magail.mack import MACK

    model = MACK.load(path, device="cpu")
    result = evaluate(model, task_id, n_episodes=episodes, seed=seed, backend=backend)
    return {
        "checkpoint": path,
        "num_timesteps": int(model.num_timesteps),
        "team_mean": result.team_mean,
        "team_std": result.team_std,
    }


def expert_quality(
    tasks: Sequence[str],
    episodes: int,
    seed: int,
    backend: str,
    random_reference: Mapping[str, Any] | None = None,
    random_source: str | None = None,
    mack_dir: str | None = None,
) -> dict[str, Any]:
    """Every available expert next to the random policy (measured, or read from ``random_reference``).

    :param random_reference: a :func:`random_scores` dict (``--random-json``); ``None`` measures them
    :param random_source: where ``random_reference`` came from, recorded in each entry
    :param mack_dir: where MACK policies trained on the true reward are (``mack-<task>.zip``)
    """
    from sb3_magail.evaluation import evaluate
    from sb3_magail.experts import expert_spec, make_expert

    data: dict[str, Any] = {}
    for task_id in tasks:
        spec = expert_spec(task_id)
        if random_reference is not None:
            if task_id not in random_reference:
                raise UnknownNameError(f"{random_source} has no random score for {task_id!r}")
            rand = dict(random_reference[task_id], source=random_source)
        else:
            result = evaluate("random", task_id, n_episodes=episodes, seed=seed, backend=backend)
            rand = {
                "team_mean": result.team_mean,
                "team_std": result.team_std,
                "per_agent": result.per_agent_mean,
                "source": "measured",
            }
        entry: dict[str, Any] = {"expert": spec.name, "kind": spec.kind, "random": rand, "mack_true_reward": None}
        if spec.available:
            expert = make_expert(task_id, backend=backend)
            # deterministic, as in `collect`: a MACK expert's demonstrations are then reproducible from the seed
            result = evaluate(expert, task_id, n_episodes=episodes, seed=seed, backend=backend, deterministic=True)
            entry.update(
                team_mean=result.team_mean,
                team_std=result.team_std,
                per_agent=result.per_agent_mean,
                per_agent_std=result.per_agent_std,
                normalized_gap=(result.team_mean - rand["team_mean"]) / abs(rand["team_mean"]),
            )
            cross = _cross_play(task_id, expert, rand, episodes, seed, backend)
            if cross:
                entry["cross_play"] = cross
        if spec.kind == "analytic":
            entry["mack_true_reward"] = _mack_true_reward(task_id, mack_dir, episodes, seed, backend)
        data[task_id] = entry
        print(_expert_row(task_id, entry), flush=True)
    return data


def _expert_row(task_id: str, entry: Mapping[str, Any]) -> str:
    rand = entry["random"]
    if "team_mean" in entry:
        expert_cell = f"{entry['team_mean']:.2f} +- {entry['team_std']:.2f}"
        gap_cell, agents_cell = f"{entry['normalized_gap']:.3f}", _fmt_agents(entry["per_agent"])
    else:
        expert_cell = f"missing: `sb3-magail train-expert {task_id}`"
        gap_cell = agents_cell = "-"
    mack = entry.get("mack_true_reward")
    if entry["kind"] != "analytic":
        mack_cell = "n/a (the expert is MACK)"
    elif mack is None:
        mack_cell = "not measured"
    else:
        mack_cell = f"{mack['team_mean']:.2f} +- {mack['team_std']:.2f} ({mack['num_timesteps']:,} steps)"
    return (
        f"| {task_id} | {entry['expert']} ({entry['kind']}) | {expert_cell} | {rand['team_mean']:.2f} +- "
        f"{rand['team_std']:.2f} | {gap_cell} | {agents_cell} | {_fmt_agents(rand['per_agent'])} | {mack_cell} |"
    )


def experts_page(
    data: Mapping[str, Any], episodes: int, seed: int, backend: str, mack_dir: str | None, command: str
) -> str:
    """The markdown page of :func:`expert_quality`."""
    from sb3_magail.experts import expert_spec

    cross_rows = [
        f"| {task_id} | {side} ({', '.join(c['agents'])}) | {c['expert_side_vs_random']:.2f} | "
        f"{c['random_vs_random']:.2f} |"
        for task_id, entry in data.items()
        for side, c in entry.get("cross_play", {}).items()
    ]
    return "\n".join(
        [
            "# Expert quality",
            "",
            "Team score = mean over agents of per-agent episode return on the true (mpe2) reward; mean +- std over",
            f"{episodes} episodes of 50 steps (the task registry's protocol), environment seed {seed}, "
            f"backend `{backend}`; the expert and the",
            "random policy play the same initial states (experts act deterministically, as when collecting\n"
            "demonstrations). Normalized gap = (expert - random) / |random|: the fraction",
            "of the random policy's loss that the expert removes (1 would be a perfect, zero-cost expert; mpe2's",
            "first two steps are fixed by the initial state, so 1 is out of reach). For reference, the paper's",
            "experts on the authors' environment fork score 0.895 (navigation: -13.50 vs random -128.13) and 0.900",
            "(communication: -6.22 vs -62.49) by the same measure (the paper's expert and random rows).",
            "",
            "| task | expert | expert team score | random team score | normalized gap | expert per-agent mean return "
            "| random per-agent mean return | MACK on the true reward |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |",
            *(_expert_row(task_id, entry) for task_id, entry in data.items()),
            "",
            "Competitive tasks, cross-play: each side's expert against uniformly random opponents (mean return per",
            "agent of that side, same episodes and seed), next to random against random:",
            "",
            "| task | expert side | expert side vs random opponents | random vs random |",
            "| --- | --- | --- | --- |",
            *cross_rows,
            "",
            "Experts: " + "; ".join(f"`{t}`: {expert_spec(t).description}" for t in data) + ".",
            "Analytic experts are in `sb3_magail/experts/analytic.py`; MACK experts are loaded from",
            "`sb3_magail/experts/checkpoints/<task>.zip` (a `sb3-magail train-expert <task>` checkpoint copied there).",
            "For the competitive tasks the team score mixes both sides; read the per-agent returns.",
            "",
            "**MACK on the true reward** (issue 4: an analytic expert must be at least as good as a MACK policy",
            "trained on the true reward with a generous budget): the policies of",
            f"`sb3-magail train-expert <task> --timesteps 2e6 --out {mack_dir}/mack-<task>.zip`",
            "(zoo_configs/mack.yml hyperparameters), evaluated like the experts but with stochastic actions.",
            "",
            stamp_line(command),
            "",
        ]
    )


__all__ = ["expert_quality", "experts_page", "random_scores", "random_scores_page"]
