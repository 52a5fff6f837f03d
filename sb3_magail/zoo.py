"""MACK and MAGAIL as rl-baselines3-zoo algorithms: ``python -m sb3_magail.zoo train|enjoy ...`` (the ``zoo`` extra).

This runs rl-zoo3's own ``train()`` and ``enjoy()`` (its flags, log folders, optuna search, saved configs),
after :func:`register` has joined our pieces in:

- ``rl_zoo3.ALGOS["mack"]`` / ``["magail"]``: a plugin algorithm must be in that shared dict before the zoo
  parses its arguments (the zoo's ``--gym-packages`` imports too late for that);
- the task ids in Gymnasium's registry, only so that the zoo's checks (``--env`` must be registered, Atari
  detection by entry point) pass. ``gym.make("coop-comm")`` raises, pointing to ``make_vec_env``: the tasks
  are multi-agent games, not Gymnasium environments;
- :class:`MultiAgentExperimentManager` in place of the zoo's ``ExperimentManager``: it builds our multi-agent
  VecEnvs (``n_envs`` games of the task, ``backend`` from the config), reads ``zoo_configs/<algo>.yml`` with
  :func:`sb3_magail.common.hyperparams.parse_hyperparams`, counts ``--eval-freq`` and ``--save-freq`` in
  joint environment steps (``num_timesteps`` of MACK/MAGAIL: one step of one game is 1), evaluates whole games
  and reports the team score (mean over agents of each agent's true return), and keeps SB3's CSV log
  (``progress.csv``, for ``sb3-magail plot``) in the run folder;
- optuna samplers for ``-optimize`` (:func:`sample_mack_params`, :func:`sample_magail_params`);
- for ``enjoy``, a view of the VecEnv whose rewards and dones are per game (the team reward), so the zoo's
  "Episode Reward" is the team score of the game it watches.

Examples::

    python -m sb3_magail.zoo train --algo magail --env coop-comm -n 20000 --eval-freq 5000 --seed 0 -f logs
    python -m sb3_magail.zoo enjoy --algo magail --env coop-comm -f logs -n 500
    python -m sb3_magail.zoo train --algo mack --env coop-nav -optimize --n-trials 20 -n 100000
"""

from __future__ import annotations

import os
import sys
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EveryNTimesteps
from stable_baselines3.common.logger import CSVOutputFormat
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from sb3_magail.common.optional import require

require("rl_zoo3", "zoo", "python -m sb3_magail.zoo")  # a missing extra: an ImportError naming it

import gymnasium as gym  # noqa: E402
import rl_zoo3  # noqa: E402
import rl_zoo3.enjoy  # noqa: E402
import rl_zoo3.exp_manager  # noqa: E402
import rl_zoo3.hyperparams_opt  # noqa: E402
import rl_zoo3.train  # noqa: E402
from rl_zoo3.exp_manager import ExperimentManager  # noqa: E402

from sb3_magail.common.hyperparams import parse_hyperparams  # noqa: E402
from sb3_magail.envs import TASKS, get_agent_layout, get_task, make_vec_env  # noqa: E402
from sb3_magail.evaluation import TeamEvalCallback  # noqa: E402
from sb3_magail.mack.callbacks import JointStepProgressBar  # noqa: E402

#: seed offset of the evaluation games (distinct from the training games' seeds)
EVAL_SEED_OFFSET = 10_000


def _not_a_gym_env(task: str, **_: Any):
    raise TypeError(
        f"{task!r} is a multi-agent task registered for rl-zoo3's checks only, not a Gymnasium environment; "
        f"build it with sb3_magail.envs.make_vec_env({task!r}, n_envs=...)"
    )


# ------------------------------------------------------------------------------------------------------
# callbacks
class CSVLog(BaseCallback):
    """Adds SB3's CSV output (``<folder>/progress.csv``) to the logger the zoo's model was given."""

    def __init__(self, folder: str):
        super().__init__()
        self.folder = folder

    def _on_training_start(self) -> None:
        os.makedirs(self.folder, exist_ok=True)
        self.model.logger.output_formats.append(CSVOutputFormat(os.path.join(self.folder, "progress.csv")))

    def _on_step(self) -> bool:
        return True


class TeamTrialEvalCallback(TeamEvalCallback):
    """rl-zoo3's ``TrialEvalCallback`` on whole games: reports the team score to optuna and prunes.

    The zoo builds it with the same arguments as its own (``eval_env, trial, n_eval_episodes, eval_freq,
    deterministic, verbose, best_model_save_path, log_path``); ``eval_freq`` counts calls, i.e. VecEnv steps,
    which the zoo derives from joint steps by dividing by its ``n_envs`` (the number of games).
    """

    def __init__(self, eval_env: VecEnv, trial: Any, n_eval_episodes: int = 5, eval_freq: int = 10000, **kwargs: Any):
        kwargs.setdefault("verbose", 0)
        super().__init__(eval_env, n_eval_episodes=n_eval_episodes, eval_freq=eval_freq, **kwargs)
        self.trial = trial
        self.eval_idx = 0
        self.is_pruned = False

    def _on_step(self) -> bool:
        if self.eval_freq <= 0 or self.n_calls % self.eval_freq != 0:
            return True
        keep_going = super()._on_step()
        self.eval_idx += 1
        self.trial.report(self.last_mean_reward, self.eval_idx)
        if self.trial.should_prune():
            self.is_pruned = True
            return False
        return keep_going


