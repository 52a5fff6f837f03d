"""Learning curves of a run as a PNG (``sb3-magail plot RUN_DIR``).

A run folder holds SB3's CSV log, ``progress.csv``, as ``sb3-magail train``, ``python -m sb3_magail.zoo train``
and ``sb3-magail demo`` write it. Plotted against ``time/total_timesteps`` (joint environment steps):

- ``rollout/ep_rew_mean``: the true team score (mean over agents of each agent's episode return on the
  environment's reward; MAGAIL's reward wrapper keeps the true reward in the episode statistics);
- ``rollout/ep_rew_wrapped_mean``: MAGAIL's discriminator reward summed over an episode (mean over agents),
  the reward the generator is trained on (MACK runs have none). It is not a score: with MAGAIL's default
  transform, ``log D`` (D = the discriminator's probability that a pair is the expert's), every step's reward
  is at most 0, and the curve *falls* as the discriminator gets better at telling the generator from the
  expert, and rises towards 0 as the generator fools it. Its panel says so;
- ``eval/mean_reward``: the team score of the periodic evaluations (``TeamEvalCallback``), when there are any.
"""

from __future__ import annotations

import csv
import math
import os
import tempfile
from pathlib import Path

#: (column, panel title) of the curves drawn, in panel order
CURVES = (
    ("rollout/ep_rew_mean", "true team score (training episodes)"),
    ("rollout/ep_rew_wrapped_mean", "discriminator reward per episode"),
)
EVAL_COLUMN = "eval/mean_reward"
STEP_COLUMN = "time/total_timesteps"
#: MAGAIL's reward transforms (``MAGAIL(reward=...)``): (y-axis label, the panel's note on how to read it)
REWARD_AXES = {
    "logd": (
        "sum of log D per episode (at most 0)",
        "log D <= 0 (MAGAIL's default): falls as the discriminator\n"
        "gets better, rises towards 0 as the generator fools it",
    ),
    "gail": (
        "sum of -log(1 - D) per episode (at least 0)",
        "-log(1 - D) >= 0: rises as the generator fools the discriminator",
    ),
    "2d-1": ("sum of 2D - 1 per episode", "2D - 1 in (-1, 1) per step: rises as the generator fools the discriminator"),
    "logit": ("sum of logit(D) per episode", "logit(D) per step: rises as the generator fools the discriminator"),
    "env": ("sum of the environment's reward", "reward='env' (the oracle): the generator's reward is the true one"),
}


def read_progress(run_dir: str | os.PathLike) -> dict[str, list[tuple[float, float]]]:
    """``{column: [(joint env steps, value), ...]}`` of every numeric column of ``run_dir/progress.csv``.

    :raises FileNotFoundError: no ``progress.csv`` in ``run_dir`` (naming what writes one)
    :raises ValueError: the file has no ``time/total_timesteps`` column or no rows
    """
    path = Path(run_dir) / "progress.csv" if Path(run_dir).is_dir() else Path(run_dir)
    if not path.is_file():
        raise FileNotFoundError(
            f"no SB3 log {path}; a run folder is what `sb3-magail train --run-dir DIR` or "
            "`python -m sb3_magail.zoo train` writes (it holds progress.csv)"
        )
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows or STEP_COLUMN not in rows[0]:
        raise ValueError(f"{path} has no rows with a {STEP_COLUMN!r} column; is it SB3's CSV log?")
    series: dict[str, list[tuple[float, float]]] = {}
    for row in rows:
        try:
            step = float(row[STEP_COLUMN])
        except (TypeError, ValueError):
            continue
        for key, text in row.items():
            if key == STEP_COLUMN or text in (None, ""):
                continue
            try:
                value = float(text)
            except ValueError:
                continue
            if math.isfinite(value):
                series.setdefault(key, []).append((step, value))
    return series


