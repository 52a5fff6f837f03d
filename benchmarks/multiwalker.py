"""The record of the paper's cooperative-control experiment (section 5.2) before it joined the grid.

Writes ``docs/multiwalker.md`` from ``docs/multiwalker.json`` (curves and GIFs under ``docs/multiwalker/``)::

    python -m benchmarks.multiwalker collect     # 50 demonstrations of the bundled expert on multiwalker-easy (bundled)
    python -m benchmarks.multiwalker render      # the doc from the recorded JSON
    python -m benchmarks.multiwalker gifs        # the three GIFs (expert on easy, BC and MAGAIL seed 0 on hard)

The experiment itself is the grid's multiwalker family, ``sb3-magail reproduce --tasks multiwalker-hard``
(``docs/reproduction/multiwalker/report.md``, protocol in ``docs/reproduction.md``). This script's own ``run``
repeated it and was removed (:data:`RUN_REMOVED`); ``docs/multiwalker.json`` and the models under ``--models`` are
that command's record, and the page says so.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import time
from pathlib import Path
from typing import Any

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402

from sb3_magail.data import collect_demonstrations, save_demonstrations  # noqa: E402
from sb3_magail.data.io import bundled_path  # noqa: E402
from sb3_magail.envs import make_vec_env  # noqa: E402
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
#: the commit whose ``benchmarks/multiwalker.py`` still has ``run`` (``git show <commit>:benchmarks/multiwalker.py``)
RUN_REMOVED = "7983255"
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
        "**A record, not a current result.** `benchmarks/multiwalker.py run` repeated the reproduction grid's "
        "multiwalker family and was removed (read it with "
        f"`git show {RUN_REMOVED}:benchmarks/multiwalker.py`); the experiment is "
        "`sb3-magail reproduce --tasks multiwalker-hard`, whose generated report is "
        "[reproduction/multiwalker/report.md](reproduction/multiwalker/report.md). The tables below are that "
        "command's recorded run.",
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
            raise FileNotFoundError(
                f"{path} is missing: the removed `run` saved it (`git show {RUN_REMOVED}:benchmarks/multiwalker.py`)"
            )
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
    parser.add_argument("command", nargs="?", default="render", choices=("collect", "render", "gifs"))
    parser.add_argument("--n", type=int, default=50, help="collect: episodes to record")
    parser.add_argument("--seed", type=int, default=0, help="collect: seed of the recorded games")
    parser.add_argument("--overwrite", action="store_true", help="collect: replace the bundled set")
    parser.add_argument("--mantissa-bits", type=int, default=7, help="collect: observation precision (23: exact)")
    parser.add_argument("--gif-steps", type=int, default=300)
    parser.add_argument("--gif-every", type=int, default=4, help="keep every k-th frame")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="render: the recorded JSON (page beside it)")
    parser.add_argument("--models", type=Path, default=ROOT / "runs" / "multiwalker", help="gifs: the recorded models")
    parser.add_argument("--demo-file", type=Path, help="demonstrations file instead of the bundled set")
    parser.add_argument("--expert", type=Path, help="PPO expert checkpoint stem instead of the bundled one")
    args = parser.parse_args(argv)
    {"collect": cmd_collect, "render": cmd_render, "gifs": cmd_gifs}[args.command](args)


if __name__ == "__main__":
    main()
