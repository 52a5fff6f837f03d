"""A VecEnv wrapper that replaces every slot's reward with a discriminator's reward.

The reward of step ``t`` is computed from the observation *before* the step and the action taken at that
step, ``r_t = r(o_t, a_t)`` (the authors' code used ``(o_t, a_{t-1})``, ``docs/background.md``, section 3).
After an automatic reset the next pre-step observation is the new episode's first one, as the VecEnv
returns it. ``a_t`` is the action the game *applies* (:meth:`AgentLayout.applied_actions`: a padded Discrete
action outside an agent's range becomes 0, a Box action is clipped to the agent's bounds), the form the
demonstrations record, so a discriminator cannot tell policy from expert by padding or bounds alone.
The environment's own reward is kept in ``info["original_env_rew"]``; the VecEnv's
``info["episode"]`` statistics are untouched, so SB3's ``rollout/ep_rew_mean`` stays the *true* return,
and the wrapped return of each finished episode is reported as ``info["episode_wrapped"] = {"r", "l"}``
(:class:`WrappedRewardLogger` logs it as ``rollout/ep_rew_wrapped_mean`` for any SB3 algorithm).

With ``keep_next_obs=True`` the wrapper also keeps each step's next observations (``last_next_obs``: the returned
observation, or ``info["terminal_observation"]`` where a game ended) and passes them to the reward function as
``next_obs=``, for discriminators over ``(s, s')``.

Usable on its own with any SB3 algorithm and a fixed discriminator (or any ``reward_fn``).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import safe_mean
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecNormalize

from sb3_magail.envs import get_agent_layout
from sb3_magail.magail.discriminators import JointSamples, MultiAgentDiscriminator

RewardFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


def refuse_normalization(env: VecEnv) -> None:
    """MAGAIL compares the generator's samples with raw demonstrations (BC, the discriminator and its reward), so
    an observation-normalizing wrapper would make the two trivially separable; and the discriminator's reward
    replaces the environment's outside any wrapper, so reward normalization would not touch it."""
    wrapper = env
    while isinstance(wrapper, VecEnvWrapper):
        if isinstance(wrapper, VecNormalize):
            raise TypeError(
                "MAGAIL does not train under VecNormalize: the demonstrations are raw observations, so BC and the "
                "discriminator would compare normalized generator samples with raw expert ones (the discriminator "
                "then separates them perfectly and its reward stops being informative), and the discriminator's "
                "reward replaces the environment's reward outside VecNormalize, so norm_reward would not apply to "
                "it. Pass the multi-agent VecEnv without VecNormalize"
            )
        wrapper = wrapper.venv


def discriminator_reward_fn(discriminator: MultiAgentDiscriminator, transform: str = "logd", device="cpu") -> RewardFn:
    """``reward_fn(obs, actions) -> rewards`` over the flat slot batch, from a discriminator.

    :param transform: reward transform of the logits
        (:func:`~sb3_magail.magail.discriminators.reward_from_logits`); default ``"logd"`` (log D), MAGAIL's
        default for the centralized and decentralized discriminators
    """

    def reward_fn(obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray | None = None) -> np.ndarray:
        nxt = None if next_obs is None else th.as_tensor(next_obs, device=device)
        samples = JointSamples(th.as_tensor(obs, device=device), th.as_tensor(actions, device=device), next_obs=nxt)
        return discriminator.reward(samples, transform).cpu().numpy().astype(np.float32)

    return reward_fn


