"""Symmetry augmentation of joint samples: the task's exact symmetries applied to demonstrations.

A few hundred expert episodes are few for a network to generalize from (behaviour cloning memorizes them and
MAGAIL's discriminator too: ``docs/magail.md``, "Conventions" and "Why MAGAIL stalls on coop-nav"). When the game
is symmetric, every transformed sample is as valid a demonstration as the original, so each minibatch can be
drawn from the whole orbit of the data instead of the data alone.

``MAGAIL(..., augment="symmetries")`` applies a fresh random element of the task's group to every joint
sample of every behaviour-cloning and discriminator minibatch (expert and generator samples alike, so the
discriminator also becomes invariant). Only tasks declared in :data:`TASK_SYMMETRIES` have one (coop-nav,
coop-comm).

Cooperative navigation (``simple_spread``, ``N`` agents and ``N`` landmarks) has three symmetries:

- the square's 8 rotations and reflections (dihedral group D4) about the origin: mpe2 has no walls, draws the
  initial positions uniformly from ``[-1, 1]^2``, moves the agents with isotropic dynamics and scores them with
  Euclidean distances, and its 4 movement actions map onto each other;
- relabelling the landmarks (the reward covers every landmark alike);
- relabelling the agents (all agents share role, reward and dynamics).

Each agent observes ``[v, p, l_1 - p, .., l_N - p, o_1 - p, .., o_{N-1} - p, c_1, .., c_{N-1}]`` (mpe2's
``simple_spread.observation``: own velocity and position, landmarks, the *other* agents in index order, and their
2-d communication, which navigation agents never use). A transformed joint sample rotates every spatial vector
(not the communication), permutes the landmark blocks of every agent the same way, moves agent ``pi(i)``'s
observation to slot ``i`` with its other-agent blocks re-ordered for its new index, and maps each action to the
one pushing in the rotated direction. The analytic expert is equivariant under them up to ties;
``tests/test_symmetries.py`` checks the transform against it on randomly drawn transforms.

Cooperative communication (``simple_speaker_listener``: a static speaker who sees the goal landmark's colour,
a listener who moves) has two:

- the same D4, acting on the listener's velocity and landmark vectors and on its movement actions (the
  speaker has no spatial input or output);
- relabelling the landmarks together with the message symbols: landmark ``k``'s colour is ``0.15 + 0.5 e_k``,
  so a relabelling ``sigma`` permutes the speaker's colour channels, the listener's landmark blocks and its
  received-message channels alike, and the speaker's word for old landmark ``k`` becomes the new index of ``k``.
  This keeps the expert's protocol (say the goal's index) intact, so the 48 transforms are symmetries of the
  expert, not only of the game.
"""

from __future__ import annotations

from collections.abc import Callable

import torch as th

from sb3_magail.envs.layout import AgentLayout
from sb3_magail.experts.analytic import MOVE_DIRECTIONS
from sb3_magail.magail.discriminators import JointSamples

#: unit force direction of mpe2's discrete movement actions [no_action, left, right, down, up]
_MOVE_DIRECTIONS = th.as_tensor(MOVE_DIRECTIONS, dtype=th.float32)


def _dihedral_matrices() -> th.Tensor:
    """(8, 2, 2): the rotations and reflections of the square (diagonal sign flips, with and without the swap)."""
    mats = []
    for swap in (False, True):
        for sx in (1.0, -1.0):
            for sy in (1.0, -1.0):
                m = th.tensor([[sx, 0.0], [0.0, sy]])
                mats.append(m @ th.tensor([[0.0, 1.0], [1.0, 0.0]]) if swap else m)
    return th.stack(mats)


def _action_maps(mats: th.Tensor) -> th.Tensor:
    """(8, 5): the action whose force is ``M e(a)`` for each matrix ``M`` and action ``a``."""
    out = th.empty(len(mats), len(_MOVE_DIRECTIONS), dtype=th.long)
    for k, m in enumerate(mats):
        moved = _MOVE_DIRECTIONS @ m.T
        match = (moved[:, None, :] - _MOVE_DIRECTIONS[None, :, :]).abs().sum(-1) < 1e-6  # (5, 5)
        out[k] = match.float().argmax(dim=1)
    return out


