"""Behaviour cloning with ``imitation``'s BC, one learner per policy group (the paper's first baseline)."""

from __future__ import annotations

import atexit
import functools
import shutil
import tempfile
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.vec_env import VecEnv

from sb3_magail.baselines.common import DEFAULT_NET_ARCH, MultiAgentBaseline, require_imitation

#: minibatches of BC per group that ``learn()`` runs unless told otherwise
DEFAULT_BC_BATCHES = 10000


def imitation_logger(verbose: int) -> Any:
    """imitation's logger: its training logs on stdout at ``verbose >= 1``, nothing otherwise.

    It writes no file, but imitation's logger wants a folder (and makes empty subfolders in it): all of them
    share one temporary folder per process, removed when the process exits.
    """
    logger = require_imitation("imitation.util.logger")
    return logger.configure(_log_folder(), ["stdout"] if verbose >= 1 else [])


@functools.cache
def _log_folder() -> str:
    folder = tempfile.mkdtemp(prefix="sb3-magail-imitation-")
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return folder


def group_transitions(demos, agents: Sequence[str]) -> Any:
    """The (observation, action) pairs of several agents (one policy group) as one imitation ``Transitions``."""
    from sb3_magail.data import to_imitation_transitions

    types = require_imitation("imitation.data.types")
    parts = [to_imitation_transitions(demos, a) for a in agents]
    return types.Transitions(
        obs=np.concatenate([p.obs for p in parts]),
        acts=np.concatenate([p.acts for p in parts]),
        infos=np.concatenate([p.infos for p in parts]),
        next_obs=np.concatenate([p.next_obs for p in parts]),
        dones=np.concatenate([p.dones for p in parts]),
    )


class ShuffledMinibatches:
    """An epoch of shuffled ``{"obs", "acts"}`` minibatches per iteration, drawn from a seeded generator.

    imitation accepts an iterable of transition batches as BC's demonstrations; collating arrays once per
    minibatch here replaces its default ``DataLoader``, which collates every sample's dict separately (the
    slower part of a BC step on these small networks). Incomplete last minibatches are dropped, as there.
    Fewer transitions than ``batch_size`` (a few demonstrations, or demonstrations thinned in time) make every
    minibatch all of them, as MAGAIL's own BC does (``MAGAIL.pretrain_bc``); ``batch_size`` is then that number.
    """

    def __init__(self, transitions: Any, batch_size: int, rng: np.random.Generator):
        self.obs, self.acts = np.asarray(transitions.obs), np.asarray(transitions.acts)
        if len(self.obs) < 1:
            raise ValueError("no demonstrated transitions to clone")
        self.batch_size = min(int(batch_size), len(self.obs))
        self.rng = rng

    def __iter__(self):
        order = self.rng.permutation(len(self.obs))
        for start in range(0, len(order) - self.batch_size + 1, self.batch_size):
            rows = order[start : start + self.batch_size]
            yield {"obs": self.obs[rows], "acts": self.acts[rows]}


