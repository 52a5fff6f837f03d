"""The paper's GAIL baseline: single-agent GAIL (``imitation``) for each agent, the other agents fixed to BC."""

from __future__ import annotations

import contextlib
import functools
import types
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import torch as th
from stable_baselines3.common.vec_env import VecEnv

from sb3_magail.baselines.bc import BC, imitation_logger
from sb3_magail.baselines.common import DEFAULT_NET_ARCH, MultiAgentBaseline, require_imitation
from sb3_magail.baselines.single_agent import SingleAgentView
from sb3_magail.magail.discriminators import reward_from_logits

#: environment steps per agent that ``learn()`` takes unless told otherwise
DEFAULT_GAIL_TIMESTEPS = 100_000

#: the generator's reward as a function of the discriminator's ``D`` (the probability that a sample is the expert's)
GAIL_REWARDS = {
    "gail": "-log(1 - D): imitation's GAIL as it ships, unbounded above",
    "logd": "log D: bounded above by 0, MAGAIL's default transform",
}

#: ``GAIL.learn``'s ``callback``: ``(agent_index, round_index, trainer) -> None``, after every GAIL round
RoundCallback = Callable[..., None]


def _make_view(game_fn, agent: int, others: Any, env_kwargs: Mapping[str, Any]):
    from stable_baselines3.common.monitor import Monitor

    return Monitor(SingleAgentView(game_fn, agent, others, env_kwargs=env_kwargs))


@contextlib.contextmanager
def _rounds_bar(shown: bool):
    """imitation's adversarial trainer draws a "round" progress bar it offers no switch for; with ``verbose=0``
    (silent) its module sees a ``tqdm`` whose bars are disabled, for the duration of one ``train()``."""
    from imitation.algorithms.adversarial import common

    if shown:
        yield
        return
    real = common.tqdm
    common.tqdm = types.SimpleNamespace(tqdm=functools.partial(real.tqdm, disable=True))
    try:
        yield
    finally:
        common.tqdm = real


@functools.cache
def _trainer_class(reward: str) -> Any:
    """imitation's ``GAIL`` for ``reward="gail"``; for ``"logd"`` a subclass whose generator reward is ``log D``
    (MAGAIL's :func:`~sb3_magail.magail.discriminators.reward_from_logits`). Built once per process: imitation
    is an optional import, so the subclass cannot be defined at module level.

    imitation's discriminator training is untouched: only the reward the generator's environment pays goes
    through ``reward_train``, which the subclass replaces (before imitation wraps the environment with it).
    """
    gail_module = require_imitation("imitation.algorithms.adversarial.gail")
    if reward == "gail":
        return gail_module.GAIL
    reward_nets = require_imitation("imitation.rewards.reward_nets")

    class LogDReward(reward_nets.RewardNet):
        """``log D = log sigmoid(logit)`` of a discriminator that outputs the expert's logit."""

        def __init__(self, base: Any) -> None:
            super().__init__(base.observation_space, base.action_space, normalize_images=base.normalize_images)
            self.base = base

        def forward(self, state: th.Tensor, action: th.Tensor, next_state: th.Tensor, done: th.Tensor) -> th.Tensor:
            return reward_from_logits(self.base(state, action, next_state, done), "logd")

    class LogDGAIL(gail_module.GAIL):
        @property
        def reward_train(self) -> Any:
            if "_logd_reward" not in self.__dict__:
                self._logd_reward = LogDReward(self._reward_net)
            return self._logd_reward

        @property
        def reward_test(self) -> Any:
            return self.reward_train

    return LogDGAIL


def _after_round(callback: RoundCallback, agent: int, trainer: Any, round_index: int) -> None:
    """imitation calls ``callback(round_index)``; ``GAIL.learn``'s callback also gets the agent and the trainer."""
    callback(agent, round_index, trainer)


