"""Saving and loading demonstrations as ``.npz`` files that load with ``allow_pickle=False``.

File layout (format ``sb3-magail-demonstrations``, version 1), all plain arrays, episodes concatenated in
order, agent ``i`` of the metadata's ``agent_ids``:

- ``metadata``: a 1-element unicode array holding :class:`DemonstrationMetadata` as JSON;
- ``format``: a 1-element unicode array holding ``{"format": ..., "version": ..., "episode_info": [...]}``;
- ``lengths`` (n_episodes,) int64 and ``terminal`` (n_episodes,) bool;
- ``obs_i`` (sum(T + 1), d_i) float32, ``acts_i`` (sum T,) int64 or (sum T, k_i) float32, ``rews_i`` (sum T,) float32.

An observation-only set (:func:`~sb3_magail.data.transforms.without_actions`) has no ``acts_i`` arrays and its
format record says ``"actions": false`` (a record without the key has actions, as every file written before).

Loading checks the file (pickled content, corrupt archives, missing arrays, inconsistent lengths, NaNs,
agents and spaces) and, when given an environment, that the demonstrations fit it
(:func:`check_compatible`).
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from sb3_magail.data.demonstrations import (
    DemonstrationError,
    DemonstrationMetadata,
    Demonstrations,
    MultiAgentEpisode,
    episode_context,
    space_from_json,
    space_to_json,
)
from sb3_magail.data.transforms import check_subsample, subsample_demonstrations
from sb3_magail.envs import AgentLayout, get_agent_layout, get_task

FORMAT_NAME = "sb3-magail-demonstrations"
FORMAT_VERSION = 1
#: folder of the demonstration sets shipped with the package
BUNDLED_DIR = Path(__file__).resolve().parent / "bundled"

_ZIP_MAGIC = b"PK\x03\x04"
_NPY_MAGIC = b"\x93NUMPY"


def bundled_path(task: str, expert: str | None = None) -> Path:
    """Path of the bundled demonstration set of a task (which may not exist).

    :param task: the task id
    :param expert: ``None`` for the set of the task's default expert, or an expert kind (``"mack"``: the MACK
        experts of the cooperative tasks, ``sb3_magail.experts.expert_spec``), whose set is ``<task>-<kind>.npz``
    """
    task_id = get_task(task).task_id
    if expert is None:
        return BUNDLED_DIR / f"{task_id}.npz"
    from sb3_magail.experts import expert_spec

    spec = expert_spec(task_id, expert)
    return BUNDLED_DIR / f"{spec.file_stem or task_id}.npz"


def save_demonstrations(path: str | os.PathLike, demos: Demonstrations, overwrite: bool = False) -> Path:
    """Write demonstrations to a compressed ``.npz`` (``.npz`` is appended to a path without it).

    :param path: destination file
    :param demos: the dataset
    :param overwrite: replace an existing file (otherwise ``FileExistsError``)
    :return: the path written
    """
    if not isinstance(demos, Demonstrations):
        raise TypeError(f"save_demonstrations takes a Demonstrations dataset, got {type(demos).__name__}")
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; pass overwrite=True to replace it")
    if len(demos) == 0:
        raise DemonstrationError("refusing to save an empty demonstration set")
    arrays: dict[str, np.ndarray] = {
        "metadata": np.array([demos.metadata.to_json()]),
        "format": np.array(
            [
                json.dumps(
                    {
                        "format": FORMAT_NAME,
                        "version": FORMAT_VERSION,
                        "episode_info": [dict(e.info) for e in demos],
                        **({} if demos.has_actions else {"actions": False}),
                    }
                )
            ]
        ),
        "lengths": np.array([e.length for e in demos], dtype=np.int64),
        "terminal": np.array([e.terminal for e in demos], dtype=bool),
    }
    for i, agent in enumerate(demos.agent_ids):
        arrays[f"obs_{i}"] = np.concatenate([e.observations[agent] for e in demos])
        if demos.has_actions:
            arrays[f"acts_{i}"] = np.concatenate([e.actions[agent] for e in demos])
        arrays[f"rews_{i}"] = np.concatenate([e.rewards[agent] for e in demos])
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)
    return path


def _resolve(path_or_name: str | os.PathLike) -> Path:
    path = Path(path_or_name)
    if path.exists():
        return path
    if isinstance(path_or_name, str) and os.sep not in path_or_name and not path_or_name.endswith(".npz"):
        try:
            bundled = bundled_path(path_or_name)
        except KeyError:
            pass
        else:
            if not bundled.exists():
                raise FileNotFoundError(
                    f"no bundled demonstrations for task {path_or_name!r} at {bundled}; generate them with "
                    "`sb3-magail collect-bundled` (the competitive tasks need their MACK expert checkpoints first)"
                )
            return bundled
    raise FileNotFoundError(f"no demonstration file {str(path_or_name)!r} (and it is not a task with bundled data)")


def _open_npz(path: Path) -> Mapping[str, np.ndarray]:
    try:
        with open(path, "rb") as f:
            head = f.read(8)
    except OSError as exc:  # a directory, no permission, an I/O error
        raise DemonstrationError(f"{path} cannot be read as a demonstration file: {exc}") from None
    if head.startswith(_NPY_MAGIC):
        raise DemonstrationError(f"{path} is a single .npy array, not an .npz demonstration file")
    if not head.startswith(_ZIP_MAGIC):
        if head[:1] == b"\x80":
            raise DemonstrationError(f"{path} is a pickle file: it contains pickled objects and is refused")
        raise DemonstrationError(f"{path} is not an .npz demonstration file (corrupt or another format)")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {}
            for key in npz.files:
                try:
                    arrays[key] = npz[key]
                except ValueError as exc:
                    if "allow_pickle" in str(exc) or "pickled" in str(exc):
                        raise DemonstrationError(
                            f"{path}: array {key!r} contains pickled objects and is refused (demonstration files "
                            "hold plain numeric arrays and JSON strings only)"
                        ) from None
                    raise
    except DemonstrationError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError) as exc:
        # a truncated archive, a damaged compressed stream (zlib), a CRC mismatch or an unreadable array header
        raise DemonstrationError(f"{path} is a corrupt .npz file: {exc}") from None
    return arrays


def _read_json(arrays: Mapping[str, np.ndarray], key: str, path: Path) -> str:
    value = arrays[key]
    if value.dtype.kind != "U" or value.shape != (1,):
        raise DemonstrationError(f"{path}: {key!r} must be a one-element string array, got {value.dtype} {value.shape}")
    return str(value[0])


def _check_space_records(metadata: DemonstrationMetadata, path: Path) -> None:
    """Every agent has one readable observation and action space record (:func:`space_from_json`)."""
    for kind, records in (("observation", metadata.observation_spaces), ("action", metadata.action_spaces)):
        for agent, record in zip(metadata.agent_ids, records):
            try:
                space_from_json(record)
            except DemonstrationError as exc:
                raise DemonstrationError(f"{path}: agent {agent!r}: {kind} space: {exc}") from None


def load_demonstrations(
    path_or_name: str | os.PathLike,
    n_episodes: int | None = None,
    env: Any = None,
    expert: str | None = None,
    subsample: int = 1,
) -> Demonstrations:
    """Load demonstrations from a file or a bundled set.

    :param path_or_name: an ``.npz`` written by :func:`save_demonstrations`, or a task id (``"coop-comm"``)
        for its bundled set ``sb3_magail/data/bundled/<task>.npz``
    :param n_episodes: keep the first ``n`` episodes (so 100/200/300/400 are nested); ``None`` keeps all
    :param env: check the demonstrations against this multi-agent VecEnv, :class:`AgentLayout` or task id
        (see :func:`check_compatible`)
    :param expert: with a task id, which expert's bundled set: ``None`` the default expert's, ``"mack"`` the MACK
        experts' (coop-nav and coop-comm: 400 stochastic episodes of MACK trained on the true reward, the paper's
        protocol; regenerated by ``python benchmarks/mack_experts.py``)
    :param subsample: keep every ``K``-th transition of each of those episodes (steps ``0, K, 2K, ...``, as Ho &
        Ermon 2016 subsample GAIL's demonstrations), episode boundaries and count kept; 1 (default) keeps all. What
        a subsampled set holds: :mod:`sb3_magail.data.transforms`
    :raises DemonstrationError: for files with pickled objects, corrupt or incomplete files, NaNs,
        inconsistent lengths, unknown agents, too few episodes, or a mismatch with ``env``
    """
    subsample = check_subsample(subsample)
    if expert is not None:
        if not isinstance(path_or_name, str):
            raise TypeError(f"expert={expert!r} selects a bundled set: pass a task id, not {path_or_name!r}")
        try:
            path = bundled_path(path_or_name, expert)
        except KeyError as exc:
            raise ValueError(f"expert={expert!r} needs a task id with that expert: {exc.args[0]}") from None
        if not path.exists():
            raise FileNotFoundError(
                f"no bundled {expert!r}-expert demonstrations for {path_or_name!r} at {path}; generate them with "
                f"`python benchmarks/mack_experts.py --tasks {get_task(path_or_name).task_id}`"
            )
    else:
        path = _resolve(path_or_name)
    arrays = _open_npz(path)
    missing = [k for k in ("metadata", "format", "lengths", "terminal") if k not in arrays]
    if missing:
        raise DemonstrationError(f"{path} is not a sb3-magail demonstration file: it lacks the arrays {missing}")
    try:
        fmt = json.loads(_read_json(arrays, "format", path))
    except json.JSONDecodeError as exc:
        raise DemonstrationError(f"{path}: the 'format' record is not valid JSON: {exc}") from None
    if not isinstance(fmt, dict) or fmt.get("format") != FORMAT_NAME:
        raise DemonstrationError(f"{path} is not a {FORMAT_NAME} file (format record {fmt!r})")
    if fmt.get("version") != FORMAT_VERSION:
        raise DemonstrationError(
            f"{path} has format version {fmt.get('version')}; this sb3-magail reads version {FORMAT_VERSION}"
        )
    try:
        metadata = DemonstrationMetadata.from_json(_read_json(arrays, "metadata", path))
    except DemonstrationError as exc:
        raise DemonstrationError(f"{path}: {exc}") from None
    _check_space_records(metadata, path)
    lengths = arrays["lengths"]
    terminal = arrays["terminal"]
    n_total = int(lengths.shape[0]) if lengths.ndim == 1 else -1
    if lengths.dtype != np.int64 or n_total < 0 or (lengths < 1).any():
        raise DemonstrationError(f"{path}: 'lengths' must be a 1-D int64 array of positive episode lengths")
    if terminal.dtype != bool or terminal.shape != (n_total,):
        raise DemonstrationError(f"{path}: 'terminal' must be a bool array with one flag per episode ({n_total})")
    if metadata.n_episodes != n_total:
        raise DemonstrationError(
            f"{path}: the metadata says {metadata.n_episodes} episodes but the arrays hold {n_total}"
        )
    infos = fmt.get("episode_info", [{}] * n_total)
    if not isinstance(infos, list) or len(infos) != n_total:
        raise DemonstrationError(f"{path}: 'episode_info' must list one record per episode ({n_total})")
    if n_episodes is not None:
        if not isinstance(n_episodes, (int, np.integer)) or n_episodes < 1:
            raise ValueError(f"n_episodes must be a positive integer or None, got {n_episodes!r}")
        if n_episodes > n_total:
            raise DemonstrationError(f"{path} holds {n_total} episodes; {n_episodes} were requested")
        n_keep = int(n_episodes)
    else:
        n_keep = n_total
    has_actions = fmt.get("actions", True)
    if not isinstance(has_actions, bool):
        raise DemonstrationError(f"{path}: the format record's 'actions' must be true or false, got {has_actions!r}")
    kinds = ("obs", "acts", "rews") if has_actions else ("obs", "rews")
    agent_keys = {k for k in arrays if k.split("_")[0] in ("obs", "acts", "rews")}
    expected = {f"{kind}_{i}" for i in range(len(metadata.agent_ids)) for kind in kinds}
    if agent_keys != expected:
        raise DemonstrationError(
            f"{path}: the per-agent arrays {sorted(agent_keys)} do not match the metadata's agents "
            f"{list(metadata.agent_ids)} (expected {sorted(expected)})"
        )
    steps = int(lengths.sum())
    ends = np.cumsum(lengths)
    starts = ends - lengths
    per_agent = []
    for i, agent in enumerate(metadata.agent_ids):
        obs, rews = arrays[f"obs_{i}"], arrays[f"rews_{i}"]
        acts = arrays[f"acts_{i}"] if has_actions else np.zeros(steps, np.int64)  # not kept: a shape check only
        for name, arr, rows in (
            ("observations", obs, steps + n_total),
            ("actions", acts, steps),
            ("rewards", rews, steps),
        ):
            if arr.ndim == 0 or arr.shape[0] != rows:
                raise DemonstrationError(
                    f"{path}: agent {agent!r} {name} have {arr.shape[0] if arr.ndim else 0} rows but the episode "
                    f"lengths {lengths.tolist()[:5]}{'...' if n_total > 5 else ''} need {rows}"
                )
        per_agent.append((obs, acts, rews))
    episodes = []
    for k in range(n_keep):
        s, e = int(starts[k]), int(ends[k])
        try:
            episodes.append(
                MultiAgentEpisode(
                    agent_ids=metadata.agent_ids,
                    observations={a: per_agent[i][0][s + k : e + k + 1] for i, a in enumerate(metadata.agent_ids)},
                    actions={a: per_agent[i][1][s:e] for i, a in enumerate(metadata.agent_ids)}
                    if has_actions
                    else None,
                    rewards={a: per_agent[i][2][s:e] for i, a in enumerate(metadata.agent_ids)},
                    terminal=bool(terminal[k]),
                    info=infos[k],
                )
            )
        except ValueError as exc:
            raise DemonstrationError(f"{path}: {episode_context(k, exc)}") from None
    try:
        demos = Demonstrations(episodes, metadata)
    except DemonstrationError as exc:
        raise DemonstrationError(f"{path}: {exc}") from None
    if env is not None:
        check_compatible(demos, env)
    return subsample_demonstrations(demos, subsample)


def _layout_of(env: Any) -> AgentLayout:
    if isinstance(env, AgentLayout):
        return env
    if isinstance(env, str):
        from sb3_magail.experts import task_layout

        return task_layout(env)
    return get_agent_layout(env)


def _same_game(recorded: str, actual: str) -> bool:
    if recorded == actual:
        return True
    try:
        game = get_task(recorded).game
    except KeyError:
        return False
    return game is not None and game == get_task(actual).game


def check_compatible(demos: Demonstrations, env: Any) -> None:
    """Refuse demonstrations that do not fit an environment: another task, other agents or other spaces.

    The backend is not compared (the PettingZoo and batched simulators are interchangeable), nor are the
    game keywords beyond what the spaces show. Variants of one game (tasks declaring the same ``game``, e.g.
    ``multiwalker-easy`` and ``multiwalker-hard``) accept each other's demonstrations.

    :param demos: the dataset
    :param env: a multi-agent VecEnv, an :class:`AgentLayout` or a task id
    :raises DemonstrationError: naming the mismatch
    """
    layout = _layout_of(env)
    meta = demos.metadata
    if meta.task_id is not None and layout.task_id is not None and not _same_game(meta.task_id, layout.task_id):
        raise DemonstrationError(
            f"these demonstrations are for task {meta.task_id!r} but the environment is task {layout.task_id!r}"
        )
    if tuple(meta.agent_ids) != tuple(layout.agent_ids):
        unknown = [a for a in meta.agent_ids if a not in layout.agent_ids]
        missing = [a for a in layout.agent_ids if a not in meta.agent_ids]
        raise DemonstrationError(
            f"the demonstrations' agents {list(meta.agent_ids)} differ from the environment's "
            f"{list(layout.agent_ids)} (unknown agents {unknown}, missing {missing})"
        )
    for kind, recorded, actual in (
        ("observation", meta.observation_spaces, layout.observation_spaces),
        ("action", meta.action_spaces, layout.action_spaces),
    ):
        for agent, rec, space in zip(meta.agent_ids, recorded, actual):
            if dict(rec) != space_to_json(space):
                raise DemonstrationError(
                    f"agent {agent!r}: the demonstrations' {kind} space {rec} differs from the environment's {space}"
                )


__all__ = ["BUNDLED_DIR", "bundled_path", "check_compatible", "load_demonstrations", "save_demonstrations"]
