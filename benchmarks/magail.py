"""MAGAIL vs BC on the cooperative particle tasks: issue 5's acceptance benchmark (writes ``docs/results-magail.md``).

For every task (``coop-comm``, ``coop-nav``), number of bundled demonstration episodes (100, 200) and seed
(0, 1, 2), in one process (or ``--jobs`` worker processes)::

    python benchmarks/magail.py --jobs 2              # the full run (~35 min on 2 cores), writes docs/
    python benchmarks/magail.py --quick               # smoke run: tiny budget, 1 seed, 20 episodes, /tmp output
    python benchmarks/magail.py --resume              # skip the runs already in docs/results-magail.json
    python benchmarks/magail.py --render-only         # rewrite docs/results-magail.md from the JSON

Methods, each trained on ``make_vec_env(task, n_envs=N, seed=seed, backend=...)`` with
``MAGAIL("MlpPolicy", venv, demonstrations=demos, discriminator=..., seed=seed)`` and the class defaults for
everything else, unless ``--magail-kwargs '<JSON>'`` sets some (the same keywords for every task; the ones used
are read back from the models and listed in the output):

- ``centralized MAGAIL``: ``pretrain_bc()``, then ``learn(budget)`` (``budget`` joint environment steps);
- ``decentralized MAGAIL``: the same with ``discriminator="decentralized"``;
- ``BC``: the centralized run's model evaluated right after ``pretrain_bc()`` and before ``learn()``. That is
  exactly a MAGAIL model trained by behaviour cloning alone (same seed, same initialization; the
  discriminator does not take part in BC), so no separate BC training is needed; torch's random state is
  restored after that evaluation, so the centralized run then trains exactly as if it had not happened. The
  decentralized run's actors after BC are fingerprinted and compared with the centralized run's as a check.

Every final model is evaluated with ``evaluate(model, task, n_episodes=100, seed=10_000 + seed, backend=...)``
(stochastic actions); the expert (``make_expert(task)``) and the random policy are evaluated on the same
evaluation seeds in the same run, and the normalized score of a run is
``(R - R_random) / (R_expert - R_random)`` with the references of *its* evaluation seed (the same initial
states, since resets do not depend on the actions). Tables give mean +- std over seeds (population std)
and the per-seed values.

Backend check (``--backend-check``, on by default): coop-comm, 200 demonstrations, centralized, seed 0,
``budget / 5`` steps, trained once on the batched backend and once on PettingZoo (the real mpe2 games). The two
backends are step-for-step identical given the same seed, so the two scores (and the trained weights) should
match up to floating-point noise.

Default budget, 3e5 joint steps per MAGAIL run (the paper: 5.5e7; issue 5 allows up to 5e6). With the
class defaults (10-step rollouts: many small updates) MAGAIL learned at ~1,900-2,900 joint steps/s per job
in the recorded ``--jobs 2`` run (decentralized and coop-comm runs the slower), so a run takes 2-3 min plus
~20-30 s of BC and its evaluation; ``--jobs 2``
trains two (task, demos, seed) cells at once, which puts the 24 runs at ~35 min. The curves of
``benchmarks/magail_curve.py`` (``docs/magail.md``) show coop-nav's MAGAIL flat from ~2e5 to 2e6 steps, so a
larger budget would not change this table's conclusions.

Results are written to ``<out>.json`` after every finished run, and the markdown is re-rendered from it, so a
crash or kill loses at most the run in progress; ``--resume`` skips the runs already recorded there (with the
same budget, games, backend and episodes). Torch, BLAS and OpenMP use one thread.
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import json
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

# one thread for BLAS/OpenMP, set before numpy and torch are imported
for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402
import torch as th  # noqa: E402
from _common import exit_with_parent, json_object  # noqa: E402  (sibling module of the benchmark scripts)

from sb3_magail import MAGAIL  # noqa: E402
from sb3_magail.data import load_demonstrations  # noqa: E402
from sb3_magail.envs import make_vec_env  # noqa: E402
from sb3_magail.evaluation import EvaluationResult, evaluate, normalized_score  # noqa: E402
from sb3_magail.experts import make_expert  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "results-magail.md"
TASKS = ("coop-comm", "coop-nav")
DEMOS = (100, 200)
SEEDS = (0, 1, 2)
METHODS = ("centralized MAGAIL", "decentralized MAGAIL", "BC")
DISCRIMINATORS = {"centralized MAGAIL": "centralized", "decentralized MAGAIL": "decentralized"}
EVAL_SEED_OFFSET = 10_000
#: joint environment steps per MAGAIL run in the paper (docs/background.md, section 3)
PAPER_BUDGET = 5.5e7
#: the paper's normalized scores at 100 / 200 demonstrations (docs/background.md, section 2, from its tables)
PAPER = {
    "coop-nav": {
        "BC": {100: 0.62, 200: 0.74},
        "centralized MAGAIL": {100: 0.71, 200: 0.92},
        "decentralized MAGAIL": {100: 0.68, 200: 0.89},
    },
    "coop-comm": {
        "BC": {100: 0.73, 200: 0.88},
        "centralized MAGAIL": {100: 0.83, 200: 0.98},
        "decentralized MAGAIL": {100: 0.78, 200: 0.97},
    },
}
#: issue 5 targets: centralized MAGAIL normalized score at 200 demonstrations
NORMALIZED_TARGETS = {"coop-comm": 0.98, "coop-nav": 0.92}
#: the MAGAIL-above-BC target is judged at this number of demonstrations
ABOVE_BC_DEMOS = 100
#: the settings a resumed run must share with the recorded one
RESUME_KEYS = ("budget", "n_envs", "backend", "episodes", "magail_kwargs")
#: MAGAIL attributes listed as the hyperparameters used
HYPERPARAMETERS = (
    "reward_transform",
    "n_disc_updates",
    "disc_batch_size",
    "disc_learning_rate",
    "disc_optimizer_name",
    "disc_kwargs",
    "gen_buffer_freshness",
    "label_smoothing",
    "gradient_penalty",
    "bc_pretrain_steps",
    "augment",
    "bc_coef",
    "bc_batch_size",
    "bc_learning_rate",
    "bc_lr_decay",
    "learning_rate",
    "lr_decay",
    "n_steps",
    "gamma",
    "gae_lambda",
    "ent_coef",
    "vf_coef",
    "max_grad_norm",
    "kfac_kwargs",
    "policy_sharing",
    "policy_kwargs",
)


# ---------------------------------------------------------------------------------------------------------
# results file
def run_key(task: str, n_demos: int, method: str, seed: int) -> str:
    return f"{task}/{n_demos}/{method}/{seed}"


def ref_key(task: str, seed: int) -> str:
    return f"{task}/{seed}"


class Results:
    """The JSON of finished runs, written after every change so that a crash loses at most one run."""

    def __init__(self, path: Path, config: dict[str, Any], resume: bool):
        self.path = path
        self.data: dict[str, Any] = {"config": config, "sessions": [], "references": {}, "runs": {}}
        if resume and path.exists():
            old = json.loads(path.read_text())
            # runs recorded before magail_kwargs was part of the config used the class defaults
            recorded = {"magail_kwargs": {}, **old["config"]}
            mismatch = {k: (recorded.get(k), config[k]) for k in RESUME_KEYS if recorded.get(k) != config[k]}
            if mismatch:
                raise SystemExit(f"--resume: {path} was recorded with other settings (recorded, now): {mismatch}")
            old["config"] = {**old["config"], **config}
            self.data = old
        self.session = {
            "command": command_line(),
            "started": utc_now(),
            "seconds": 0.0,
            "load_average": load(),
            "commit": git_commit(),
        }
        self.data["sessions"].append(self.session)
        #: train + evaluation seconds of the MAGAIL runs of this session, for the time estimate
        self.run_seconds: list[float] = []
        self._start = time.perf_counter()

    @classmethod
    def recorded(cls, path: Path) -> Results:
        """The results file as recorded, without opening a new session."""
        results = cls.__new__(cls)
        results.path, results.data = path, json.loads(path.read_text())
        return results

    @property
    def runs(self) -> dict[str, dict[str, Any]]:
        return self.data["runs"]

    @property
    def references(self) -> dict[str, dict[str, Any]]:
        return self.data["references"]

    def save(self) -> None:
        self.session["seconds"] = time.perf_counter() - self._start
        self.session["finished"] = utc_now()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(self.data, indent=1, sort_keys=False) + "\n")
        tmp.replace(self.path)


# ---------------------------------------------------------------------------------------------------------
# measurements
def result_record(result: EvaluationResult) -> dict[str, Any]:
    return {
        "team_mean": result.team_mean,
        "team_std": result.team_std,
        "per_agent": result.per_agent_mean,
        "episodes": result.n_episodes,
    }


def score(policy: Any, task: str, seed: int, args: argparse.Namespace, backend: str | None = None):
    start = time.perf_counter()
    result = evaluate(
        policy, task, n_episodes=args.episodes, seed=EVAL_SEED_OFFSET + seed, backend=backend or args.backend
    )
    return result_record(result), time.perf_counter() - start


def measure_references(results: Results, task: str, seed: int, args: argparse.Namespace) -> None:
    """Expert and random on the evaluation seed of ``seed``, if not recorded yet."""
    key = ref_key(task, seed)
    if key in results.references:
        return
    expert, _ = score(make_expert(task, backend=args.backend), task, seed, args)
    random, _ = score("random", task, seed, args)
    results.references[key] = {"task": task, "seed": seed, "expert": expert, "random": random}
    results.save()
    say(f"{task} seed {seed}: expert {expert['team_mean']:.2f}, random {random['team_mean']:.2f}")


def fingerprint(model: MAGAIL) -> str:
    """A hash of the policy's weights (actors and critics), to check that two runs start from the same BC actors."""
    digest = hashlib.sha256()
    for name, tensor in sorted(model.policy.state_dict().items()):
        digest.update(name.encode())
        digest.update(tensor.detach().cpu().numpy().tobytes())
    return digest.hexdigest()[:16]