# ------------------------------------------------------------------------------------------------------
# the experiment manager
class MultiAgentExperimentManager(ExperimentManager):
    """rl-zoo3's ``ExperimentManager`` for sb3-magail's multi-agent tasks (see the module docstring)."""

    def __init__(self, args: Any, algo: str, env_id: str, *pos: Any, config: str | None = None, **kwargs: Any):
        super().__init__(args, algo, env_id, *pos, config=config, **kwargs)
        if config is None:
            from sb3_magail.training import find_config

            self.config = str(find_config(algo))
        self.backend = "pettingzoo"
        self.deterministic_eval = False  # the policies are stochastic, as when they were trained and evaluated here

    @staticmethod
    def _preprocess_schedules(hyperparams: dict[str, Any]) -> dict[str, Any]:
        # parse_hyperparams already read `lin_<x>`; a number stays a number (the zoo would make it a
        # constant schedule, while MACK decays a plain learning rate with its own lr_decay)
        return hyperparams

    def _preprocess_hyperparams(self, hyperparams: dict[str, Any]):
        hyperparams = parse_hyperparams(hyperparams)
        self.backend = hyperparams.pop("backend", "pettingzoo")
        if hyperparams.get("normalize"):
            raise ValueError("normalize: VecNormalize is not supported for MACK/MAGAIL runs through the zoo")
        hyperparams.pop("normalize", None)
        return super()._preprocess_hyperparams(hyperparams)

    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> VecEnv:
        """``n_envs`` games of the task (one VecEnv slot per agent); evaluation games get their own seeds."""
        kwargs = self.eval_env_kwargs if eval_env else self.env_kwargs
        seed = self.seed + (EVAL_SEED_OFFSET if eval_env else 0)
        return make_vec_env(self.env_name.gym_id, n_envs=n_envs, seed=seed, backend=self.backend, **(kwargs or {}))

    def create_callbacks(self) -> None:
        """The zoo's callbacks with frequencies in joint environment steps and a team-score evaluation."""
        self.callbacks.append(CSVLog(self.save_path))
        if self.show_progress:
            self.callbacks.append(JointStepProgressBar())
        if self.save_freq > 0:
            checkpoint = CheckpointCallback(save_freq=1, save_path=self.save_path, name_prefix="rl_model", verbose=1)
            self.callbacks.append(EveryNTimesteps(self.save_freq, checkpoint))
        if self.eval_freq > 0 and not self.optimize_hyperparameters:
            if self.verbose > 0:
                print(f"Evaluating the team score every {self.eval_freq} joint environment steps")
            evaluation = TeamEvalCallback(
                self.create_envs(self.n_eval_envs, eval_env=True),
                n_eval_episodes=self.n_eval_episodes,
                eval_freq=1,
                log_path=self.save_path,
                best_model_save_path=self.save_path,
                deterministic=self.deterministic_eval,
                seed=self.seed + EVAL_SEED_OFFSET,
                verbose=self.verbose,
            )
            self.callbacks.append(EveryNTimesteps(self.eval_freq, evaluation))

    def objective(self, trial: Any) -> float:
        # the zoo's objective, with its TrialEvalCallback evaluating whole games
        original = rl_zoo3.exp_manager.TrialEvalCallback
        rl_zoo3.exp_manager.TrialEvalCallback = TeamTrialEvalCallback
        try:
            return super().objective(trial)
        finally:
            rl_zoo3.exp_manager.TrialEvalCallback = original


# ------------------------------------------------------------------------------------------------------
# optuna
def sample_mack_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """MACK's search space: K-FAC step, KL clip, rollout length, discount, entropy bonus."""
    return {
        "learning_rate": trial.suggest_float("learning_rate", 0.01, 1.0, log=True),
        "kfac_kwargs": {"kl_clip": trial.suggest_float("kl_clip", 1e-3, 0.1, log=True)},
        "n_steps": trial.suggest_categorical("n_steps", [5, 10, 25, 50]),
        "gamma": trial.suggest_categorical("gamma", [0.95, 0.99]),
        "ent_coef": trial.suggest_float("ent_coef", 1e-5, 0.01, log=True),
    }


def sample_magail_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """MAGAIL's search space: the generator's step and rollout length, the discriminator's rate and updates."""
    return {
        "learning_rate": trial.suggest_float("learning_rate", 0.05, 1.0, log=True),
        "n_steps": trial.suggest_categorical("n_steps", [5, 10, 25]),
        "disc_learning_rate": trial.suggest_float("disc_learning_rate", 1e-4, 1e-2, log=True),
        "n_disc_updates": trial.suggest_categorical("n_disc_updates", [1, 5, 10]),
        "bc_coef": trial.suggest_categorical("bc_coef", [0.0, 0.1, 1.0]),
    }


