"""The main job (``make demo``): centralized MAGAIL on cooperative communication, next to BC and the expert.

Trains MAGAIL from the bundled 200 expert episodes, evaluates the actors right after their BC pretraining
(the BC baseline: the same actors trained by behaviour cloning alone), after adversarial training, the
analytic expert and the random policy, each over the same 100 evaluation episodes, and prints the table
with normalized scores ``(R - R_random) / (R_expert - R_random)`` and what to read from them. With ``out_dir``
it also keeps MAGAIL's SB3 CSV log there and writes its learning curves (``curves.png``,
:mod:`sb3_magail.plotting`) and a GIF of three episodes of the trained actors (``episodes.gif``,
:mod:`sb3_magail.render`). SB3's progress bar shows the MAGAIL phase, the long one: by default the task's
``zoo_configs/magail.yml`` budget (coop-comm: 1.6e6 joint steps, about seven minutes on one thread), of which the
first updates train the critics alone (``vf_warmup_updates``); a budget inside that warm-up leaves the actors at
their BC start, and the demo says so.

Every row is scored with sampled actions (:func:`~sb3_magail.evaluation.evaluate`'s default), on the same
episodes and from the same random stream (so that two identical policies score alike); the bundled demonstrations
of the cooperative tasks were played by the analytic experts, which are deterministic.
"""

from __future__ import annotations

import os
import time
import warnings
from dataclasses import dataclass

from sb3_magail.common.scoped import global_random_state, torch_threads
from sb3_magail.evaluation import EvaluationResult, evaluate, normalized_score

#: the folder ``sb3-magail demo`` writes into by default (git-ignored in a checkout, with its numbered siblings)
DEFAULT_OUT_DIR = "sb3-magail-demo"
#: the files a demo writes into its folder
OUTPUTS = ("progress.csv", "curves.png", "episodes.gif")


@dataclass
class DemoRow:
    method: str
    result: EvaluationResult
    normalized: float


