"""MAGAIL's discriminator loop: the rollout's joint samples against expert minibatches, one update per batch.

A mixin of :class:`~sb3_magail.MAGAIL` (it reads the model's rollout, layout, discriminator and its keywords):
:meth:`DiscriminatorTraining.train_discriminator` is the first part of each ``MAGAIL.train()``. For a discriminator
over next observations (``disc_kwargs={"use_next_observations": True}``) it also keeps each rollout step's next
observations, which the reward wrapper reads from the games (``keep_next_obs``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th

from sb3_magail.common.joint import applied_actions
from sb3_magail.common.kfac import KFAC
from sb3_magail.magail.discriminators import JointSamples, MultiAgentDiscriminator


class DiscriminatorTraining:
    """The discriminator part of :class:`~sb3_magail.MAGAIL`."""

    discriminator: MultiAgentDiscriminator
    n_disc_updates: int
    disc_batch_size: int
    gen_buffer_freshness: float
    gen_buffer_size: int | None
    label_smoothing: float
    gradient_penalty: float
    _gen_fifo: list[JointSamples]

    def collect_rollouts(self, env, callback, rollout_buffer, n_rollout_steps: int) -> bool:
        keep = bool(self.discriminator.use_next_observations)
        self._rollout_next_obs: list[np.ndarray] | None = [] if keep else None
        if hasattr(self.env, "keep_next_obs"):  # the reward wrapper
            self.env.keep_next_obs = keep
        return super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)

    def _update_info_buffer(self, infos: list[dict[str, Any]], dones: np.ndarray | None = None) -> None:
        super()._update_info_buffer(infos, dones)
        next_obs = getattr(self, "_rollout_next_obs", None)
        if next_obs is not None:  # this step's next observation of each slot, kept by the reward wrapper
            next_obs.append(self.env.last_next_obs)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_rollout_next_obs"]

    def _generator_samples(self) -> JointSamples:
        """The rollout's joint samples with the actions the games applied (the rollout buffer keeps the sampled
        ones, which a Gaussian policy draws outside the bounds; demonstrations record applied actions), and their
        next observations when the discriminator reads them."""
        obs, actions = self.rollout_samples()
        cached = getattr(self, "_applied_cache", None)
        if cached is None or cached[0] is not actions:
            next_obs = None
            if getattr(self, "_rollout_next_obs", None):
                next_obs = th.as_tensor(np.stack(self._rollout_next_obs).reshape(obs.shape), device=obs.device)
            cached = (actions, applied_actions(actions, self.agent_layout), next_obs)
            self._applied_cache = cached
        return JointSamples(obs, cached[1], True, cached[2])

    def _disc_batches(self, current: JointSamples) -> list[tuple[JointSamples, JointSamples]]:
        """(expert, generator) minibatches for this iteration's discriminator updates."""
        expert = self._resolve_demonstrations()
        n_agents = self.agent_layout.n_agents
        n_expert, n_current = len(expert) // n_agents, len(current) // n_agents
        capacity = self.gen_buffer_size or 10 * n_current
        stale = None
        if self.gen_buffer_freshness < 1.0 and self._gen_fifo:
            stale = JointSamples.cat(self._gen_fifo)
        batches = []
        for _ in range(self.n_disc_updates):
            size = min(self.disc_batch_size, n_current)
            e_rows = th.randint(0, n_expert, (min(self.disc_batch_size, n_expert),), device=self.device)
            if stale is None:
                gen = current.select(th.randint(0, n_current, (size,), device=self.device), n_agents)
            else:
                n_fresh = max(1, round(self.gen_buffer_freshness * size))
                fresh = current.select(th.randint(0, n_current, (n_fresh,), device=self.device), n_agents)
                n_stale = len(stale) // n_agents
                old = stale.select(th.randint(0, n_stale, (size - n_fresh,), device=self.device), n_agents)
                gen = JointSamples.cat([fresh, old])
            batches.append((expert.select(e_rows, n_agents), gen))
        if self.gen_buffer_freshness < 1.0:
            self._gen_fifo.append(current)
            while sum(len(s) for s in self._gen_fifo) // n_agents > capacity:
                self._gen_fifo.pop(0)
        return batches

    def _policy_sampler(self, obs: th.Tensor) -> th.Tensor:
        return applied_actions(self.policy.sample_actions(obs)[0], self.agent_layout)

    def train_discriminator(self) -> dict[str, float]:
        """Update the discriminator on this rollout's samples against expert samples; returns the metrics."""
        self.discriminator.train()
        metrics_all: list[dict[str, float]] = []
        for expert, gen in self._disc_batches(self._generator_samples()):
            expert, gen = self._augmented(expert), self._augmented(gen)
            loss, metrics = self.discriminator.loss(
                expert,
                gen,
                policy_sampler=self._policy_sampler,
                label_smoothing=self.label_smoothing,
                gradient_penalty=self.gradient_penalty,
            )
            self.disc_optimizer.zero_grad()
            if isinstance(self.disc_optimizer, KFAC):
                # sampled Fisher of the Bernoulli classifier: labels drawn from the discriminator itself
                pos, neg = self.discriminator.classification_batches(expert, gen, self._policy_sampler)
                logits = th.cat([self.discriminator.logits(pos), self.discriminator.logits(neg)])
                with self.disc_optimizer.accumulate_stats():
                    sampled = th.bernoulli(th.sigmoid(logits.detach()))
                    th.nn.functional.binary_cross_entropy_with_logits(logits, sampled).backward()
                self.disc_optimizer.zero_grad()
            loss.backward()
            self.disc_optimizer.step()
            metrics_all.append(metrics)
        self.discriminator.eval()
        if not metrics_all:
            return {}
        return {k: float(np.mean([m[k] for m in metrics_all])) for k in metrics_all[0]}


__all__ = ["DiscriminatorTraining"]
