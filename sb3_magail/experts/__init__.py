"""Experts: analytic ones for the cooperative particle tasks, MACK checkpoints for the competitive ones, and a
parameter-shared PPO checkpoint for ``multiwalker-easy``.

>>> from sb3_magail.experts import make_expert
>>> from sb3_magail.evaluation import evaluate
>>> expert = make_expert("coop-comm")
>>> evaluate(expert, "coop-comm", n_episodes=10, seed=0).team_mean > -20
True

An expert is anything :func:`sb3_magail.evaluation.evaluate` and
:func:`sb3_magail.data.collect_demonstrations` accept: the analytic experts are callables over the VecEnv's
padded observation batch with an SB3-style ``predict``; the competitive tasks' experts are
:class:`sb3_magail.MACK` models loaded from ``sb3_magail/experts/checkpoints/<task>.zip``; the multiwalker expert is
an SB3 PPO policy with its frozen observation normalization (:class:`~sb3_magail.experts.ppo.NormalizedPPOExpert`,
``checkpoints/multiwalker-easy.zip`` + ``.npz``, trained by ``benchmarks/multiwalker_expert.py``). Quality is
measured by ``sb3-magail experts-table`` (``docs/experts.md``; multiwalker: ``docs/multiwalker.md``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

from sb3_magail.envs import BACKENDS, AgentLayout, get_task, layout_of_game
from sb3_magail.experts.analytic import AnalyticExpert, CoopCommExpert, CoopNavExpert, plan_moves

#: folder of the trained expert checkpoints shipped with the package
CHECKPOINT_DIR = Path(__file__).resolve().parent / "checkpoints"


@dataclass(frozen=True)
class ExpertSpec:
    """A registered expert.

    :param task_id: the task it plays
    :param name: short name, recorded in demonstration metadata and the quality table
    :param kind: ``"analytic"`` (built from code), ``"mack"`` or ``"ppo"`` (loaded from a checkpoint)
    :param description: one line for tables and ``--help``
    :param build: for analytic experts, ``build(layout, **kwargs)`` returns the expert
    :param file_stem: name of its checkpoint (``<file_stem>.zip``) and bundled demonstrations (``<file_stem>.npz``)
        when it is not the task's default expert (default: the task id)
    """

    task_id: str
    name: str
    kind: str
    description: str
    build: Callable[..., Any] | None = None
    file_stem: str | None = None

    @property
    def checkpoint(self) -> Path | None:
        """Where a MACK or PPO expert's checkpoint lives (``None`` for analytic experts)."""
        if self.kind not in ("mack", "ppo"):
            return None
        return CHECKPOINT_DIR / f"{self.file_stem}.zip" if self.file_stem else checkpoint_path(self.task_id)

    @property
    def available(self) -> bool:
        """Whether :func:`make_expert` can build this expert now (a MACK or PPO expert needs its checkpoint)."""
        if self.kind == "ppo":
            return self.checkpoint is not None and all(
                self.checkpoint.with_suffix(s).exists() for s in (".zip", ".npz")
            )
        return self.kind == "analytic" or (self.checkpoint is not None and self.checkpoint.exists())


_EXPERTS: dict[str, ExpertSpec] = {
    "coop-nav": ExpertSpec(
        "coop-nav",
        CoopNavExpert.name,
        "analytic",
        "shared assignment of agents to landmarks + model-predictive discrete controller",
        CoopNavExpert,
    ),
    "coop-comm": ExpertSpec(
        "coop-comm",
        CoopCommExpert.name,
        "analytic",
        "speaker names the goal landmark; listener decodes it and steers with the same controller",
        CoopCommExpert,
    ),
    "keep-away": ExpertSpec("keep-away", "mack-keep-away", "mack", "MACK trained on the true reward"),
    "predator-prey": ExpertSpec("predator-prey", "mack-predator-prey", "mack", "MACK trained on the true reward"),
    "multiwalker-easy": ExpertSpec(
        "multiwalker-easy",
        "ppo-multiwalker-easy",
        "ppo",
        "SB3 PPO, one policy shared by the walkers, trained on the true reward (docs/experts.md)",
    ),
}
#: the registered experts, by task id (read-only view)
EXPERTS: Mapping[str, ExpertSpec] = MappingProxyType(_EXPERTS)

#: experts a task offers besides its default one, by task id and kind (``make_expert(task, expert=kind)``): the
#: paper's protocol for the cooperative tasks, MACK trained on the true reward (``benchmarks/mack_experts.py``)
_ALTERNATIVE_EXPERTS: dict[tuple[str, str], ExpertSpec] = {
    (task, "mack"): ExpertSpec(
        task,
        f"mack-{task}",
        "mack",
        "MACK trained on the true reward, the paper's expert protocol (benchmarks/mack_experts.py)",
        file_stem=f"{task}-mack",
    )
    for task in ("coop-nav", "coop-comm")
}
#: the alternative experts, by (task id, kind) (read-only view)
ALTERNATIVE_EXPERTS: Mapping[tuple[str, str], ExpertSpec] = MappingProxyType(_ALTERNATIVE_EXPERTS)


def checkpoint_path(task: str) -> Path:
    """Path of the shipped MACK checkpoint of a task (which may not exist yet)."""
    return CHECKPOINT_DIR / f"{get_task(task).task_id}.zip"