def hyperparameters(model: MAGAIL) -> dict[str, str]:
    return {name: repr(getattr(model, name)) for name in HYPERPARAMETERS}


def train_run(
    task: str, n_demos: int, method: str, seed: int, budget: int, backend: str, args: argparse.Namespace, on_bc=None
) -> tuple[dict[str, Any], MAGAIL]:
    """Build, BC-pretrain (then ``on_bc(model, bc_seconds, bc_fingerprint)`` is called), train, evaluate one run."""
    demos = load_demonstrations(task, n_episodes=n_demos)
    venv = make_vec_env(task, n_envs=args.n_envs, seed=seed, backend=backend)
    model = MAGAIL(
        "MlpPolicy", venv, demonstrations=demos, discriminator=DISCRIMINATORS[method], seed=seed, **args.magail_kwargs
    )
    start = time.perf_counter()
    model.pretrain_bc()
    bc_seconds = time.perf_counter() - start
    bc_fingerprint = fingerprint(model)
    if on_bc is not None:
        on_bc(model, bc_seconds, bc_fingerprint)
    start = time.perf_counter()
    model.learn(budget)
    learn_seconds = time.perf_counter() - start
    final, eval_seconds = score(model, task, seed, args, backend=backend)
    train_returns = [info["r"] for info in model.ep_info_buffer]
    record = {
        "task": task,
        "n_demos": n_demos,
        "method": method,
        "seed": seed,
        "backend": backend,
        **final,
        "timesteps": int(model.num_timesteps),
        "bc_seconds": bc_seconds,
        "learn_seconds": learn_seconds,
        "train_seconds": bc_seconds + learn_seconds,
        "steps_per_second": model.num_timesteps / learn_seconds,
        "eval_seconds": eval_seconds,
        "bc_fingerprint": bc_fingerprint,
        "train_ep_rew_mean": float(np.mean(train_returns)) if train_returns else None,
        "hyperparameters": hyperparameters(model),
    }
    venv.close()
    return record, model


