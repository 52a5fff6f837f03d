"""MACK's policy: decentralized actors and centralized critics ``V_i(s, a_-i)``, one pair per policy group.

Paper, section 4.3 ("MACK"): each agent's actor sees only its own observation; each agent's baseline is
centralized and sees all agents' observations and the *other* agents' actions (centralized training,
decentralized execution). Agents of one policy group (e.g. the three navigation agents) share one actor and
one critic. So that a shared critic knows whose value it estimates, agent ``i``'s critic input is ordered
agent-centrically: ``[o_i, o_j for j in others(i), actions_j for j in others(i)]``, where ``others(i)`` lists
the other agents by policy group (in the order of the groups), and within a group by offset ``(j - i) mod n``
from agent ``i``. So every member of a shared group sees the same roles in the same column blocks, also when
roles interleave (A, B, A): member 0 sees ``[A, B]`` = agents ``[2, 1]``, member 2 sees agents ``[0, 1]``. Discrete
actions enter as one-hot vectors of each agent's own size; Box actions as the env applies them, clipped to
each agent's bounds (:meth:`MACKPolicy.applied_actions`).

The authors' release (``sandbox/mack``, ``irl/mack/gail.py`` of ermongroup/multiagent-gail) feeds every
critic all observations in agent order plus the actions of all agents but ``k``, where ``k`` is the *first*
member of the shared group, for every member of that group: its shared critics cannot tell the members
apart. The agent-centric order above is this package's choice.

The policy works on the flat VecEnv batch (``n_games * n_agents`` padded slots, game-major) so that
``predict``, SB3's ``evaluate_policy`` and :func:`sb3_magail.evaluation.evaluate` work unchanged; the
:class:`~sb3_magail.envs.AgentLayout` says which slot is which agent.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import CategoricalDistribution, DiagGaussianDistribution, Distribution
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import Schedule
from torch import nn
from torch.distributions import Categorical

from sb3_magail.common.joint import applied_actions, joint_rows
from sb3_magail.common.kfac import KFAC
from sb3_magail.envs.layout import AgentLayout

_HALF_LOG_2PI = 0.5 * float(np.log(2.0 * np.pi))


def mlp(in_dim: int, hidden: Sequence[int], activation_fn: type[nn.Module]) -> tuple[nn.Sequential, int]:
    """A plain MLP trunk; returns it and its output size."""
    layers: list[nn.Module] = []
    last = in_dim
    for width in hidden:
        layers += [nn.Linear(last, width), activation_fn()]
        last = width
    return nn.Sequential(*layers), last


def policy_kl(old: th.distributions.Distribution, new: th.distributions.Distribution) -> th.Tensor:
    """Per-sample KL(old || new) of two action distributions of the same kind.

    Categorical distributions are compared through their log-probabilities, ``sum p_old (log p_old - log p_new)``:
    torch's ``kl_divergence`` returns ``inf`` wherever a new probability underflows to 0 in float32 while the old one
    is still above it (a near-deterministic policy, e.g. BC from a few demonstrations), which would make every step
    look infinitely large. Diagonal Gaussians are summed over action dimensions.
    """
    if isinstance(old, th.distributions.Categorical):
        return (old.probs * (old.logits - new.logits)).sum(-1)
    kl = th.distributions.kl_divergence(old, new)
    return kl.sum(-1) if kl.ndim > 1 else kl


class GroupNetworks(nn.Module):
    """Actor and centralized critic of one policy group.

    :param obs_dim: the group's own observation size
    :param action_space: the group's own action space
    :param critic_in_dim: size of the agent-centric joint critic input
    :param pi_arch: actor hidden sizes
    :param vf_arch: critic hidden sizes
    :param activation_fn: activation between hidden layers
    :param log_std_init: initial log standard deviation (Box actions)
    """

    def __init__(
        self,
        obs_dim: int,
        action_space: spaces.Space,
        critic_in_dim: int,
        pi_arch: Sequence[int],
        vf_arch: Sequence[int],
        activation_fn: type[nn.Module],
        log_std_init: float,
    ):
        super().__init__()
        self.actor, pi_out = mlp(obs_dim, pi_arch, activation_fn)
        self.critic, vf_out = mlp(critic_in_dim, vf_arch, activation_fn)
        self.value_head = nn.Linear(vf_out, 1)
        if isinstance(action_space, spaces.Discrete):
            self.action_dist: Distribution = CategoricalDistribution(int(action_space.n))
            self.action_head = nn.Linear(pi_out, int(action_space.n))
            self.log_std = None
        else:
            dim = int(action_space.shape[0])
            self.action_dist = DiagGaussianDistribution(dim)
            self.action_head = nn.Linear(pi_out, dim)
            self.log_std = nn.Parameter(th.full((dim,), float(log_std_init)))

    def distribution(self, obs: th.Tensor) -> Distribution:
        """Action distribution for a batch of the group's own observations (N, obs_dim)."""
        out = self.action_head(self.actor(obs))
        if self.log_std is None:
            # SB3's proba_distribution without torch's argument check of the logits, which costs about as much as
            # these small networks' forward pass; the rollout's sampler (``sample``) never checked them either, and
            # K-FAC skips non-finite gradients with a warning
            self.action_dist.distribution = Categorical(logits=out, validate_args=False)
            return self.action_dist
        return self.action_dist.proba_distribution(out, self.log_std)

    def sample(self, obs: th.Tensor, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor]:
        """Actions and their log-probabilities for a batch of the group's own observations.

        The same distribution as :meth:`distribution`, sampled without building a torch ``Distribution``
        (whose construction and argument checks cost more than the network on the rollout path): categorical
        actions by inverse-CDF sampling, Gaussian ones as ``mean + std * noise``.
        """
        out = self.action_head(self.actor(obs))
        if self.log_std is None:
            log_p = th.log_softmax(out, dim=-1)
            if deterministic:
                actions = out.argmax(dim=-1)
            else:
                cdf = log_p.exp().cumsum(dim=-1)
                u = th.rand(out.shape[0], 1, device=out.device, dtype=cdf.dtype) * cdf[:, -1:]
                actions = (cdf <= u).sum(dim=-1).clamp_max(out.shape[-1] - 1)
            return actions, log_p.gather(-1, actions[:, None]).squeeze(-1)
        log_std = self.log_std.expand_as(out)
        if deterministic:
            return out, (-log_std - _HALF_LOG_2PI).sum(-1)
        noise = th.randn_like(out)
        return out + log_std.exp() * noise, (-0.5 * noise * noise - log_std - _HALF_LOG_2PI).sum(-1)

    def value(self, critic_in: th.Tensor) -> th.Tensor:
        return self.value_head(self.critic(critic_in)).squeeze(-1)

    def actor_parameters(self) -> list[nn.Parameter]:
        """The actor's parameters (trunk, action head and, for Box actions, ``log_std``)."""
        params = [*self.actor.parameters(), *self.action_head.parameters()]
        return params if self.log_std is None else [*params, self.log_std]

    def critic_parameters(self) -> list[nn.Parameter]:
        """The centralized critic's parameters (trunk and value head)."""
        return [*self.critic.parameters(), *self.value_head.parameters()]


