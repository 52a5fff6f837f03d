"""MAGAIL: multi-agent generative adversarial imitation learning (Song et al. 2018) on MACK.

Each iteration (paper, Algorithm 1): roll out the current policies in the environment wrapped by
:class:`~sb3_magail.magail.reward_wrapper.DiscriminatorRewardWrapper`; update the discriminator(s) on the
rollout's joint samples against expert samples; relabel the rollout's rewards with the updated
discriminator (adding back the time-limit bootstrap) and recompute returns; take one MACK (K-FAC) step.
Actors are first pretrained by behaviour cloning on the demonstrations (the paper, following InfoGAIL).
"""

from __future__ import annotations

import os
import warnings
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import safe_mean
from stable_baselines3.common.vec_env import VecEnv

from sb3_magail.common.config import task_config
from sb3_magail.common.kfac import KFAC
from sb3_magail.data.bundled import DEFAULT_DEMO_EPISODES
from sb3_magail.mack.mack import MACK
from sb3_magail.mack.policies import MACKPolicy, policy_kl
from sb3_magail.magail.adversary import DiscriminatorTraining
from sb3_magail.magail.bc import BehaviourCloning
from sb3_magail.magail.discriminators import (
    REWARD_TRANSFORMS,
    SYMMETRIC_TRANSFORMS,
    JointSamples,
    MultiAgentDiscriminator,
    make_discriminator,
    reward_from_logits,
)
from sb3_magail.magail.persistence import add_demonstrations, read_demonstrations
from sb3_magail.magail.reward_wrapper import DiscriminatorRewardWrapper, refuse_normalization
from sb3_magail.magail.symmetries import task_symmetries

SelfMAGAIL = TypeVar("SelfMAGAIL", bound="MAGAIL")

#: MAGAIL's K-FAC KL clip unless ``kfac_kwargs`` sets one (MACK's, the authors', is 0.001)
DEFAULT_KL_CLIP = 0.01

#: the generator's class defaults until 2026-12-25 (20 games x 10 steps per update in the zoo entries of that time):
#: ``MAGAIL(..., **DEFAULTS_BEFORE_2026_12_25)`` reruns a page generated before then with the class defaults. On
#: the environment's own reward and 20 games that generator loses ground from a good BC start (docs/generator.md)
DEFAULTS_BEFORE_2026_12_25: dict[str, Any] = {
    "n_steps": 10,
    "gae_lambda": 1.0,
    "critic_kl_clip": "joint",
    "vf_warmup_updates": 100,
    "critic_updates": 1,
    "gradient_penalty": 0.0,
}