def expert_spec(task: str, expert: str | None = None) -> ExpertSpec:
    """The registered expert of a task id (or alias); ``KeyError`` listing the tasks that have one.

    :param task: the task
    :param expert: ``None`` for the task's default expert, or a kind (``"analytic"``, ``"mack"``, ``"ppo"``):
        the default one when it is of that kind, else one of :data:`ALTERNATIVE_EXPERTS`
    """
    task_id = get_task(task).task_id
    if task_id not in _EXPERTS:
        raise KeyError(f"no expert is registered for task {task_id!r}; experts exist for {sorted(_EXPERTS)}")
    default = _EXPERTS[task_id]
    if expert is None or expert == default.kind:
        return default
    if (task_id, expert) in _ALTERNATIVE_EXPERTS:
        return _ALTERNATIVE_EXPERTS[(task_id, expert)]
    kinds = [default.kind] + [k for t, k in _ALTERNATIVE_EXPERTS if t == task_id]
    raise KeyError(f"task {task_id!r} has no {expert!r} expert; its experts are {kinds}")


def task_layout(task: str, env_kwargs: Mapping[str, Any] | None = None) -> AgentLayout:
    """The agent layout (one game) of a registered task, read from a probe PettingZoo game."""
    spec = get_task(task)
    game = spec.make_parallel_env(**dict(env_kwargs or {}))
    try:
        return layout_of_game(game, task=spec)
    finally:
        game.close()


def load_mack_expert(task: str, path: str | Path | None = None, device: str = "cpu") -> Any:
    """Load a MACK expert checkpoint.

    :param task: the task id
    :param path: the ``.zip`` (default: the shipped ``sb3_magail/experts/checkpoints/<task>.zip``)
    :param device: torch device for the loaded model
    :raises FileNotFoundError: when the checkpoint does not exist, naming the command that trains it
    """
    task_id = get_task(task).task_id
    path = Path(path) if path is not None else checkpoint_path(task_id)
    if not path.exists():
        raise FileNotFoundError(
            f"no MACK expert checkpoint for task {task_id!r} at {path}; train one with `sb3-magail train-expert "
            f"{task_id} --out {path}`"
        )
    try:
        from sb3_magail.mack import MACK
    except ImportError as exc:
        raise ImportError(f"loading the {task_id!r} expert checkpoint needs sb3_magail.mack.MACK: {exc}") from exc
    return MACK.load(path, device=device)


def make_expert(
    task: str,
    backend: str = "pettingzoo",
    env_kwargs: Mapping[str, Any] | None = None,
    checkpoint: str | Path | None = None,
    expert: str | None = None,
    **expert_kwargs: Any,
) -> Any:
    """The expert of a particle task, as a policy :func:`~sb3_magail.evaluation.evaluate` accepts.

    The analytic experts read observations only, so the same object plays on every backend (``backend`` is
    validated for symmetry with :func:`~sb3_magail.envs.make_vec_env`); MACK experts are loaded on the CPU.

    :param task: ``"coop-nav"``, ``"coop-comm"``, ``"keep-away"``, ``"predator-prey"`` or ``"multiwalker-easy"``
        (aliases resolve)
    :param backend: ``"pettingzoo"`` or ``"batched"``
    :param env_kwargs: game keywords overriding the task's protocol, used to check that the analytic expert
        understands the observations (e.g. ``{"N": 4}`` for navigation with four agents)
    :param checkpoint: a MACK expert's ``.zip`` instead of the shipped one
    :param expert: which of the task's experts (see :func:`expert_spec`): ``None`` the default one, ``"mack"``
        the MACK expert of the cooperative tasks (the paper's protocol)
    :param expert_kwargs: keywords of the analytic expert's constructor (controller and assignment options)
    :raises FileNotFoundError: for a MACK expert whose checkpoint is missing
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; expected one of {BACKENDS}")
    spec = expert_spec(task, expert)
    if spec.kind == "analytic":
        if checkpoint is not None:
            raise ValueError(f"the {spec.task_id!r} expert is analytic and has no checkpoint")
        return spec.build(task_layout(spec.task_id, env_kwargs), **expert_kwargs)  # type: ignore[misc]
    if expert_kwargs:
        raise TypeError(f"unexpected keywords {sorted(expert_kwargs)} for the {spec.kind} expert of {spec.task_id!r}")
    if spec.kind == "ppo":
        from sb3_magail.experts.ppo import NormalizedPPOExpert

        stem = Path(checkpoint) if checkpoint is not None else spec.checkpoint
        if not all(stem.with_suffix(s).exists() for s in (".zip", ".npz")):  # type: ignore[union-attr]
            raise FileNotFoundError(
                f"no PPO expert checkpoint for task {spec.task_id!r} at {stem}(.zip/.npz); train one with "
                "`python benchmarks/multiwalker_expert.py` and bundle it with its --bundle option"
            )
        return NormalizedPPOExpert.load(stem, name=spec.name)  # type: ignore[arg-type]
    if spec.file_stem is not None and checkpoint is None:
        if not spec.checkpoint.exists():  # type: ignore[union-attr]
            raise FileNotFoundError(
                f"no {spec.name} checkpoint at {spec.checkpoint}; train it with "
                f"`python benchmarks/mack_experts.py --tasks {spec.task_id}`"
            )
        checkpoint = spec.checkpoint
    model = load_mack_expert(spec.task_id, checkpoint)
    if spec.file_stem is not None:
        model.name = spec.name  # recorded in the demonstrations it collects
    return model


def expert_name(expert: Any) -> str:
    """A short name for an expert object (its ``name`` attribute, else its class name)."""
    name = getattr(expert, "name", None)
    if isinstance(name, str) and name:
        return name
    if isinstance(expert, str):
        return expert
    return type(expert).__name__


__all__ = [
    "ALTERNATIVE_EXPERTS",
    "CHECKPOINT_DIR",
    "EXPERTS",
    "AnalyticExpert",
    "CoopCommExpert",
    "CoopNavExpert",
    "ExpertSpec",
    "checkpoint_path",
    "expert_name",
    "expert_spec",
    "load_mack_expert",
    "make_expert",
    "plan_moves",
    "task_layout",
]
