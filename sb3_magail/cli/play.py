"""``evaluate``, ``render`` and ``plot``: play a model (or the expert, or random) and show what it does."""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from typing import Any

from sb3_magail.cli.common import (
    Command,
    add_backend_arg,
    add_game_args,
    check_out_suffix,
    default_backend,
    game_name,
    game_of,
    one_line,
    progress_bar,
    refuse_existing,
    steps,
    write_json,
)
from sb3_magail.errors import InputNotFoundError, UsageError
from sb3_magail.models import load_model


def resolve_policy(spec: str, game: str | Callable[..., Any], backend: str):
    """``expert``, ``random`` or a model file -> what :func:`sb3_magail.evaluation.evaluate` takes."""
    if spec == "random":
        return "random"
    if spec == "expert":
        if not isinstance(game, str):
            raise UsageError(f"'expert' plays the registered tasks; {game_name(game)} has none: pass a model .zip")
        from sb3_magail.experts import make_expert

        return make_expert(game, backend=backend)
    model = load_model(spec)
    trained_on = getattr(getattr(model, "agent_layout", None), "task_id", None)
    if isinstance(game, str) and trained_on is not None and trained_on != game:
        raise UsageError(f"{spec!r} was trained on task {trained_on!r}, not {game!r}; pass --task {trained_on}")
    return model


def resolve_policies(specs: list[str], game: str | Callable[..., Any], backend: str):
    """One MODEL, or ``ROLE=MODEL`` pairs for cross-play (every role of the task given once)."""
    from sb3_magail.envs import get_task

    pairs = [spec.partition("=") for spec in specs]
    if len(specs) == 1 and not pairs[0][1]:
        return resolve_policy(specs[0], game, backend)
    if any(not sep for _, sep, _ in pairs):
        raise UsageError("give one MODEL, or ROLE=MODEL for every role (e.g. adversary=expert agent=run.zip)")
    given = [role for role, _, _ in pairs]
    roles = None
    if isinstance(game, str):  # a game outside the registry: evaluate() checks the roles against the game
        roles = list(dict.fromkeys(get_task(game).roles.values())) or None
    for role in given:
        if roles is not None and role not in roles:
            raise UsageError(f"task {game!r} has roles {roles}, not {role!r}")
        if given.count(role) > 1:
            raise UsageError(f"role {role!r} is given twice")
    if roles is not None and set(given) != set(roles):
        raise UsageError(
            f"cross-play needs a MODEL for every role of {game!r}: missing {sorted(set(roles) - set(given))}"
        )
    return {role: resolve_policy(model, game, backend) for role, _, model in pairs}


def _models_arg(p: argparse.ArgumentParser, help: str) -> None:
    p.add_argument("models", nargs="+", metavar="MODEL", help=help)


# ------------------------------------------------------------------------------------------------------
def _evaluate_args(p: argparse.ArgumentParser) -> None:
    _models_arg(p, "a saved model .zip, 'expert' or 'random'; or ROLE=MODEL for every role (cross-play)")
    add_game_args(p)
    p.add_argument("--episodes", type=steps, default=100, help="evaluation episodes")
    p.add_argument("--seed", type=int, default=0, help="environment seed")
    add_backend_arg(p, None)
    p.add_argument("--deterministic", action="store_true", help="greedy actions instead of sampled ones")
    p.add_argument("--json", default=None, help="also write the result to this JSON file")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --json file")


def evaluate_cmd(args: argparse.Namespace) -> int:
    """Team score (mean over agents of each agent's true return) and per-agent returns of a model or a mix."""
    from sb3_magail.evaluation import evaluate

    refuse_existing(args.json, overwrite=args.overwrite)
    game = game_of(args)
    backend = default_backend(game, args.backend)
    policy = resolve_policies(args.models, game, backend)
    options: dict[str, Any] = {"backend": backend} if isinstance(game, str) else {}
    result = evaluate(
        policy, game, n_episodes=args.episodes, seed=args.seed, deterministic=args.deterministic, **options
    )
    name = game_name(game)
    print(f"{' '.join(args.models)} on {name} ({backend}): {result}")
    print("| agent | mean return | std |")
    print("| --- | --- | --- |")
    for agent, mean in result.per_agent_mean.items():
        print(f"| {agent} | {mean:.2f} | {result.per_agent_std[agent]:.2f} |")
    print(f"| team | {result.team_mean:.2f} | {result.team_std:.2f} |")
    if args.json:
        data = {
            "models": args.models,
            "task": name,
            "backend": backend,
            "episodes": result.n_episodes,
            "seed": args.seed,
            "team_mean": result.team_mean,
            "team_std": result.team_std,
            "per_agent_mean": result.per_agent_mean,
            "per_agent_std": result.per_agent_std,
        }
        write_json(args.json, data, args.overwrite)
    return 0