def _random_permutations(n_samples: int, n: int, generator: th.Generator | None) -> th.Tensor:
    """(n_samples, n) uniformly random permutations of ``0..n-1``, drawn on the CPU."""
    return th.rand(n_samples, n, generator=generator).argsort(dim=1)


class SpreadSymmetries:
    """Random D4 x landmark-relabelling x agent-relabelling transforms of cooperative-navigation joint samples.

    :param layout: the game's agent layout: ``N`` agents with ``6 N``-dimensional observations and 5 discrete
        actions (mpe2's ``simple_spread`` with ``continuous_actions=False``)
    :raises ValueError: for any other layout
    """

    def __init__(self, layout: AgentLayout) -> None:
        n = layout.n_agents
        if not layout.discrete or any(d != 6 * n for d in layout.obs_dims) or any(a != 5 for a in layout.action_dims):
            raise ValueError(
                "the navigation symmetries need N agents with 6N-dimensional observations and 5 discrete actions "
                f"(simple_spread), got {n} agents with observation sizes {list(layout.obs_dims)} and action sizes "
                f"{list(layout.action_dims)}"
            )
        self.n = n
        self.mats = _dihedral_matrices()
        self.action_maps = _action_maps(self.mats)
        # other-agent position lookup: in agent q's observation, agent r != q is block r - (r > q)
        q = th.arange(n)[:, None]
        r = th.arange(n)[None, :]
        self.other_block = r - (r > q).long()  # (n, n); the diagonal is unused
        # slot i's other agents, by new index: j != i, ascending
        self.others_of = th.stack([th.cat([th.arange(i), th.arange(i + 1, n)]) for i in range(n)])  # (n, n-1)

    def __call__(self, samples: JointSamples, generator: th.Generator | None = None) -> JointSamples:
        """A random transform per joint sample.

        :param samples: joint samples in slot form
        :param generator: a CPU random generator (default: torch's global one)
        """
        n = self.n
        device = samples.obs.device
        n_samples = len(samples) // n
        obs = samples.obs.reshape(n_samples, n, 3 * n, 2)
        actions = samples.actions.reshape(n_samples, n)
        mats = self.mats.to(device=device, dtype=obs.dtype)
        k = th.randint(0, len(mats), (n_samples,), generator=generator).to(device)
        n_spatial = 2 + n + (n - 1)  # velocity, position, landmarks, other agents
        spatial = th.einsum("bij,banj->bani", mats[k], obs[:, :, :n_spatial])
        vel_pos, landmarks, others = spatial[:, :, :2], spatial[:, :, 2 : 2 + n], spatial[:, :, 2 + n :]
        comm = obs[:, :, n_spatial:]
        # landmarks: block j of every agent becomes old block sigma(j)
        sigma = _random_permutations(n_samples, n, generator).to(device)
        landmarks = th.gather(landmarks, 2, sigma[:, None, :, None].expand(-1, n, -1, 2))
        # agents: slot i gets old agent pi(i); its other agents, new indices j != i ascending, are old pi(j)
        pi = _random_permutations(n_samples, n, generator).to(device)
        rows = th.arange(n_samples, device=device)[:, None]
        vel_pos, landmarks, others, comm = (x[rows, pi] for x in (vel_pos, landmarks, others, comm))
        new_j = self.others_of.to(device)
        old_self = pi[:, :, None].expand(-1, -1, n - 1)  # (B, n, n-1): old index of slot i's own agent
        old_other = th.gather(pi, 1, new_j.reshape(1, -1).expand(n_samples, -1)).reshape(n_samples, n, n - 1)
        block = self.other_block.to(device)[old_self, old_other]  # position of old_other in old_self's list
        index = block[..., None].expand(-1, -1, -1, 2)
        others, comm = th.gather(others, 2, index), th.gather(comm, 2, index)
        new_obs = th.cat([vel_pos, landmarks, others, comm], dim=2).reshape(n_samples * n, 6 * n)
        new_actions = self.action_maps.to(device)[k[:, None], actions[rows, pi]].reshape(-1)
        return JointSamples(new_obs.to(samples.obs.dtype), new_actions.to(samples.actions.dtype))


