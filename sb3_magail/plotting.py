"""Learning curves of a run as a PNG (``sb3-magail plot RUN_DIR``).

A run folder holds SB3's CSV log, ``progress.csv``, as ``sb3-magail train``, ``python -m sb3_magail.zoo train``
and ``sb3-magail demo`` write it. Plotted against ``time/total_timesteps`` (joint environment steps):

- ``rollout/ep_rew_mean``: the true team score (mean over agents of each agent's episode return on the
  environment's reward; MAGAIL's reward wrapper keeps the true reward in the episode statistics);
- ``rollout/ep_rew_wrapped_mean``: MAGAIL's discriminator reward summed over an episode (mean over agents),
  the reward the generator is trained on (MACK runs have none);
- ``eval/mean_reward``: the team score of the periodic evaluations (``TeamEvalCallback``), when there are any.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

#: (column, panel title) of the curves drawn, in panel order
CURVES = (
    ("rollout/ep_rew_mean", "true team score (training episodes)"),
    ("rollout/ep_rew_wrapped_mean", "discriminator reward per episode"),
)
EVAL_COLUMN = "eval/mean_reward"
STEP_COLUMN = "time/total_timesteps"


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


def plot_run(run_dir: str | os.PathLike, out: str | os.PathLike | None = None, title: str | None = None) -> str:
    """Draw a run's learning curves (see the module docstring) and save them as a PNG.

    :param run_dir: the run folder (or its ``progress.csv``)
    :param out: the PNG (default: ``<run_dir>/curves.png``)
    :param title: figure title (default: the folder's name)
    :return: the PNG's path
    :raises ValueError: the log has none of the curves (e.g. no episode ended yet)
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 3.8), squeeze=False)
    for ax, (key, label) in zip(axes[0], panels):
        steps, values = zip(*series[key])
        ax.plot(steps, values, label="training episodes")
        if key == "rollout/ep_rew_mean" and series.get(EVAL_COLUMN):
            eval_steps, eval_values = zip(*series[EVAL_COLUMN])
            ax.plot(eval_steps, eval_values, "o-", label="evaluation")
            ax.legend()
        ax.set_xlabel("joint environment steps")
        ax.set_title(label)
        ax.grid(alpha=0.3)
    fig.suptitle(title or folder.name)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return str(out)