class GAIL(MultiAgentBaseline):
    """Per-agent GAIL: for each agent, the other agents play their BC policies and the agent is trained with
    ``imitation.algorithms.adversarial.gail.GAIL`` (a PPO generator, a ``BasicRewardNet`` discriminator over
    its own observation and action) in a :class:`~sb3_magail.baselines.single_agent.SingleAgentView` of the
    game. The trained GAIL policies are then played together (:meth:`predict`), as in the paper.

    Each agent's generator starts from its BC policy (``init_from_bc``; the same 2 x 128 network), as the
    paper's policies were pretrained by BC. Unlike MAGAIL, every agent has its own network even when the task
    shares one between agents of a role, and each agent is trained against BC partners, not against the
    other agents' learning policies.

    :param env: a registered task id or a multi-agent VecEnv (its task and game keywords build the views)
    :param demonstrations: a :class:`~sb3_magail.data.Demonstrations`, a path or a bundled task name;
        ``None``: the task's bundled 200 episodes
    :param seed: seed of BC, of the views' episodes and of each generator and discriminator
    :param total_timesteps: environment steps *per agent* that ``learn()`` takes by default
        (``DEFAULT_GAIL_TIMESTEPS``)
    :param bc: a trained :class:`~sb3_magail.baselines.BC` of the same game for the fixed partners (and the
        generators' start); ``None`` trains one at ``learn()`` with ``bc_kwargs``
    :param bc_kwargs: keywords of that BC (``n_batches``, ...)
    :param n_envs: copies of the single-agent view each generator collects from
    :param n_steps: PPO steps per view copy between updates (a GAIL round is ``n_envs * n_steps`` steps)
    :param demo_batch_size: expert samples (and as many generator samples) per discriminator step; an agent with
        fewer demonstrated transitions takes all of them in every step
    :param n_disc_updates_per_round: discriminator steps per round
    :param disc_hidden: hidden sizes of the discriminator (the paper's: 128, 128)
    :param disc_learning_rate: the discriminator's Adam learning rate
    :param ppo_kwargs: further PPO keywords (defaults: ``n_epochs=5``, ``batch_size=256``, ``gamma=0.99``,
        ``ent_coef=0``, ``learning_rate=3e-4``; ``batch_size`` at most one round)
    :param init_from_bc: start each generator from its agent's BC policy
    :param reward: the generator's reward (:data:`GAIL_REWARDS`): ``"gail"``, imitation's ``-log(1 - D)``
        (the default, the baseline as imitation ships it), or ``"logd"``, ``log D``, bounded above by 0: on
        coop-nav the unbounded one leads the agents away from the expert (docs/reproduction.md)
    :param game_fn: a callable building the PettingZoo game, needed only for a game that is not a registered task
    :param net_arch: hidden sizes of the generator policies (and of the BC trained here)
    :param verbose: 0 silent, 1 imitation's and PPO's training logs
    :param device: torch device
    """

    _saved_keywords = (
        "seed",
        "total_timesteps",
        "bc_kwargs",
        "n_envs",
        "n_steps",
        "demo_batch_size",
        "n_disc_updates_per_round",
        "disc_hidden",
        "disc_learning_rate",
        "ppo_kwargs",
        "init_from_bc",
        "reward",
        "net_arch",
    )

    def __init__(
        self,
        env: str | VecEnv,
        demonstrations: Any = None,
        seed: int | None = None,
        total_timesteps: int = DEFAULT_GAIL_TIMESTEPS,
        bc: BC | None = None,
        bc_kwargs: dict[str, Any] | None = None,
        n_envs: int = 8,
        n_steps: int = 256,
        demo_batch_size: int = 1024,
        n_disc_updates_per_round: int = 4,
        disc_hidden: Sequence[int] = (128, 128),
        disc_learning_rate: float = 3e-4,
        ppo_kwargs: dict[str, Any] | None = None,
        init_from_bc: bool = True,
        reward: str = "gail",
        game_fn: Callable[..., Any] | None = None,
        net_arch: Sequence[int] = DEFAULT_NET_ARCH,
        verbose: int = 0,
        device: th.device | str = "auto",
    ):
        super().__init__(env, demonstrations, seed=seed, net_arch=net_arch, verbose=verbose, device=device)
        for name, value in (("total_timesteps", total_timesteps), ("n_envs", n_envs), ("n_steps", n_steps)):
            if int(value) < 1:
                raise ValueError(f"{name} must be >= 1, got {value}")
        if int(demo_batch_size) < 1 or int(n_disc_updates_per_round) < 1:
            raise ValueError("demo_batch_size and n_disc_updates_per_round must be >= 1")
        if reward not in GAIL_REWARDS:
            raise ValueError(f"unknown reward {reward!r}; expected one of {sorted(GAIL_REWARDS)} ({GAIL_REWARDS})")
        if bc is not None:
            if not isinstance(bc, BC):
                raise TypeError(f"bc must be a trained sb3_magail.baselines.BC, got {type(bc).__name__}")
            if not bc.agent_layout.same_game(self.agent_layout):
                raise ValueError(f"bc was trained on another game ({bc.agent_layout!r}, not {self.agent_layout!r})")
        if self.task_id is None and game_fn is None:
            raise ValueError(
                "GAIL builds single-agent views of the game: for a game that is not a registered task, pass "
                "game_fn=<the callable returning its PettingZoo ParallelEnv>"
            )
        self.total_timesteps = int(total_timesteps)
        self.bc = bc
        self.bc_kwargs = dict(bc_kwargs or {})
        self.n_envs = int(n_envs)
        self.n_steps = int(n_steps)
        self.demo_batch_size = int(demo_batch_size)
        self.n_disc_updates_per_round = int(n_disc_updates_per_round)
        self.disc_hidden = tuple(int(h) for h in disc_hidden)
        self.disc_learning_rate = float(disc_learning_rate)
        self.ppo_kwargs = dict(ppo_kwargs or {})
        self.init_from_bc = bool(init_from_bc)
        self.reward = reward
        self.game_fn = game_fn
        self.num_timesteps = 0
        self.groups = tuple((i,) for i in range(self.agent_layout.n_agents))

    def _views(self, agent: int, others: Any) -> VecEnv:
        from stable_baselines3.common.vec_env import DummyVecEnv

        game = self.task_id if self.game_fn is None else self.game_fn
        fn = functools.partial(_make_view, game, agent, others, self.env_kwargs)
        venv = DummyVecEnv([fn] * self.n_envs)
        venv.seed(None if self.seed is None else self.seed + 1000 * (agent + 1))
        return venv

    def learn(self, total_timesteps: int | None = None, callback: RoundCallback | None = None) -> GAIL:
        """Train BC (unless given), then each agent's GAIL generator for ``total_timesteps`` of its own view.

        :param total_timesteps: environment steps per agent (default: the constructor's, 100000); imitation runs
            whole rounds of ``n_envs * n_steps`` steps, so each agent takes the largest multiple not above it
        :param callback: called after every GAIL round as ``callback(agent_index, round_index, trainer)``, with
            ``trainer`` imitation's ``GAIL`` of that agent (its ``gen_algo`` is the PPO generator, whose
            ``ep_info_buffer`` holds the true returns of the view's last episodes; its ``venv`` is the view)
        :return: this model, with ``num_timesteps`` the environment steps taken over all agents' views
        """
        from stable_baselines3 import PPO

        trainer_class = _trainer_class(self.reward)
        reward_nets = require_imitation("imitation.rewards.reward_nets")
        networks = require_imitation("imitation.util.networks")
        from sb3_magail.data import to_imitation_trajectories

        total_timesteps = self.total_timesteps if total_timesteps is None else int(total_timesteps)
        if total_timesteps < 1:
            raise ValueError(f"total_timesteps must be >= 1, got {total_timesteps}")
        demos = self._resolve_demonstrations()
        if self.bc is None:
            bc_kwargs = {"net_arch": self.net_arch, **self.bc_kwargs}
            self.bc = BC(self._env_arg(), demos, seed=self.seed, verbose=self.verbose, device=self.device, **bc_kwargs)
            self.bc.learn()
        bc = self.bc
        variable_horizon = len({e.length for e in demos}) > 1 or any(e.terminal for e in demos)
        layout = self.agent_layout
        round_steps = self.n_envs * self.n_steps
        if total_timesteps < round_steps:
            raise ValueError(
                f"total_timesteps={total_timesteps} is less than one GAIL round (n_envs * n_steps = {round_steps})"
            )
        policies = []
        self.num_timesteps = 0
        for i in range(layout.n_agents):
            self._seed_torch(offset=i)
            venv = self._views(i, bc)
            ppo_kwargs = {
                "n_epochs": 5,
                "batch_size": min(256, round_steps),
                "gamma": 0.99,
                "ent_coef": 0.0,
                "learning_rate": 3e-4,
                **self.ppo_kwargs,
            }
            gen = PPO(
                "MlpPolicy",
                venv,
                n_steps=self.n_steps,
                policy_kwargs={"net_arch": list(self.net_arch), "activation_fn": th.nn.ReLU},
                seed=None if self.seed is None else self.seed + i,
                device=self.device,
                verbose=self.verbose,
                **ppo_kwargs,
            )
            if self.init_from_bc:
                gen.policy.load_state_dict(bc.agent_policy(i).state_dict())
            reward_net = reward_nets.BasicRewardNet(
                venv.observation_space,
                venv.action_space,
                hid_sizes=self.disc_hidden,
                normalize_input_layer=networks.RunningNorm,
            )
            trajectories = to_imitation_trajectories(demos, i)
            trainer = trainer_class(
                demonstrations=trajectories,
                # at most the agent's demonstrated transitions (imitation refuses a larger batch)
                demo_batch_size=min(self.demo_batch_size, sum(len(t.acts) for t in trajectories)),
                venv=venv,
                gen_algo=gen,
                reward_net=reward_net,
                n_disc_updates_per_round=self.n_disc_updates_per_round,
                disc_opt_kwargs={"lr": self.disc_learning_rate},
                allow_variable_horizon=variable_horizon,
                custom_logger=imitation_logger(self.verbose),
            )
            if self.verbose >= 1:
                print(f"GAIL: agent {layout.agent_ids[i]!r}, {total_timesteps} steps")
            each_round = None if callback is None else functools.partial(_after_round, callback, i, trainer)
            with _rounds_bar(self.verbose >= 1):
                trainer.train(total_timesteps, callback=each_round)
            self.num_timesteps += int(gen.num_timesteps)
            policies.append(gen.policy)
            venv.close()
        self.policies = policies
        self.trained = True
        return self

    def _env_arg(self) -> str | VecEnv:
        return self.env if self.env is not None else self.task_id  # type: ignore[return-value]


__all__ = ["DEFAULT_GAIL_TIMESTEPS", "GAIL", "GAIL_REWARDS"]