# ------------------------------------------------------------------------------------------------------
def _render_args(p: argparse.ArgumentParser) -> None:
    _models_arg(p, "as for `evaluate`: a .zip, 'expert', 'random', ROLE=MODEL")
    add_game_args(p)
    p.add_argument("--out", required=True, help="FILE.gif or FILE.mp4 (a video), or FILE.png (a strip of frames)")
    p.add_argument("--episodes", type=steps, default=3, help="episodes in the video")
    p.add_argument("--seed", type=int, default=0, help="environment seed")
    add_backend_arg(
        p,
        None,
        help="whose frames: 'batched' draws the simulator's own state in mpe2's colours (the particle tasks), "
        "'pettingzoo' records the game's own render()",
    )
    p.add_argument("--size", type=steps, default=350, help="the longer side of a frame in pixels")
    p.add_argument("--fps", type=steps, default=10, help="frames per second")
    p.add_argument("--strip", type=steps, default=6, help="frames side by side in a .png strip (evenly spaced)")
    p.add_argument("--deterministic", action="store_true", help="greedy actions instead of sampled ones")
    p.add_argument("--overwrite", action="store_true", help="replace an existing video")


def render_cmd(args: argparse.Namespace) -> int:
    """A GIF or MP4 (one frame per step) or a PNG strip of episodes played by a model, the expert or random."""
    from sb3_magail.envs import get_task
    from sb3_magail.render import render_episodes, write_strip, write_video

    check_out_suffix(args.out, (".gif", ".mp4", ".png"), ".gif or .mp4 (a video) or .png (a strip of frames)")
    refuse_existing(args.out, overwrite=args.overwrite)
    game = game_of(args)
    backend = default_backend(game, args.backend)
    if backend == "batched" and not (isinstance(game, str) and get_task(game).batched):
        raise UsageError(
            f"the batched backend draws the particle tasks; render {game_name(game)!r} with --backend pettingzoo"
        )
    policy = resolve_policies(args.models, game, backend)
    horizon = get_task(game).env_kwargs().get("max_cycles", 500) if isinstance(game, str) else None
    bar = progress_bar(args.episodes * horizon, "frames") if horizon else None
    options: dict[str, Any] = {"backend": backend} if isinstance(game, str) else {}
    frames = render_episodes(
        policy,
        game,
        n_episodes=args.episodes,
        seed=args.seed,
        deterministic=args.deterministic,
        size=args.size,
        progress=bar.update if bar is not None else None,
        **options,
    )
    if bar is not None:
        bar.close()
    if args.out.lower().endswith(".png"):
        write_strip(frames, args.out, n_frames=args.strip)
        print(f"wrote {args.out}: {min(args.strip, len(frames))} of {len(frames)} frames side by side ({backend})")
    else:
        write_video(frames, args.out, fps=args.fps)
        height, width = frames[0].shape[:2]
        print(f"wrote {args.out}: {len(frames)} frames of {args.episodes} episode(s), {width}x{height} ({backend})")
    return 0


# ------------------------------------------------------------------------------------------------------
def _plot_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder holding progress.csv (or the CSV itself)")
    p.add_argument("--out", default=None, help="the PNG (default: RUN_DIR/curves.png)")
    p.add_argument("--title", default=None, help="figure title (default: the folder's name)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing PNG")


def plot_cmd(args: argparse.Namespace) -> int:
    """Learning curves of a run (true team score and discriminator reward against env steps) as a PNG."""
    from sb3_magail.plotting import plot_run

    folder = args.run_dir if os.path.isdir(args.run_dir) else os.path.dirname(args.run_dir)
    out = args.out or os.path.join(folder, "curves.png")
    refuse_existing(out, overwrite=args.overwrite)
    try:
        written = plot_run(args.run_dir, out, title=args.title)
    except FileNotFoundError as exc:  # plot_run's documented answer to a folder without an SB3 log
        raise InputNotFoundError(one_line(exc)) from None
    print(f"wrote {written}")
    return 0


COMMANDS = [
    Command(
        "evaluate",
        _evaluate_args,
        evaluate_cmd,
        "sb3-magail evaluate runs/magail-coop-comm-seed0/model.zip --task coop-comm --episodes 100\n"
        "  sb3-magail evaluate expert --task coop-comm\n"
        "  sb3-magail evaluate adversary=expert agent=random --task keep-away   # cross-play by role\n"
        "  sb3-magail evaluate random --env mpe2.simple_crypto_v3:parallel_env   # a game outside the registry",
    ),
    Command(
        "render",
        _render_args,
        render_cmd,
        "sb3-magail render expert --task predator-prey --out predator-prey.gif --episodes 2\n"
        "  sb3-magail render runs/magail-coop-comm-seed0/model.zip --task coop-comm --out magail.mp4\n"
        "  sb3-magail render expert --task coop-nav --out coop-nav.png --episodes 1 --strip 6",
    ),
    Command("plot", _plot_args, plot_cmd, "sb3-magail plot runs/magail-coop-comm-seed0 --out magail-coop-comm.png"),
]