@torch_threads(1)  # the demo's networks are small; the caller's thread count is restored afterwards
def run_demo(
    task: str = "coop-comm",
    timesteps: int | None = None,
    n_demos: int = 200,
    episodes: int = 100,
    seed: int = 0,
    backend: str = "batched",
    discriminator: str = "centralized",
    verbose: int = 1,
    out_dir: str | None = None,
    bc_steps: int | None = None,
    overwrite: bool = False,
) -> list[DemoRow]:
    """Run the demo and return its rows (expert, MAGAIL, BC, random).

    :param timesteps: MAGAIL's budget in joint environment steps (``None``: the task's zoo_configs budget)
    :param out_dir: a folder for the training log, ``curves.png`` and ``episodes.gif`` (``None``: none written)
    :param bc_steps: BC pretraining steps (``None``: MAGAIL's for the task)
    :param overwrite: replace the demo's files in an ``out_dir`` that already holds them (otherwise refused
        before anything runs)
    :raises FileExistsError: ``out_dir`` holds a previous demo's files and ``overwrite`` is not set
    """
    from sb3_magail import MAGAIL
    from sb3_magail.data import load_demonstrations
    from sb3_magail.experts import make_expert

    if out_dir is not None:
        if os.path.exists(out_dir) and not os.path.isdir(out_dir):
            raise NotADirectoryError(f"out_dir {out_dir!r} is a file; pass a folder for the demo's outputs")
        taken = [name for name in OUTPUTS if os.path.exists(os.path.join(out_dir, name))]
        if taken and not overwrite:
            raise FileExistsError(
                f"{out_dir} already holds {taken} of an earlier run; pass another folder, or overwrite=True to "
                "replace them"
            )

    t0 = time.time()

    def say(msg: str) -> None:
        if verbose:
            print(f"[{time.time() - t0:6.1f}s] {msg}", flush=True)

    def score(policy) -> EvaluationResult:
        # common random numbers: every row samples its actions from the same torch stream, so that two identical
        # policies (MAGAIL inside its critic-only warm-up and BC) score alike; the caller's streams are restored
        import torch

        with global_random_state():
            torch.manual_seed(10_000 + seed)
            return evaluate(policy, task, n_episodes=episodes, seed=10_000 + seed, backend=backend)

    demos = load_demonstrations(task, n_episodes=n_demos)
    say(f"{len(demos)} bundled expert episodes of {task!r} ({demos.n_transitions} joint steps)")
    expert = score(make_expert(task, backend=backend))
    random = score("random")
    extra = {} if bc_steps is None else {"bc_pretrain_steps": bc_steps}
    model = MAGAIL("MlpPolicy", task, demonstrations=demos, discriminator=discriminator, seed=seed, **extra)
    model.pretrain_bc()
    bc = score(model)
    say(f"BC pretraining done: team score {bc.team_mean:.2f}")
    if timesteps is None:
        timesteps = model._default_budget()
    n_games = model.agent_layout.n_games
    warmup = model.vf_warmup_updates * model.n_steps * n_games
    say(f"MAGAIL ({discriminator}) for {timesteps:,} joint environment steps ...")
    if timesteps <= warmup:
        say(
            f"note: {timesteps:,} joint steps are within MAGAIL's critic-only warm-up ({model.vf_warmup_updates} "
            f"updates of {model.n_steps * n_games:,} joint steps, {warmup:,} in all): the actors stay at their BC "
            "start; pass a larger budget to see the adversarial stage"
        )
    log_interval = 1
    if out_dir is not None:
        from stable_baselines3.common.logger import configure

        os.makedirs(out_dir, exist_ok=True)
        model.set_logger(configure(out_dir, ["csv"]))
        log_interval = max(timesteps // (model.n_steps * n_games) // 100, 1)  # about 100 points on the curve
    # SB3's progress bar, in joint environment steps (tqdm and rich are in the core install)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="rich is experimental")
        model.learn(timesteps, log_interval=log_interval, progress_bar=bool(verbose))
    magail = score(model)
    say(f"done: team score {magail.team_mean:.2f}")
    if out_dir is not None:
        from sb3_magail.plotting import plot_run
        from sb3_magail.render import render_episodes, write_video

        try:
            curve = plot_run(
                out_dir,
                os.path.join(out_dir, "curves.png"),
                title=f"MAGAIL ({discriminator}) on {task}",
                reward=model.reward_transform,
            )
        except ValueError as exc:  # e.g. no training episode ended within a tiny budget
            curve = f"none ({exc})"
        frames = render_episodes(model, task, n_episodes=3, seed=seed, backend=backend)
        video = write_video(frames, os.path.join(out_dir, "episodes.gif"))
        say(f"learning curves: {curve}; three episodes of the trained actors: {video}; SB3 log: {out_dir}/progress.csv")
        if model.reward_transform == "logd":
            say(
                "curves.png, left: the true team score of the training episodes. Right: the discriminator's reward, "
                "log D summed over an episode: at most 0, it falls as the discriminator gets better at telling the "
                "generator from the expert; it is the generator's training signal, not a score"
            )
    rows = [
        DemoRow(name, result, normalized_score(result.team_mean, random.team_mean, expert.team_mean))
        for name, result in (("expert", expert), (f"MAGAIL ({discriminator})", magail), ("BC", bc), ("random", random))
    ]
    return rows


#: normalized score from which BC counts as saturated: at the expert's level, with no room above it
SATURATED = 0.95


def notes(rows: list[DemoRow]) -> list[str]:
    """What to read from the table: how it was scored and, when MAGAIL is below a saturated BC, why."""
    by_name = {row.method: row for row in rows}
    out = [
        "Scored with sampled actions (evaluate's default) on the same episodes for every row; normalized: "
        "0 = random, 1 = expert."
    ]
    bc = by_name.get("BC")
    magail = next((row for row in rows if row.method.startswith("MAGAIL")), None)
    if bc is not None and magail is not None and bc.normalized >= SATURATED and magail.normalized < bc.normalized:
        out.append(
            f"MAGAIL below BC ({magail.normalized:.3f} < {bc.normalized:.3f}) is expected here: BC, MAGAIL's own "
            "start, is already at the expert's level, and the adversarial stage trains on the discriminator's "
            "reward, not the true one, so it has no room to gain and can lose a little. docs/generator.md "
            "measures the zoo entry against its BC start over 5 seeds, from 200 demonstrations and from 10, where BC "
            "is weak and MAGAIL has room (sb3-magail demo --demos 10)."
        )
    else:
        out.append(
            "BC is MAGAIL's own start (its actors after behaviour cloning); MAGAIL against it over 5 seeds, with "
            "95% intervals: docs/generator.md (the zoo entries) and docs/reproduction.md (the paper's grid)."
        )
    return out


def format_table(rows: list[DemoRow], episodes: int) -> str:
    """The table (Markdown), followed by its :func:`notes`."""
    lines = [
        f"| method | team score (mean +- std over {episodes} episodes) | normalized score |",
        "| --- | --- | --- |",
    ]
    for row in rows:
        lines.append(
            f"| {row.method} | {row.result.team_mean:.2f} +- {row.result.team_std:.2f} | {row.normalized:.3f} |"
        )
    return "\n".join([*lines, "", *notes(rows)])