class GroupOptimizers:
    """One K-FAC optimizer per policy group, saved and loaded as one object (``policy.optimizer``).

    ``param_groups`` concatenates the groups' param groups so SB3's ``update_learning_rate`` sets them all.
    """

    def __init__(self, optimizers: Sequence[KFAC]):
        self.optimizers = list(optimizers)

    @property
    def param_groups(self) -> list[dict[str, Any]]:
        return [g for opt in self.optimizers for g in opt.param_groups]

    def zero_grad(self, set_to_none: bool = True) -> None:
        for opt in self.optimizers:
            opt.zero_grad(set_to_none=set_to_none)

    def state_dict(self) -> dict[str, Any]:
        return {"groups": [opt.state_dict() for opt in self.optimizers]}

    def load_state_dict(self, state_dict: dict[str, Any], strict: bool = True) -> None:
        groups = state_dict.get("groups") if isinstance(state_dict, dict) else None
        if groups is None or len(groups) != len(self.optimizers):
            found = "no" if groups is None else len(groups)
            raise ValueError(f"optimizer state holds {found} policy groups, this policy has {len(self.optimizers)}")
        for opt, sd in zip(self.optimizers, groups):
            opt.load_state_dict(sd)


class MACKPolicy(BasePolicy):
    """Actors and centralized critics for every policy group of a multi-agent VecEnv.

    :param observation_space: the VecEnv's padded observation space
    :param action_space: the VecEnv's padded action space
    :param lr_schedule: learning-rate schedule (the K-FAC optimizers start at ``lr_schedule(1)``)
    :param agent_layout: the VecEnv's agent layout (set by :class:`~sb3_magail.mack.MACK`)
    :param policy_sharing: ``"task"`` (the task's declaration, default), ``"role"``, ``"all"``, ``"none"`` or
        explicit groups of agent indices
    :param net_arch: ``dict(pi=[...], vf=[...])``; default the authors' ``pi=[128, 128]``, ``vf=[256, 256]``
    :param activation_fn: activation function (default ReLU, as the authors)
    :param ortho_init: orthogonal initialization (gains sqrt(2) hidden, 0.01 actor head, 1 value head)
    :param log_std_init: initial log std of Gaussian actors
    :param kfac_kwargs: keywords for :class:`~sb3_magail.common.kfac.KFAC` (``momentum``, ``kl_clip``, ...)
    :param critic_kl_clip: ``"joint"``: one KL clip (``kfac_kwargs["kl_clip"]``) over actor and critic together, as
        the authors and Baselines' discrete ACKTR; a float or ``None``: the critic is a separate KL block with this
        bound (``None``: unclipped), and the actor keeps ``kl_clip`` for itself
    :param normalize_images: unused (flat observations only); kept for SB3's signature
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        agent_layout: AgentLayout | None = None,
        policy_sharing: str | Sequence[Sequence[int]] = "task",
        net_arch: dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        ortho_init: bool = True,
        log_std_init: float = 0.0,
        kfac_kwargs: dict[str, Any] | None = None,
        critic_kl_clip: float | str | None = "joint",
        normalize_images: bool = False,
    ):
        if agent_layout is None:
            raise ValueError("MACKPolicy needs the VecEnv's agent_layout (build the model with MACK(...))")
        super().__init__(observation_space, action_space, normalize_images=False)
        self.agent_layout = agent_layout
        self.policy_sharing = policy_sharing
        self.groups = agent_layout.groups_for(policy_sharing)
        net_arch = dict(net_arch or {})
        unknown = set(net_arch) - {"pi", "vf"}
        if unknown:
            raise ValueError(f"net_arch takes keys 'pi' and 'vf', got {sorted(unknown)}")
        self.net_arch = {"pi": list(net_arch.get("pi", [128, 128])), "vf": list(net_arch.get("vf", [256, 256]))}
        self.activation_fn = activation_fn
        self.ortho_init = ortho_init
        self.log_std_init = log_std_init
        self.kfac_kwargs = dict(kfac_kwargs or {})
        if isinstance(critic_kl_clip, str) and critic_kl_clip != "joint":
            raise ValueError(f"critic_kl_clip must be 'joint', a positive float or None, got {critic_kl_clip!r}")
        if isinstance(critic_kl_clip, (int, float)) and not critic_kl_clip > 0:
            raise ValueError(f"critic_kl_clip must be 'joint', a positive float or None, got {critic_kl_clip!r}")
        self.critic_kl_clip = critic_kl_clip

        layout = agent_layout
        self._n_agents = layout.n_agents
        self._obs_pad = int(layout.observation_space.shape[0])
        self._discrete = layout.discrete
        self._act_pad = layout.action_feature_size
        self._build_critic_index()
        self.group_nets = nn.ModuleList()
        for members in self.groups:
            lead = members[0]
            self.group_nets.append(
                GroupNetworks(
                    layout.obs_dims[lead],
                    layout.action_spaces[lead],
                    int(self._critic_index[lead].numel()),
                    self.net_arch["pi"],
                    self.net_arch["vf"],
                    activation_fn,
                    log_std_init,
                )
            )
        if ortho_init:
            self._orthogonal_init()
        lr = lr_schedule(1.0)
        self.optimizer = GroupOptimizers([self._make_optimizer(nets, lr) for nets in self.group_nets])

    # ---------------------------------------------------------------------------------------------------
    # construction helpers
    def other_agents(self, agent: int) -> list[int]:
        """The other agents in the order agent ``agent``'s critic sees them: by policy group (in group order),
        then by offset ``(j - agent) mod n_agents`` within a group."""
        n = self._n_agents
        return [j for members in self.groups for j in sorted(members, key=lambda j: (j - agent) % n) if j != agent]

    def _build_critic_index(self) -> None:
        """Agent ``i``'s critic input ``[o_i, o_others(i), a_others(i)]`` as columns of the game's joint row (see
        :meth:`AgentLayout.feature_index`)."""
        layout = self.agent_layout
        n = self._n_agents
        self._critic_index = [
            th.as_tensor(layout.feature_index([i, *self.other_agents(i)], self.other_agents(i))) for i in range(n)
        ]
        for g, members in enumerate(self.groups):
            # non-persistent: moves with .to(device), stays out of state_dict()
            self.register_buffer(
                f"_critic_index_{g}", th.stack([self._critic_index[i] for i in members]), persistent=False
            )

    def _make_optimizer(self, nets: GroupNetworks, lr: float) -> KFAC:
        if self.critic_kl_clip == "joint":
            return KFAC(nets, lr=lr, **self.kfac_kwargs)
        params = [
            {"params": nets.actor_parameters()},
            {"params": nets.critic_parameters(), "kl_clip": self.critic_kl_clip},
        ]
        return KFAC(nets, lr=lr, params=params, **self.kfac_kwargs)

    def _orthogonal_init(self) -> None:
        for nets in self.group_nets:
            for module in [*nets.actor, *nets.critic]:
                if isinstance(module, nn.Linear):
                    nn.init.orthogonal_(module.weight, gain=np.sqrt(2))
                    nn.init.zeros_(module.bias)
            nn.init.orthogonal_(nets.action_head.weight, gain=0.01)
            nn.init.zeros_(nets.action_head.bias)
            nn.init.orthogonal_(nets.value_head.weight, gain=1.0)
            nn.init.zeros_(nets.value_head.bias)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            agent_layout=self.agent_layout,
            policy_sharing=self.policy_sharing,
            net_arch=self.net_arch,
            activation_fn=self.activation_fn,
            ortho_init=self.ortho_init,
            log_std_init=self.log_std_init,
            kfac_kwargs=self.kfac_kwargs,
            critic_kl_clip=self.critic_kl_clip,
            lr_schedule=self._dummy_schedule,
        )
        return data

    @staticmethod
    def _dummy_schedule(_: float) -> float:
        return 0.0

    # ---------------------------------------------------------------------------------------------------
    # shapes
    def _n_games(self, obs: th.Tensor) -> int:
        if obs.ndim != 2 or obs.shape[0] % self._n_agents or obs.shape[1] != self._obs_pad:
            raise ValueError(
                f"MACK expects the flat VecEnv batch of shape (n_games * {self._n_agents}, {self._obs_pad}) with "
                f"slots game-major ({', '.join(self.agent_layout.agent_ids)}); got {tuple(obs.shape)}. predict() "
                "takes whole games: for one game's {agent: observation} dict use sb3_magail.evaluation.predict_game"
            )
        return obs.shape[0] // self._n_agents

    def group_observations(self, obs: th.Tensor, group: int) -> th.Tensor:
        """Flat padded obs (n_games * n_agents, D) -> the group's own observations ``(n_games * |g|, d_g)``."""
        n_games = self._n_games(obs)
        members = list(self.groups[group])
        d = self.agent_layout.obs_dims[members[0]]
        return obs.view(n_games, self._n_agents, -1)[:, members, :d].reshape(-1, d)

    def critic_inputs(self, obs: th.Tensor, actions: th.Tensor, group: int) -> th.Tensor:
        """Agent-centric critic inputs of a group's members: ``(n_games * |g|, F)``, rows game-major."""
        n_games = self._n_games(obs)
        index = getattr(self, f"_critic_index_{group}")  # (|g|, F)
        return joint_rows(obs, actions, self.agent_layout)[:, index].reshape(n_games * len(self.groups[group]), -1)

    def _scatter(self, per_group: list[th.Tensor], n_games: int, trailing: tuple[int, ...], dtype) -> th.Tensor:
        """Per-group tensors (n_games * |g|, *trailing) -> slot order (n_games * n_agents, *trailing)."""
        out = th.zeros((n_games, self._n_agents, *trailing), dtype=dtype, device=per_group[0].device)
        for members, values in zip(self.groups, per_group):
            out[:, list(members)] = values.view(n_games, len(members), *trailing).to(dtype)
        return out.view(n_games * self._n_agents, *trailing)

    def _pad_actions(self, actions: th.Tensor) -> th.Tensor:
        if self._discrete:
            return actions
        padded = th.zeros((actions.shape[0], self._act_pad), dtype=th.float32, device=actions.device)
        padded[:, : actions.shape[1]] = actions
        return padded

    def _group_actions(self, actions: th.Tensor, n_games: int, group: int) -> th.Tensor:
        """Padded slot actions -> the group's own actions ``(n_games * |g|,)`` or ``(n_games * |g|, k_g)``."""
        members = list(self.groups[group])
        if self._discrete:
            return actions.long().view(n_games, self._n_agents)[:, members].reshape(-1)
        k = self.agent_layout.action_dims[members[0]]
        return actions.view(n_games, self._n_agents, -1)[:, members, :k].reshape(-1, k)

    def _action_trailing(self) -> tuple[int, ...]:
        return () if self._discrete else (self._act_pad,)

    # ---------------------------------------------------------------------------------------------------
    # SB3 interface
    def distributions(self, obs: th.Tensor) -> list[Distribution]:
        return [nets.distribution(self.group_observations(obs, g)) for g, nets in enumerate(self.group_nets)]

    def sample_actions(self, obs: th.Tensor, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor]:
        """Actions (padded, slot order) and their log-probabilities."""
        n_games = self._n_games(obs)
        acts, logps = [], []
        for g, nets in enumerate(self.group_nets):
            a, logp = nets.sample(self.group_observations(obs, g), deterministic)
            logps.append(logp)
            acts.append(self._pad_actions(a))
        dtype = th.long if self._discrete else th.float32
        return (
            self._scatter(acts, n_games, self._action_trailing(), dtype),
            self._scatter(logps, n_games, (), th.float32),
        )

    def applied_actions(self, actions: th.Tensor) -> th.Tensor:
        """Padded slot actions -> the actions the env applies (:meth:`AgentLayout.applied_actions`: Box actions
        clipped to each agent's bounds). Critics see these."""
        return applied_actions(actions, self.agent_layout)

    def values(self, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """``V_i(o_all, a_others(i))`` for every slot given all slots' same-step *applied* actions
        (:meth:`applied_actions`): ``(n_slots,)``."""
        n_games = self._n_games(obs)
        per_group = [nets.value(self.critic_inputs(obs, actions, g)) for g, nets in enumerate(self.group_nets)]
        return self._scatter(per_group, n_games, (), th.float32)

    def forward(self, obs: th.Tensor, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Sample every slot's action, then each agent's centralized value given the others' sampled actions (as
        the env applies them)."""
        actions, log_prob = self.sample_actions(obs, deterministic)
        return actions, self.values(obs, self.applied_actions(actions)).unsqueeze(-1), log_prob

    def predict_values(self, obs: th.Tensor) -> th.Tensor:
        """``V_i(s, a_-i)`` with the other agents' actions sampled from their current policies, as the env would
        apply them: ``(n_slots, 1)``."""
        actions, _ = self.sample_actions(obs)
        return self.values(obs, self.applied_actions(actions)).unsqueeze(-1)

    def evaluate_actions(self, obs: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Values (given the applied actions), log-probabilities and entropies (slot order) of the given joint
        sampled actions."""
        n_games = self._n_games(obs)
        logps, ents = [], []
        for g, dist in enumerate(self.distributions(obs)):
            a = self._group_actions(actions, n_games, g)
            logps.append(dist.log_prob(a))
            ents.append(dist.entropy())
        values = self.values(obs, self.applied_actions(actions))
        return (
            values.unsqueeze(-1),
            self._scatter(logps, n_games, (), th.float32),
            self._scatter(ents, n_games, (), th.float32),
        )

    def _predict(self, observation: th.Tensor, deterministic: bool = False) -> th.Tensor:
        return self.sample_actions(observation, deterministic)[0]

    def group_networks(self, agent: str | int) -> GroupNetworks:
        """The networks acting for one agent."""
        i = self.agent_layout.agent_index(agent)
        return self.group_nets[next(g for g, members in enumerate(self.groups) if i in members)]


MlpPolicy = MACKPolicy
