"""Evaluation on the true reward: per-agent returns, the paper's team score, normalized scores, cross-play.

Team score (``docs/background.md``, section 2): the mean over agents of each agent's episode return on the
true reward. The normalized score is ``(R - R_random) / (R_expert - R_random)``, with both references
measured on the same environment configuration (``sb3-magail random-scores`` writes them to ``docs/``).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EventCallback
from stable_baselines3.common.vec_env import VecEnv

from sb3_magail.envs import AgentLayout, get_agent_layout, make_vec_env
from sb3_magail.envs.sides import game_sides
from sb3_magail.policy_adapters import (
    PolicyLike,
    RandomPolicy,
    as_policy_fn,
    check_same_game,
    policy_owners,
)

_check_same_game = check_same_game  # the name render.py and older code import


@dataclass(frozen=True)
class EvaluationResult:
    """Returns of ``n_episodes`` evaluation episodes.

    :param agent_ids: the game's agents, in column order
    :param episode_returns: (n_episodes, n_agents) true episode return of each agent
    :param episode_lengths: (n_episodes,) episode lengths
    :param episode_failures: (n_episodes,) 1.0 for an episode that ended in failure, 0.0 for one that did not, NaN
        where the game has no notion of failure (it reports no ``info["failure"]`` at the episode's end; the
        multiwalker tasks do: a walker or the package fell, see :mod:`sb3_magail.envs.multiwalker`)
    """

    agent_ids: tuple[str, ...]
    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    episode_failures: np.ndarray | None = None

    @property
    def failure_rate(self) -> float:
        """Share of episodes that ended in failure (multiwalker: a walker or the package fell); NaN for games
        without a failure notion (the particle tasks)."""
        if self.episode_failures is None:
            return float("nan")
        known = self.episode_failures[~np.isnan(self.episode_failures)]
        return float(known.mean()) if known.size else float("nan")

    @property
    def n_episodes(self) -> int:
        return int(self.episode_returns.shape[0])

    @property
    def team_returns(self) -> np.ndarray:
        """(n_episodes,) team score of each episode: mean over agents of per-agent returns."""
        return self.episode_returns.mean(axis=1)

    @property
    def per_agent_mean(self) -> dict[str, float]:
        return dict(zip(self.agent_ids, self.episode_returns.mean(axis=0).tolist()))

    @property
    def per_agent_std(self) -> dict[str, float]:
        return dict(zip(self.agent_ids, self.episode_returns.std(axis=0).tolist()))

    @property
    def team_mean(self) -> float:
        return float(self.team_returns.mean())

    @property
    def team_std(self) -> float:
        return float(self.team_returns.std())

    def __str__(self) -> str:
        agents = ", ".join(f"{a}: {m:.2f}" for a, m in self.per_agent_mean.items())
        failures = "" if np.isnan(self.failure_rate) else f", failure rate {self.failure_rate:.3f}"
        return f"team {self.team_mean:.2f} +- {self.team_std:.2f} over {self.n_episodes} episodes ({agents}){failures}"


def normalized_score(score: float, random_score: float, expert_score: float) -> float:
    """``(score - random) / (expert - random)``: 0 for the random policy, 1 for the expert."""
    gap = expert_score - random_score
    if not np.isfinite(gap) or abs(gap) < 1e-12:
        raise ValueError(
            f"cannot normalize: expert score {expert_score} and random score {random_score} must differ and be finite"
        )
    return float((score - random_score) / gap)


def evaluate(
    policy_or_model: PolicyLike,
    task_or_venv: str | VecEnv,
    n_episodes: int = 100,
    deterministic: bool = False,
    seed: int | None = 0,
    n_envs: int = 10,
    backend: str = "pettingzoo",
    callback: Callable[[np.ndarray, np.ndarray, np.ndarray, list], None] | None = None,
    **env_kwargs: Any,
) -> EvaluationResult:
    """Run ``n_episodes`` complete episodes and collect every agent's true return.

    :param policy_or_model: an SB3 model (``.predict``), a callable ``obs_batch -> action_batch`` over the
        VecEnv's slots, ``"random"``, or a mapping ``{agent id or role: policy}`` for cross-play
    :param task_or_venv: what :func:`~sb3_magail.envs.make_vec_env` accepts (a task id or a callable returning a
        PettingZoo ``ParallelEnv``; a fresh VecEnv of ``n_envs`` games is built and closed) or a multi-agent VecEnv
    :param n_episodes: number of episodes (split evenly over the games, as SB3's ``evaluate_policy`` does)
    :param deterministic: passed to ``predict``. The default, ``False``, samples each model's actions: the
        convention of every result in this repository (``sb3-magail reproduce`` and the demo score the particle
        tasks with sampled actions; the multiwalker grid sets ``eval_deterministic`` and scores mean actions).
        Demonstrations, however, are collected with ``deterministic=True`` (``sb3-magail collect``, the bundled
        sets of the MACK experts), so a MACK expert scored here with sampled actions is not the expert its
        demonstrations show, and an imitator can outscore it; pass ``deterministic=True`` to score what the
        demonstrations recorded. The analytic experts and callables ignore the flag. ``TeamEvalCallback``
        follows SB3's ``EvalCallback`` instead (``deterministic=True`` by default)
    :param seed: seeds the environment (and the random policy); ``None`` leaves the VecEnv's state alone
    :param n_envs: game copies when a task id or factory is given
    :param backend: simulator when a task id is given
    :param callback: called after each step with ``(obs, rewards, dones, infos)``
    :param env_kwargs: ``make_vec_env`` keywords (``roles=``, game keywords) when a task id or factory is given
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    own_env = not isinstance(task_or_venv, VecEnv)
    venv = (
        make_vec_env(task_or_venv, n_envs=min(n_envs, n_episodes), seed=seed, backend=backend, **env_kwargs)
        if own_env
        else task_or_venv
    )
    try:
        layout = get_agent_layout(venv)
        check_same_game(policy_or_model, layout)
        if not own_env and seed is not None:
            venv.seed(seed)
        act = as_policy_fn(policy_or_model, layout, deterministic=deterministic, seed=seed)
        n_games, n_agents = layout.n_games, layout.n_agents
        targets = np.array([(n_episodes + g) // n_games for g in range(n_games)])
        counts = np.zeros(n_games, dtype=int)
        returns: list[list[np.ndarray]] = [[] for _ in range(n_games)]
        lengths: list[list[int]] = [[] for _ in range(n_games)]
        failures: list[list[float]] = [[] for _ in range(n_games)]
        obs = venv.reset()
        while (counts < targets).any():
            actions = act(obs)
            obs, rewards, dones, infos = venv.step(actions)
            if callback is not None:
                callback(obs, rewards, dones, infos)
            for g in np.flatnonzero(dones.reshape(n_games, n_agents).all(axis=1)):
                if counts[g] >= targets[g]:
                    continue
                slots = range(g * n_agents, (g + 1) * n_agents)
                episode = [infos[s].get("episode") for s in slots]
                if any(e is None for e in episode):
                    raise RuntimeError("the VecEnv did not report per-agent episode statistics in info['episode']")
                returns[g].append(np.array([e["r"] for e in episode], dtype=np.float64))
                lengths[g].append(int(episode[0]["l"]))
                flags = [infos[s]["failure"] for s in slots if "failure" in infos[s]]
                failures[g].append(float(any(flags)) if flags else float("nan"))
                counts[g] += 1
        episode_returns = np.stack([r for game in returns for r in game])
        episode_lengths = np.array([n for game in lengths for n in game])
        episode_failures = np.array([f for game in failures for f in game], dtype=np.float64)
        return EvaluationResult(layout.agent_ids, episode_returns, episode_lengths, episode_failures)
    finally:
        if own_env:
            venv.close()


@dataclass(frozen=True)
class CrossPlayResult:
    """One cross-play cell: an agent-side policy against an adversary-side policy in a two-sided game.

    :param agent_side: the roles of the agent side (the paper's "agent": keep-away's agent, predator-prey's prey)
    :param adversary_side: the roles of the other side
    :param evaluation: every agent's returns in the cell's episodes
    :param agent_return: the cell's number: mean over episodes of the agent side's mean per-agent return
    :param agent_std: standard deviation over episodes of that side's mean per-agent return
    :param adversary_return: the same for the adversary side
    :param expert_return: reference: the agent side's return when the task's expert plays both sides
        (``None`` when ``references=False``)
    :param random_return: reference: the agent side's return when uniform random policies play both sides
    """

    agent_side: tuple[str, ...]
    adversary_side: tuple[str, ...]
    evaluation: EvaluationResult
    agent_return: float
    agent_std: float
    adversary_return: float
    expert_return: float | None = None
    random_return: float | None = None

    def __str__(self) -> str:
        refs = ""
        if self.expert_return is not None:
            refs = f" (expert vs expert {self.expert_return:.2f}, random vs random {self.random_return:.2f})"
        return (
            f"agent side {self.agent_return:.2f} +- {self.agent_std:.2f}, adversary side {self.adversary_return:.2f} "
            f"over {self.evaluation.n_episodes} episodes{refs}"
        )


def cross_play(
    agent_model: PolicyLike,
    adversary_model: PolicyLike,
    task: str | VecEnv,
    n_episodes: int = 100,
    deterministic: bool = False,
    seed: int | None = 0,
    n_envs: int = 10,
    backend: str = "pettingzoo",
    references: bool = True,
    sides: Any = None,
    **env_kwargs: Any,
) -> CrossPlayResult:
    """One cross-play cell, as the paper compares methods on the competitive tasks: ``agent_model`` plays the
    agent side, ``adversary_model`` the adversary side, and the number is the agent side's mean episode return.

    Built on :func:`evaluate`'s role mapping: the game is played with ``{role: agent_model for the agent side's
    roles} | {role: adversary_model for the other side's}``, so each model acts only for its side's slots. A
    model trained on the whole game (MAGAIL, BC, GAIL, a MACK expert) is used for one side only.

    :param agent_model: anything :func:`evaluate` accepts, or ``"expert"`` for the task's expert
    :param adversary_model: the same for the adversary side
    :param task: what :func:`evaluate` accepts: a two-sided registered task id (``"keep-away"``,
        ``"predator-prey"``), a callable returning a PettingZoo ``ParallelEnv`` (your own game: pass ``sides``;
        one VecEnv of ``n_envs`` games is built and reseeded for every play of the cell), or a multi-agent VecEnv
    :param n_episodes: evaluation episodes
    :param deterministic: passed to the models' ``predict``
    :param seed: environment seed (the same seed plays every cell on the same initial states)
    :param n_envs: game copies when a task id or a factory is given
    :param backend: simulator when a task id is given
    :param references: also measure the agent side's return with the expert on both sides and with random
        policies on both sides (same episodes; cached per configuration within the process); skipped for a game
        that is not a registered task
    :param sides: ``(adversary side, agent side)``, each named by roles, agent ids or agent indices; default the
        task registry's (:mod:`sb3_magail.envs.sides`: the first side is the adversary, keep-away's adversary and
        predator-prey's predators)
    :param env_kwargs: ``make_vec_env`` keywords (``roles=``, game keywords) when a task id or a factory is given
    """
    if isinstance(task, str):
        layout = _task_layout(task, env_kwargs)
    elif isinstance(task, VecEnv):
        layout = get_agent_layout(task)
    elif callable(task):
        # your own game: built once, as evaluate builds it (make_vec_env), and every play of this cell (the
        # references too) reseeds it, so they all play the same episodes
        venv = make_vec_env(task, n_envs=min(n_envs, n_episodes), seed=seed, backend=backend, **env_kwargs)
        try:
            return cross_play(
                agent_model,
                adversary_model,
                venv,
                n_episodes=n_episodes,
                deterministic=deterministic,
                seed=seed,
                references=references,
                sides=sides,
            )
        finally:
            venv.close()
    else:
        raise TypeError(
            "cross_play takes what evaluate takes: a task id, a callable returning a PettingZoo ParallelEnv, or a "
            f"multi-agent VecEnv; got {type(task).__name__}"
        )
    two = game_sides(layout, sides, needed_by="cross-play", how_to_pass="sides=((adversary side...), (agent side...))")
    # the mapping keys are the sides' names (an index stands for its agent id)
    adversary, agent = (tuple(layout.agent_ids[k] if isinstance(k, int) else k for k in side) for side in two[:2])
    agent_idx, adversary_idx = list(two.agent_members), list(two.adversary_members)

    def resolve(model: PolicyLike) -> PolicyLike:
        if isinstance(model, str) and model == "expert":
            from sb3_magail.experts import make_expert

            if layout.task_id is None:
                raise ValueError("'expert' names the task's expert; this game is not a registered task")
            return make_expert(layout.task_id)
        return model

    def play(agent_policy: PolicyLike, adversary_policy: PolicyLike) -> EvaluationResult:
        mapping = {**{r: resolve(adversary_policy) for r in adversary}, **{r: resolve(agent_policy) for r in agent}}
        return evaluate(
            mapping,
            task,
            n_episodes=n_episodes,
            deterministic=deterministic,
            seed=seed,
            n_envs=n_envs,
            backend=backend,
            **env_kwargs,
        )

    result = play(agent_model, adversary_model)
    side_returns = result.episode_returns[:, agent_idx].mean(axis=1)
    expert_return = random_return = None
    if references and layout.task_id is not None:
        key = None
        if isinstance(task, str):
            key = (layout.task_id, n_episodes, deterministic, seed, n_envs, backend, repr(sorted(env_kwargs.items())))
        if key is not None and key in _REFERENCE_CACHE:
            expert_return, random_return = _REFERENCE_CACHE[key]
        else:
            expert_return = float(play("expert", "expert").episode_returns[:, agent_idx].mean())
            random_return = float(play("random", "random").episode_returns[:, agent_idx].mean())
            if key is not None:
                _REFERENCE_CACHE[key] = (expert_return, random_return)
    return CrossPlayResult(
        agent_side=agent,
        adversary_side=adversary,
        evaluation=result,
        agent_return=float(side_returns.mean()),
        agent_std=float(side_returns.std()),
        adversary_return=float(result.episode_returns[:, adversary_idx].mean()),
        expert_return=expert_return,
        random_return=random_return,
    )


_REFERENCE_CACHE: dict[tuple, tuple[float, float]] = {}


def _task_layout(task: str, env_kwargs: dict[str, Any]) -> AgentLayout:
    from sb3_magail.experts import task_layout

    return task_layout(task, env_kwargs)


def predict_game(
    model: Any, observations: Mapping[str, np.ndarray], deterministic: bool = False
) -> dict[str, np.ndarray | int]:
    """Actions of every agent of *one* game, from that game's observations as PettingZoo gives them.

    ``model.predict`` takes whole games, the VecEnv's flat padded batch ``(k * n_agents, obs_dim)`` (game-major,
    as :func:`~sb3_magail.envs.make_vec_env` returns it): a centralized critic and a policy shared by a role
    need every agent of a game at once. This helper pads one game's ``{agent: observation}`` dict into that
    batch, predicts, and returns ``{agent: action}`` in each agent's own action space, ready for
    ``parallel_env.step``.

    :param model: a MACK or MAGAIL model (anything with ``predict`` and ``agent_layout``)
    :param observations: ``{agent id: observation}`` for every agent of the model's game
    :param deterministic: passed to ``predict``
    """
    layout = getattr(model, "agent_layout", None)
    if not isinstance(layout, AgentLayout):
        raise TypeError(f"predict_game needs a MACK or MAGAIL model (with an agent_layout), got {type(model).__name__}")
    missing = [a for a in layout.agent_ids if a not in observations]
    if missing:
        raise KeyError(f"no observation for agents {missing}; a game's observations are {list(layout.agent_ids)}")
    batch = np.stack([layout.pad_observation(a, observations[a]) for a in layout.agent_ids])
    actions, _ = model.predict(batch, deterministic=deterministic)
    out: dict[str, np.ndarray | int] = {}
    for i, agent in enumerate(layout.agent_ids):
        action = layout.unpad_action(i, actions[i])
        out[agent] = int(action) if layout.discrete else action
    return out


class TeamEvalCallback(EventCallback):
    """SB3's ``EvalCallback`` for multi-agent VecEnvs: evaluates whole games and logs the team score.

    SB3's ``evaluate_policy`` and ``EvalCallback`` treat every VecEnv slot as an environment: they count one
    episode per (game, agent) slot and warn about a missing ``Monitor`` on every call. This callback runs
    :func:`evaluate` instead, so ``n_eval_episodes`` counts games, and logs ``eval/mean_reward`` (the team
    score: mean over agents of each agent's return), ``eval/std_reward``, ``eval/mean_ep_length`` and
    ``eval/<agent>/mean_reward``; the best model by team score is saved like ``EvalCallback`` does.

    :param eval_env: a multi-agent VecEnv, or what :func:`~sb3_magail.envs.make_vec_env` accepts (a task id or a
        PettingZoo factory; ``min(n_eval_episodes, 10)`` games are built)
    :param callback_on_new_best: called when the team score reaches a new best
    :param callback_after_eval: called after every evaluation
    :param n_eval_episodes: episodes (games played to the end) per evaluation
    :param eval_freq: evaluate every ``eval_freq`` calls of the callback, i.e. VecEnv steps, as in SB3 (one VecEnv
        step of a MACK model is ``n_games`` joint environment steps)
    :param log_path: folder for ``evaluations.npz`` (``timesteps``, ``results`` = team returns, ``agent_results``,
        ``ep_lengths``); ``None`` writes nothing
    :param best_model_save_path: folder for ``best_model.zip``; ``None`` saves nothing
    :param deterministic: deterministic actions (SB3's ``EvalCallback`` default; :func:`evaluate` samples by
        default, see its ``deterministic``)
    :param seed: seeds the evaluation games at every evaluation (the same episodes each time); ``None`` lets them run on
    :param verbose: 1 prints each evaluation
    """

    def __init__(
        self,
        eval_env: Any,
        callback_on_new_best: BaseCallback | None = None,
        callback_after_eval: BaseCallback | None = None,
        n_eval_episodes: int = 5,
        eval_freq: int = 10000,
        log_path: str | None = None,
        best_model_save_path: str | None = None,
        deterministic: bool = True,
        seed: int | None = None,
        verbose: int = 1,
    ):
        super().__init__(callback_after_eval, verbose=verbose)
        self.callback_on_new_best = callback_on_new_best
        if callback_on_new_best is not None:
            callback_on_new_best.parent = self
        if not isinstance(eval_env, VecEnv):
            eval_env = make_vec_env(eval_env, n_envs=min(n_eval_episodes, 10), seed=seed)
        get_agent_layout(eval_env)  # a multi-agent VecEnv, or a clear error
        self.eval_env = eval_env
        self.n_eval_episodes = n_eval_episodes
        self.eval_freq = eval_freq
        self.log_path = log_path
        self.best_model_save_path = best_model_save_path
        self.deterministic = deterministic
        self.seed = seed
        self.best_mean_reward = -np.inf
        self.last_mean_reward = -np.inf
        self.evaluations_timesteps: list[int] = []
        self.evaluations_results: list[np.ndarray] = []
        self.evaluations_agent_results: list[np.ndarray] = []
        self.evaluations_length: list[np.ndarray] = []

    def _init_callback(self) -> None:
        for folder in (self.log_path, self.best_model_save_path):
            if folder is not None:
                os.makedirs(folder, exist_ok=True)
        if self.callback_on_new_best is not None:
            self.callback_on_new_best.init_callback(self.model)

    def _on_step(self) -> bool:
        if self.eval_freq <= 0 or self.n_calls % self.eval_freq != 0:
            return True
        result = evaluate(
            self.model, self.eval_env, n_episodes=self.n_eval_episodes, deterministic=self.deterministic, seed=self.seed
        )
        mean, std = result.team_mean, result.team_std
        self.last_mean_reward = mean
        if self.log_path is not None:
            self.evaluations_timesteps.append(self.num_timesteps)
            self.evaluations_results.append(result.team_returns)
            self.evaluations_agent_results.append(result.episode_returns)
            self.evaluations_length.append(result.episode_lengths)
            np.savez(
                os.path.join(self.log_path, "evaluations.npz"),
                timesteps=np.array(self.evaluations_timesteps),
                results=np.array(self.evaluations_results),
                agent_results=np.array(self.evaluations_agent_results),
                ep_lengths=np.array(self.evaluations_length),
                agent_ids=np.array(result.agent_ids),
            )
        if self.verbose >= 1:
            agents = ", ".join(f"{a} {m:.2f}" for a, m in result.per_agent_mean.items())
            print(
                f"Eval num_timesteps={self.num_timesteps}, team score={mean:.2f} +/- {std:.2f} over "
                f"{result.n_episodes} episodes (per agent: {agents})"
            )
        self.logger.record("eval/mean_reward", mean)
        self.logger.record("eval/std_reward", std)
        self.logger.record("eval/mean_ep_length", float(result.episode_lengths.mean()))
        for agent, value in result.per_agent_mean.items():
            self.logger.record(f"eval/{agent}/mean_reward", value)
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)
        keep_going = True
        if mean > self.best_mean_reward:
            if self.verbose >= 1:
                print("New best team score!")
            if self.best_model_save_path is not None:
                self.model.save(os.path.join(self.best_model_save_path, "best_model"))
            self.best_mean_reward = mean
            if self.callback_on_new_best is not None:
                keep_going = self.callback_on_new_best.on_step()
        if self.callback is not None:
            keep_going = keep_going and self._on_event()
        return keep_going


__all__ = [
    "CrossPlayResult",
    "EvaluationResult",
    "RandomPolicy",
    "TeamEvalCallback",
    "as_policy_fn",
    "cross_play",
    "evaluate",
    "normalized_score",
    "policy_owners",
    "predict_game",
]
