"""Reward recovery (MA-AIRL's metric) and cross-play scores of trained models.

Reward recovery: how well MAGAIL's learned per-agent reward (the discriminator's reward to the generator,
``model.discriminator.reward(samples, model.reward_transform)``, the reward the generator was trained on) tracks
each agent's true reward. On held-out rollouts of the expert and of the trained policy (fresh initial states:
seed ``RECOVERY_SEED_OFFSET + seed``, not the demonstrations'), it gives per agent the Pearson and the Spearman
correlation between learned and true reward over every step (``step``) and between learned and true episode
returns (``episode``), between the learned and the true discounted return-to-go of every step (``return_to_go``,
discounted with the model's ``gamma`` within each complete episode: the quantity MA-AIRL's released code
correlates, there bootstrapped at a cut rollout's end, here never cut), and their mean over agents. Episodes may
end at different steps in different games (multiwalker ends one when a walker or the package falls): every game
plays the same number of complete episodes, and the steps a game takes after its last one are left out.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def _rollouts(
    policy: Any,
    task: str,
    n_episodes: int,
    seed: int,
    n_envs: int = 10,
    backend: str = "batched",
    deterministic: bool = False,
):
    """(obs, actions, true rewards) of complete episodes, ``ceil(n_episodes / n_envs)`` per game, slot form per
    step: arrays of shape (steps, n_slots, ...), with the episode index of every (step, game), ``-1`` for the steps
    a game takes after its last episode (episodes of different lengths), and the next observations (the terminal
    one where an episode ended) for discriminators over ``(s, s')``."""
    from sb3_magail.envs import get_agent_layout, make_vec_env
    from sb3_magail.evaluation import as_policy_fn

    n_envs = min(n_envs, n_episodes)
    rounds = -(-n_episodes // n_envs)
    venv = make_vec_env(task, n_envs=n_envs, seed=seed, backend=backend)
    try:
        layout = get_agent_layout(venv)
        act = as_policy_fn(policy, layout, deterministic=deterministic, seed=seed)
        obs = venv.reset()
        all_obs, all_actions, all_rewards, episode_ids, all_next = [], [], [], [], []
        finished = np.zeros(n_envs, dtype=int)  # complete episodes of each game
        games = np.arange(n_envs)
        while (finished < rounds).any():
            actions = np.asarray(act(obs))
            next_obs, rewards, dones, infos = venv.step(actions)
            after = np.array(next_obs, dtype=np.float32)
            for i in np.flatnonzero(dones):
                after[i] = infos[i].get("terminal_observation", after[i])
            all_next.append(after)
            all_obs.append(obs)
            all_actions.append(actions)
            all_rewards.append(np.asarray(rewards, dtype=np.float64))
            episode_ids.append(np.where(finished < rounds, finished * n_envs + games, -1))
            finished += np.asarray(dones).reshape(n_envs, layout.n_agents).all(axis=1)
            obs = next_obs
        arrays = (all_obs, all_actions, all_rewards, episode_ids, all_next)
        return (layout, *(np.stack(a) for a in arrays))
    finally:
        venv.close()


def _correlations(learned: np.ndarray, true: np.ndarray) -> dict[str, float | None]:
    from scipy import stats

    if learned.size < 3 or np.ptp(learned) == 0 or np.ptp(true) == 0:
        return {"pearson": None, "spearman": None, "n": int(learned.size)}
    return {
        "pearson": float(stats.pearsonr(learned, true)[0]),
        "spearman": float(stats.spearmanr(learned, true)[0]),
        "n": int(learned.size),
    }


def _mean(values: list[float | None]) -> float | None:
    kept = [v for v in values if v is not None]
    return float(np.mean(kept)) if kept else None


def returns_to_go(rewards: np.ndarray, episode_ids: np.ndarray, gamma: float) -> np.ndarray:
    """Discounted return-to-go of every (step, game) within its episode: ``G_t = r_t + gamma * G_{t+1}`` while the
    next step of the same game belongs to the same episode, ``G_t = r_t`` at an episode's last step.

    :param rewards: (steps, n_games) rewards of one agent
    :param episode_ids: (steps, n_games) episode index of every (step, game) (:func:`_rollouts`; ``-1`` after a
        game's last complete episode, whose entries are returned but meaningless)
    :param gamma: discount factor
    """
    if rewards.shape != episode_ids.shape or rewards.ndim != 2:
        raise ValueError(f"rewards {rewards.shape} and episode_ids {episode_ids.shape} must both be (steps, n_games)")
    out = np.array(rewards, dtype=np.float64)
    for t in range(out.shape[0] - 2, -1, -1):
        same = episode_ids[t + 1] == episode_ids[t]
        out[t] += gamma * np.where(same, out[t + 1], 0.0)
    return out


def learned_rewards(model: Any, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray | None = None) -> np.ndarray:
    """The model's per-slot generator reward of every (step, slot): shape (steps, n_slots)."""
    import torch as th

    from sb3_magail.magail.discriminators import JointSamples

    steps, n_slots = obs.shape[:2]
    samples = JointSamples(
        th.as_tensor(obs.reshape(steps * n_slots, -1), dtype=th.float32),
        th.as_tensor(actions.reshape(steps * n_slots, *actions.shape[2:])),
        next_obs=None if next_obs is None else th.as_tensor(next_obs.reshape(steps * n_slots, -1), dtype=th.float32),
    )
    return model.discriminator.reward(samples, model.reward_transform).cpu().numpy().reshape(steps, n_slots)


def reward_recovery(
    model: Any,
    task: str,
    expert: Any,
    n_episodes: int,
    seed: int,
    backend: str = "batched",
    expert_deterministic: bool = False,
) -> dict[str, Any]:
    """Correlations between a MAGAIL model's learned rewards and the true rewards (module docstring).

    :param model: a trained :class:`~sb3_magail.MAGAIL`
    :param task: its task id
    :param expert: the expert policy whose held-out rollouts are scored
    :param n_episodes: episodes per source (expert, policy)
    :param seed: environment seed of the held-out rollouts
    :param backend: simulator of the rollouts (``"pettingzoo"`` for tasks without a batched one)
    :param expert_deterministic: the expert plays its mean actions (as it did in its demonstrations); the policy
        always samples, as the generator did in training
    :return: ``{source: {"step"|"episode"|"return_to_go": {"pearson", "spearman", "per_agent": {...}}}}``
    """
    out: dict[str, Any] = {"episodes": n_episodes, "seed": seed, "transform": model.reward_transform}
    for source, policy in (("expert", expert), ("policy", model)):
        deterministic = expert_deterministic and source == "expert"
        layout, obs, actions, true, episode_ids, next_obs = _rollouts(
            policy, task, n_episodes, seed, backend=backend, deterministic=deterministic
        )
        learned = learned_rewards(model, obs, actions, next_obs)
        n_agents = layout.n_agents
        kept = episode_ids >= 0  # (steps, n_games)
        per_level: dict[str, Any] = {}
        for level in ("step", "episode", "return_to_go"):
            per_agent = {}
            for i, agent in enumerate(layout.agent_ids):
                r_hat, r = learned[:, i::n_agents], true[:, i::n_agents]  # (steps, n_games)
                if level == "return_to_go":
                    r_hat, r = (returns_to_go(x, episode_ids, model.gamma) for x in (r_hat, r))
                r_hat, r = r_hat[kept], r[kept]  # row-major over (step, game)
                if level == "episode":
                    ids = episode_ids[kept]
                    r_hat = np.bincount(ids, weights=r_hat)
                    r = np.bincount(ids, weights=r)
                per_agent[agent] = _correlations(r_hat.reshape(-1), r.reshape(-1))
            per_level[level] = {
                "pearson": _mean([c["pearson"] for c in per_agent.values()]),
                "spearman": _mean([c["spearman"] for c in per_agent.values()]),
                "per_agent": per_agent,
            }
        out[source] = per_level
    return out


def cross_play_score(agent_model: Any, adversary_model: Any, task: str, n_episodes: int, seed: int) -> dict[str, Any]:
    """One cross-play cell (:func:`sb3_magail.evaluation.cross_play`, stochastic actions, batched backend): the agent
    side's mean episode return when ``agent_model`` plays the agent side and ``adversary_model`` the adversary."""
    from sb3_magail.evaluation import cross_play

    result = cross_play(
        agent_model, adversary_model, task, n_episodes=n_episodes, seed=seed, backend="batched", references=False
    )
    return {
        "agent_return": result.agent_return,
        "agent_return_std": result.agent_std,
        "adversary_return": result.adversary_return,
        "per_agent": result.evaluation.per_agent_mean,
        "episodes": result.evaluation.n_episodes,
    }