def cell_records(
    task: str, n_demos: int, seed: int, args: argparse.Namespace, recorded: set[str], on_record=None
) -> dict[str, dict[str, Any]]:
    """The records of one (task, demos, seed) not in ``recorded``: the centralized run (and the BC row from it)
    and the decentralized run. ``on_record(key, record)`` is called as each one is finished."""
    out: dict[str, dict[str, Any]] = {}

    def add(key: str, record: dict[str, Any]) -> None:
        out[key] = record
        if on_record is not None:
            on_record(key, record)

    for method in ("centralized MAGAIL", "decentralized MAGAIL"):
        key = run_key(task, n_demos, method, seed)
        needed = [key] if method != "centralized MAGAIL" else [key, run_key(task, n_demos, "BC", seed)]
        if all(k in recorded for k in needed):
            continue

        def record_bc(model: MAGAIL, bc_seconds: float, bc_fingerprint: str) -> None:
            # the evaluation samples actions from torch's global generator: restore it afterwards, so that
            # the run's training is exactly that of a MAGAIL run whose BC stage was not evaluated
            rng_state = th.random.get_rng_state()
            bc, eval_seconds = score(model, task, seed, args)
            th.random.set_rng_state(rng_state)
            add(
                run_key(task, n_demos, "BC", seed),
                {
                    "task": task,
                    "n_demos": n_demos,
                    "method": "BC",
                    "seed": seed,
                    "backend": args.backend,
                    **bc,
                    "timesteps": 0,
                    "bc_seconds": bc_seconds,
                    "train_seconds": bc_seconds,
                    "eval_seconds": eval_seconds,
                    "bc_fingerprint": bc_fingerprint,
                    "hyperparameters": hyperparameters(model),
                },
            )
            say(f"{task} {n_demos} demos seed {seed} BC: {bc['team_mean']:.2f} ({bc_seconds:.0f} s)")

        on_bc = record_bc if method == "centralized MAGAIL" else None
        record, _ = train_run(task, n_demos, method, seed, args.budget, args.backend, args, on_bc=on_bc)
        add(key, record)
        say(
            f"{task} {n_demos} demos seed {seed} {method}: {record['team_mean']:.2f} "
            f"({record['learn_seconds']:.0f} s, {record['steps_per_second']:,.0f} steps/s)"
        )
    return out