class BC(MultiAgentBaseline):
    """Behaviour cloning of every agent: ``imitation.algorithms.bc.BC`` once per policy group, trained on the
    (observation, action) pairs of that group's agents (max likelihood of ``a_i`` given ``o_i``, the paper's BC
    baseline), then played together in a multi-agent VecEnv by :meth:`predict`.

    How it differs from :meth:`sb3_magail.MAGAIL.pretrain_bc`, which stays MAGAIL's initialization: that
    method trains MAGAIL's own MACK actors in place (``bc_batch_size`` 256 joint samples per step, Adam,
    optionally a decaying step and symmetry augmentation, no regularizer) so that adversarial training starts
    from them. This class is the stand-alone baseline: separate SB3 ``ActorCriticPolicy`` networks trained by
    imitation's BC loop, whose loss adds imitation's entropy bonus (``ent_weight``) and L2 penalty
    (``l2_weight``) to the negative log-likelihood, on minibatches of ``batch_size`` single-agent samples
    pooled over the group's agents; nothing of it is adversarial and no environment step is taken.

    :param env: a registered task id or a multi-agent VecEnv (only the game's agents and spaces are used)
    :param demonstrations: a :class:`~sb3_magail.data.Demonstrations`, a path or a bundled task name;
        ``None``: the task's bundled 200 episodes
    :param seed: seed of the networks' initialization and of the minibatch order
    :param n_batches: minibatches per group that ``learn()`` runs by default (``DEFAULT_BC_BATCHES``)
    :param batch_size: samples per minibatch; a group with fewer demonstrated transitions takes all of them in
        every minibatch (as ``MAGAIL.pretrain_bc`` does), so that a handful of demonstrations still trains
    :param learning_rate: Adam's learning rate
    :param ent_weight: imitation's entropy bonus weight
    :param l2_weight: imitation's L2 penalty weight
    :param policy_sharing: the policy groups: ``"task"`` (the task's declared sharing), ``"role"``, ``"none"``
        (one network per agent), ``"all"`` or explicit groups of agent indices (see ``AgentLayout.groups_for``)
    :param net_arch: hidden sizes of each policy's MLP (the paper's actor: 128, 128)
    :param verbose: 0 silent, 1 imitation's training logs
    :param device: torch device
    """

    _saved_keywords = (
        "seed",
        "n_batches",
        "batch_size",
        "learning_rate",
        "ent_weight",
        "l2_weight",
        "policy_sharing",
        "net_arch",
    )

    def __init__(
        self,
        env: str | VecEnv,
        demonstrations: Any = None,
        seed: int | None = None,
        n_batches: int = DEFAULT_BC_BATCHES,
        batch_size: int = 256,
        learning_rate: float = 1e-3,
        ent_weight: float = 1e-3,
        l2_weight: float = 0.0,
        policy_sharing: str | list[list[int]] = "task",
        net_arch: Sequence[int] = DEFAULT_NET_ARCH,
        verbose: int = 0,
        device: th.device | str = "auto",
    ):
        super().__init__(env, demonstrations, seed=seed, net_arch=net_arch, verbose=verbose, device=device)
        if int(n_batches) < 1 or int(batch_size) < 1:
            raise ValueError(f"n_batches and batch_size must be >= 1, got {n_batches} and {batch_size}")
        if learning_rate <= 0:
            raise ValueError(f"learning_rate must be > 0, got {learning_rate}")
        self.n_batches = int(n_batches)
        self.batch_size = int(batch_size)
        self.learning_rate = float(learning_rate)
        self.ent_weight = float(ent_weight)
        self.l2_weight = float(l2_weight)
        self.policy_sharing = policy_sharing if isinstance(policy_sharing, str) else [list(g) for g in policy_sharing]
        self.groups = self.agent_layout.groups_for(policy_sharing)

    def learn(self, n_batches: int | None = None, progress_bar: bool = False) -> BC:
        """Train every group's policy by behaviour cloning, from a fresh initialization.

        :param n_batches: minibatches per group (default: the constructor's ``n_batches``, 10000)
        :param progress_bar: show imitation's progress bar
        :return: this model
        """
        bc_module = require_imitation("imitation.algorithms.bc")
        n_batches = self.n_batches if n_batches is None else int(n_batches)
        if n_batches < 1:
            raise ValueError(f"n_batches must be >= 1, got {n_batches}")
        demos = self._resolve_demonstrations()
        layout = self.agent_layout
        self._seed_torch()
        self._build_policies()
        rng = np.random.default_rng(self.seed)
        self.final_loss: list[float] = []
        for g, members in enumerate(self.groups):
            obs_space, act_space = self._group_spaces(g)
            data = group_transitions(demos, [layout.agent_ids[i] for i in members])
            batches = ShuffledMinibatches(data, self.batch_size, rng)
            trainer = bc_module.BC(
                observation_space=obs_space,
                action_space=act_space,
                rng=rng,
                policy=self.policies[g],
                demonstrations=batches,
                batch_size=batches.batch_size,
                optimizer_kwargs={"lr": self.learning_rate},
                ent_weight=self.ent_weight,
                l2_weight=self.l2_weight,
                device=self.device,
                custom_logger=imitation_logger(self.verbose),
            )
            with warnings.catch_warnings():
                # imitation 1.0.1 logs its loss terms with float() of tensors that require grad; torch warns on each
                warnings.filterwarnings("ignore", message="Converting a tensor with requires_grad=True to a scalar")
                trainer.train(n_batches=n_batches, progress_bar=progress_bar, log_interval=max(1, n_batches // 10))
            self.policies[g] = trainer.policy
            self.final_loss.append(self._nll(g, demos, members))
        self.trained = True
        return self

    def _nll(self, g: int, demos, members: Sequence[int]) -> float:
        """Mean negative log-likelihood of the group's demonstrated actions under its trained policy."""
        data = group_transitions(demos, [self.agent_layout.agent_ids[i] for i in members])
        policy = self.policies[g]
        with th.no_grad():
            obs = th.as_tensor(np.array(data.obs), device=self.device)
            acts = th.as_tensor(np.array(data.acts), device=self.device)
            _, log_prob, _ = policy.evaluate_actions(obs, acts)
        return float(-log_prob.mean())


__all__ = ["BC", "DEFAULT_BC_BATCHES"]
