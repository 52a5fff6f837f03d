"""MAGAIL discriminators (Song et al. 2018, section 4.2 "Practical multi-agent imitation learning").

Every discriminator is a network producing *logits* ``l``; ``D = sigmoid(l)`` is the probability that a
sample comes from the **expert** (label 1; generator samples get label 0). This is the opposite of the
paper's sign convention (which calls the policy side 1) and the same as ``imitation``'s. The generator's
reward is a fixed transform of the logits (:func:`reward_from_logits`).

Three priors on the reward structure, one class each:

- :class:`CentralizedDiscriminator` (cooperative): one network over all agents' observations and one-hot
  actions; every agent receives the same reward.
- :class:`DecentralizedDiscriminator` (mixed): one network per agent over its own observation and action
  (or one per policy-sharing group, with an agent indicator); agent ``i``'s reward comes from ``D_i``.
- :class:`ZeroSumDiscriminator` (competitive, two sides): the paper's ordering
  ``v(pi_E1, pi_2) >= v(pi_E1, pi_E2) >= v(pi_1, pi_E2)`` is turned into a classifier on *expert states*:
  the joint action (expert side-1 actions, policy side-2 actions) is labelled 1 and (policy side-1
  actions, expert side-2 actions) is labelled 0. Side 1 is rewarded with the transform of ``l``, side 2
  with its negation (``r_2 = -r_1``). Sides may be teams (predator-prey: the predators are one side).

All of them take the flat slot batch (``n_samples * n_agents`` padded slots, game-major) that the VecEnv and
the rollout buffer hold; the joint views come from :meth:`AgentLayout.feature_index`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch as th
from torch import nn
from torch.nn import functional as F

from sb3_magail.common.joint import joint_rows
from sb3_magail.envs.layout import AgentLayout
from sb3_magail.envs.sides import game_sides, task_sides
from sb3_magail.mack.policies import mlp

REWARD_TRANSFORMS = ("gail", "logd", "2d-1", "logit")
#: transforms symmetric under the zero-sum negation: ``-f(l) = f(-l)``, so side 2 (rewarded ``-f(l)``) gets the
#: transform of its own logit ``-l`` and both sides are bounded alike (``2d-1`` in (-1, 1), ``logit`` in R)
SYMMETRIC_TRANSFORMS = ("2d-1", "logit")


def reward_from_logits(logits: th.Tensor, kind: str) -> th.Tensor:
    r"""Generator reward from discriminator logits ``l`` (``D = sigmoid(l)`` = P(expert)).

    .. math::

        \text{gail}: & -\log(1 - D) = \operatorname{softplus}(l) \quad (\ge 0, \text{GAIL, Ho \& Ermon 2016})\\
        \text{logd}: & \log D = -\operatorname{softplus}(-l) \quad (\le 0)\\
        \text{2d-1}: & 2D - 1 \in (-1, 1) \quad (\text{the authors' released code})\\
        \text{logit}: & \log D - \log(1 - D) = l \quad (\text{the raw logit})

    ``logit`` is the form of AIRL's reward ``log D - log(1 - D)`` but not AIRL itself: AIRL's discriminator is
    ``D = exp f / (exp f + pi(a|s))`` and its reward is ``f(s, a) - log pi(a|s)``; these discriminators are plain
    classifiers. All four increase with ``D``: the generator is paid for looking like the expert (the paper's
    ``min_pi max_D`` objective, section 4.1, with the labels swapped as documented in the module).

    :param logits: discriminator logits, any shape
    :param kind: one of :data:`REWARD_TRANSFORMS`
    """
    if kind == "gail":
        return F.softplus(logits)
    if kind == "logd":
        return -F.softplus(-logits)
    if kind == "2d-1":
        return 2.0 * th.sigmoid(logits) - 1.0
    if kind == "logit":
        return logits
    if kind == "airl":
        raise ValueError(
            "the reward transform 'airl' was the raw logit and is now called 'logit' (AIRL's f(s, a) - log pi(a|s) "
            "needs an AIRL discriminator, which sb3-magail does not implement)"
        )
    raise ValueError(f"unknown reward transform {kind!r}; expected one of {REWARD_TRANSFORMS}")


@dataclass
class JointSamples:
    """A batch of joint samples in slot form.

    :param obs: (n_samples * n_agents, d_max) padded observations, game-major (each block of ``n_agents``
        rows is one joint sample)
    :param actions: the slots' padded actions: (n_samples * n_agents,) int64 or (n_samples * n_agents, A)
    :param has_actions: ``False`` for observation-only demonstrations, whose ``actions`` are zero placeholders of the
        right shape that nothing may read: a state-only discriminator (``use_actions=False``) selects no action
        column, and BC and the other discriminators refuse such samples (:mod:`sb3_magail.magail.bc`)
    :param next_obs: the same slots' padded observations after the step (the final observation at an episode's
        end), for a discriminator over ``(s, s')`` (``use_next_observations=True``); ``None`` when not collected
    """

    obs: th.Tensor
    actions: th.Tensor
    has_actions: bool = True
    next_obs: th.Tensor | None = None

    def __len__(self) -> int:
        return int(self.obs.shape[0])

    @classmethod
    def from_flat(cls, flat, device: th.device | str = "cpu") -> JointSamples:
        """Slot-form samples of flattened demonstrations (:func:`~sb3_magail.data.to_flat_arrays`): each
        transition becomes ``n_agents`` rows of padded observations and actions, as the VecEnv holds them."""
        n_slots, ids = len(flat) * len(flat.agent_ids), flat.agent_ids
        if flat.has_actions:
            actions = flat.joint_actions()
            actions = actions.reshape(n_slots, *actions.shape[2:])
        elif flat.layout.discrete:
            actions = np.zeros(n_slots, np.int64)
        else:
            actions = np.zeros((n_slots, flat.layout.action_feature_size), np.float32)
        next_obs = np.stack([flat.layout.pad_observation(i, flat.next_observations[a]) for i, a in enumerate(ids)], 1)
        return cls(
            th.as_tensor(flat.padded_observations().reshape(n_slots, -1), device=device),
            th.as_tensor(actions, device=device),
            flat.has_actions,
            th.as_tensor(next_obs.reshape(n_slots, -1), device=device),
        )

    @classmethod
    def cat(cls, parts: Sequence[JointSamples]) -> JointSamples:
        """The joint samples of ``parts``, one after the other (next observations only if every part has them)."""
        next_obs = None if any(p.next_obs is None for p in parts) else th.cat([p.next_obs for p in parts])
        has_actions = all(p.has_actions for p in parts)
        return cls(th.cat([p.obs for p in parts]), th.cat([p.actions for p in parts]), has_actions, next_obs)

    def select(self, rows: th.Tensor, n_agents: int) -> JointSamples:
        """The joint samples ``rows`` (indices of joint samples, not slots)."""
        slots = (rows[:, None] * n_agents + th.arange(n_agents, device=rows.device)[None, :]).reshape(-1)
        next_obs = None if self.next_obs is None else self.next_obs[slots]
        return JointSamples(self.obs[slots], self.actions[slots], self.has_actions, next_obs)


class MultiAgentDiscriminator(nn.Module):
    """Base class: logits per joint sample and head, per-slot rewards, and the classification loss.

    :param layout: the game's agent layout
    :param hidden: hidden layer sizes (the authors: ``[128, 128]``)
    :param activation_fn: activation between hidden layers
    """

    kind = "base"
    #: whether the input holds every agent's next observation (the ``(s, s')`` discriminators)
    use_next_observations = False

    def __init__(self, layout: AgentLayout, hidden: Sequence[int] = (128, 128), activation_fn=nn.ReLU):
        super().__init__()
        self.layout = layout.with_n_games(1)
        self.hidden = list(hidden)
        self.activation_fn = activation_fn

    def _next_obs_index(self, agents: Sequence[int]) -> np.ndarray:
        """Columns of ``agents``' next observations in :meth:`rows` (after the ``joint_rows`` part)."""
        width = self.layout.n_agents * (self.layout.observation_space.shape[0] + self.layout.action_feature_size)
        return self.layout.feature_index(agents, []) + width

    def rows(self, samples: JointSamples) -> th.Tensor:
        """One row per joint sample: :func:`~sb3_magail.common.joint.joint_rows`, then, for a discriminator over
        next observations, every slot's padded next observation."""
        rows = joint_rows(samples.obs, samples.actions, self.layout)
        if not self.use_next_observations:
            return rows
        if samples.next_obs is None:
            raise ValueError(
                "this discriminator reads next observations (use_next_observations=True) but the samples carry none "
                "(JointSamples.next_obs is None)"
            )
        return th.cat([rows, samples.next_obs.reshape(rows.shape[0], -1)], dim=1)

    # -- to implement ------------------------------------------------------------------------------
    def logits(self, samples: JointSamples) -> th.Tensor:
        """(n_samples, n_heads) logits."""
        raise NotImplementedError

    def slot_logits(self, samples: JointSamples) -> th.Tensor:
        """(n_samples * n_agents,) logit that defines each slot's reward (before the side sign)."""
        raise NotImplementedError

    def slot_signs(self) -> th.Tensor:
        """(n_agents,) +1 or -1: the sign of each agent's reward (only zero-sum games have -1)."""
        return th.ones(self.layout.n_agents)

    # -- shared ---------------------------------------------------------------------------------------
    def reward(self, samples: JointSamples, transform: str) -> th.Tensor:
        """Per-slot generator reward, (n_samples * n_agents,), without gradient."""
        with th.no_grad():
            r = reward_from_logits(self.slot_logits(samples), transform)
            signs = self.slot_signs().to(r.device).repeat(r.shape[0] // self.layout.n_agents)
            return r * signs

    def classification_batches(
        self, expert: JointSamples, generator: JointSamples, policy_sampler: Callable | None
    ) -> tuple[JointSamples, JointSamples]:
        """The (positive, negative) samples the classifier separates: (expert, generator) by default."""
        return expert, generator

    def loss(
        self,
        expert: JointSamples,
        generator: JointSamples,
        policy_sampler: Callable[[th.Tensor], th.Tensor] | None = None,
        label_smoothing: float = 0.0,
        gradient_penalty: float = 0.0,
    ) -> tuple[th.Tensor, dict[str, float]]:
        """Binary cross-entropy of positives (label 1) against negatives (label 0), mean over heads.

        :param expert: expert joint samples
        :param generator: generator joint samples (unused by the zero-sum discriminator)
        :param policy_sampler: ``obs -> padded actions`` of the current policy (zero-sum only)
        :param label_smoothing: targets ``1 - eps`` and ``eps`` instead of 1 and 0
        :param gradient_penalty: coefficient of a penalty ``(|grad_x l| - 0)^2`` on interpolated inputs
            (zero-centred, as in Mescheder et al. 2018), 0 disables
        :return: the loss and ``disc_loss``, ``disc_acc_expert``, ``disc_acc_gen``, ``disc_entropy``
        """
        pos, neg = self.classification_batches(expert, generator, policy_sampler)
        pos_logits, neg_logits = self.logits(pos), self.logits(neg)
        eps = float(label_smoothing)
        loss = F.binary_cross_entropy_with_logits(
            pos_logits, th.full_like(pos_logits, 1.0 - eps)
        ) + F.binary_cross_entropy_with_logits(neg_logits, th.full_like(neg_logits, eps))
        if gradient_penalty > 0.0:
            loss = loss + gradient_penalty * self._gradient_penalty(pos, neg)
        with th.no_grad():
            all_logits = th.cat([pos_logits.reshape(-1), neg_logits.reshape(-1)])
            p = th.sigmoid(all_logits)
            entropy = -(p * th.log(p + 1e-12) + (1 - p) * th.log(1 - p + 1e-12)).mean()
            metrics = {
                "disc_loss": float(loss.item()),
                "disc_acc_expert": float((pos_logits > 0).float().mean().item()),
                "disc_acc_gen": float((neg_logits < 0).float().mean().item()),
                "disc_entropy": float(entropy.item()),
            }
        return loss, metrics

    def _gradient_penalty(self, pos: JointSamples, neg: JointSamples) -> th.Tensor:
        n = min(len(pos), len(neg)) // self.layout.n_agents
        k = self.layout.n_agents
        first = th.arange(n, device=pos.obs.device)
        rows_p, rows_n = self.rows(pos.select(first, k)), self.rows(neg.select(first, k))
        alpha = th.rand(n, 1, device=rows_p.device)
        mixed = (alpha * rows_p + (1 - alpha) * rows_n).detach().requires_grad_(True)
        out = self._logits_from_rows(mixed)
        (grad,) = th.autograd.grad(out.sum(), mixed, create_graph=True)
        return (grad.norm(dim=1) ** 2).mean()

    def _logits_from_rows(self, rows: th.Tensor) -> th.Tensor:
        raise NotImplementedError


class CentralizedDiscriminator(MultiAgentDiscriminator):
    """One network over all agents' observations and actions; one shared reward for every agent.

    :param layout: the game's agent layout
    :param hidden: hidden layer sizes
    :param activation_fn: activation between hidden layers
    :param use_actions: ``False`` for a state-only discriminator ``D(o_1..o_N)``: it can only tell the policy's
        occupancy from the expert's by *where* the agents are, not by which actions they take there (as in
        state-only adversarial imitation, e.g. Torabi et al. 2018's GAIfO); the actions then matter only
        through the states they lead to
    :param use_next_observations: ``True`` adds every agent's next observation to the input: with
        ``use_actions=False`` the ``(s, s')`` discriminator ``D(o_1..o_N, o'_1..o'_N)`` of state-only imitation
        (GAIfO), which tells the policy from the expert by the transitions it causes; needs one-step successors
        (no subsampled demonstrations)
    """

    kind = "centralized"

    def __init__(
        self,
        layout: AgentLayout,
        hidden: Sequence[int] = (128, 128),
        activation_fn=nn.ReLU,
        use_actions: bool = True,
        use_next_observations: bool = False,
    ):
        super().__init__(layout, hidden, activation_fn)
        n = layout.n_agents
        self.use_actions = bool(use_actions)
        self.use_next_observations = bool(use_next_observations)
        index = layout.feature_index(range(n), range(n) if self.use_actions else [])
        if self.use_next_observations:
            index = np.concatenate([index, self._next_obs_index(range(n))])
        self.register_buffer("index", th.as_tensor(index), persistent=False)
        trunk, out = mlp(int(self.index.numel()), self.hidden, activation_fn)
        self.net = nn.Sequential(trunk, nn.Linear(out, 1))

    def _logits_from_rows(self, rows: th.Tensor) -> th.Tensor:
        return self.net(rows[:, self.index])

    def logits(self, samples: JointSamples) -> th.Tensor:
        return self._logits_from_rows(self.rows(samples))

    def slot_logits(self, samples: JointSamples) -> th.Tensor:
        return self.logits(samples).repeat(1, self.layout.n_agents).reshape(-1)


class DecentralizedDiscriminator(MultiAgentDiscriminator):
    """One network per agent (or per sharing group, with a one-hot agent indicator) on its own (o_i, a_i).

    :param layout: the game's agent layout
    :param hidden: hidden layer sizes
    :param activation_fn: activation between hidden layers
    :param sharing: ``"none"`` (one network per agent, the paper) or any policy-sharing mode of
        :meth:`AgentLayout.groups_for` (``"task"``, ``"role"``, ...)
    :param use_actions: ``False`` for state-only discriminators ``D_i(o_i)`` (see :class:`CentralizedDiscriminator`)
    :param use_next_observations: ``True`` adds the agent's own next observation, ``D_i(o_i, o'_i)`` with
        ``use_actions=False`` (see :class:`CentralizedDiscriminator`)
    """

    kind = "decentralized"

    def __init__(
        self,
        layout: AgentLayout,
        hidden: Sequence[int] = (128, 128),
        activation_fn=nn.ReLU,
        sharing: str | Sequence[Sequence[int]] = "none",
        use_actions: bool = True,
        use_next_observations: bool = False,
    ):
        super().__init__(layout, hidden, activation_fn)
        self.groups = layout.groups_for(sharing)
        self.use_actions = bool(use_actions)
        self.use_next_observations = bool(use_next_observations)
        self.nets = nn.ModuleList()
        for g, members in enumerate(self.groups):
            index = th.stack([th.as_tensor(self._agent_index(layout, i)) for i in members])
            self.register_buffer(f"index_{g}", index, persistent=False)
            indicator = len(members) if len(members) > 1 else 0
            trunk, out = mlp(int(index.shape[1]) + indicator, self.hidden, activation_fn)
            self.nets.append(nn.Sequential(trunk, nn.Linear(out, 1)))

    def _agent_index(self, layout: AgentLayout, i: int) -> np.ndarray:
        index = layout.feature_index([i], [i] if self.use_actions else [])
        return np.concatenate([index, self._next_obs_index([i])]) if self.use_next_observations else index

    def _logits_from_rows(self, rows: th.Tensor) -> th.Tensor:
        n_samples = rows.shape[0]
        out = th.zeros(n_samples, self.layout.n_agents, device=rows.device)
        for g, (members, net) in enumerate(zip(self.groups, self.nets)):
            x = rows[:, getattr(self, f"index_{g}")]  # (n_samples, |g|, F)
            if len(members) > 1:
                eye = th.eye(len(members), device=rows.device).expand(n_samples, -1, -1)
                x = th.cat([x, eye], dim=2)
            out[:, list(members)] = net(x).squeeze(-1)
        return out

    def logits(self, samples: JointSamples) -> th.Tensor:
        return self._logits_from_rows(self.rows(samples))

    def slot_logits(self, samples: JointSamples) -> th.Tensor:
        return self.logits(samples).reshape(-1)


class ZeroSumDiscriminator(CentralizedDiscriminator):
    """Two-sided zero-sum prior: side 1 is rewarded with the transform of ``l``, side 2 with its negation.

    Trained on expert states only: positives pair the expert's side-1 actions with the current policy's
    side-2 actions, negatives the policy's side-1 actions with the expert's side-2 actions (the paper's
    ``v(pi_E1, pi_2) >= v(pi_E1, pi_E2) >= v(pi_1, pi_E2)``).

    :param layout: the game's agent layout
    :param sides: the members of side 1 and side 2, each named by role, agent id or agent index
        (``[["adversary"], ["agent"]]``, ``[["adversary_0"], [1, 2]]``; the task's declared ``sides`` by default)
    :param hidden: hidden layer sizes
    :param activation_fn: activation between hidden layers
    """

    kind = "zero-sum"

    def __init__(
        self,
        layout: AgentLayout,
        sides: Sequence[Sequence[int]],
        hidden: Sequence[int] = (128, 128),
        activation_fn=nn.ReLU,
    ):
        # no use_actions here: the zero-sum labels are defined by whose actions are paired on expert states
        super().__init__(layout, hidden, activation_fn)
        sides = game_sides(layout, sides, needed_by="a zero-sum discriminator", how_to_pass="sides=").members
        self.sides = sides
        signs = th.ones(layout.n_agents)
        signs[sides[1]] = -1.0
        self.register_buffer("signs", signs, persistent=False)

    def slot_signs(self) -> th.Tensor:
        return self.signs

    def classification_batches(
        self, expert: JointSamples, generator: JointSamples, policy_sampler: Callable | None
    ) -> tuple[JointSamples, JointSamples]:
        if policy_sampler is None:
            raise ValueError("the zero-sum discriminator needs the policy to sample actions on expert states")
        with th.no_grad():
            policy_actions = policy_sampler(expert.obs)
        n = self.layout.n_agents
        side2 = th.zeros(n, dtype=th.bool)
        side2[self.sides[1]] = True
        side2 = side2.to(expert.obs.device).repeat(len(expert) // n)
        if expert.actions.ndim > 1:
            side2 = side2[:, None]
        positives = th.where(side2, policy_actions.to(expert.actions.dtype), expert.actions)  # E side 1, pi side 2
        negatives = th.where(side2, expert.actions, policy_actions.to(expert.actions.dtype))  # pi side 1, E side 2
        return JointSamples(expert.obs, positives), JointSamples(expert.obs, negatives)


DISCRIMINATORS = {
    "centralized": CentralizedDiscriminator,
    "decentralized": DecentralizedDiscriminator,
    "zero-sum": ZeroSumDiscriminator,
}


def make_discriminator(
    kind: str,
    layout: AgentLayout,
    sides: Sequence[Sequence[int]] | None = None,
    **kwargs,
) -> MultiAgentDiscriminator:
    """Build a discriminator by name (``"centralized"``, ``"decentralized"``, ``"zero-sum"``)."""
    if kind not in DISCRIMINATORS:
        raise ValueError(f"unknown discriminator {kind!r}; expected one of {sorted(DISCRIMINATORS)}")
    if kind == "zero-sum":
        if sides is None:  # the task's declaration, or the message that says how to pass them
            sides = game_sides(
                layout, needed_by="the zero-sum discriminator", how_to_pass='disc_kwargs={"sides": [[...], [...]]}'
            ).members
        return ZeroSumDiscriminator(layout, sides, **kwargs)
    return DISCRIMINATORS[kind](layout, **kwargs)


__all__ = [
    "DISCRIMINATORS",
    "REWARD_TRANSFORMS",
    "SYMMETRIC_TRANSFORMS",
    "CentralizedDiscriminator",
    "DecentralizedDiscriminator",
    "JointSamples",
    "MultiAgentDiscriminator",
    "ZeroSumDiscriminator",
    "make_discriminator",
    "reward_from_logits",
    "task_sides",
]