def _cell_worker(task: str, n_demos: int, seed: int, args: argparse.Namespace, recorded: set[str]):
    """``cell_records`` in a worker process of ``--jobs`` (one torch thread, like the parent)."""
    th.set_num_threads(1)
    return cell_records(task, n_demos, seed, args, recorded)


def run_cells(results: Results, args: argparse.Namespace) -> None:
    """Every (task, demos, seed) cell, ``--jobs`` at a time; results are saved as they arrive."""
    cells = [(t, d, s) for t in args.tasks for d in args.demos for s in args.seeds]

    def remaining() -> int:
        return sum(run_key(t, d, m, s) not in results.runs for t, d, s in cells for m in DISCRIMINATORS)

    def store(key: str, record: dict[str, Any]) -> None:
        results.runs[key] = record
        results.save()
        args.out.write_text(render(results, args))
        if "learn_seconds" in record:
            results.run_seconds.append(record["train_seconds"] + record["eval_seconds"])
            left = remaining()
            eta = np.mean(results.run_seconds) * left / 60 / max(1, args.jobs)
            say(f"{left} MAGAIL runs left, ~{eta:.0f} min")

    if args.jobs <= 1:
        for task, n_demos, seed in cells:
            cell_records(task, n_demos, seed, args, set(results.runs), on_record=store)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        args.jobs, mp_context=spawn, initializer=exit_with_parent, initargs=(os.getpid(),)
    ) as pool:
        futures = [pool.submit(_cell_worker, *cell, args, set(results.runs)) for cell in cells]
        for future in as_completed(futures):
            for key, record in future.result().items():
                store(key, record)


