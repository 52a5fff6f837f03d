"""MAGAIL's demonstrations and behaviour cloning: the expert samples, BC pretraining and the BC term.

A mixin of :class:`~sb3_magail.MAGAIL` (it reads the model's policy, layout, device, seed and BC keywords): the
demonstrations resolved once into joint samples, :meth:`BehaviourCloning.pretrain_bc` (the actors' start, the
paper following InfoGAIL) and the optional ``bc_coef`` term added to every actor's loss in MACK's step.
Observation-only demonstrations (``demos.without_actions()``) need a state-only discriminator and no BC: anything
else is refused with a :class:`~sb3_magail.errors.UsageError` that names the keywords, when they are resolved.
"""

from __future__ import annotations

from typing import Any

import torch as th

from sb3_magail.data.bundled import resolve_demonstrations
from sb3_magail.errors import UsageError
from sb3_magail.magail.discriminators import JointSamples


class BehaviourCloning:
    """The demonstration and behaviour-cloning part of :class:`~sb3_magail.MAGAIL`."""

    demonstrations: Any
    bc_pretrain_steps: int
    bc_batch_size: int
    bc_learning_rate: float
    bc_lr_decay: str
    bc_coef: float
    bc_done: bool
    _expert: JointSamples | None

    def _resolve_demonstrations(self) -> JointSamples:
        if self._expert is not None:
            return self._expert
        from sb3_magail.data import to_flat_arrays

        demos, bundled = resolve_demonstrations(self.demonstrations, self.agent_layout, "MAGAIL", self.verbose)
        if not demos.has_actions:
            self._check_observation_only()
        if self.discriminator.use_next_observations:
            self._check_next_observations(demos.subsample)
        if bundled is not None:
            self.demonstrations = bundled
        self._expert = JointSamples.from_flat(to_flat_arrays(demos), device=self.device)
        return self._expert

    def _check_next_observations(self, subsample: int) -> None:
        """A discriminator over ``(s, s')`` needs one-step successors, unaugmented (the symmetries map ``s`` only)."""
        if subsample > 1:
            raise UsageError(
                f"use_next_observations=True compares one-step transitions (s, s'), but these demonstrations keep one "
                f"step in {subsample} (subsample={subsample}), so their next observations are {subsample} steps later; "
                "use them without subsample=, or a discriminator without next observations"
            )
        if self._augment_fn is not None:
            raise UsageError(
                "augment='symmetries' does not transform next observations, so it cannot go with a discriminator over "
                "(s, s') (use_next_observations=True); pass augment=None"
            )

    def _check_observation_only(self) -> None:
        """Refuse, before any training, what would read the actions an observation-only set does not have."""
        fix = "MAGAIL learns from observation-only demonstrations with "
        fix += 'disc_kwargs={"use_actions": False} (centralized or decentralized), bc_pretrain_steps=0 and bc_coef=0'
        if self.discriminator.kind == "zero-sum":
            raise UsageError(
                "the zero-sum discriminator pairs the expert's actions with the policy's, so it cannot learn from the "
                f"observation-only demonstrations (no actions); {fix}"
            )
        if self.discriminator.use_actions:
            raise UsageError(
                f"the {self.discriminator.kind} discriminator reads (observation, action) pairs but these "
                f'demonstrations are observation-only (no actions): pass disc_kwargs={{"use_actions": False}} for a '
                f"state-only discriminator; {fix}"
            )
        bc_steps = 0 if self.bc_done else self.bc_pretrain_steps
        for name, value in (("bc_pretrain_steps", bc_steps), ("bc_coef", self.bc_coef)):
            if value > 0:
                raise UsageError(
                    f"{name}={value}: behaviour cloning needs the demonstrated actions, but these demonstrations are "
                    f"observation-only (no actions); pass {name}=0. {fix}"
                )

    def pretrain_bc(
        self, n_steps: int | None = None, batch_size: int | None = None, learning_rate: float | None = None
    ):
        """Behaviour cloning of every actor on the demonstrations (max likelihood of a_i given o_i).

        :return: the final mean negative log-likelihood per policy group
        """
        expert = self._resolve_demonstrations()
        if not expert.has_actions:
            raise UsageError(
                "pretrain_bc: behaviour cloning needs the demonstrated actions, but these demonstrations are "
                "observation-only (no actions); train MAGAIL without BC (bc_pretrain_steps=0) or on a set with actions"
            )
        n_steps = self.bc_pretrain_steps if n_steps is None else n_steps
        batch_size = batch_size or self.bc_batch_size
        lr = learning_rate or self.bc_learning_rate
        n_agents = self.agent_layout.n_agents
        n_samples = len(expert) // n_agents
        generator = th.Generator(device="cpu").manual_seed(int(self.seed or 0) + 17)
        losses = []
        self.policy.set_training_mode(True)
        for g, nets in enumerate(self.policy.group_nets):
            opt = th.optim.Adam(self._actor_parameters(nets), lr=lr)
            loss = th.zeros(())
            for step in range(n_steps):
                if self.bc_lr_decay == "linear":
                    for param_group in opt.param_groups:
                        param_group["lr"] = lr * (1.0 - step / n_steps)
                rows = th.randint(0, n_samples, (min(batch_size, n_samples),), generator=generator).to(self.device)
                # BC draws its rows and transforms from its own generator: the same actors whatever the discriminator
                loss = self._expert_nll(g, nets, self._augmented(expert.select(rows, n_agents), generator))
                opt.zero_grad()
                loss.backward()
                opt.step()
            losses.append(float(loss.item()))
        self.bc_done = True
        if getattr(self, "_logger", None) is not None:
            for g, value in enumerate(losses):
                self.logger.record(f"bc/group_{g}_nll", value)
        return losses

    def _expert_nll(self, group: int, nets, batch: JointSamples) -> th.Tensor:
        """Mean negative log-likelihood of the batch's expert actions under policy group ``group``."""
        n_samples = len(batch) // self.agent_layout.n_agents
        dist = nets.distribution(self.policy.group_observations(batch.obs, group))
        return -dist.log_prob(self.policy._group_actions(batch.actions, n_samples, group)).mean()

    def _actor_regularizer(self, group: int, nets) -> th.Tensor | float:
        if self.bc_coef == 0.0:
            return 0.0
        expert = self._resolve_demonstrations()
        n_agents = self.agent_layout.n_agents
        n_samples = len(expert) // n_agents
        rows = th.randint(0, n_samples, (min(self.bc_batch_size, n_samples),), device=self.device)
        nll = self._expert_nll(group, nets, self._augmented(expert.select(rows, n_agents)))
        self.logger.record(f"train/bc_nll_group_{group}", float(nll.item()))
        return self.bc_coef * nll

    def _augmented(self, samples: JointSamples, generator: th.Generator | None = None) -> JointSamples:
        return samples if self._augment_fn is None else self._augment_fn(samples, generator)

    def _actor_parameters(self, nets) -> list[th.nn.Parameter]:
        """What behaviour cloning trains and the KL bound steps back: a group's actor, action head and log-std."""
        params = [*nets.actor.parameters(), *nets.action_head.parameters()]
        return params if nets.log_std is None else [*params, nets.log_std]


__all__ = ["BehaviourCloning"]
