"""MACK's rollout collection: every slot's action first, then each agent's centralized value given the others'
same-step actions, and time-limit ends valued jointly for the whole game.

``collect_rollouts`` is SB3's, overridden because the critic needs the other agents' *same-step* actions: the
policy samples every slot's action first and then evaluates each agent's value given the others' sampled
actions; at a time-limit end the terminal state is valued the same way.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv


class JointRollouts:
    """Mixin of :class:`~sb3_magail.mack.MACK` (before SB3's ``OnPolicyAlgorithm``): rollouts of whole games and
    the flat slot views of them that the critics, the policy-gradient loss and MAGAIL's discriminators read."""

    def _make_rollout_buffer(self) -> RolloutBuffer:
        return RolloutBuffer(
            self.n_steps,
            self.observation_space,  # type: ignore[arg-type]
            self.action_space,
            device=self.device,
            gamma=self.gamma,
            gae_lambda=self.gae_lambda,
            n_envs=self.n_envs,
        )

    def _update_info_buffer(self, infos: list[dict[str, Any]], dones: np.ndarray | None = None) -> None:
        super()._update_info_buffer(infos, dones)
        for info in infos:
            episode = info.get("episode")
            if episode is not None and "agent" in episode:
                self._agent_ep_info[episode["agent"]].append(episode["r"])

    def _terminal_values(self, infos: list[dict[str, Any]], dones: np.ndarray) -> np.ndarray:
        """Per-slot ``V(terminal state)`` for slots truncated by a time limit (0 elsewhere).

        The critic needs the whole game's terminal observation and the other agents' actions there, so the
        terminal state of each ended game is evaluated jointly, with actions sampled from the policy.
        """
        values = np.zeros(len(infos), dtype=np.float32)
        if not np.any(dones):
            return values
        layout = self.agent_layout
        n = layout.n_agents
        truncated = np.array(
            [
                bool(d and info.get("TimeLimit.truncated", False) and info.get("terminal_observation") is not None)
                for d, info in zip(dones, infos)
            ]
        )
        games = np.unique(np.flatnonzero(truncated) // n)
        if len(games) == 0:
            return values
        slots = (games[:, None] * n + np.arange(n)[None, :]).reshape(-1)
        terminal_obs = np.stack([infos[s]["terminal_observation"] for s in slots]).astype(np.float32)
        with th.no_grad():
            v = self.policy.predict_values(obs_as_tensor(terminal_obs, self.device)).cpu().numpy().reshape(-1)
        values[slots] = v
        return np.where(truncated, values, 0.0)

    def collect_rollouts(
        self, env: VecEnv, callback: BaseCallback, rollout_buffer: RolloutBuffer, n_rollout_steps: int
    ) -> bool:
        """Collect ``n_rollout_steps`` steps of every game; values use the other agents' same-step actions."""
        assert self._last_obs is not None, "No previous observation was provided"
        self.policy.set_training_mode(False)
        n_steps = 0
        rollout_buffer.reset()
        self._rollout_tensors = None
        callback.on_rollout_start()
        n_games = self.n_games
        # gamma * V(terminal) added to each step's reward at time-limit ends; kept apart so that a subclass
        # relabelling the rewards (MAGAIL) can add it back
        self._rollout_bootstrap = np.zeros((n_rollout_steps, env.num_envs), dtype=np.float32)
        self._rollout_applied = (
            None
            if isinstance(self.action_space, spaces.Discrete)
            else np.zeros((n_rollout_steps, env.num_envs, self.action_space.shape[0]), dtype=np.float32)
        )
        no_values = th.zeros(env.num_envs)
        while n_steps < n_rollout_steps:
            with th.no_grad():
                obs_tensor = obs_as_tensor(self._last_obs, self.device)
                actions, log_probs = self.policy.sample_actions(obs_tensor)
                # what the env applies (Box: clipped to each agent's bounds); critics and discriminators see these,
                # the log-probabilities stay those of the sampled actions (SB3 stores unclipped actions too)
                clipped_actions = self.policy.applied_actions(actions).cpu().numpy()
            actions = actions.cpu().numpy()
            if self._rollout_applied is not None:
                self._rollout_applied[n_steps] = clipped_actions
            new_obs, rewards, dones, infos = env.step(clipped_actions)
            self.num_timesteps += n_games  # joint environment steps
            callback.update_locals(locals())
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            n_steps += 1
            if isinstance(self.action_space, spaces.Discrete):
                actions = actions.reshape(-1, 1)
            # time-limit ends bootstrap from the terminal state's value (SB3 issue #633), evaluated jointly
            self._rollout_bootstrap[n_steps - 1] = self.gamma * self._terminal_values(infos, dones)
            rewards = rewards + self._rollout_bootstrap[n_steps - 1]
            # values are filled in below, for the whole rollout at once
            rollout_buffer.add(self._last_obs, actions, rewards, self._last_episode_starts, no_values, log_probs)
            self._last_obs = new_obs
            self._last_episode_starts = dones
        with th.no_grad():
            # V_i(s_t, a_-i,t) of every step in one batched pass per group (the parameters do not change
            # during the rollout, so this equals evaluating them step by step)
            obs_all, actions_all = self.rollout_samples()
            rollout_buffer.values[:] = (
                self.policy.values(obs_all, actions_all).cpu().numpy().reshape(rollout_buffer.values.shape)
            )
            values = self.policy.predict_values(obs_as_tensor(new_obs, self.device))
        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)
        self._rollout_last = (values, dones)
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    def rollout_samples(self) -> tuple[th.Tensor, th.Tensor]:
        """The rollout's observations and the actions *the env applied* (Box actions clipped to each agent's
        bounds) as flat slot tensors, (n_steps * n_slots, ...): each block of ``n_agents`` rows is one joint
        sample. Critics and discriminators see these. Converted once per rollout."""
        return self._rollout_views()[:2]

    def rollout_policy_actions(self) -> th.Tensor:
        """The rollout's actions as sampled by the policy (before clipping), aligned with
        :meth:`rollout_samples`; the policy-gradient log-probabilities use these."""
        return self._rollout_views()[2]

    def _rollout_views(self) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        if self._rollout_tensors is None:
            buf = self.rollout_buffer
            obs = th.as_tensor(buf.observations.reshape(-1, buf.observations.shape[-1]), device=self.device)
            if isinstance(self.action_space, spaces.Discrete):
                actions = th.as_tensor(buf.actions.reshape(-1), device=self.device).long()
                applied = actions
            else:
                actions = th.as_tensor(buf.actions.reshape(obs.shape[0], -1), device=self.device)
                applied_np = getattr(self, "_rollout_applied", None)
                if applied_np is None:  # a buffer filled elsewhere: apply the bounds here
                    applied = self.policy.applied_actions(actions)
                else:
                    applied = th.as_tensor(applied_np.reshape(obs.shape[0], -1), device=self.device)
            self._rollout_tensors = (obs, applied, actions)
        return self._rollout_tensors


__all__ = ["JointRollouts"]
