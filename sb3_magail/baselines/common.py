"""What the two baselines share: the environment and demonstrations they take, per-agent play in a multi-agent
VecEnv, and the checkpoint format.

A baseline holds one SB3 ``ActorCriticPolicy`` per *policy group* (BC: a group of the layout's
``share_groups``; GAIL: one group per agent). :meth:`MultiAgentBaseline.predict` turns a batch of the VecEnv's
padded slot observations into padded slot actions: every group's policy acts for its agents' slots on their
true (unpadded) observations, so a baseline plays wherever an SB3 model does (``evaluate``, cross-play).

A checkpoint is a ``.zip`` holding ``data.json`` (the class, the game's agents and spaces, the game keywords
and the constructor keywords, all JSON) and one ``policy_<g>.pth`` state dict of tensors per group, read back
with ``torch.load(weights_only=True)``: nothing in it is unpickled.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import VecEnv

from sb3_magail.common.optional import require
from sb3_magail.data.bundled import DEFAULT_DEMO_EPISODES, resolve_demonstrations
from sb3_magail.data.transforms import require_actions
from sb3_magail.envs import AgentLayout, get_agent_layout, get_task

#: bundled demonstration episodes used when none are given (as MAGAIL)
#: the paper's actor (2 x 128 ReLU, ``docs/background.md``); used for BC and the GAIL generators
DEFAULT_NET_ARCH = (128, 128)
CHECKPOINT_FORMAT = "sb3-magail-baseline"
CHECKPOINT_VERSION = 1

SelfBaseline = TypeVar("SelfBaseline", bound="MultiAgentBaseline")


def require_imitation(module: str = "imitation") -> Any:
    """Import a module of ``imitation`` or raise an ImportError naming both installation steps."""
    try:
        return require(module, "baselines", "sb3_magail.baselines (BC and GAIL)")
    except ImportError as exc:
        raise ImportError(
            f"{exc}. imitation itself pins stable-baselines3~=2.2.1 and gymnasium~=0.29, so install it without "
            "its dependencies after the extra: pip install 'sb3-magail[baselines]' && "
            "pip install --no-deps imitation==1.0.1"
        ) from exc.__cause__


def make_policy(
    observation_space: spaces.Space, action_space: spaces.Space, net_arch: Sequence[int], device: th.device | str
) -> ActorCriticPolicy:
    """An SB3 ``ActorCriticPolicy`` (separate actor and value MLPs of ``net_arch``, ReLU) for one agent's spaces.

    Its own optimizer is unused (imitation's BC and the GAIL generator bring theirs), so the learning-rate
    schedule is a constant placeholder.
    """
    policy = ActorCriticPolicy(
        observation_space,
        action_space,
        lr_schedule=lambda _: 1e-3,
        net_arch=list(net_arch),
        activation_fn=th.nn.ReLU,
    )
    return policy.to(device)


def _space_json(space: spaces.Space) -> dict[str, Any]:
    from sb3_magail.data import space_to_json

    return space_to_json(space)


def _space_from_json(data: dict[str, Any]) -> spaces.Space:
    from sb3_magail.data import space_from_json

    return space_from_json(data)


class MultiAgentBaseline:
    """Base of :class:`~sb3_magail.baselines.BC` and :class:`~sb3_magail.baselines.GAIL`.

    :param env: a registered task id or a multi-agent VecEnv of ``make_vec_env`` (only its layout and game
        keywords are used; the baselines build what they train on themselves)
    :param demonstrations: a :class:`~sb3_magail.data.Demonstrations`, a path to a saved set, or a bundled
        task name; ``None`` uses the task's bundled set (its first ``DEFAULT_DEMO_EPISODES`` episodes)
    :param seed: seed of every random stream the baseline uses (network initialization, minibatches)
    :param net_arch: hidden sizes of every policy's actor (and value) MLP
    :param verbose: 0 silent, 1 progress messages and imitation's training logs
    :param device: torch device
    """

    #: names of the constructor keywords saved in a checkpoint (JSON-able)
    _saved_keywords: ClassVar[tuple[str, ...]] = ("net_arch", "seed")

    def __init__(
        self,
        env: str | VecEnv,
        demonstrations: Any = None,
        seed: int | None = None,
        net_arch: Sequence[int] = DEFAULT_NET_ARCH,
        verbose: int = 0,
        device: th.device | str = "auto",
    ):
        from stable_baselines3.common.utils import get_device

        if isinstance(env, str):
            task = get_task(env)
            from sb3_magail.experts import task_layout

            self.env: VecEnv | None = None
            self.env_kwargs: dict[str, Any] = task.env_kwargs()
            self.agent_layout = task_layout(task.task_id)
        elif isinstance(env, VecEnv):
            self.env = env
            self.agent_layout = get_agent_layout(env).with_n_games(1)
            self.env_kwargs = dict(getattr(env, "env_kwargs", {}) or {})
        else:
            raise TypeError(
                f"{type(self).__name__} takes a registered task id or a multi-agent VecEnv of "
                f"sb3_magail.envs.make_vec_env, got {type(env).__name__}"
            )
        if seed is not None and (not isinstance(seed, (int, np.integer)) or isinstance(seed, bool)):
            raise TypeError(f"seed must be an integer or None, got {seed!r}")
        self.task_id = self.agent_layout.task_id
        self.demonstrations = demonstrations
        self.seed = None if seed is None else int(seed)
        self.net_arch = tuple(int(h) for h in net_arch)
        self.verbose = verbose
        self.device = get_device(device)
        self.policies: list[ActorCriticPolicy] = []
        self.groups: tuple[tuple[int, ...], ...] = ()
        self.trained = False

    # ----------------------------------------------------------------------------------------------
    # demonstrations
    def _resolve_demonstrations(self):
        demos, _ = resolve_demonstrations(self.demonstrations, self.agent_layout, type(self).__name__, self.verbose)
        # both baselines clone the demonstrated actions (GAIL starts from BC and its discriminator reads actions)
        require_actions(demos, f"the {type(self).__name__} baseline")
        return demos

    # ----------------------------------------------------------------------------------------------
    # playing
    def _seed_torch(self, offset: int = 0) -> None:
        if self.seed is not None:
            th.manual_seed(self.seed + offset)

    def group_of(self, agent: str | int) -> int:
        """Index of the policy group that acts for an agent."""
        i = self.agent_layout.agent_index(agent)
        return next(g for g, members in enumerate(self.groups) if i in members)

    def agent_policy(self, agent: str | int) -> ActorCriticPolicy:
        """The SB3 policy acting for one agent (on its true observation, in its own action space)."""
        self._check_trained()
        return self.policies[self.group_of(agent)]

    def _check_trained(self) -> None:
        if not self.policies:
            raise RuntimeError(f"this {type(self).__name__} has no policies yet: call learn() (or load a checkpoint)")

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, None]:
        """Actions for a batch of a multi-agent VecEnv's slot observations (SB3's ``predict`` signature).

        :param observation: (n_games * n_agents, d_max) padded observations, game-major as the VecEnv gives them
        :param state: unused (the policies are not recurrent)
        :param episode_start: unused
        :param deterministic: each policy's most likely action instead of a sample
        :return: (n_games * n_agents,) Discrete or (n_games * n_agents, k_max) padded Box actions, and ``None``
        """
        self._check_trained()
        layout = self.agent_layout
        obs = np.asarray(observation, dtype=np.float32)
        d_max = layout.observation_space.shape[0]
        if obs.ndim != 2 or obs.shape[1] != d_max or obs.shape[0] % layout.n_agents != 0:
            raise ValueError(
                f"{type(self).__name__}.predict takes the (n_games * {layout.n_agents}, {d_max}) slot observations of "
                f"a multi-agent VecEnv of this game, got shape {obs.shape}"
            )
        n_games = obs.shape[0] // layout.n_agents
        if layout.discrete:
            actions = np.zeros(obs.shape[0], dtype=np.int64)
        else:
            actions = np.zeros((obs.shape[0], layout.action_space.shape[0]), dtype=np.float32)
        for g, members in enumerate(self.groups):
            slots = [np.arange(n_games) * layout.n_agents + i for i in members]
            own = np.concatenate([layout.unpad_observation(i, obs[s]) for i, s in zip(members, slots)])
            acts, _ = self.policies[g].predict(own, deterministic=deterministic)
            for k, (i, s) in enumerate(zip(members, slots)):
                actions[s] = layout.pad_action(i, acts[k * n_games : (k + 1) * n_games])
        return actions, None

    # ----------------------------------------------------------------------------------------------
    # checkpoints
    def _group_spaces(self, g: int) -> tuple[spaces.Space, spaces.Space]:
        first = self.groups[g][0]
        return self.agent_layout.observation_spaces[first], self.agent_layout.action_spaces[first]

    def _build_policies(self) -> None:
        self.policies = [
            make_policy(*self._group_spaces(g), self.net_arch, self.device) for g in range(len(self.groups))
        ]

    def save(self, path: str | os.PathLike) -> Path:
        """Write the policies and what rebuilds them to a ``.zip`` (``.zip`` is appended to a path without it).

        Like SB3's ``save``, an existing file at ``path`` is replaced. Demonstrations are never written into
        it; when they were given as a path or bundled name, that name is kept.
        """
        import sb3_magail

        self._check_trained()
        path = Path(path)
        if path.suffix != ".zip":
            path = path.with_name(path.name + ".zip")
        layout = self.agent_layout
        demos = self.demonstrations
        data = {
            "format": CHECKPOINT_FORMAT,
            "version": CHECKPOINT_VERSION,
            "class": type(self).__name__,
            "sb3_magail_version": sb3_magail.__version__,
            "task_id": self.task_id,
            "env_kwargs": self.env_kwargs,
            "agent_ids": list(layout.agent_ids),
            "roles": list(layout.roles),
            "share_groups": [list(g) for g in layout.share_groups],
            "observation_spaces": [_space_json(s) for s in layout.observation_spaces],
            "action_spaces": [_space_json(s) for s in layout.action_spaces],
            "groups": [list(g) for g in self.groups],
            "keywords": {k: getattr(self, k) for k in self._saved_keywords},
            "demonstrations": os.fspath(demos) if isinstance(demos, (str, os.PathLike)) else None,
        }
        try:
            text = json.dumps(data, sort_keys=True)
        except TypeError as exc:
            raise TypeError(f"{type(self).__name__}.save: a keyword is not JSON-serializable ({exc})") from None
        path.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(path, "w") as archive:
            archive.writestr("data.json", text)
            for g, policy in enumerate(self.policies):
                buffer = io.BytesIO()
                th.save(policy.state_dict(), buffer)
                archive.writestr(f"policy_{g}.pth", buffer.getvalue())
        return path

    @classmethod
    def load(cls: type[SelfBaseline], path: str | os.PathLike, env: str | VecEnv | None = None, device="auto"):
        """Rebuild a saved baseline.

        :param path: the ``.zip`` written by :meth:`save` (``.zip`` may be left off)
        :param env: a task id or VecEnv to attach (checked against the saved game); default the saved task
        :param device: torch device
        :raises ValueError: for a file that is not a baseline checkpoint of this class, or a mismatched ``env``
        """
        path = Path(path)
        if not path.exists() and path.suffix != ".zip" and path.with_name(path.name + ".zip").exists():
            path = path.with_name(path.name + ".zip")
        if not path.exists():
            raise FileNotFoundError(f"no baseline checkpoint at {path}")
        if not zipfile.is_zipfile(path):
            raise ValueError(f"{path} is not a {cls.__name__} checkpoint (not a zip archive)")
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            if "data.json" not in names:
                raise ValueError(f"{path} is not a sb3-magail baseline checkpoint (no data.json; an SB3 model?)")
            try:
                data = json.loads(archive.read("data.json"))
            except json.JSONDecodeError as exc:
                raise ValueError(f"{path}: data.json is not valid JSON ({exc})") from None
            if data.get("format") != CHECKPOINT_FORMAT or data.get("version") != CHECKPOINT_VERSION:
                raise ValueError(
                    f"{path} is not a {CHECKPOINT_FORMAT} checkpoint of version {CHECKPOINT_VERSION} "
                    f"(format {data.get('format')!r}, version {data.get('version')!r})"
                )
            if data.get("class") != cls.__name__:
                raise ValueError(
                    f"{path} holds a {data.get('class')} baseline; load it with that class, not {cls.__name__}"
                )
            states = []
            for g in range(len(data["groups"])):
                member = f"policy_{g}.pth"
                if member not in names:
                    raise ValueError(f"{path} lacks {member} (a damaged checkpoint)")
                states.append(th.load(io.BytesIO(archive.read(member)), map_location="cpu", weights_only=True))
        saved = AgentLayout(
            tuple(data["agent_ids"]),
            tuple(data["roles"]),
            tuple(_space_from_json(s) for s in data["observation_spaces"]),
            tuple(_space_from_json(s) for s in data["action_spaces"]),
            share_groups=tuple(tuple(g) for g in data["share_groups"]),
            task_id=data["task_id"],
        )
        keywords = dict(data["keywords"])
        model = cls(
            env if env is not None else (data["task_id"] or _no_env(path)),
            demonstrations=data.get("demonstrations"),
            device=device,
            **keywords,
        )
        if not model.agent_layout.same_game(saved):
            raise ValueError(
                f"{path} was saved for agents {list(saved.agent_ids)} with spaces {saved.observation_spaces} / "
                f"{saved.action_spaces}; the given environment's game differs ({model.agent_layout!r})"
            )
        if env is None:
            model.env_kwargs = dict(data["env_kwargs"])
        model.groups = tuple(tuple(g) for g in data["groups"])
        model._build_policies()
        for policy, state in zip(model.policies, states):
            policy.load_state_dict(state)
        model.trained = True
        return model


def _no_env(path: Path):
    raise ValueError(f"{path} was saved for a game that is not a registered task: pass env=<its VecEnv> to load()")


__all__ = ["DEFAULT_DEMO_EPISODES", "DEFAULT_NET_ARCH", "MultiAgentBaseline", "make_policy", "require_imitation"]
