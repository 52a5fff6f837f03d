"""``train``, ``train-expert`` and ``demo``: training from the zoo configs, and the main job.

A ``train`` run folder holds ``config.yml``, whose ``status`` is ``running`` while the run goes on and
``finished`` once the model is saved (``interrupted`` after Ctrl-C). A rerun into the folder of a run that did
not finish replaces its partial log; a finished run is replaced only with ``--overwrite``.
"""

from __future__ import annotations

import argparse
import os
import re
import socket
import sys
import warnings
from collections.abc import Callable
from typing import Any

from sb3_magail.cli.common import (
    Command,
    add_backend_arg,
    add_game_args,
    game_name,
    game_of,
    has_progress_bars,
    refuse_existing,
    steps,
    task_id,
)
from sb3_magail.errors import OutputExistsError

#: ``config.yml`` statuses of a run folder
RUNNING, INTERRUPTED, FINISHED = "running", "interrupted", "finished"


def _config_args(p: argparse.ArgumentParser, algo: str) -> None:
    p.add_argument(
        "--hyperparams",
        default=None,
        help=f"a YAML file in zoo_configs' format (default: the task's entry in zoo_configs/{algo}.yml; for --env, "
        "the entry named by the MODULE:FACTORY text, else the class defaults)",
    )


def _train_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--algo", choices=("mack", "magail"), required=True, help="MACK on the true reward, or MAGAIL")
    add_game_args(p)
    p.add_argument(
        "--timesteps", type=steps, default=None, help="joint environment steps (default: the config's n_timesteps)"
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (games and networks)")
    p.add_argument("--out", default=None, help="model .zip to write (default: <run-dir>/model.zip)")
    p.add_argument(
        "--run-dir",
        default=None,
        help="folder for the SB3 CSV log progress.csv and config.yml (default: runs/<algo>-<task>-seed<seed>)",
    )
    _config_args(p, "<algo>")
    p.add_argument("--n-envs", type=steps, default=None, help="games stepped together (default: the config's)")
    add_backend_arg(p, None)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--overwrite", action="store_true", help="replace the model and log of a finished run")
    p.add_argument("--verbose", type=int, default=0, choices=(0, 1, 2), help="SB3 verbosity (1: log table)")


def _task_config(algo: str, game: str | Callable[..., Any], path: str | None, cls: type):
    """The entry of ``<algo>.yml`` for the game: a registered task's, or for ``--env`` the ``--hyperparams``
    entry named by its ``module:factory`` text (none: the class defaults)."""
    from sb3_magail.common.config import EnvConfig, TaskConfig, load_task_config

    name = game_name(game)
    if isinstance(game, str) or path is not None:
        return load_task_config(algo, name, path, cls=cls)
    return TaskConfig(algo=algo, task=name, env=EnvConfig(), keywords={}, source="the class defaults")


def _read_run(config_path: str) -> dict[str, Any] | None:
    import yaml

    if not os.path.exists(config_path):
        return None
    with open(config_path) as f:
        data = yaml.safe_load(f)
    return data if isinstance(data, dict) else {}


def _write_run(config_path: str, data: dict[str, Any]) -> None:
    import yaml

    tmp = config_path + ".tmp"
    with open(tmp, "w") as f:
        yaml.safe_dump(data, f, sort_keys=False)
    os.replace(tmp, config_path)


def _pid_alive(pid: Any) -> bool:
    try:
        os.kill(int(pid), 0)
    except (OSError, TypeError, ValueError):
        return False
    return True


def check_run_dir(run_dir: str, out: str, overwrite: bool) -> str | None:
    """Refuse to replace a finished run (or one still going) unless asked; return a note when a partial log of an
    interrupted run will be replaced.

    :raises OutputExistsError: the model exists, or the folder holds a finished run (or one without a status:
        written before statuses were kept, so it is taken as finished), and ``overwrite`` is not set
    """
    config_path = os.path.join(run_dir, "config.yml")
    log = os.path.join(run_dir, "progress.csv")
    run = _read_run(config_path)
    status = (run or {}).get("status")
    if status == RUNNING and run.get("host") == socket.gethostname() and _pid_alive(run.get("pid")):
        if run.get("pid") != os.getpid():
            raise OutputExistsError(
                f"{run_dir} is the folder of a run still going (pid {run['pid']}); choose --run-dir"
            )
    refuse_existing(out, overwrite=overwrite)
    if os.path.exists(log) and not overwrite:
        if status in (RUNNING, INTERRUPTED):
            return f"replacing the partial log of an interrupted run in {run_dir} (started by `{run.get('command')}`)"
        raise OutputExistsError(
            f"{log} exists (a finished run); pass --overwrite to replace it (or choose --out / --run-dir)"
        )
    return None


def train_cmd(args: argparse.Namespace) -> int:
    """Train MACK or MAGAIL with the task's zoo_configs hyperparameters; save the model and its SB3 log."""
    from stable_baselines3.common.logger import configure

    if args.algo == "mack":
        from sb3_magail import MACK as cls
    else:
        from sb3_magail import MAGAIL as cls

    game = game_of(args)
    name = game_name(game)
    config = _task_config(args.algo, game, args.hyperparams, cls)
    env = config.env.override(n_envs=args.n_envs, backend=args.backend, n_timesteps=args.timesteps)
    budget = env.n_timesteps or 1_000_000
    folder_name = re.sub(r"[^\w.-]+", "-", name).strip("-")
    run_dir = args.run_dir or os.path.join("runs", f"{args.algo}-{folder_name}-seed{args.seed}")
    out = args.out or os.path.join(run_dir, "model.zip")
    note = check_run_dir(run_dir, out, args.overwrite)
    venv = env.make_vec_env(game, seed=args.seed)
    model = cls(env.policy, venv, seed=args.seed, verbose=args.verbose, **config.keywords)
    if note:
        print(note)
    os.makedirs(run_dir, exist_ok=True)
    model.set_logger(configure(run_dir, ["csv"] + (["stdout"] if args.verbose else [])))
    log = os.path.join(run_dir, "progress.csv")
    run = {
        "algo": args.algo,
        "task": name,
        "seed": args.seed,
        "n_timesteps": budget,
        "n_envs": env.n_envs,
        "backend": env.backend,
        "hyperparams": {
            k: v if isinstance(v, (int, float, str, bool, list, dict)) else repr(v) for k, v in config.keywords.items()
        },
        "hyperparams_from": config.source,
        "command": "sb3-magail " + " ".join(sys.argv[1:]),
        "status": RUNNING,
        "host": socket.gethostname(),
        "pid": os.getpid(),
    }
    config_path = os.path.join(run_dir, "config.yml")
    _write_run(config_path, run)
    iterations = max(budget // max(model.n_steps * env.n_envs, 1), 1)
    print(f"{args.algo} on {name}: {budget:,} joint environment steps, {env.n_envs} games ({env.backend}); log {log}")
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="rich is experimental")  # SB3's progress bar is tqdm.rich
            model.learn(
                budget,
                log_interval=max(iterations // 100, 1),
                progress_bar=has_progress_bars() and not args.no_progress,
            )
    except KeyboardInterrupt:
        _write_run(config_path, {**run, "status": INTERRUPTED, "num_timesteps": int(model.num_timesteps)})
        raise
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    model.save(out)
    _write_run(config_path, {**run, "status": FINISHED, "model": out, "num_timesteps": int(model.num_timesteps)})
    print(f"saved {out} after {model.num_timesteps:,} joint steps")
    game_arg = f"--task {name}" if isinstance(game, str) else f"--env {name}"
    print(f"next: sb3-magail evaluate {out} {game_arg}   |   sb3-magail plot {run_dir}")
    return 0


# ------------------------------------------------------------------------------------------------------
def _train_expert_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("task", type=task_id, help="task id")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--timesteps", type=steps, default=None, help="override the zoo budget (joint env steps)")
    p.add_argument("--out", default=None, help="checkpoint (default: mack-<task>.zip in the current folder)")
    p.add_argument("--curve", default=None, help="learning-curve CSV (default: --out with .csv for .zip)")
    _config_args(p, "mack")
    p.add_argument("--overwrite", action="store_true", help="replace an existing checkpoint / curve")
    p.add_argument("--verbose", type=int, default=0, choices=(0, 1, 2), help="MACK verbosity")


def train_expert_cmd(args: argparse.Namespace) -> int:
    """Train MACK on a task's true reward (zoo_configs/mack.yml) and save an expert checkpoint where you run it."""
    from sb3_magail.common.config import load_task_config
    from sb3_magail.experts import checkpoint_path, expert_spec
    from sb3_magail.mack import MACK
    from sb3_magail.training import load_hyperparams, train_mack

    task = args.task
    out = args.out or f"mack-{task}.zip"
    curve_path = args.curve or f"{out[:-4] if out.endswith('.zip') else out}.csv"  # runs/x-0.zip: runs/x-0.csv
    refuse_existing(out, curve_path, overwrite=args.overwrite)
    load_task_config("mack", task, args.hyperparams, cls=MACK)  # refuses unknown keywords before any work
    model, curve = train_mack(
        task,
        seed=args.seed,
        n_timesteps=args.timesteps,
        hyperparams=load_hyperparams("mack", task, args.hyperparams),
        verbose=args.verbose,
        curve_path=curve_path,
    )
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    model.save(out, include_optimizer=False)
    curve.write_csv(curve_path)
    last = curve.rows[-1] if curve.rows else {}
    print(f"saved {out} after {model.num_timesteps} joint steps; learning curve {curve_path}; last row: {last}")
    try:
        spec = expert_spec(task, "mack")  # the task's default expert, or the cooperative tasks' MACK alternative
    except KeyError:
        spec = None
    if spec is not None and spec.checkpoint is not None and spec.file_stem:  # coop-nav, coop-comm: not the default
        print(
            f"to make it the bundled MACK expert of {task} (make_expert({task!r}, expert='mack'), the paper's "
            f"protocol), copy it to {spec.checkpoint} (in a checkout: sb3_magail/experts/checkpoints/"
            f"{spec.checkpoint.name}); `python benchmarks/mack_experts.py` retrains it and regenerates its bundled "
            f"demonstrations; or use it directly with make_expert({task!r}, expert='mack', checkpoint={out!r})"
        )
    else:
        print(
            f"to make it the bundled {task} expert, copy it to {checkpoint_path(task)} (in a checkout: "
            f"sb3_magail/experts/checkpoints/{task}.zip), then rerun `sb3-magail experts-table`; or use it directly "
            f"with make_expert({task!r}, checkpoint={out!r})"
        )
    return 0


# ------------------------------------------------------------------------------------------------------
def fresh_dir(base: str) -> str:
    """``base``, or ``base-2``, ``base-3``, ... : the first that does not exist (nothing earlier is overwritten)."""
    candidate, k = base, 1
    while os.path.exists(candidate):
        k += 1
        candidate = f"{base}-{k}"
    return candidate


def _demo_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--task", type=task_id, default="coop-comm", help="task id")
    p.add_argument(
        "--timesteps",
        type=steps,
        default=None,
        help="MAGAIL budget in joint environment steps (default: the task's zoo_configs/magail.yml n_timesteps)",
    )
    p.add_argument("--demos", type=steps, default=200, help="bundled demonstration episodes")
    p.add_argument("--episodes", type=steps, default=100, help="evaluation episodes")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    add_backend_arg(p, "batched")
    p.add_argument(
        "--discriminator",
        choices=("centralized", "decentralized", "zero-sum"),
        default="centralized",
        help="MAGAIL's discriminator",
    )
    p.add_argument(
        "--out-dir",
        default="sb3-magail-demo",
        help="folder for the log, learning curve (PNG) and episodes (GIF); a numbered sibling if it exists",
    )
    p.add_argument("--no-outputs", action="store_true", help="print the table only (no log, PNG or GIF)")
    p.add_argument(
        "--bc-steps", type=steps, default=None, help="BC pretraining steps (default: MAGAIL's for the task, 10000)"
    )


def demo_cmd(args: argparse.Namespace) -> int:
    """The main job: MAGAIL on coop-comm from the bundled demonstrations, next to BC and the expert."""
    from sb3_magail.demo import format_table, run_demo

    out_dir = None if args.no_outputs else fresh_dir(args.out_dir)
    rows = run_demo(
        task=args.task,
        timesteps=args.timesteps,
        n_demos=args.demos,
        episodes=args.episodes,
        seed=args.seed,
        backend=args.backend,
        discriminator=args.discriminator,
        out_dir=out_dir,
        bc_steps=args.bc_steps,
    )
    print()
    print(format_table(rows, args.episodes))
    return 0


COMMANDS = [
    Command(
        "train",
        _train_args,
        train_cmd,
        "sb3-magail train --algo magail --task coop-comm --timesteps 2e4 --out magail-coop-comm.zip\n"
        "  sb3-magail plot runs/magail-coop-comm-seed0",
    ),
    Command(
        "train-expert",
        _train_expert_args,
        train_expert_cmd,
        "sb3-magail train-expert keep-away --timesteps 3e6 --out keep-away.zip",
    ),
    Command("demo", _demo_args, demo_cmd, "sb3-magail demo --timesteps 3e4 --episodes 20"),
]