class DiscriminatorRewardWrapper(VecEnvWrapper):
    """Replace each slot's reward with ``reward_fn(pre-step observations, applied actions)`` (module docstring).

    :param venv: a multi-agent VecEnv (its agent layout is used to check batch shapes)
    :param reward_fn: ``(obs (n_slots, d), actions (n_slots, ...)) -> (n_slots,)`` rewards, or a discriminator
    :param transform: reward transform when ``reward_fn`` is a discriminator
        (:func:`~sb3_magail.magail.discriminators.reward_from_logits`). Default ``"logd"`` (log D, at most 0),
        the default of :class:`~sb3_magail.MAGAIL` for the centralized and decentralized discriminators;
        ``"gail"`` (-log(1 - D), at least 0) scored below it on coop-comm (``docs/reward-transforms.md``); a
        zero-sum discriminator's MAGAIL default is ``"2d-1"``
    :param keep_next_obs: keep each step's next observations and pass them as ``reward_fn(..., next_obs=)``
        (default: whether ``reward_fn`` is a discriminator over next observations)
    """

    def __init__(
        self,
        venv: VecEnv,
        reward_fn: RewardFn | MultiAgentDiscriminator,
        transform: str = "logd",
        keep_next_obs: bool | None = None,
    ):
        super().__init__(venv)
        if keep_next_obs is None:
            keep_next_obs = bool(getattr(reward_fn, "use_next_observations", False))
        self.keep_next_obs = keep_next_obs
        self.last_next_obs: np.ndarray | None = None
        self.agent_layout = get_agent_layout(venv)
        if isinstance(reward_fn, MultiAgentDiscriminator):
            reward_fn = discriminator_reward_fn(reward_fn, transform)
        self.reward_fn = reward_fn
        self._last_obs: np.ndarray | None = None
        self._actions: np.ndarray | None = None
        self._returns = np.zeros(self.num_envs, dtype=np.float64)
        self._lengths = np.zeros(self.num_envs, dtype=np.int64)

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self._last_obs = obs
        self._returns[:] = 0.0
        self._lengths[:] = 0
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = self.agent_layout.applied_actions(actions)
        self.venv.step_async(actions)

    def step_wait(self):
        if self._last_obs is None:
            raise RuntimeError("DiscriminatorRewardWrapper.step() called before reset()")
        obs, env_rewards, dones, infos = self.venv.step_wait()
        if self.keep_next_obs:
            self.last_next_obs = np.array(obs, dtype=np.float32)
            for i in np.flatnonzero(dones):
                if infos[i].get("terminal_observation") is not None:
                    self.last_next_obs[i] = infos[i]["terminal_observation"]
            raw = self.reward_fn(self._last_obs, self._actions, next_obs=self.last_next_obs)
        else:
            raw = self.reward_fn(self._last_obs, self._actions)
        rewards = np.asarray(raw, dtype=np.float32).reshape(-1)
        if rewards.shape != (self.num_envs,):
            raise ValueError(f"reward_fn returned shape {rewards.shape}, expected ({self.num_envs},)")
        # the environment's own rewards of the last step, (n_slots,), as in each info["original_env_rew"]
        self.last_env_rewards = np.asarray(env_rewards, dtype=np.float32).reshape(-1).copy()
        self._returns += rewards
        self._lengths += 1
        for i, info in enumerate(infos):
            info["original_env_rew"] = float(env_rewards[i])
            if dones[i]:
                info["episode_wrapped"] = {"r": float(self._returns[i]), "l": int(self._lengths[i])}
        self._returns[dones] = 0.0
        self._lengths[dones] = 0
        self._last_obs = obs  # after an autoreset this is already the next episode's first observation
        return obs, rewards, dones, infos


class WrappedRewardLogger(BaseCallback):
    """Logs ``rollout/ep_rew_wrapped_mean`` (mean wrapped return of the last ``window`` episodes).

    :param window: number of slot-episodes averaged
    """

    def __init__(self, window: int = 100):
        super().__init__()
        self.returns: deque[float] = deque(maxlen=window)

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            if "episode_wrapped" in info:
                self.returns.append(info["episode_wrapped"]["r"])
        return True

    def _on_rollout_end(self) -> None:
        if self.returns:
            self.logger.record("rollout/ep_rew_wrapped_mean", safe_mean(list(self.returns)))