class MAGAIL(BehaviourCloning, DiscriminatorTraining, MACK):
    """Multi-agent GAIL with a MACK generator.

    Paper: https://arxiv.org/abs/1807.09936

    The generator defaults are the particle tasks' measured generator (``docs/generator.md``): 50 steps per game
    between updates, GAE lambda 0.9, constant K-FAC lr 0.25 with every step bounded at KL 0.01 (K-FAC's clip and
    the measured ``max_policy_kl``), the critics in a KL block of their own (0.1) with five K-FAC steps per
    rollout, the critics fitted alone for the first 30 updates after BC; the bounded ``logd`` reward, 5
    discriminator steps at 1e-3 per iteration and a gradient penalty of 1. They were measured at 512 games x 50
    steps = 25600 joint samples per update, where they hold a good BC start on the environment's own reward and
    the earlier defaults on 20 games lose it; give the VecEnv as many games as the simulator allows (the batched
    particle backend runs hundreds). The defaults before 2026-12-25: :data:`DEFAULTS_BEFORE_2026_12_25`. Why, and the
    measurements behind each parameter's default: ``docs/generator.md``, ``docs/magail.md`` ("Conventions").

    :param policy: ``"MlpPolicy"`` or a MACK policy class
    :param env: a multi-agent VecEnv or a registered task id. A task id builds the task's games from its
        ``zoo_configs/magail.yml`` entry (number of games, backend), and that entry's other keys are the task's
        tuned MAGAIL keywords: each one the caller does not pass is taken from there (recorded in
        ``task_keywords``), and ``learn()`` without ``total_timesteps`` runs the entry's ``n_timesteps``. A VecEnv
        (even one of a registered task) gets the class defaults below, and ``learn()`` needs ``total_timesteps``.
        ``VecNormalize`` is refused: the demonstrations are raw observations. ``MACK(policy, "<task id>")`` does the
        same with ``zoo_configs/mack.yml``
    :param demonstrations: a :class:`~sb3_magail.data.Demonstrations`, a path to a saved set, or a bundled
        task name; ``None`` uses the task's bundled set (first ``DEFAULT_DEMO_EPISODES`` episodes) for a
        registered task and raises at ``learn()`` otherwise. An observation-only set (``demos.without_actions()``)
        needs a state-only discriminator (``disc_kwargs``) and ``bc_pretrain_steps=0``: ``learn()`` says so otherwise
    :param discriminator: ``"centralized"``, ``"decentralized"`` or ``"zero-sum"``
    :param reward: reward transform of the logits (:func:`~sb3_magail.magail.discriminators.reward_from_logits`):
        ``"logd"`` (log D), ``"gail"`` (-log(1-D)), ``"2d-1"`` (2D - 1) or ``"logit"`` (the raw logit). ``None``
        (default): ``"logd"``, bounded above by 0, for the centralized and decentralized discriminators; ``"2d-1"``
        for zero-sum, so that both sides' rewards lie in (-1, 1) (a warning says so for ``logd`` and ``gail``;
        why: ``docs/magail.md``, "Conventions"). ``"env"``: the oracle. The generator is trained on the
        environment's own reward (``info["original_env_rew"]``) along exactly the same path (BC start, critic
        warm-up, batches, K-FAC, KL bound); the discriminator is still trained (with the default transform) and
        ``train/reward_env_corr`` logs how its reward correlates with the environment's. An oracle that does not
        improve on its start says the generator fails; one that does, while the imitation run does not, says the
        learned reward fails
    :param n_disc_updates: discriminator minibatch steps per iteration
    :param disc_batch_size: joint samples per side (expert / generator) in a discriminator minibatch
    :param disc_learning_rate: discriminator learning rate
    :param disc_optimizer: ``"adam"`` or ``"kfac"``
    :param disc_kwargs: discriminator keywords (``hidden=[128, 128]``, ``use_actions=False`` for a state-only
        centralized or decentralized discriminator, with ``use_next_observations=True`` for ``(s, s')``, ``sharing``
        for decentralized, ``sides`` for zero-sum: two lists of roles, agent ids or agent indices such as
        ``[["adversary"], ["agent"]]``, by default the task's declaration)
    :param gen_buffer_freshness: fraction of generator samples drawn from the current rollout; the rest come
        from a FIFO of earlier rollouts (the authors' code: 0.1; default 1.0 = current rollout only)
    :param gen_buffer_size: capacity of that FIFO in joint samples (default: 10 rollouts)
    :param label_smoothing: discriminator label smoothing (targets ``1 - eps`` / ``eps``)
    :param gradient_penalty: coefficient of a zero-centred penalty on the discriminator's input gradient at
        interpolates of expert and generator samples (0 disables; without the default 1 the learned reward turned
        against the game's on coop-nav at 200 demonstrations: ``docs/generator.md``)
    :param bc_pretrain_steps: behaviour-cloning (Adam) steps before adversarial training (0 disables; the
        authors used 500, shorter BC is underfit: ``docs/magail.md``, "Conventions")
    :param augment: ``"symmetries"`` applies a random element of the task's symmetry group to every joint sample
        of every BC and discriminator minibatch (expert and generator samples alike; see
        :mod:`sb3_magail.magail.symmetries`, coop-nav only); ``None`` (default, the paper) trains on the samples
        as they are. The augmented data wants a longer BC (``docs/magail.md``, "Conventions")
    :param bc_coef: weight of a behaviour-cloning term (the NLL of a ``bc_batch_size`` expert minibatch, after
        augmentation) added to every actor's loss in each MACK step after the critic warm-up; keeps the actors
        near the demonstrations while the adversarial reward corrects where BC's errors compound (0 disables,
        the paper)
    :param bc_batch_size: BC minibatch size (joint samples)
    :param bc_learning_rate: BC (Adam) learning rate
    :param bc_lr_decay: ``"constant"`` (default) or ``"linear"``: the BC learning rate falls linearly to 0 over
        the ``pretrain_bc()`` steps (it halves the mean step, which suits a wider actor: ``docs/magail.md``)
    :param learning_rate: MACK's K-FAC learning rate (see :class:`~sb3_magail.mack.MACK`)
    :param n_steps: steps per game between updates
    :param gamma: discount factor (the authors: 0.99 for MAGAIL)
    :param gae_lambda: GAE lambda (1.0: n-step returns)
    :param ent_coef: entropy coefficient
    :param vf_coef: value-loss coefficient
    :param max_grad_norm: gradient-norm clipping inside K-FAC
    :param kfac_kwargs: further K-FAC keywords; ``kl_clip`` defaults to ``DEFAULT_KL_CLIP`` (0.01) unless set
    :param critic_kl_clip: the critics' own KL bound, or ``"joint"`` (see MACK). The critics' own block frees the
        actors' step from the critics' share of a shared (``"joint"``) budget (``docs/generator.md``)
    :param policy_sharing: policy-sharing mode (see MACK)
    :param lr_decay: ``"linear"`` or ``"constant"``
    :param vf_warmup_updates: first updates that train only the critics (see MACK)
    :param critic_updates: K-FAC steps of the critics per rollout (see MACK; 1: the joint step only)
    :param critic_refit_batch_size: agent samples per group each critic refit fits, drawn anew per refit (see
        MACK; ``None``: the whole rollout)
    :param vf_fisher_coef: weight of the value head's sampled Fisher (see MACK)
    :param fisher_batch_size: agent samples of K-FAC's sampled-Fisher pass (see MACK)
    :param normalize_advantage: normalize advantages per group (see MACK)
    :param max_policy_kl: bound on each policy group's *measured* mean KL(pi_old || pi_new) over the rollout's
        observations in one update; a step that exceeds it is shrunk by halving (a backtracking line search, as in
        TRPO), momentum buffers included (``None`` disables). K-FAC bounds a quadratic KL estimate, which fails on
        the near-deterministic actors BC produces (``docs/magail.md``, "A BC start that collapsed")
    :param relabel_rewards: ``True`` (the paper's Algorithm 1): the generator's step uses the rewards of the
        discriminator just updated on this rollout; ``False``: the rewards the wrapper paid during the rollout, from
        the discriminator before the update (the authors' release and imitation's ``AdversarialTrainer``)
    :param stats_window_size: episodes averaged in ``rollout/`` logs
    :param tensorboard_log: tensorboard log folder
    :param policy_kwargs: extra policy arguments
    :param verbose: verbosity
    :param seed: random seed
    :param device: torch device
    :param _init_setup_model: build the networks at construction
    """

    policy_aliases: ClassVar[dict[str, type[MACKPolicy]]] = {"MlpPolicy": MACKPolicy}  # type: ignore[assignment]
    checkpoint_kind: ClassVar[str] = "MAGAIL"
    discriminator: MultiAgentDiscriminator

    @task_config("magail")
    def __init__(
        self,
        policy: str | type[MACKPolicy] = "MlpPolicy",
        env: GymEnv | str | None = None,
        demonstrations: Any = None,
        discriminator: str = "centralized",
        reward: str | None = None,
        n_disc_updates: int = 5,
        disc_batch_size: int = 1000,
        disc_learning_rate: float = 1e-3,
        disc_optimizer: str = "adam",
        disc_kwargs: dict[str, Any] | None = None,
        gen_buffer_freshness: float = 1.0,
        gen_buffer_size: int | None = None,
        label_smoothing: float = 0.0,
        gradient_penalty: float = 1.0,
        bc_pretrain_steps: int = 10000,
        augment: str | None = None,
        bc_coef: float = 0.0,
        bc_batch_size: int = 256,
        bc_learning_rate: float = 1e-3,
        bc_lr_decay: str = "constant",
        learning_rate: float | Schedule = 0.25,
        n_steps: int = 50,
        gamma: float = 0.99,
        gae_lambda: float = 0.9,
        ent_coef: float = 0.0,
        vf_coef: float = 0.5,
        max_grad_norm: float = 0.5,
        kfac_kwargs: dict[str, Any] | None = None,
        critic_kl_clip: float | str | None = 0.1,
        policy_sharing: str | list[list[int]] = "task",
        lr_decay: str = "constant",
        vf_warmup_updates: int = 30,
        critic_updates: int = 5,
        critic_refit_batch_size: int | None = None,
        vf_fisher_coef: float = 1.0,
        fisher_batch_size: int | None = 1024,
        normalize_advantage: bool = False,
        max_policy_kl: float | None = DEFAULT_KL_CLIP,
        relabel_rewards: bool = True,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ):
        if discriminator not in ("centralized", "decentralized", "zero-sum"):
            raise ValueError(
                f"unknown discriminator {discriminator!r}; expected 'centralized', 'decentralized' or 'zero-sum'"
            )
        #: "discriminator" (imitation) or "env": the oracle, the same generator on the environment's own reward
        self.reward_source = "env" if reward == "env" else "discriminator"
        if reward is None or reward == "env":
            reward = "2d-1" if discriminator == "zero-sum" else "logd"
        if reward == "airl":
            reward_from_logits(th.zeros(1), reward)  # raises: 'airl' was renamed 'logit'
        if reward not in REWARD_TRANSFORMS:
            raise ValueError(
                f"unknown reward transform {reward!r}; expected one of {REWARD_TRANSFORMS}, or 'env' (the "
                "environment's own reward: the oracle that tells a failing reward from a failing generator)"
            )
        if discriminator == "zero-sum" and reward not in SYMMETRIC_TRANSFORMS:
            warnings.warn(
                f"reward={reward!r} with the zero-sum discriminator: side 2 is rewarded -{reward}(l), which is not "
                f"{reward}(-l), so the two sides' rewards are bounded differently (one side unbounded); "
                f"use one of {SYMMETRIC_TRANSFORMS} (the zero-sum default is '2d-1')",
                UserWarning,
                stacklevel=3,
            )
        if disc_optimizer not in ("adam", "kfac"):
            raise ValueError(f"disc_optimizer must be 'adam' or 'kfac', got {disc_optimizer!r}")
        if not 0.0 < gen_buffer_freshness <= 1.0:
            raise ValueError(f"gen_buffer_freshness must be in (0, 1], got {gen_buffer_freshness}")
        if bc_lr_decay not in ("linear", "constant"):
            raise ValueError(f"bc_lr_decay must be 'linear' or 'constant', got {bc_lr_decay!r}")
        if bc_coef < 0:
            raise ValueError(f"bc_coef must be >= 0, got {bc_coef}")
        if n_disc_updates < 0 or disc_batch_size < 1 or bc_pretrain_steps < 0:
            raise ValueError("n_disc_updates and bc_pretrain_steps must be >= 0 and disc_batch_size >= 1")
        if augment not in (None, "symmetries"):
            raise ValueError(f"augment must be None or 'symmetries', got {augment!r}")
        if max_policy_kl is not None and not max_policy_kl > 0:
            raise ValueError(f"max_policy_kl must be > 0 or None, got {max_policy_kl}")
        self.demonstrations = demonstrations
        self.discriminator_kind = discriminator
        self.reward_transform = reward
        self.n_disc_updates = n_disc_updates
        self.disc_batch_size = disc_batch_size
        self.disc_learning_rate = disc_learning_rate
        self.disc_optimizer_name = disc_optimizer
        self.disc_kwargs = dict(disc_kwargs or {})
        self.gen_buffer_freshness = gen_buffer_freshness
        self.gen_buffer_size = gen_buffer_size
        self.label_smoothing = label_smoothing
        self.gradient_penalty = gradient_penalty
        self.bc_pretrain_steps = bc_pretrain_steps
        self.augment = augment
        self.bc_coef = bc_coef
        self.bc_batch_size = bc_batch_size
        self.bc_learning_rate = bc_learning_rate
        self.bc_lr_decay = bc_lr_decay
        self.max_policy_kl = max_policy_kl
        self.relabel_rewards = relabel_rewards
        self.bc_done = False
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            n_steps=n_steps,
            gamma=gamma,
            gae_lambda=gae_lambda,
            ent_coef=ent_coef,
            vf_coef=vf_coef,
            max_grad_norm=max_grad_norm,
            kfac_kwargs={"kl_clip": DEFAULT_KL_CLIP, **(kfac_kwargs or {})},
            critic_kl_clip=critic_kl_clip,
            policy_sharing=policy_sharing,
            lr_decay=lr_decay,
            vf_warmup_updates=vf_warmup_updates,
            critic_updates=critic_updates,
            critic_refit_batch_size=critic_refit_batch_size,
            vf_fisher_coef=vf_fisher_coef,
            fisher_batch_size=fisher_batch_size,
            normalize_advantage=normalize_advantage,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=_init_setup_model,
        )

    # -------------------------------------------------------------------------------------------------
    # set-up
    def _setup_model(self) -> None:
        super()._setup_model()
        kwargs = dict(self.disc_kwargs)  # zero-sum without "sides": the task's (sb3_magail.envs.sides)
        self.discriminator = make_discriminator(self.discriminator_kind, self.agent_layout, **kwargs).to(self.device)
        if self.disc_optimizer_name == "kfac":
            self.disc_optimizer = KFAC(self.discriminator, lr=self.disc_learning_rate, kl_clip=None)
        else:
            self.disc_optimizer = th.optim.Adam(self.discriminator.parameters(), lr=self.disc_learning_rate)
        self._augment_fn = task_symmetries(self.agent_layout) if self.augment == "symmetries" else None
        self._gen_fifo: list[JointSamples] = []
        self._expert: JointSamples | None = None
        self._disc_ep_info: list[float] = []
        if self.env is not None:
            self._wrap_reward(self.env)

    def _wrap_reward(self, env: VecEnv) -> None:
        refuse_normalization(env)
        if not isinstance(env, DiscriminatorRewardWrapper):
            env = DiscriminatorRewardWrapper(env, self._reward_fn)
        self.env = env

    def _reward_fn(self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray | None = None) -> np.ndarray:
        nxt = None if next_obs is None else th.as_tensor(next_obs, device=self.device)  # (s, s') discriminators
        samples = JointSamples(
            th.as_tensor(obs, device=self.device), th.as_tensor(actions, device=self.device), True, nxt
        )
        return self.discriminator.reward(samples, self.reward_transform).cpu().numpy()

    def set_env(self, env: GymEnv, force_reset: bool = True) -> None:
        super().set_env(env, force_reset=force_reset)
        self._wrap_reward(self.env)

    def _excluded_save_params(self) -> list[str]:
        return [
            *super()._excluded_save_params(),
            "discriminator",
            "disc_optimizer",
            "demonstrations",
            "_expert",
            "_gen_fifo",
            "_disc_ep_info",
            "_augment_fn",
            "_applied_cache",
            "_rollout_env_rewards",
        ]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, variables = super()._get_torch_save_params()
        return [*state_dicts, "discriminator", "disc_optimizer"], variables

    def save(  # type: ignore[override]
        self, path, exclude=None, include=None, include_optimizer: bool = True, include_demonstrations: bool = True
    ) -> None:
        """Save policy, discriminator and all optimizer states, and what ``learn()`` needs to go on.

        Demonstrations given as a path or a bundled name are kept as that name and resolved again at ``learn()``.
        A :class:`~sb3_magail.data.Demonstrations` object is written into the zip as ``demonstrations.npz`` (the
        format of :func:`~sb3_magail.data.save_demonstrations`, read back without pickle), so that
        ``MAGAIL.load(path, env=venv).learn(...)`` goes on with the same set; ``include_demonstrations=False``
        leaves it out (then pass ``demonstrations=`` to ``load``). Nothing is pickled.
        """
        from sb3_magail.data import Demonstrations

        demos = self.demonstrations
        self._demonstrations_source = os.fspath(demos) if isinstance(demos, (str, os.PathLike)) else None
        super().save(path, exclude=exclude, include=include, include_optimizer=include_optimizer)
        if isinstance(demos, Demonstrations) and include_demonstrations:
            add_demonstrations(path, demos)

    @classmethod
    def load(cls, path, env: GymEnv | None = None, device: th.device | str = "auto", **kwargs: Any):  # type: ignore[override]
        """SB3's ``load``; the demonstrations are, in order: ``demonstrations=`` if given, the set saved in the zip,
        or the path or bundled name the model was trained with."""
        model = super().load(path, env=env, device=device, **kwargs)
        if model.demonstrations is None:
            model.demonstrations = read_demonstrations(path) or getattr(model, "_demonstrations_source", None)
        return model

    # -------------------------------------------------------------------------------------------------
    # training
    def learn(
        self: SelfMAGAIL,
        total_timesteps: int | None = None,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "MAGAIL",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfMAGAIL:
        """Adversarial imitation for ``total_timesteps`` joint environment steps.

        ``total_timesteps=None`` follows the rule of ``env``: a model built from a task id
        (``MAGAIL(policy, "coop-comm")``) runs that task's tuned budget, the ``n_timesteps`` of its
        ``zoo_configs/magail.yml`` entry, like the entry's other keywords; a model built on a VecEnv got the class
        defaults and needs ``total_timesteps``, even for a VecEnv of a registered task. With ``verbose >= 1`` the
        chosen budget is printed.
        """
        self._check_env_for_learning()
        if total_timesteps is None:
            total_timesteps = self._default_budget()
        self._resolve_demonstrations()
        if self.bc_pretrain_steps > 0 and not self.bc_done:
            self.pretrain_bc()
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def collect_rollouts(self, env, callback, rollout_buffer, n_rollout_steps: int) -> bool:
        self._rollout_env_rewards: list[np.ndarray] = []
        return super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)

    def _update_info_buffer(self, infos: list[dict[str, Any]], dones: np.ndarray | None = None) -> None:
        super()._update_info_buffer(infos, dones)
        env_rewards = getattr(self, "_rollout_env_rewards", None)
        if env_rewards is not None:  # the environment's own reward of each slot, kept by the reward wrapper
            env_rewards.append(self.env.last_env_rewards)
        for info in infos:
            if "episode_wrapped" in info:
                self._disc_ep_info.append(info["episode_wrapped"]["r"])
        del self._disc_ep_info[: -self._stats_window_size]

    def dump_logs(self, iteration: int = 0) -> None:
        if self._disc_ep_info:
            self.logger.record("rollout/ep_rew_wrapped_mean", safe_mean(self._disc_ep_info))
        super().dump_logs(iteration)

    def _relabel_rewards(self) -> None:
        """Rewards of the rollout from the updated discriminator (or, with ``reward="env"``, the environment's own),
        plus the time-limit bootstrap; new returns. Logs the Pearson correlation of the two per-slot rewards."""
        buf = self.rollout_buffer
        learned = self.discriminator.reward(self._generator_samples(), self.reward_transform).cpu().numpy()
        env_rewards = np.stack(self._rollout_env_rewards).reshape(-1)
        if learned.std() > 0 and env_rewards.std() > 0:
            self.logger.record("train/reward_env_corr", float(np.corrcoef(learned, env_rewards)[0, 1]))
        if getattr(self, "reward_source", "discriminator") == "env":
            rewards = env_rewards
        elif getattr(self, "relabel_rewards", True):
            rewards = learned
        else:  # the rewards the wrapper paid during the rollout, before this iteration's discriminator update
            return
        buf.rewards[:] = rewards.reshape(buf.rewards.shape) + self._rollout_bootstrap
        last_values, dones = self._rollout_last
        buf.compute_returns_and_advantage(last_values=last_values, dones=dones)

    def _policy_kl(self, old: th.distributions.Distribution, nets, group_obs: th.Tensor) -> float:
        """Mean KL(old || current) of a group's action distributions over ``group_obs``."""
        return float(policy_kl(old, nets.distribution(group_obs).distribution).mean())

    @th.no_grad()
    def _limit_policy_kl(self, snapshot: list[tuple[list[th.Tensor], th.distributions.Distribution]]) -> None:
        """Shrink each group's actor step (parameters and K-FAC momentum buffers alike) by halving until its measured
        KL is at most ``max_policy_kl`` (10 halvings, then the step is undone)."""
        obs = self.rollout_samples()[0]
        measured, fractions = [], []
        for g, (nets, opt) in enumerate(zip(self.policy.group_nets, self.policy.optimizer.optimizers)):
            old_params, old_dist = snapshot[g]
            group_obs = self.policy.group_observations(obs, g)
            params = self._actor_parameters(nets)
            kl = self._policy_kl(old_dist, nets, group_obs)
            measured.append(kl)
            fraction = 1.0
            if kl > self.max_policy_kl:
                steps = [p.detach() - p0 for p, p0 in zip(params, old_params)]
                fraction = 0.0
                for k in range(1, 11):
                    alpha = 0.5**k
                    for p, p0, step in zip(params, old_params, steps):
                        p.copy_(p0 + alpha * step)
                    if self._policy_kl(old_dist, nets, group_obs) <= self.max_policy_kl:
                        fraction = alpha
                        break
                if fraction == 0.0:
                    for p, p0 in zip(params, old_params):
                        p.copy_(p0)
                for p in params:
                    buf = opt.state.get(p, {}).get("momentum_buffer")
                    if buf is not None:
                        buf.mul_(fraction)
            fractions.append(fraction)
        self.logger.record("train/policy_kl", float(np.max(measured)))
        self.logger.record("train/policy_step_fraction", float(np.min(fractions)))

    def train(self) -> None:
        """Discriminator update(s), reward relabelling, then MACK's K-FAC step (its actor steps bounded in measured
        KL by ``max_policy_kl``)."""
        metrics = self.train_discriminator()
        for key, value in metrics.items():
            self.logger.record(f"train/{key}", value)
        self._relabel_rewards()
        self.logger.record("train/disc_reward_mean", float(self.rollout_buffer.rewards.mean()))  # the reward trained on
        snapshot = None
        if self.max_policy_kl is not None and self._n_updates >= self.vf_warmup_updates:
            obs = self.rollout_samples()[0]
            with th.no_grad():
                snapshot = [
                    (
                        [p.detach().clone() for p in self._actor_parameters(nets)],
                        nets.distribution(self.policy.group_observations(obs, g)).distribution,
                    )
                    for g, nets in enumerate(self.policy.group_nets)
                ]
        super().train()
        if snapshot is not None:
            self._limit_policy_kl(snapshot)


__all__ = ["DEFAULT_DEMO_EPISODES", "MAGAIL"]