def _convert_mack(params: dict[str, Any]) -> dict[str, Any]:
    """An optuna trial's flat parameters -> MACK keywords (``--trial-id`` reloads a trial through this)."""
    params = dict(params)
    if "kl_clip" in params:
        params["kfac_kwargs"] = {"kl_clip": params.pop("kl_clip")}
    return params


# ------------------------------------------------------------------------------------------------------
# enjoy
class TeamRewardView(VecEnvWrapper):
    """What the zoo's ``enjoy`` steps: observations and actions per slot (what the model needs), rewards, dones
    and infos per game. A game's reward is its team reward (mean over agents), so the return the zoo prints
    for game 0 is its team score. Only for ``enjoy``: it is not a VecEnv to train on."""

    def __init__(self, venv: VecEnv):
        super().__init__(venv)
        self.layout = get_agent_layout(venv)

    def reset(self) -> np.ndarray:
        return self.venv.reset()

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        n_games, n_agents = self.layout.n_games, self.layout.n_agents
        team = rewards.reshape(n_games, n_agents).mean(axis=1)
        game_dones = dones.reshape(n_games, n_agents)[:, 0]
        return obs, team, game_dones, [infos[g * n_agents] for g in range(n_games)]

    def render(self, mode: str | None = None) -> None:
        return None


def create_test_env(env_id: str, n_envs: int = 1, seed: int = 0, hyperparams: dict | None = None, **kwargs: Any):
    """rl-zoo3's ``create_test_env`` for our tasks: ``n_envs`` games, the run's backend and env_kwargs."""
    hyperparams = dict(hyperparams or {})
    venv = make_vec_env(
        env_id,
        n_envs=n_envs,
        seed=seed,
        backend=hyperparams.get("backend", "pettingzoo"),
        **(kwargs.get("env_kwargs") or {}),
    )
    return TeamRewardView(venv)


# ------------------------------------------------------------------------------------------------------
def register() -> None:
    """Join MACK, MAGAIL, the tasks and the multi-agent experiment manager into rl-zoo3 (idempotent)."""
    from sb3_magail import MACK, MAGAIL

    rl_zoo3.ALGOS["mack"] = MACK  # rl_zoo3.ALGOS is rl_zoo3.utils.ALGOS, the dict train/enjoy read
    rl_zoo3.ALGOS["magail"] = MAGAIL
    for task_id in TASKS:
        if task_id not in gym.registry:
            gym.register(id=task_id, entry_point=_not_a_gym_env, kwargs={"task": task_id})
    rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER["mack"] = sample_mack_params
    rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER["magail"] = sample_magail_params
    rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER["mack"] = _convert_mack
    rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER["magail"] = dict
    rl_zoo3.train.ExperimentManager = MultiAgentExperimentManager
    rl_zoo3.enjoy.create_test_env = create_test_env


USAGE = """usage: python -m sb3_magail.zoo {train,enjoy} --algo {mack,magail} --env TASK [rl-zoo3 options]

  train   rl-zoo3's train.py: --seed, -n, --eval-freq, --eval-episodes, --save-freq, -params, -conf,
          --tensorboard-log, -f, -optimize --n-trials, -P (progress bar), ...; `train --help` lists them
  enjoy   rl-zoo3's enjoy.py on a trained run: -f, --exp-id, -n, --load-best, ... (frames: `sb3-magail render`)

TASK is a task id (coop-nav, coop-comm, keep-away, predator-prey, ...); hyperparameters come from
zoo_configs/<algo>.yml (or -conf FILE). Frequencies and -n count joint environment steps.
"""


def _resolve_env(argv: list[str]) -> list[str]:
    """``--env <alias>`` -> ``--env <task id>`` (a bad task name fails here, in one line)."""
    argv = list(argv)
    for i, arg in enumerate(argv):
        if arg == "--env" and i + 1 < len(argv):
            argv[i + 1] = get_task(argv[i + 1]).task_id
        elif arg.startswith("--env="):
            argv[i] = "--env=" + get_task(arg.split("=", 1)[1]).task_id
    return argv


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in ("train", "enjoy"):
        print(USAGE, file=sys.stderr if argv and argv[0] not in ("-h", "--help") else sys.stdout)
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    command, rest = argv[0], argv[1:]
    try:
        rest = _resolve_env(rest)
    except KeyError as exc:
        print(f"python -m sb3_magail.zoo {command}: error: {exc.args[0]}", file=sys.stderr)
        return 2
    if command == "enjoy" and "--no-render" not in rest:
        rest.append("--no-render")  # the zoo's window rendering is single-agent Gymnasium's; use sb3-magail render
    register()
    saved = sys.argv
    sys.argv = [f"sb3_magail.zoo {command}", *rest]
    try:
        if command == "train":
            rl_zoo3.train.train()
        else:
            rl_zoo3.enjoy.enjoy()
    finally:
        sys.argv = saved
    return 0


if __name__ == "__main__":
    sys.exit(main())