class SpeakerListenerSymmetries:
    """Random D4 x landmark-and-message-relabelling transforms of cooperative-communication joint samples.

    :param layout: the game's agent layout: a ``speaker`` (observation 3, ``Discrete(3)``) and a ``listener``
        (observation 11, ``Discrete(5)``), mpe2's ``simple_speaker_listener`` with discrete actions
    :raises ValueError: for any other layout
    """

    def __init__(self, layout: AgentLayout) -> None:
        roles = dict(zip(layout.roles, range(layout.n_agents)))
        if (
            not layout.discrete
            or layout.n_agents != 2
            or set(roles) != {"speaker", "listener"}
            or (layout.obs_dims[roles["speaker"]], layout.action_dims[roles["speaker"]]) != (3, 3)
            or (layout.obs_dims[roles["listener"]], layout.action_dims[roles["listener"]]) != (11, 5)
        ):
            raise ValueError(
                "the communication symmetries need a speaker (observation 3, 3 discrete actions) and a listener "
                f"(observation 11, 5 discrete actions) (simple_speaker_listener), got roles {list(layout.roles)} "
                f"with observation sizes {list(layout.obs_dims)} and action sizes {list(layout.action_dims)}"
            )
        self.speaker, self.listener = roles["speaker"], roles["listener"]
        self.mats = _dihedral_matrices()
        self.action_maps = _action_maps(self.mats)

    def __call__(self, samples: JointSamples, generator: th.Generator | None = None) -> JointSamples:
        """A random transform per joint sample.

        :param samples: joint samples in slot form
        :param generator: a CPU random generator (default: torch's global one)
        """
        device = samples.obs.device
        n_samples = len(samples) // 2
        obs = samples.obs.reshape(n_samples, 2, -1).clone()
        actions = samples.actions.reshape(n_samples, 2).clone()
        mats = self.mats.to(device=device, dtype=obs.dtype)
        k = th.randint(0, len(mats), (n_samples,), generator=generator).to(device)
        sigma = _random_permutations(n_samples, 3, generator).to(device)  # new landmark j is old sigma(j)
        spk, lis = self.speaker, self.listener
        # listener: [velocity, landmark 0..2] rotated; landmark blocks and message channels relabelled
        spatial = th.einsum("bij,bnj->bni", mats[k], obs[:, lis, :8].reshape(n_samples, 4, 2))
        landmarks = th.gather(spatial[:, 1:], 1, sigma[:, :, None].expand(-1, -1, 2))
        obs[:, lis, :8] = th.cat([spatial[:, :1], landmarks], dim=1).reshape(n_samples, 8)
        obs[:, lis, 8:11] = th.gather(obs[:, lis, 8:11], 1, sigma)
        actions[:, lis] = self.action_maps.to(device)[k, actions[:, lis]]
        # speaker: colour channels relabelled; the word for old landmark k becomes k's new index
        obs[:, spk, :3] = th.gather(obs[:, spk, :3], 1, sigma)
        actions[:, spk] = th.gather(sigma.argsort(dim=1), 1, actions[:, spk : spk + 1].long()).squeeze(1)
        return JointSamples(obs.reshape(samples.obs.shape), actions.reshape(-1).to(samples.actions.dtype))


#: task id -> factory of its symmetry augmentation ``JointSamples -> JointSamples``
TASK_SYMMETRIES: dict[str, Callable[[AgentLayout], Callable[..., JointSamples]]] = {
    "coop-nav": SpreadSymmetries,
    "coop-comm": SpeakerListenerSymmetries,
}


def task_symmetries(layout: AgentLayout) -> Callable[..., JointSamples]:
    """The symmetry augmentation of the layout's registered task.

    :raises ValueError: for a game that is not a registered task, or a task without declared symmetries
    """
    task = layout.task_id
    if task not in TASK_SYMMETRIES:
        known = ", ".join(sorted(TASK_SYMMETRIES))
        where = "a game that is not a registered task" if task is None else f"task {task!r}"
        raise ValueError(f"augment='symmetries' needs a task with declared symmetries ({known}); got {where}")
    return TASK_SYMMETRIES[task](layout)


__all__ = ["TASK_SYMMETRIES", "SpeakerListenerSymmetries", "SpreadSymmetries", "task_symmetries"]