def _run_config(folder: Path) -> dict:
    """``config.yml`` of a run folder as ``sb3-magail train`` writes it (algo, task, seed, hyperparams), or ``{}``."""
    path = folder / "config.yml"
    if not path.is_file():
        return {}
    import yaml

    try:
        config = yaml.safe_load(path.read_text())
    except yaml.YAMLError:
        return {}
    return config if isinstance(config, dict) else {}


def _default_title(folder: Path, config: dict) -> str:
    """The run's algorithm, task and seed from its ``config.yml``; else the folder's name, unless it is a
    temporary folder, whose generated name says nothing."""
    if config.get("task"):
        algo = str(config.get("algo", "")).upper() or "run"
        seed = f", seed {config['seed']}" if config.get("seed") is not None else ""
        return f"{algo} on {config['task']}{seed}"
    try:
        folder.resolve().relative_to(Path(tempfile.gettempdir()).resolve())
    except ValueError:
        return folder.name
    return "learning curves"


def plot_run(
    run_dir: str | os.PathLike,
    out: str | os.PathLike | None = None,
    title: str | None = None,
    reward: str | None = None,
) -> str:
    """Draw a run's learning curves (see the module docstring) and save them as a PNG.

    The figure is a :class:`matplotlib.figure.Figure` of its own: matplotlib's backend and pyplot's figures are
    left alone (an interactive session keeps showing its plots).

    :param run_dir: the run folder (or its ``progress.csv``)
    :param out: the PNG (default: ``<run_dir>/curves.png``)
    :param title: figure title (default: algorithm, task and seed from the run's ``config.yml``, which
        ``sb3-magail train`` writes; else the folder's name, or "learning curves" for a temporary folder)
    :param reward: MAGAIL's reward transform, to label the discriminator reward's axis (default: the run's
        ``config.yml`` hyperparameter ``reward``, else ``"logd"``, MAGAIL's default)
    :return: the PNG's path
    :raises ValueError: the log has none of the curves (e.g. no episode ended yet), or ``reward`` is unknown
    """
    from matplotlib.figure import Figure

    run = Path(run_dir)
    series = read_progress(run)
    panels = [(key, label) for key, label in CURVES if series.get(key)]
    if not panels:
        raise ValueError(
            f"{run} logs none of {[k for k, _ in CURVES]} yet (no training episode has ended); train longer"
        )
    folder = run if run.is_dir() else run.parent
    out = Path(out) if out is not None else folder / "curves.png"
    if out.suffix.lower() != ".png":
        raise ValueError(f"the plot is written as PNG; {out} does not end in .png")
    config = _run_config(folder)
    if reward is not None and reward not in REWARD_AXES:
        raise ValueError(f"unknown reward transform {reward!r}; expected one of {sorted(REWARD_AXES)}")
    if reward is None:
        hyperparams = config.get("hyperparams") if isinstance(config.get("hyperparams"), dict) else {}
        reward = hyperparams.get("reward") or "logd"
    fig = Figure(figsize=(5.5 * len(panels), 4.2))
    axes = fig.subplots(1, len(panels), squeeze=False)
    for ax, (key, label) in zip(axes[0], panels):
        steps, values = zip(*series[key])
        ax.plot(steps, values, label="training episodes")
        if key == "rollout/ep_rew_mean":
            ax.set_ylabel("team return (true reward)")
            if series.get(EVAL_COLUMN):
                eval_steps, eval_values = zip(*series[EVAL_COLUMN])
                ax.plot(eval_steps, eval_values, "o-", label="evaluation")
                ax.legend()
            ax.set_title(label)
        else:
            ylabel, note = REWARD_AXES.get(reward, ("discriminator reward per episode", f"reward={reward!r}"))
            ax.set_ylabel(ylabel)
            ax.set_title(f"{label}\n{note}", fontsize="small")
        ax.set_xlabel("joint environment steps")
        ax.grid(alpha=0.3)
    fig.suptitle(title or _default_title(folder, config))
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    return str(out)
