"""MACK: multi-agent ACKTR (Song et al. 2018, section 4.3), the generator of MAGAIL.

An SB3 ``OnPolicyAlgorithm`` over a multi-agent VecEnv (:func:`sb3_magail.envs.make_vec_env`): decentralized
actors, centralized critics ``V_i(s, a_-i)``, K-FAC natural-gradient updates (:mod:`sb3_magail.common.kfac`)
with one optimizer per policy group, and a linear learning-rate decay (the paper's replacement for ACKTR's
trust-region schedule).
Rollouts (``collect_rollouts``, the same-step centralized values): :mod:`sb3_magail.mack.rollouts`.
"""

from __future__ import annotations

from collections import deque
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ConvertCallback
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import LinearSchedule, explained_variance, safe_mean
from stable_baselines3.common.vec_env import VecEnv
from torch.nn import functional as F

from sb3_magail.common.checkpoints import _read_data, check_checkpoint
from sb3_magail.common.config import task_config
from sb3_magail.envs import AgentLayout, get_agent_layout
from sb3_magail.mack.callbacks import JointStepProgressBar
from sb3_magail.mack.policies import MACKPolicy
from sb3_magail.mack.rollouts import JointRollouts

SelfMACK = TypeVar("SelfMACK", bound="MACK")

#: the critics' own KL bound (the actors keep ``kl_clip``); why not the authors' joint clip: see ``MACK``
DEFAULT_CRITIC_KL_CLIP = 0.1


