"""The paper's cooperative-control experiment (section 5.2): imitation on multiwalker-hard from easy-ground demos.

Writes ``docs/multiwalker.md`` (+ ``docs/multiwalker.json``, curves and GIFs under ``docs/multiwalker/``)::

    python benchmarks/multiwalker.py collect     # 50 demonstrations of the bundled expert on multiwalker-easy (bundled)
    python benchmarks/multiwalker.py run         # expert reference + BC / MAGAIL grid, resumable; renders the doc
    python benchmarks/multiwalker.py render      # the doc from the JSON only
    python benchmarks/multiwalker.py gifs        # the three GIFs (expert on easy, BC and MAGAIL seed 0 on hard)

Protocol (``run``):

- demonstrations: the first ``--demos`` (10, the paper's number) episodes of the bundled ``multiwalker-easy`` set,
  recorded from the expert (``make_expert("multiwalker-easy")``, a parameter-shared PPO policy, see
  ``docs/experts.md``) on flat ground with the heavy package;
- every method trains on ``make_vec_env("multiwalker-hard", n_envs=--games, seed=seed)`` (bumpy ground, package
  of half the density), seeds ``--seeds``;
- ``BC``: ``MAGAIL(...).pretrain_bc()`` alone (``--bc-steps`` Adam steps, maximum likelihood of each walker's
  action given its observation; the walkers share one actor);
- ``centralized MAGAIL``: the same model after BC, then ``learn(--budget)`` joint steps with the centralized
  discriminator (continuous actions: the discriminator scores the env-applied, clipped actions);
- ``decentralized MAGAIL``: a second model of the same seed (hence the same BC actors) with
  ``discriminator="decentralized"``;
- ``expert``: the expert itself on hard ground (the imperfect expert's own failure rate), and on easy ground;
- evaluation: ``evaluate(policy, task, n_episodes=--episodes, seed=10_000 + seed, deterministic=True)``: the
  actors' mean actions, the same initial states for every method of a seed; failure = a walker or the package
  fell (``EvaluationResult.failure_rate``).

Tables give mean +- std over seeds (population std) and the paired per-seed MAGAIL - BC differences with a 95%
t-interval. Learning curves are the training episodes' true team return and failure share per rollout batch
(stochastic actions, on hard ground). Results are written to the JSON after every run (``run`` resumes).
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Any

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402
import torch  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # python benchmarks/X.py and python -m benchmarks.X
from benchmarks._common import exit_with_parent  # noqa: E402
from sb3_magail.data import collect_demonstrations, load_demonstrations, save_demonstrations  # noqa: E402
from sb3_magail.data.io import bundled_path  # noqa: E402
from sb3_magail.envs import make_vec_env  # noqa: E402
from sb3_magail.evaluation import evaluate  # noqa: E402
from sb3_magail.experiments.paper import MULTIWALKER as MULTIWALKER_PAPER  # noqa: E402
from sb3_magail.experts import make_expert  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "multiwalker.md"
DEFAULT_OUT = ROOT / "docs" / "multiwalker.json"
ASSETS = ROOT / "docs" / "multiwalker"
EASY, HARD = "multiwalker-easy", "multiwalker-hard"
METHODS = ("BC", "centralized MAGAIL", "decentralized MAGAIL")
#: the paper's figures with 10 demonstrations (failure rate, reward), as the reproduction grid has them
PAPER = {"BC": MULTIWALKER_PAPER["bc"], "centralized MAGAIL": MULTIWALKER_PAPER["centralized"]}
EVAL_SEED = 10_000
#: what the rendered document says about the conditions of the recorded run (kept with the generator)
NOTES = [
    "- **CPU.** The recorded run had two worker processes on the machine's otherwise idle 2 cores (about 4 min); "
    "budgets were chosen when the machine was shared, to finish within an hour ({seeds}).",
    "- **The expert walks on flat ground and falls on bumpy ground.** The bundled PPO expert (1,753,088 joint "
    "steps, `docs/experts.md`) carries the package forward on `multiwalker-easy` and rarely falls there, and falls in "
    "most `multiwalker-hard` episodes (the expert row): the front walker starts beyond the flat start pad, on "
    "the obstacles, with a package of half the density. This is the paper's premise, a force profile that does "
    "not transfer, in a stronger form than the paper's expert shows.",
    "- **A longer adversarial stage does not change it.** Centralized MAGAIL at 200,000 joint steps (about 6 min "
    "per run), the same BC and seeds, measured on an earlier copy of the same 50 demonstrations whose "
    "observations kept 12 mantissa bits (`collect --mantissa-bits 12`, 6.6 MB; the bundled copy keeps 7, 4.7 MB): "
    "`python benchmarks/multiwalker.py run --seeds 0 1 2 3 4 --budget 200000 "
    "--games 8 --episodes 30 --expert-episodes 50 --bc-steps 2000 --discriminators centralized --out "
    "runs/multiwalker-2e5.json --models runs/multiwalker-2e5 --magail-kwargs "
    '\'{{"n_steps": 25, "vf_warmup_updates": 10}}\'` gave failure rate 0.900 +- 0.021 against BC\'s '
    "0.893 +- 0.039, paired MAGAIL - BC +0.007 [-0.061, +0.075] (team return -0.56 [-11.52, +10.41]): not "
    "distinguishable either.",
    "- **MAGAIL settings.** The class defaults were tuned on the particle tasks (10-step rollouts, 100 critic-only "
    "updates after BC); with 8 games they would leave few actor updates within this budget, so the run "
    "uses 25-step rollouts and 10 warm-up updates (`--magail-kwargs`, also the `zoo_configs/magail.yml` entry). "
    "Nothing else was tuned.",
]


# ------------------------------------------------------------------------------------------------------
# statistics
def paired_interval(a: list[float], b: list[float]) -> tuple[float, float, float]:
    """Mean of the paired differences ``a - b`` and its 95% t-interval."""
    try:
        from sb3_magail.common.stats import paired_difference  # type: ignore[attr-defined]

        result = paired_difference(a, b)
        return float(result.mean), float(result.low), float(result.high)
    except ImportError:
        pass
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    n = d.size
    if n < 2:
        return float(d.mean()), float("nan"), float("nan")
    from scipy import stats

    half = stats.t.ppf(0.975, n - 1) * d.std(ddof=1) / math.sqrt(n)
    return float(d.mean()), float(d.mean() - half), float(d.mean() + half)


# ------------------------------------------------------------------------------------------------------
# results file
class Results:
    def __init__(self, path: Path, config: dict[str, Any]):
        self.path = path
        self.data: dict[str, Any] = {"config": config, "runs": {}, "curves": {}}
        if path.exists():
            old = json.loads(path.read_text())
            if old.get("config") == config:
                self.data = old
            else:
                print(f"{path}: recorded with another configuration; starting afresh")
                if old.get("config", {}).get("expert_episodes") == config.get("expert_episodes"):
                    # the expert's evaluation does not depend on the imitation settings: keep it
                    self.data["runs"] = {k: v for k, v in old["runs"].items() if k.startswith("expert on")}

    def has(self, key: str) -> bool:
        return key in self.data["runs"]

    def add(self, key: str, record: dict[str, Any], curve: list | None = None) -> None:
        self.data["runs"][key] = record
        if curve is not None:
            self.data["curves"][key] = curve
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.path.write_text(json.dumps(self.data, indent=1))


def record(result, seconds: float, **extra: Any) -> dict[str, Any]:
    return {
        "failure_rate": result.failure_rate,
        "team_mean": result.team_mean,
        "team_std": result.team_std,
        "mean_length": float(result.episode_lengths.mean()),
        "episodes": result.n_episodes,
        "seconds": round(seconds, 1),
        **extra,
    }


class Curve(BaseCallback):
    """Training episodes' true team return and failure per rollout (every slot's ``info["episode"]``)."""

    def __init__(self, n_agents: int):
        super().__init__()
        self.n_agents = n_agents
        self.rows: list[list[float]] = []
        self._returns: list[float] = []
        self._fails: list[float] = []

    def _on_step(self) -> bool:
        infos, dones = self.locals.get("infos", []), self.locals.get("dones")
        if dones is None:
            return True
        for slot in np.flatnonzero(np.asarray(dones)):
            if slot % self.n_agents == 0 and "episode" in infos[slot]:
                self._returns.append(float(infos[slot]["episode"]["r"]))
                self._fails.append(float(bool(infos[slot].get("failure", False))))
        return True

    def _on_rollout_end(self) -> None:
        if len(self._returns) >= 10:
            self.rows.append([int(self.num_timesteps), float(np.mean(self._returns)), float(np.mean(self._fails))])
            self._returns, self._fails = [], []


# ------------------------------------------------------------------------------------------------------
# commands
def round_mantissa(x: np.ndarray, bits: int) -> np.ndarray:
    """float32 values rounded to ``bits`` mantissa bits (of 23): relative error below ``2**-bits``; the zeroed
    low bits compress well, which keeps the bundled set small while it stays float32."""
    if bits >= 23:
        return x
    drop = 23 - bits
    raw = np.ascontiguousarray(x, dtype=np.float32).view(np.uint32)
    rounded = (raw + np.uint32(1 << (drop - 1))) & np.uint32((0xFFFFFFFF >> drop) << drop)
    return rounded.view(np.float32)


def compact(demos, bits: int):
    """The demonstrations with observations rounded by :func:`round_mantissa` (actions and rewards exact)."""
    from dataclasses import replace

    from sb3_magail.data import Demonstrations

    episodes = [replace(e, observations={a: round_mantissa(o, bits) for a, o in e.observations.items()}) for e in demos]
    return Demonstrations(episodes, demos.metadata)


def cmd_collect(args: argparse.Namespace) -> None:
    expert = make_expert(EASY, checkpoint=args.expert)
    start = time.time()
    demos = collect_demonstrations(expert, EASY, n_episodes=args.n, seed=args.seed, n_envs=10, deterministic=True)
    demos = compact(demos, args.mantissa_bits)
    path = save_demonstrations(args.demo_file or bundled_path(EASY), demos, overwrite=args.overwrite)
    fails = np.mean([e.team_return < -50 for e in demos])
    print(
        f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB): {len(demos)} episodes, mean length "
        f"{np.mean([e.length for e in demos]):.0f}, team return {demos.team_returns().mean():.2f}, "
        f"falls {fails:.2f} ({time.time() - start:.0f} s)"
    )


def magail_model(seed: int, demos, discriminator: str, args: argparse.Namespace):
    from sb3_magail.magail import MAGAIL

    venv = make_vec_env(HARD, n_envs=args.games, seed=seed)
    kwargs = dict(json.loads(args.magail_kwargs))
    return MAGAIL(
        "MlpPolicy",
        venv,
        demonstrations=demos,
        discriminator=discriminator,
        bc_pretrain_steps=args.bc_steps,
        seed=seed,
        **kwargs,
    )


def score(policy, task: str, seed: int, args: argparse.Namespace):
    start = time.time()
    result = evaluate(policy, task, n_episodes=args.episodes, seed=EVAL_SEED + seed, n_envs=10, deterministic=True)
    return result, time.time() - start


def expert_job(task: str, args: argparse.Namespace) -> list[tuple[str, dict, Any]]:
    torch.set_num_threads(1)
    expert = make_expert(EASY, checkpoint=args.expert)
    start = time.time()
    result = evaluate(expert, task, n_episodes=args.expert_episodes, seed=EVAL_SEED, n_envs=10, deterministic=True)
    rec = record(result, time.time() - start, seed=0, method=f"expert on {task}")
    rec["episode_failures"] = result.episode_failures.tolist()
    rec["episode_team_returns"] = result.team_returns.tolist()
    return [(f"expert on {task}", rec, None)]


def cell_job(seed: int, discriminator: str, need_bc: bool, args: argparse.Namespace) -> list[tuple[str, dict, Any]]:
    """BC (when ``need_bc``) and one MAGAIL run of a seed; models are saved under ``--models``."""
    torch.set_num_threads(1)
    out = []
    demos = load_demonstrations(args.demo_file or EASY, n_episodes=args.demos)
    model = magail_model(seed, demos, discriminator, args)
    start = time.time()
    nll = model.pretrain_bc()
    bc_seconds = time.time() - start
    args.models.mkdir(parents=True, exist_ok=True)
    if need_bc:
        state = torch.get_rng_state()
        result, eval_seconds = score(model, HARD, seed, args)
        torch.set_rng_state(state)  # the MAGAIL run trains as if BC had not been evaluated
        rec = record(result, bc_seconds, eval_seconds=round(eval_seconds, 1), seed=seed, method="BC", bc_nll=nll)
        out.append((f"BC/{seed}", rec, None))
        model.save(args.models / f"bc-{seed}.zip")
    curve = Curve(model.agent_layout.n_agents)
    start = time.time()
    model.learn(args.budget, callback=curve)
    train_seconds = time.time() - start
    result, eval_seconds = score(model, HARD, seed, args)
    method = f"{discriminator} MAGAIL"
    rec = record(result, train_seconds, eval_seconds=round(eval_seconds, 1), seed=seed, method=method, bc_nll=nll)
    out.append((f"{method}/{seed}", rec, curve.rows))
    model.save(args.models / f"{discriminator}-magail-{seed}.zip")
    model.get_env().close()
    return out


def cmd_run(args: argparse.Namespace) -> None:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    config = {
        "demos": args.demos,
        "bc_steps": args.bc_steps,
        "budget": args.budget,
        "games": args.games,
        "episodes": args.episodes,
        "expert_episodes": args.expert_episodes,
        "magail_kwargs": json.loads(args.magail_kwargs),
    }
    results = Results(args.out, config)
    results.data["command"] = f"python benchmarks/multiwalker.py {args.argv}"
    jobs = [(expert_job, (task, args)) for task in (EASY, HARD) if not results.has(f"expert on {task}")]
    for discriminator in args.discriminators:  # BC and centralized MAGAIL of every seed first
        for seed in args.seeds:
            if not results.has(f"{discriminator} MAGAIL/{seed}"):
                need_bc = discriminator == "centralized" and not results.has(f"BC/{seed}")
                jobs.append((cell_job, (seed, discriminator, need_bc, args)))
    print(f"{len(jobs)} jobs on {args.jobs} processes", flush=True)
    context = multiprocessing.get_context("fork")
    # workers exit when this process is killed (they would otherwise run on as orphans)
    with ProcessPoolExecutor(
        args.jobs, mp_context=context, initializer=exit_with_parent, initargs=(os.getpid(),)
    ) as pool:
        futures = [pool.submit(fn, *fn_args) for fn, fn_args in jobs]
        for future in as_completed(futures):
            for key, rec, curve in future.result():
                results.add(key, rec, curve)
                print(
                    f"{key}: failure {rec['failure_rate']:.3f}, return {rec['team_mean']:.2f} ({rec['seconds']:.0f} s)",
                    flush=True,
                )
    cmd_render(args)


def summary(results: dict[str, Any], method: str) -> dict[str, Any] | None:
    runs = sorted((r for r in results["runs"].values() if r["method"] == method), key=lambda r: r["seed"])
    if not runs:
        return None
    fail = [r["failure_rate"] for r in runs]
    ret = [r["team_mean"] for r in runs]
    return {
        "seeds": [r["seed"] for r in runs],
        "failure": fail,
        "return": ret,
        "length": [r["mean_length"] for r in runs],
        "seconds": [r["seconds"] for r in runs],
    }


def fmt(values: list[float], digits: int = 3) -> str:
    return f"{np.mean(values):.{digits}f} +- {np.std(values):.{digits}f}"


def plot_curves(results: dict[str, Any], name: str = "curves.png") -> str | None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    curves = results.get("curves", {})
    if not curves:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    colours = {"centralized MAGAIL": "tab:blue", "decentralized MAGAIL": "tab:orange"}
    for key, rows in sorted(curves.items()):
        if not rows:
            continue
        method, seed = key.split("/")
        arr = np.asarray(rows)
        label = method if seed == str(min(int(k.split("/")[1]) for k in curves if k.startswith(method))) else None
        axes[0].plot(arr[:, 0], arr[:, 1], color=colours.get(method), alpha=0.7, label=label)
        axes[1].plot(arr[:, 0], arr[:, 2], color=colours.get(method), alpha=0.7, label=label)
    axes[0].set_ylabel("training episodes' team return")
    axes[1].set_ylabel("training episodes' failure share")
    for ax in axes:
        ax.set_xlabel("joint environment steps (multiwalker-hard)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    ASSETS.mkdir(parents=True, exist_ok=True)
    path = ASSETS / name
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path.relative_to(DOC.parent).as_posix()


def expert_curve_plot() -> str | None:
    """Plot ``docs/multiwalker/expert-curve.csv`` (written when the expert is bundled) to a PNG next to it."""
    path = ASSETS / "expert-curve.csv"
    if not path.exists():
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = np.genfromtxt(path, delimiter=",", names=True)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    axes[0].plot(data["joint_steps"], data["team_return"])
    axes[0].set_ylabel("training episodes' team return")
    axes[1].plot(data["joint_steps"], data["failure_rate"])
    axes[1].set_ylabel("training episodes' failure share")
    for ax in axes:
        ax.set_xlabel("joint environment steps (multiwalker-easy)")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(ASSETS / "expert-curve.png", dpi=80)
    plt.close(fig)
    return "multiwalker/expert-curve.png"


def expert_command(stem: Path | None = None) -> str:
    from sb3_magail.experts.ppo import ppo_checkpoint_stem

    stem = ppo_checkpoint_stem(EASY) if stem is None else Path(stem)
    if not stem.with_suffix(".npz").exists():
        return "(no bundled expert)"
    with np.load(stem.with_suffix(".npz"), allow_pickle=False) as stats:
        return str(stats["command"]) if "command" in stats else "(not recorded)"


def bundled_note() -> list[str]:
    """Which checkpoint of the training run was bundled (the last row of its bundled curve)."""
    path = ASSETS / "expert-curve.csv"
    if not path.exists():
        return []
    steps = int(path.read_text().splitlines()[-1].split(",")[0])
    return [
        f"The run was stopped at 2.0 million joint steps (its return had been flat for half a million) and its "
        f"checkpoint after {steps:,} joint steps bundled, the last one without falls in a 20-episode check on "
        "flat ground (`docs/experts.md` compares the checkpoints; bundled with "
        f"`python benchmarks/multiwalker_expert.py --bundle runs/mw-expert/ckpt_{steps:09d}`).",
        "",
    ]


def cmd_render(args: argparse.Namespace) -> None:
    results = json.loads(args.out.read_text())
    cfg = results["config"]
    runs = results["runs"]
    lines = [
        "# Cooperative control: multiwalker",
        "",
        "The paper's third experiment (section 5.2): three bipedal walkers carry a long package. The expert is "
        "trained on flat ground with the stock (heavy) package (`multiwalker-easy`); imitation runs on bumpy ground "
        "with a package of half the density (`multiwalker-hard`), from the expert's easy-ground demonstrations. "
        "Failure = the episode ends because a walker or the package fell (`EvaluationResult.failure_rate`); "
        "success = it did not (the walkers kept the package up until the end of the terrain or the 500-step limit).",
        "",
        f"Generated by `{results.get('command', 'python benchmarks/multiwalker.py run')}` ({_describe(cfg)}); "
        "do not edit by hand (`python benchmarks/multiwalker.py render` rewrites it from the JSON). "
        f"{os.cpu_count()} CPUs shared with other jobs; rendered "
        f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC.",
        "",
        "## The expert",
        "",
        "SB3 PPO with one policy shared by the three walkers (every VecEnv slot is one walker), trained on the true "
        "reward of `multiwalker-easy` behind `VecNormalize` (`benchmarks/multiwalker_expert.py`; rl-zoo3's "
        "BipedalWalker-v3 PPO entry with a shorter rollout and larger minibatches, see `docs/experts.md` for why PPO "
        "and not MACK). Bundled as `sb3_magail/experts/checkpoints/multiwalker-easy.zip` + `.npz` "
        '(`make_expert("multiwalker-easy")`). Training command:',
        "",
        f"    {expert_command(args.expert)}",
        "",
        *bundled_note(),
        f"Evaluated with deterministic (mean) actions on {cfg['expert_episodes']} episodes per variant (environment "
        f"seed {EVAL_SEED}; mean +- std over episodes):",
        "",
        "| ground | success rate | failure rate | team return | mean episode length |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for task in (EASY, HARD):
        r = runs.get(f"expert on {task}")
        if r is None:
            continue
        lines.append(
            f"| {task} | {1 - r['failure_rate']:.1%} | {r['failure_rate']:.1%} | {r['team_mean']:.2f} +- "
            f"{r['team_std']:.2f} | {r['mean_length']:.0f} |"
        )
    curve = expert_curve_plot()
    if curve:
        lines += ["", f"![PPO expert training curve on multiwalker-easy]({curve})"]
    lines += [
        "",
        "## Imitation on bumpy ground",
        "",
        f"From the first {cfg['demos']} episodes of the bundled `multiwalker-easy` demonstrations "
        '(`load_demonstrations("multiwalker-easy", n_episodes=10)`); deterministic evaluation on '
        f"{cfg['episodes']} `multiwalker-hard` episodes per seed and method (environment seed {EVAL_SEED} + seed); "
        "mean +- std over seeds:",
        "",
        "| method | failure rate | team return | mean episode length | seeds | paper (failure, reward) |",
        "| --- | ---: | ---: | ---: | ---: | --- |",
    ]
    r = runs.get(f"expert on {HARD}")
    if r is not None:
        lines.append(
            f"| expert (trained on easy ground) | {r['failure_rate']:.3f} | {r['team_mean']:.2f} | "
            f"{r['mean_length']:.0f} | {cfg['expert_episodes']} episodes | |"
        )
    summaries = {}
    for method in METHODS:
        s = summary(results, method)
        if s is None:
            continue
        summaries[method] = s
        paper = PAPER.get(method)
        paper_cell = f"{paper[0]:.1%}, {paper[1]}" if paper else ""
        lines.append(
            f"| {method} | {fmt(s['failure'])} | {fmt(s['return'], 2)} | {fmt(s['length'], 0)} | "
            f"{len(s['seeds'])} | {paper_cell} |"
        )
    seeds = summaries.get("BC", {"seeds": []})["seeds"]
    lines += [
        "",
        "The paper's rewards come from the authors' multiwalker fork and are not on our scale; its failure rates are "
        "comparable in kind. Per seed (failure rate / team return):",
        "",
        "| method | " + " | ".join(f"seed {x}" for x in seeds) + " |",
        "| --- |" + " ---: |" * len(seeds),
    ]
    for method, s in summaries.items():
        cells = [f"{f:.2f} / {ret:.1f}" for f, ret in zip(s["failure"], s["return"])]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Paired differences over seeds (MAGAIL - BC on the same seed: the same BC actors and evaluation states), "
        "mean and 95% t-interval; a difference is a result only when the interval excludes 0:",
        "",
        "| comparison | failure rate | team return | failure rate verdict |",
        "| --- | --- | --- | --- |",
    ]
    bc = summaries.get("BC")
    for method in ("centralized MAGAIL", "decentralized MAGAIL"):
        s = summaries.get(method)
        if s is None or bc is None:
            continue
        common = sorted(set(s["seeds"]) & set(bc["seeds"]))
        fm, flo, fhi = paired_interval(_pick(s, "failure", common), _pick(bc, "failure", common))
        rm, rlo, rhi = paired_interval(_pick(s, "return", common), _pick(bc, "return", common))
        verdict = "lower than BC (met)" if fhi < 0 else ("higher than BC" if flo > 0 else "not distinguishable")
        lines.append(
            f"| {method} - BC ({len(common)} seeds) | {fm:+.3f} [{flo:+.3f}, {fhi:+.3f}] | "
            f"{rm:+.2f} [{rlo:+.2f}, {rhi:+.2f}] | {verdict} |"
        )
        if method == "centralized MAGAIL":
            acceptance = "met" if fhi < 0 else "not met"
    if bc is not None and "centralized MAGAIL" in summaries:
        lines += [
            "",
            "Issue 16's acceptance (centralized MAGAIL's failure rate on `multiwalker-hard` lower than BC's beyond "
            f"noise; the paper: 26.2% vs 39.8%): **{acceptance}** in this run.",
        ]
    n_seeds = len(summaries.get("BC", {"seeds": []})["seeds"])
    seeds_text = f"{n_seeds} seeds" + ("" if n_seeds >= 5 else ", not the issue's 5")
    lines += ["", "## What limits this comparison", "", *(n.format(seeds=seeds_text) for n in NOTES)]
    if args.out.resolve() == DEFAULT_OUT.resolve():
        lines += other_configurations()
    curve = plot_curves(
        results, "curves.png" if args.out.resolve() == DEFAULT_OUT.resolve() else f"{args.out.stem}.png"
    )
    if curve:
        lines += [
            "",
            "## Learning curves",
            "",
            "Training episodes of the MAGAIL runs on `multiwalker-hard` (stochastic actions; true reward), per "
            "rollout batch of at least 10 finished episodes:",
            "",
            f"![MAGAIL training curves on multiwalker-hard]({curve})",
        ]
    gifs = [p for p in ("expert-easy.gif", "bc-hard.gif", "magail-hard.gif") if (ASSETS / p).exists()]
    if gifs:
        lines += [
            "",
            "## Videos",
            "",
            "The expert on flat ground, BC and centralized MAGAIL (seed 0) on bumpy ground; every 4th frame of the "
            "first 300 steps, at half resolution (`python benchmarks/multiwalker.py gifs`).",
            "",
        ]
        lines += [f"![{p}](multiwalker/{p})" for p in gifs]
    doc = DOC if args.out.resolve() == DEFAULT_OUT.resolve() else args.out.with_suffix(".md")
    doc.write_text("\n".join(lines) + "\n")
    print(f"wrote {doc}")


def other_configurations() -> list[str]:
    """A table of the other configurations tried (``docs/multiwalker-*.json``, each with its own markdown)."""
    rows = []
    for path in sorted(DEFAULT_OUT.parent.glob("multiwalker-*.json")):
        other = json.loads(path.read_text())
        bc, cent = summary(other, "BC"), summary(other, "centralized MAGAIL")
        if bc is None or cent is None:
            continue
        common = sorted(set(bc["seeds"]) & set(cent["seeds"]))
        m, lo, hi = paired_interval(_pick(cent, "failure", common), _pick(bc, "failure", common))
        rows.append(
            f"| [{path.stem}]({path.with_suffix('.md').name}): {_describe(other['config'])} | {len(common)} | "
            f"{fmt(bc['failure'])} | {fmt(cent['failure'])} | {m:+.3f} [{lo:+.3f}, {hi:+.3f}] |"
        )
    if not rows:
        return []
    return [
        "",
        "Other configurations tried (each generated by the command at the top of its own page):",
        "",
        "| configuration | seeds | BC failure rate | centralized MAGAIL failure rate | difference, 95% interval |",
        "| --- | ---: | ---: | ---: | --- |",
        *rows,
    ]


def _pick(summ: dict[str, Any], key: str, seeds: list[int]) -> list[float]:
    return [summ[key][summ["seeds"].index(x)] for x in seeds]


def _describe(cfg: dict[str, Any]) -> str:
    return (
        f"{cfg['demos']} demonstrations, {cfg['bc_steps']} BC steps, MAGAIL budget {cfg['budget']:,} joint steps on "
        f"{cfg['games']} games, {cfg['episodes']} evaluation episodes per seed and method, MAGAIL keywords "
        f"{cfg['magail_kwargs'] or 'class defaults'}"
    )


def cmd_gifs(args: argparse.Namespace) -> None:
    import imageio.v2 as imageio

    from sb3_magail.magail import MAGAIL

    ASSETS.mkdir(parents=True, exist_ok=True)
    clips = [("expert-easy.gif", make_expert(EASY, checkpoint=args.expert), EASY)]
    for name, saved in (("bc-hard.gif", "bc-0.zip"), ("magail-hard.gif", "centralized-magail-0.zip")):
        path = args.models / saved
        if not path.exists():
            raise FileNotFoundError(f"{path} is missing: `python benchmarks/multiwalker.py run` saves it")
        clips.append((name, MAGAIL.load(path, device="cpu"), HARD))
    for name, policy, task in clips:
        venv = make_vec_env(task, n_envs=1, seed=EVAL_SEED, render_mode="rgb_array")
        obs = venv.reset()
        frames = []
        for t in range(args.gif_steps):
            actions, _ = policy.predict(obs, deterministic=True)
            obs, _, dones, _ = venv.step(actions)
            if t % args.gif_every == 0:
                frame = venv.env_method("render", indices=[0])[0]
                frames.append(frame[::2, ::2])
            if dones.all():
                break
        venv.close()
        imageio.mimsave(ASSETS / name, frames, duration=1000 * args.gif_every / 50, loop=0)
        print(f"wrote {ASSETS / name} ({(ASSETS / name).stat().st_size / 1e3:.0f} kB, {len(frames)} frames)")
    cmd_render(args)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=("collect", "run", "render", "gifs"))
    parser.add_argument("--n", type=int, default=50, help="collect: episodes to record")
    parser.add_argument("--seed", type=int, default=0, help="collect: seed of the recorded games")
    parser.add_argument("--overwrite", action="store_true", help="collect: replace the bundled set")
    parser.add_argument("--mantissa-bits", type=int, default=7, help="collect: observation precision (23: exact)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--demos", type=int, default=10)
    parser.add_argument("--bc-steps", type=int, default=5000)
    parser.add_argument("--budget", type=int, default=50_000, help="MAGAIL joint steps after BC")
    parser.add_argument("--games", type=int, default=8)
    parser.add_argument("--episodes", type=int, default=50, help="evaluation episodes per seed and method")
    parser.add_argument("--expert-episodes", type=int, default=100, help="evaluation episodes of the expert")
    parser.add_argument("--magail-kwargs", default="{}", help="JSON object of MAGAIL keywords")
    parser.add_argument("--gif-steps", type=int, default=300)
    parser.add_argument("--gif-every", type=int, default=4, help="keep every k-th frame")
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, help="results JSON (another path: the markdown goes next to it)"
    )
    parser.add_argument(
        "--discriminators", nargs="+", default=["centralized", "decentralized"], help="run: MAGAIL variants"
    )
    parser.add_argument("--jobs", type=int, default=1, help="run: worker processes")
    parser.add_argument("--models", type=Path, default=ROOT / "runs" / "multiwalker", help="run: saved models")
    parser.add_argument("--demo-file", type=Path, help="demonstrations file instead of the bundled set")
    parser.add_argument("--expert", type=Path, help="PPO expert checkpoint stem instead of the bundled one")
    args = parser.parse_args(argv)
    args.argv = shlex.join(sys.argv[1:] if argv is None else argv)
    {"collect": cmd_collect, "run": cmd_run, "render": cmd_render, "gifs": cmd_gifs}[args.command](args)


if __name__ == "__main__":
    main()