def backend_check(results: Results, args: argparse.Namespace) -> None:
    """coop-comm, 200 demos, centralized, seed 0, budget / 5: batched vs PettingZoo."""
    task, n_demos, seed, budget = "coop-comm", 200, 0, max(1, args.budget // 5)
    check = results.data.setdefault("backend_check", {"task": task, "n_demos": n_demos, "seed": seed, "runs": {}})
    check["budget"] = budget
    weights = {}
    for backend in ("batched", "pettingzoo"):
        if backend in check["runs"]:
            continue
        expert, _ = score(make_expert(task, backend=backend), task, seed, args, backend=backend)
        random, _ = score("random", task, seed, args, backend=backend)
        record, model = train_run(task, n_demos, "centralized MAGAIL", seed, budget, backend, args)
        record["normalized"] = normalized_score(record["team_mean"], random["team_mean"], expert["team_mean"])
        record["expert"], record["random"] = expert, random
        weights[backend] = {k: v.detach().cpu().numpy() for k, v in model.policy.state_dict().items()}
        check["runs"][backend] = record
        results.save()
        say(
            f"backend check {backend}: {record['team_mean']:.2f} (normalized {record['normalized']:.3f}, "
            f"{record['steps_per_second']:,.0f} steps/s)"
        )
    if len(weights) == 2:
        a, b = weights["batched"], weights["pettingzoo"]
        check["max_abs_weight_diff"] = float(max(np.abs(a[k] - b[k]).max() for k in a))
        results.save()


# ---------------------------------------------------------------------------------------------------------
# summary and markdown
def normalized(results: Results, record: dict[str, Any]) -> float:
    ref = results.references[ref_key(record["task"], record["seed"])]
    return normalized_score(record["team_mean"], ref["random"]["team_mean"], ref["expert"]["team_mean"])


def summarize(results: Results, args: argparse.Namespace) -> dict[tuple[str, int, str], dict[str, Any]]:
    """Per (task, n_demos, method): scores and normalized scores over the seeds that finished."""
    out = {}
    for task in args.tasks:
        for n_demos in args.demos:
            for method in METHODS:
                recs = [results.runs.get(run_key(task, n_demos, method, s)) for s in args.seeds]
                recs = [r for r in recs if r is not None]
                if not recs:
                    continue
                scores = [r["team_mean"] for r in recs]
                norms = [normalized(results, r) for r in recs]
                train = [r["train_seconds"] for r in recs]
                steps = sum(r["timesteps"] for r in recs)
                learn = sum(r.get("learn_seconds", 0.0) for r in recs)
                out[(task, n_demos, method)] = {
                    "seeds": [r["seed"] for r in recs],
                    "scores": scores,
                    "normalized_per_seed": norms,
                    "score": float(np.mean(scores)),
                    "score_std": float(np.std(scores)),
                    "normalized": float(np.mean(norms)),
                    "normalized_std": float(np.std(norms)),
                    "train_seconds": float(np.mean(train)),
                    "steps_per_second": steps / learn if learn > 0 else None,
                }
    return out


def targets(summary: dict, args: argparse.Namespace) -> list[tuple[str, str, bool | None]]:
    """(target, measured, met) rows; ``met`` is None when the runs it needs are missing."""
    rows = []
    for task, goal in NORMALIZED_TARGETS.items():
        if task not in args.tasks:
            continue
        s = summary.get((task, 200, "centralized MAGAIL"))
        name = f"{task}: centralized MAGAIL normalized >= {goal:.2f} at 200 demos"
        if s is None:
            rows.append((name, "not run", None))
        else:
            rows.append((name, f"{s['normalized']:.3f} +- {s['normalized_std']:.3f}", s["normalized"] >= goal))
    for task in args.tasks:
        bc = summary.get((task, ABOVE_BC_DEMOS, "BC"))
        for method in ("centralized MAGAIL", "decentralized MAGAIL"):
            s = summary.get((task, ABOVE_BC_DEMOS, method))
            name = f"{task}: {method} above BC at {ABOVE_BC_DEMOS} demos"
            if s is None or bc is None:
                rows.append((name, "not run", None))
                continue
            wins = sum(m > b for m, b in zip(s["normalized_per_seed"], bc["normalized_per_seed"]))
            measured = (
                f"{s['normalized']:.3f} vs {bc['normalized']:.3f} ({s['normalized'] - bc['normalized']:+.3f}; "
                f"higher on {wins} of {len(s['normalized_per_seed'])} seeds)"
            )
            rows.append((name, measured, s["normalized"] > bc["normalized"]))
    return rows


def fmt_seconds(seconds: float) -> str:
    return f"{seconds / 60:.1f} min" if seconds >= 120 else f"{seconds:.0f} s"


def render(results: Results, args: argparse.Namespace) -> str:
    summary = summarize(results, args)
    n_expected = len(args.tasks) * len(args.demos) * len(args.seeds) * len(METHODS)
    n_done = sum(len(s["seeds"]) for s in summary.values())
    sessions = results.data["sessions"]
    total = sum(s["seconds"] for s in sessions)
    status = "complete" if n_done == n_expected else f"**incomplete: {n_done} of {n_expected} runs finished**"
    any_run = next(iter(results.runs.values()), None)
    lines = [
        "# MAGAIL vs BC on the cooperative particle tasks",
        "",
        "Issue 5's benchmark: centralized and decentralized MAGAIL and BC (the same actors after `pretrain_bc()`",
        "only, evaluated before `learn()`), bundled demonstrations, every model trained with the class defaults"
        + (f" except `{json.dumps(args.magail_kwargs)}`." if args.magail_kwargs else "."),
        "Generated by `benchmarks/magail.py`; do not edit by hand.",
        "",
        f"- command: `{sessions[0]['command']}`" + "".join(f"; resumed with `{s['command']}`" for s in sessions[1:]),
        f"- date: {sessions[0]['started']} to {sessions[-1].get('finished', '?')} "
        f"({fmt_seconds(total)} of wall time in {len(sessions)} session(s)); {status}",
        f"- machine: {machine()}; load average {sessions[0]['load_average']} at the start; commit "
        f"{sessions[0].get('commit') or git_commit(before=sessions[0]['started'])}",
        f"- budget: {args.budget:,} joint environment steps per MAGAIL run (the paper: {PAPER_BUDGET:.1e} per run, "
        f"{PAPER_BUDGET / args.budget:.0f}x more; the default is sized for a ~1 h benchmark on this machine, see the "
        f"script's docstring), {args.n_envs} games per VecEnv, `{args.backend}` backend; "
        f"seeds {', '.join(map(str, args.seeds))}",
        f"- evaluation: `evaluate(model, task, n_episodes={args.episodes}, seed={EVAL_SEED_OFFSET} + seed, "
        f"backend={args.backend!r})`, stochastic actions; expert and random on the same seeds in this run; "
        "normalized score `(R - R_random) / (R_expert - R_random)` per seed with that seed's references",
        "- mean +- std are over seeds (population std); team score = mean over agents of per-agent episode return",
        "",
    ]
    if any_run is not None:
        origin = "the class defaults" + (", with `--magail-kwargs` where given" if args.magail_kwargs else "")
        lines += [f"MAGAIL hyperparameters (read from the models; {origin}):", ""]
        lines += [f"- `{k}`: `{v}`" for k, v in any_run["hyperparameters"].items()]
        lines.append("")

    lines += [
        "## References (measured in this run)",
        "",
        "| task | seed | expert | random |",
        "| --- | ---: | ---: | ---: |",
    ]
    for ref in results.references.values():
        if ref["task"] in args.tasks and ref["seed"] in args.seeds:
            e, r = ref["expert"], ref["random"]
            lines.append(
                f"| {ref['task']} | {ref['seed']} | {e['team_mean']:.2f} +- {e['team_std']:.2f} | "
                f"{r['team_mean']:.2f} +- {r['team_std']:.2f} |"
            )
    lines += ["", "(+- here: std over the evaluation episodes.)", ""]

    lines += [
        "## Results",
        "",
        "| task | demos | method | team score | per seed | normalized | per seed | paper | train time | steps/s |",
        "| --- | ---: | --- | ---: | --- | ---: | --- | ---: | ---: | ---: |",
    ]
    for (task, n_demos, method), s in summary.items():
        paper = PAPER.get(task, {}).get(method, {}).get(n_demos)
        sps = f"{s['steps_per_second']:,.0f}" if s["steps_per_second"] else "-"
        lines.append(
            f"| {task} | {n_demos} | {method} | {s['score']:.2f} +- {s['score_std']:.2f} | "
            f"{', '.join(f'{v:.2f}' for v in s['scores'])} | {s['normalized']:.3f} +- {s['normalized_std']:.3f} | "
            f"{', '.join(f'{v:.3f}' for v in s['normalized_per_seed'])} | "
            f"{'-' if paper is None else f'{paper:.2f}'} | {fmt_seconds(s['train_seconds'])} | {sps} |"
        )
    lines += [
        "",
        "Train time: mean per seed; MAGAIL's includes its BC pretraining. Steps/s: joint environment steps of",
        "`learn()` per second of `learn()` (rollouts, discriminator and K-FAC updates). Paper: the normalized score",
        "from its tables ([background.md](background.md), section 2), "
        f"after {PAPER_BUDGET:.1e} steps per run on the authors' MPE fork.",
        "",
    ]

    lines += ["## Targets", "", "| target | measured | met |", "| --- | --- | --- |"]
    for name, measured, met in targets(summary, args):
        lines.append(f"| {name} | {measured} | {'-' if met is None else ('met' if met else 'not met')} |")
    lines.append("")

    same, differ = [], []
    for task in args.tasks:
        for n_demos in args.demos:
            for seed in args.seeds:
                c = results.runs.get(run_key(task, n_demos, "centralized MAGAIL", seed))
                d = results.runs.get(run_key(task, n_demos, "decentralized MAGAIL", seed))
                if c and d:
                    (same if c["bc_fingerprint"] == d["bc_fingerprint"] else differ).append(f"{task}/{n_demos}/{seed}")
    if same or differ:
        lines += [
            "BC check: the policy weights after `pretrain_bc()` are "
            + (
                f"identical in the centralized and decentralized runs of all {len(same)} (task, demos, seed) cells, "
                "so the BC row is the starting point of both MAGAIL rows."
                if not differ
                else f"DIFFERENT between the centralized and decentralized runs of {', '.join(differ)}."
            ),
            "",
        ]

    check = results.data.get("backend_check")
    if check and check.get("runs"):
        lines += [
            "## Backend check",
            "",
            f"{check['task']}, {check['n_demos']} demos, centralized MAGAIL, seed {check['seed']}, "
            f"{check['budget']:,} steps, each model evaluated on the backend it was trained on "
            "(expert and random measured there too).",
            "",
            "| backend | team score | normalized | steps/s | train time |",
            "| --- | ---: | ---: | ---: | ---: |",
        ]
        for backend, r in check["runs"].items():
            lines.append(
                f"| {backend} | {r['team_mean']:.2f} +- {r['team_std']:.2f} | {r['normalized']:.3f} | "
                f"{r['steps_per_second']:,.0f} | {fmt_seconds(r['train_seconds'])} |"
            )
        if "max_abs_weight_diff" in check:
            runs = check["runs"]
            gap = abs(runs["batched"]["team_mean"] - runs["pettingzoo"]["team_mean"])
            lines += [
                "",
                f"Score difference {gap:.3f}; largest absolute difference between the two trained policies' weights: "
                f"{check['max_abs_weight_diff']:.2e}.",
            ]
        lines.append("")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------------
# context
_T0 = time.perf_counter()


def say(message: str) -> None:
    print(f"[{time.perf_counter() - _T0:7.0f} s] {message}", flush=True)


def utc_now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def load() -> str:
    try:
        return " ".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        return "?"


def command_line() -> str:
    return " ".join(shlex.quote(a) for a in ["python", "benchmarks/magail.py", *sys.argv[1:]])


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{cpu}, nproc {os.cpu_count()}, one torch/BLAS thread; Python {platform.python_version()}, "
        f"torch {th.__version__}, numpy {np.__version__}"
    )