class MACK(JointRollouts, OnPolicyAlgorithm):
    """Multi-agent ACKTR with centralized critics and role-based parameter sharing.

    Paper: https://arxiv.org/abs/1807.09936 (section 4.3; ACKTR: https://arxiv.org/abs/1708.05144)

    ``num_timesteps`` counts *joint* environment steps summed over games (one step of one game = 1, however
    many agents it has), so budgets compare with the paper's and with single-policy SB3 baselines on the same
    games; ``time/fps`` is joint steps per second.

    Value loss: ``(V - R)^2 / 2`` averaged (the authors' and Baselines ACKTR's ``mse``), times ``vf_coef``. How shared
    groups are trained, and each default that differs from the authors' release with the measurement behind it, are
    in ``docs/mack.md`` ("Shared groups and the defaults, against the authors' release").

    :param policy: ``"MlpPolicy"`` or a :class:`~sb3_magail.mack.policies.MACKPolicy` subclass
    :param env: a multi-agent VecEnv (``make_vec_env``), which gets the class defaults below, or a registered task
        id: its ``zoo_configs/mack.yml`` entry builds the VecEnv (its ``n_envs`` games on its ``backend``, seeded
        with ``seed``) and fills in every keyword the caller does not pass (recorded in ``task_keywords``), and
        ``learn()`` without ``total_timesteps`` runs the entry's ``n_timesteps``; ``MAGAIL(policy, "<task id>")``
        does the same with ``zoo_configs/magail.yml``
    :param learning_rate: K-FAC learning rate (the authors' ``run_simple.py``: 0.1); a float is decayed linearly
        to 0 over ``learn()`` when ``lr_decay="linear"`` (default); any SB3 schedule is used as given
    :param n_steps: steps per game between updates (the batch is ``n_steps * n_games`` samples per agent)
    :param gamma: discount factor (the authors' MACK ``learn``: 0.995; their MAGAIL generator: 0.99)
    :param gae_lambda: GAE lambda; 1.0 gives n-step returns bootstrapped from the last value (advantage
        ``R - V``), as the authors' MAGAIL generator (``irl/mack/gail.py``); the authors' MACK (``sandbox/mack``)
        used GAE with lambda 0.95
    :param ent_coef: entropy bonus coefficient (the authors: 0)
    :param vf_coef: value-loss coefficient
    :param max_grad_norm: global gradient-norm clipping of K-FAC's cold-start SGD steps only (as Baselines;
        the natural-gradient steps are bounded by the KL clip instead)
    :param kfac_kwargs: further :class:`~sb3_magail.common.kfac.KFAC` keywords (``momentum=0.9``,
        ``damping=0.01``, ``kl_clip=0.001``, ``stats_decay=0.99``, ``Ts``, ``Tf``, ``cold_iters=10``, ...)
    :param critic_kl_clip: the critics' own KL bound (default 0.1; ``None``: unclipped), the actors keeping
        ``kl_clip``; ``"joint"``: one KL clip over each group's actor and critic, as the authors (see above and
        :class:`~sb3_magail.mack.policies.MACKPolicy`)
    :param policy_sharing: ``"task"`` (the task's declaration: role sharing), ``"role"``, ``"all"``,
        ``"none"`` or explicit groups of agent indices
    :param lr_decay: ``"linear"`` or ``"constant"``, applied when ``learning_rate`` is a float. The authors'
        ``Scheduler("linear")`` is advanced once per agent per update against the total number of timesteps,
        so over their runs it left the learning rate within 1% of its start: effectively constant
    :param vf_fisher_coef: weight of the sampled Gaussian Fisher of the value head (ACKTR)
    :param fisher_batch_size: agent samples per group drawn at random from the rollout for K-FAC's sampled
        Fisher (statistics) pass, or ``None`` for the whole rollout as in ACKTR. The factors are running
        averages over many updates (``stats_decay`` 0.99), so a subsample estimates them almost as well at a
        fraction of the cost of a second backward over the whole batch (``tests/test_mack.py`` compares one
        update's factors with the whole-rollout ones: within 20% for A and 35% for G, bounds that 16 samples
        miss on every hidden layer's A).
    :param normalize_advantage: normalize advantages per group (the authors did not)
    :param vf_warmup_updates: number of first updates that train only the critics (policy loss weight 0);
        useful after pretraining the actors (MAGAIL's BC), so that the first policy steps use a fitted baseline
    :param critic_updates: K-FAC steps of the critics per rollout: the joint actor-critic step and
        ``critic_updates - 1`` more on the value loss alone, over the same rollout (the actors untouched). A batch of
        hundreds of games gives few updates per budget, and one natural-gradient step per batch leaves the
        critics under-fitted (docs/generator.md). Each refit is a K-FAC step: it counts towards ``cold_iters`` and the
        ``Ts``/``Tf`` periods
    :param critic_refit_batch_size: agent samples per group that each of those ``critic_updates - 1`` refits fits,
        drawn at random anew for every refit, or ``None`` (default) for the whole rollout, where each refit is
        another forward and backward pass of the critics over every sample (coop-nav's zoo entry refits on
        quarters: docs/generator.md)
    :param stats_window_size: episodes averaged in ``rollout/`` logs
    :param tensorboard_log: tensorboard log folder
    :param policy_kwargs: extra policy arguments (``net_arch=dict(pi=..., vf=...)``, ``activation_fn``, ...)
    :param verbose: 0 none, 1 training info, 2 debug
    :param seed: random seed
    :param device: torch device
    :param _init_setup_model: build the networks at construction
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": MACKPolicy}
    #: what a zip saved by this class holds, read by ``common.checkpoints.check_checkpoint`` ("MACK": no discriminator)
    checkpoint_kind: ClassVar[str] = "MACK"
    policy: MACKPolicy

    @task_config("mack")
    def __init__(
        self,
        policy: str | type[MACKPolicy] = "MlpPolicy",
        env: GymEnv | str | None = None,
        learning_rate: float | Schedule = 0.1,
        n_steps: int = 50,
        gamma: float = 0.99,
        gae_lambda: float = 1.0,
        ent_coef: float = 0.0,
        vf_coef: float = 0.5,
        max_grad_norm: float = 0.5,
        kfac_kwargs: dict[str, Any] | None = None,
        critic_kl_clip: float | str | None = DEFAULT_CRITIC_KL_CLIP,
        policy_sharing: str | list[list[int]] = "task",
        lr_decay: str = "linear",
        vf_fisher_coef: float = 1.0,
        fisher_batch_size: int | None = 1024,
        normalize_advantage: bool = False,
        vf_warmup_updates: int = 0,
        critic_updates: int = 1,
        critic_refit_batch_size: int | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ):
        if env is not None:
            if not isinstance(env, VecEnv):
                raise TypeError(
                    f"MACK needs a multi-agent VecEnv (sb3_magail.envs.make_vec_env) or a task id, got "
                    f"{type(env).__name__}"
                )
            self.agent_layout: AgentLayout = get_agent_layout(env)
        if lr_decay not in ("linear", "constant"):
            raise ValueError(f"lr_decay must be 'linear' or 'constant', got {lr_decay!r}")
        if isinstance(policy_sharing, str) and policy_sharing not in ("task", "role", "all", "none"):
            raise ValueError(
                f"unknown policy_sharing {policy_sharing!r}; expected 'task', 'role', 'all', 'none' or a list of "
                "groups of agent indices"
            )
        self.lr_decay = lr_decay
        self.policy_sharing = policy_sharing
        self.kfac_kwargs = dict(kfac_kwargs or {})
        self.critic_kl_clip = critic_kl_clip
        if "lr" in self.kfac_kwargs:
            raise ValueError("set the K-FAC learning rate with learning_rate=..., not kfac_kwargs['lr']")
        self.kfac_kwargs.setdefault("max_grad_norm", max_grad_norm)
        if fisher_batch_size is not None and fisher_batch_size < 1:
            raise ValueError(f"fisher_batch_size must be >= 1 or None (the whole rollout), got {fisher_batch_size}")
        self.vf_fisher_coef = vf_fisher_coef
        self.fisher_batch_size = fisher_batch_size
        self.normalize_advantage = normalize_advantage
        self.vf_warmup_updates = vf_warmup_updates
        if int(critic_updates) != critic_updates or critic_updates < 1:
            raise ValueError(f"critic_updates must be an integer >= 1 (1: the joint step only), got {critic_updates}")
        self.critic_updates = int(critic_updates)
        size = critic_refit_batch_size
        if size is not None and not (int(size) == size >= 1):
            raise ValueError(f"critic_refit_batch_size must be an integer >= 1 or None (whole rollout), got {size!r}")
        self.critic_refit_batch_size = None if size is None else int(size)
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
            use_sde=False,
            sde_sample_freq=-1,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
            supported_action_spaces=(spaces.Discrete, spaces.Box),
        )
        if _init_setup_model:
            self._setup_model()

    # -------------------------------------------------------------------------------------------------
    def _setup_lr_schedule(self) -> None:
        if self.lr_decay == "linear" and isinstance(self.learning_rate, (int, float)):
            self.learning_rate = LinearSchedule(float(self.learning_rate), 0.0, 1.0)
        super()._setup_lr_schedule()

    def _setup_model(self) -> None:
        if getattr(self, "agent_layout", None) is None:
            raise ValueError("MACK needs an environment with an agent layout (or a saved model that has one)")
        self._setup_lr_schedule()
        self.set_random_seed(self.seed)
        self.rollout_buffer = self._make_rollout_buffer()
        kwargs = dict(self.policy_kwargs)
        kwargs.setdefault("kfac_kwargs", self.kfac_kwargs)
        kwargs.setdefault("critic_kl_clip", getattr(self, "critic_kl_clip", "joint"))  # "joint": saved before
        self.policy = self.policy_class(  # type: ignore[assignment]
            self.observation_space,
            self.action_space,
            self.lr_schedule,
            agent_layout=self.agent_layout,
            policy_sharing=self.policy_sharing,
            **kwargs,
        )
        self.policy = self.policy.to(self.device)
        self._rollout_tensors: tuple[th.Tensor, th.Tensor, th.Tensor] | None = None
        self._rollout_applied: np.ndarray | None = None
        self._agent_ep_info = {agent: deque(maxlen=self._stats_window_size) for agent in self.agent_layout.agent_ids}

    @property
    def n_games(self) -> int:
        return self.n_envs // self.agent_layout.n_agents

    def set_env(self, env: GymEnv, force_reset: bool = True) -> None:
        layout = get_agent_layout(env)
        if not layout.same_game(self.agent_layout):
            raise ValueError(
                f"the new env's agents/spaces {layout!r} differ from the model's {self.agent_layout!r}; a MACK "
                "model can only move to another VecEnv of the same game"
            )
        super().set_env(env, force_reset=force_reset)
        self.agent_layout = layout
        if self.rollout_buffer.n_envs != self.n_envs:
            self.rollout_buffer = self._make_rollout_buffer()

    def save(self, path, exclude=None, include=None, include_optimizer: bool = True) -> None:  # type: ignore[override]
        """SB3's ``save``; ``include_optimizer=False`` leaves out the K-FAC state (factors and eigenbases, most
        of a checkpoint's size): the loaded model predicts identically but resumes with fresh curvature."""
        self._optimizer_saved = include_optimizer
        try:
            super().save(path, exclude=exclude, include=include)
        finally:
            self._optimizer_saved = True

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, variables = super()._get_torch_save_params()
        if not getattr(self, "_optimizer_saved", True):
            state_dicts = [name for name in state_dicts if name != "policy.optimizer"]
        return state_dicts, variables

    @classmethod
    def load(cls, path, env: GymEnv | None = None, device: th.device | str = "auto", **kwargs: Any):  # type: ignore[override]
        """SB3's ``load``, after checking that ``path`` was saved by this class and that ``env`` (if given) is
        the saved model's game (:func:`~sb3_magail.common.checkpoints.check_checkpoint`)."""
        check_checkpoint(cls, path, env)
        read = _read_data(path)
        if read is not None and "agent_layout" in read[0] and "critic_kl_clip" not in read[0]:
            kwargs.setdefault("critic_kl_clip", "joint")  # saved before critic_kl_clip existed: one joint KL block
        model = super().load(path, env=env, device=device, **kwargs)
        model._optimizer_saved = True
        if env is not None:
            model.agent_layout = get_agent_layout(env)
        return model

    def _check_env_for_learning(self) -> None:
        if self.env is None:
            raise ValueError(
                f"this {type(self).__name__} model has no environment to learn in (it was loaded without env=): "
                f"pass one to load, {type(self).__name__}.load(path, env=make_vec_env(...)), or call "
                "model.set_env(venv) before learn()"
            )

    def _init_callback(self, callback: MaybeCallback, progress_bar: bool = False) -> BaseCallback:
        if isinstance(callback, list):
            callback = CallbackList(callback)
        if not isinstance(callback, BaseCallback):
            callback = ConvertCallback(callback)
        if progress_bar:
            callback = CallbackList([callback, JointStepProgressBar()])
        callback.init_callback(self)
        return callback

    def dump_logs(self, iteration: int = 0) -> None:
        for agent, returns in self._agent_ep_info.items():
            if returns:
                self.logger.record(f"rollout/{agent}/ep_rew_mean", safe_mean(list(returns)))
        super().dump_logs(iteration)

    # -------------------------------------------------------------------------------------------------
    # update
    def _fisher_rows(self, n: int, device: th.device) -> th.Tensor | None:
        """The rows of a group's ``n`` rollout samples that K-FAC's sampled-Fisher pass uses (``None``: all)."""
        if self.fisher_batch_size is not None and self.fisher_batch_size < n:
            return th.randperm(n, device=device)[: self.fisher_batch_size]
        return None

    def _fisher_loss(self, dist, values: th.Tensor) -> th.Tensor:
        """ACKTR's sampled-Fisher loss of a forward pass over (a random subset of) a group's rollout samples:
        -log pi(a) at actions drawn from the current policy, plus a Gaussian Fisher for the value head (its output
        perturbed by unit noise). Its backward, inside ``accumulate_stats()``, feeds K-FAC's Kronecker factors."""
        with th.no_grad():
            sampled = dist.get_actions(deterministic=False)
            value_target = values + th.randn_like(values)
        return -dist.log_prob(sampled).mean() - self.vf_fisher_coef * ((values - value_target) ** 2).mean()

    def _actor_regularizer(self, group: int, nets) -> th.Tensor | float:
        """Extra actor loss of policy group ``group`` added to the policy-gradient loss (none in MACK)."""
        return 0.0

    def train(self) -> None:
        """One K-FAC natural-gradient step per policy group on the whole rollout (ACKTR)."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)  # type: ignore[arg-type]
        buf = self.rollout_buffer
        n_rows = buf.buffer_size * self.n_games  # joint samples: (step, game) pairs
        n_agents = self.agent_layout.n_agents
        # (n_steps, n_slots, ...) -> (n_rows * n_agents, ...): each block of n_agents rows is one joint sample
        obs, actions = self.rollout_samples()
        policy_actions = self.rollout_policy_actions()
        advantages = th.as_tensor(buf.advantages.reshape(n_rows, n_agents), device=self.device)
        returns = th.as_tensor(buf.returns.reshape(n_rows, n_agents), device=self.device)

        stats: dict[str, list[float]] = {
            k: [] for k in ("policy", "value", "entropy", "kl", "scale", "grad_norm", "actor_kl", "actor_scale")
        }
        for g, (members, nets, opt) in enumerate(
            zip(self.policy.groups, self.policy.group_nets, self.policy.optimizer.optimizers)
        ):
            members = list(members)
            group_obs = self.policy.group_observations(obs, g)
            critic_in = self.policy.critic_inputs(obs, actions, g)
            rows = self._fisher_rows(group_obs.shape[0], group_obs.device) if opt.stats_due else None
            if opt.stats_due and rows is not None:
                with opt.accumulate_stats():
                    self._fisher_loss(nets.distribution(group_obs[rows]), nets.value(critic_in[rows])).backward()
            # (a distribution object is reused by the next nets.distribution call: build the loss's after the above)
            dist = nets.distribution(group_obs)
            values = nets.value(critic_in)
            if opt.stats_due and rows is None:
                # the Fisher batch is the whole rollout: the loss's forward pass serves it too (the networks run once)
                with opt.accumulate_stats():
                    self._fisher_loss(dist, values).backward(retain_graph=True)
            log_prob = dist.log_prob(self.policy._group_actions(policy_actions, n_rows, g))
            entropy = dist.entropy()
            adv = advantages[:, members].reshape(-1)
            ret = returns[:, members].reshape(-1)
            if self.normalize_advantage and adv.numel() > 1:
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)

            policy_loss = -(adv * log_prob).mean()
            # the authors' and Baselines ACKTR's mse, (V - R)^2 / 2 (rl/acktr/utils.py of the MAGAIL release)
            value_loss = 0.5 * F.mse_loss(values, ret)
            entropy_loss = -entropy.mean()
            pg_coef = 0.0 if self._n_updates < self.vf_warmup_updates else 1.0
            actor_loss = policy_loss + self.ent_coef * entropy_loss
            if pg_coef > 0.0:
                actor_loss = actor_loss + self._actor_regularizer(g, nets)
            loss = pg_coef * actor_loss + self.vf_coef * value_loss

            opt.zero_grad()
            loss.backward()
            opt.step()

            stats["policy"].append(policy_loss.item())
            stats["value"].append(value_loss.item())
            stats["entropy"].append(entropy_loss.item())
            stats["kl"].append(opt.last_kl)
            stats["scale"].append(opt.last_scale)
            stats["grad_norm"].append(opt.last_grad_norm)
            stats["actor_kl"].append(opt.last_group_kl[0])  # the actor's block (the joint one unless separate)
            stats["actor_scale"].append(opt.last_group_scale[0])

        n_refits = getattr(self, "critic_updates", 1) - 1
        # the critics' inputs do not change between refits: gathered once for all of them
        critic_ins = (
            [self.policy.critic_inputs(obs, actions, g) for g in range(len(self.policy.groups))] if n_refits else []
        )
        refits = [self._critic_step(critic_ins, returns) for _ in range(n_refits)]
        self._n_updates += 1
        ev = explained_variance(buf.values.flatten(), buf.returns.flatten())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/explained_variance", ev)
        self.logger.record("train/policy_loss", float(np.mean(stats["policy"])))
        self.logger.record("train/value_loss", float(np.mean(stats["value"])))
        if refits:
            self.logger.record("train/value_loss_refit", refits[-1])
        self.logger.record("train/entropy_loss", float(np.mean(stats["entropy"])))
        kls = [k for k in stats["kl"] if np.isfinite(k)]
        if kls:  # NaN during K-FAC's cold-start SGD steps
            self.logger.record("train/kl", float(np.mean(kls)))
        self.logger.record("train/kfac_step_scale", float(np.mean(stats["scale"])))
        if self.policy.critic_kl_clip != "joint":
            actor_kls = [k for k in stats["actor_kl"] if np.isfinite(k)]
            if actor_kls:
                self.logger.record("train/actor_kl", float(np.mean(actor_kls)))
            self.logger.record("train/actor_step_scale", float(np.mean(stats["actor_scale"])))
        self.logger.record("train/grad_norm", float(np.nanmean(stats["grad_norm"])))

    def _critic_step(self, critic_ins: list[th.Tensor], returns: th.Tensor) -> float:
        """One more K-FAC step of every group's critic on the rollout's value loss (``critic_updates``); the actors'
        parameters get no gradient, so K-FAC leaves them (and their momentum) as they are. Returns the mean loss."""
        losses = []
        for g, (members, nets, opt) in enumerate(
            zip(self.policy.groups, self.policy.group_nets, self.policy.optimizer.optimizers)
        ):
            critic_in = critic_ins[g]
            ret = returns[:, list(members)].reshape(-1)
            size = self.critic_refit_batch_size  # (set by __init__, which load() runs too: None for older saves)
            if size is not None and size < critic_in.shape[0]:
                picked = th.randperm(critic_in.shape[0], device=critic_in.device)[:size]
                critic_in, ret = critic_in[picked], ret[picked]
            if opt.stats_due:
                rows = self._fisher_rows(critic_in.shape[0], critic_in.device)
                sub = critic_in if rows is None else critic_in[rows]
                with opt.accumulate_stats():
                    values = nets.value(sub)
                    with th.no_grad():
                        target = values + th.randn_like(values)
                    (-self.vf_fisher_coef * ((values - target) ** 2).mean()).backward()
            value_loss = 0.5 * F.mse_loss(nets.value(critic_in), ret)
            opt.zero_grad(set_to_none=True)
            (self.vf_coef * value_loss).backward()
            opt.step()
            losses.append(value_loss.item())
        return float(np.mean(losses))

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3's ``predict`` over the VecEnv's flat batch of whole games, ``(n_games * n_agents, obs_dim)``, slots
        game-major. One PettingZoo game's ``{agent: observation}`` dict goes through
        :func:`sb3_magail.evaluation.predict_game` instead."""
        if isinstance(observation, dict):
            layout = self.agent_layout
            raise TypeError(
                f"{type(self).__name__}.predict takes the VecEnv's flat batch of whole games, an array of shape "
                f"(n_games * {layout.n_agents}, {self.observation_space.shape[0]}) with slots game-major "
                f"({', '.join(layout.agent_ids)}), not a dict (keys {sorted(map(str, observation))}); for one "
                "PettingZoo game's {agent: observation} dict use sb3_magail.evaluation.predict_game(model, "
                "observations), which returns {agent: action}"
            )
        return super().predict(observation, state, episode_start, deterministic)

    def learn(
        self: SelfMACK,
        total_timesteps: int | None = None,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "MACK",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfMACK:
        """Train for ``total_timesteps`` joint environment steps (summed over games); ``None`` runs the budget of the
        task entry the model was built from (``MACK(policy, "<task id>")``)."""
        self._check_env_for_learning()
        if total_timesteps is None:
            total_timesteps = self._default_budget()
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def _default_budget(self) -> int:
        """The ``n_timesteps`` of the task entry the model was built from; a model built on a VecEnv has none."""
        name = type(self).__name__
        config = f"zoo_configs/{self.checkpoint_kind.lower()}.yml"
        budget = getattr(self, "_task_budget", None)
        if budget is None:
            task_id = self.agent_layout.task_id
            hint = (
                f"; {task_id!r} has a tuned budget in {config}, which {name}(policy, {task_id!r}) takes together "
                "with the entry's keywords"
                if task_id is not None
                else " (a game that is not a registered task has no tuned budget)"
            )
            raise ValueError(
                "learn() needs total_timesteps: this model was built on a VecEnv, which gets the class defaults, "
                f"not a task's zoo_configs entry{hint}"
            )
        if self.verbose >= 1:
            print(
                f"{name}: learn() without total_timesteps runs the task's {config} budget of {budget} joint "
                "environment steps"
            )
        return int(budget)

    def _excluded_save_params(self) -> list[str]:
        return [
            *super()._excluded_save_params(),
            "_agent_ep_info",
            "_rollout_bootstrap",
            "_rollout_last",
            "_rollout_tensors",
            "_rollout_applied",
        ]