def git_commit(before: str | None = None) -> str:
    """The checked-out commit, flagged when tracked files of ``sb3_magail/`` differ from it; with ``before`` (a
    date), the last commit before it instead (for results files recorded without their commit)."""

    def git(*cmd: str) -> str:
        return subprocess.run(["git", *cmd], capture_output=True, text=True, cwd=ROOT).stdout.strip()

    try:
        if before is not None:
            return git("rev-list", "-1", "--abbrev-commit", f"--before={before}", "HEAD") + f" (last before {before})"
        dirty = git("status", "--porcelain", "--untracked-files=no", "--", "sb3_magail")
        return git("rev-parse", "--short", "HEAD") + (" (sb3_magail/ has uncommitted changes)" if dirty else "")
    except OSError:
        return "?"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--budget", type=float, default=3e5, help="joint environment steps per MAGAIL run")
    parser.add_argument("--n-envs", type=int, default=20, help="games per training VecEnv")
    parser.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    parser.add_argument("--demos", type=int, nargs="+", default=list(DEMOS), choices=DEMOS)
    parser.add_argument("--backend", default="batched", choices=("batched", "pettingzoo"))
    parser.add_argument("--episodes", type=int, default=None, help="evaluation episodes (default 100, quick 20)")
    parser.add_argument(
        "--backend-check",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also train coop-comm/200/centralized/seed 0 for budget/5 on both backends and compare",
    )
    parser.add_argument("--quick", action="store_true", help="smoke run: budget 3000, seed 0, 20 episodes")
    parser.add_argument(
        "--magail-kwargs",
        type=json_object,
        default={},
        help='JSON of MAGAIL keywords overriding the class defaults, e.g. \'{"reward": "logd"}\'',
    )
    parser.add_argument("--out", type=Path, default=None, help="markdown output (the JSON goes next to it)")
    parser.add_argument("--resume", action="store_true", help="skip the runs already recorded in the JSON")
    parser.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="(task, demos, seed) cells trained at once in worker processes, one core each (steps/s then "
        "reflect the shared machine)",
    )
    parser.add_argument("--render-only", action="store_true", help="only rewrite the markdown from the JSON")
    args = parser.parse_args(argv)
    if args.quick:
        explicit = set(argv if argv is not None else sys.argv[1:])
        if "--budget" not in explicit:
            args.budget = 3000
        if "--seeds" not in explicit:
            args.seeds = [0]
        if args.out is None:
            args.out = Path(tempfile.gettempdir()) / "results-magail-quick.md"
    args.episodes = args.episodes or (20 if args.quick else 100)
    args.budget = int(args.budget)
    args.out = args.out or DOC
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    th.set_num_threads(1)
    config = {
        k: getattr(args, k)
        for k in ("budget", "n_envs", "backend", "episodes", "seeds", "tasks", "demos", "magail_kwargs")
    }
    if args.render_only:
        results = Results.recorded(args.out.with_suffix(".json"))
        for key, value in results.data["config"].items():
            setattr(args, key, value)
        args.out.write_text(render(results, args))
        print(render(results, args))
        return 0
    results = Results(args.out.with_suffix(".json"), config, resume=args.resume)
    say(f"MAGAIL benchmark: {config}; results to {args.out} and {results.path}")
    try:
        for task in args.tasks:
            for seed in args.seeds:
                measure_references(results, task, seed, args)
        run_cells(results, args)
        if args.backend_check:
            backend_check(results, args)
    finally:
        results.save()
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(render(results, args))
    print(render(results, args))
    say(f"done; wrote {args.out} and {results.path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
