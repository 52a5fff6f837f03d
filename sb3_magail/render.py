"""Videos of episodes: frames of either backend, written as GIF or MP4, or a PNG strip (``sb3-magail render``).

:func:`render_episodes` takes what :func:`~sb3_magail.evaluation.evaluate` takes: a registered task, your own
PettingZoo game as a factory, or a multi-agent VecEnv. The PettingZoo backend's frames are the game's own
(``render_mode="rgb_array"``, e.g. mpe2's). The batched simulator has no pygame world: its frames are drawn from
its state in mpe2's colours by :func:`~sb3_magail.envs.batched.drawing.draw_particle_frame`. MP4 needs the
``video`` extra (imageio-ffmpeg); GIF and PNG need nothing beyond the core install.

>>> from sb3_magail.render import render_episodes
>>> frames = render_episodes("random", "coop-comm", n_episodes=1, backend="batched", size=64)
>>> len(frames), frames[0].shape  # one frame per step of a 50-step episode
(50, (64, 64, 3))
"""

from __future__ import annotations

import inspect
import os
from typing import Any

import numpy as np

from sb3_magail.common.optional import CORE, require
from sb3_magail.envs.batched.drawing import draw_particle_frame

#: frames per second of a written video (mpe2's ``render_fps`` is 10)
DEFAULT_FPS = 10


def _resize(frame: np.ndarray, size: int) -> np.ndarray:
    """Nearest-neighbour resize so that the longer side is ``size`` pixels (the aspect ratio is kept)."""
    h, w = frame.shape[:2]
    scale = size / max(h, w)
    out_h, out_w = max(1, round(h * scale)), max(1, round(w * scale))
    if (out_h, out_w) == (h, w):
        return frame
    rows = (np.arange(out_h) * h / out_h).astype(int)
    cols = (np.arange(out_w) * w / out_w).astype(int)
    return frame[rows][:, cols]


def _timeline(frame: np.ndarray, t: int, horizon: int) -> np.ndarray:
    """A 3-pixel bar along the bottom showing step ``t`` of ``horizon``, in alternating greys: consecutive
    frames always differ (GIF writers merge identical ones, which would change the frame count)."""
    frame = np.array(frame, dtype=np.uint8, copy=True)
    size = frame.shape[1]
    frame[-3:, : max(1, min(size, (t + 1) * size // max(horizon, 1)))] = 90 if t % 2 == 0 else 150
    return frame


def _wants_render_mode(factory: Any) -> bool:
    """Whether a game factory takes a ``render_mode`` keyword (by name or through ``**kwargs``)."""
    try:
        params = inspect.signature(factory).parameters.values()
    except (TypeError, ValueError):  # a builtin or C callable without a signature: do not guess
        return False
    return any(p.name == "render_mode" or p.kind is inspect.Parameter.VAR_KEYWORD for p in params)


def _render_vec_env(task: Any, seed: int | None, backend: str | None, env_kwargs: dict[str, Any]):
    """``(venv, backend, owned)``: a one-game VecEnv whose frames can be drawn, built as :func:`evaluate` builds
    one (through :func:`~sb3_magail.envs.make_vec_env`), or the caller's own VecEnv."""
    from stable_baselines3.common.vec_env import VecEnv

    from sb3_magail.envs import BACKENDS, get_task, make_vec_env
    from sb3_magail.envs.batched.vec_env import BatchedParticleVecEnv

    if backend is not None and backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; expected one of {BACKENDS}")
    if isinstance(task, VecEnv):
        if env_kwargs:
            raise TypeError(
                f"game keywords {sorted(env_kwargs)} apply when a task id or a factory is given, not a VecEnv"
            )
        own = "batched" if isinstance(getattr(task, "unwrapped", task), BatchedParticleVecEnv) else "pettingzoo"
        if backend is not None and backend != own:
            raise ValueError(f"backend={backend!r}, but the VecEnv given is a {own!r} one; leave backend unset")
        if seed is not None:
            task.seed(seed)
        return task, own, False
    if isinstance(task, str):
        spec = get_task(task)
        backend = backend or ("batched" if spec.batched else "pettingzoo")
        if backend == "batched" and not spec.batched:
            raise ValueError(
                f"the batched backend draws the particle tasks; render {spec.task_id!r} with backend='pettingzoo'"
            )
        source: Any = spec.task_id
    elif callable(task):
        if backend == "batched":
            raise ValueError(
                "the batched backend simulates the registered particle tasks only; a game factory is rendered by "
                "its own render(): backend='pettingzoo' (or leave backend unset)"
            )
        backend, source = "pettingzoo", task
        if "render_mode" not in env_kwargs and not _wants_render_mode(task):
            # a factory without a render_mode keyword builds its game as it likes; checked once the game is built
            return make_vec_env(source, n_envs=1, seed=seed, backend=backend, **env_kwargs), backend, True
    else:
        raise TypeError(
            "render_episodes takes a task id, a callable returning a PettingZoo ParallelEnv, or a multi-agent VecEnv "
            f"(what evaluate takes), got {type(task).__name__}"
        )
    if backend == "pettingzoo":
        env_kwargs = {"render_mode": "rgb_array", **env_kwargs}
    venv = make_vec_env(source, n_envs=1, seed=seed, backend=backend, **env_kwargs)
    return venv, backend, True


def render_episodes(
    policy: Any,
    task: Any,
    n_episodes: int = 1,
    seed: int | None = 0,
    backend: str | None = None,
    deterministic: bool = False,
    size: int = 350,
    progress: Any = None,
    **env_kwargs: Any,
) -> list[np.ndarray]:
    """Frames of ``n_episodes`` episodes of one game, one per step: the state after each reset and after every
    step but the last (the VecEnv resets a game as it ends), so an episode of ``T`` steps gives ``T`` frames.
    A bar along the bottom of each frame shows the step within the episode (of ``max_cycles`` when the game's
    keywords give it, else of the episode's own length).

    :param policy: anything :func:`sb3_magail.evaluation.evaluate` accepts (a model, ``"random"``, an expert, a
        ``{role or agent id: policy}`` mapping)
    :param task: what :func:`~sb3_magail.evaluation.evaluate` accepts: a registered task id, a callable
        returning a PettingZoo ``ParallelEnv`` (your own game; it is built with ``render_mode="rgb_array"``
        when it takes a ``render_mode`` keyword, and must otherwise build its game with that render mode), or a
        multi-agent VecEnv (its first game is drawn; a PettingZoo one needs games built with
        ``render_mode="rgb_array"``)
    :param n_episodes: episodes to draw
    :param seed: environment seed (and the random policy's); ``None`` leaves a given VecEnv's state alone
    :param backend: for a task id: ``"batched"`` (frames drawn from the simulator's state, the particle tasks)
        or ``"pettingzoo"`` (the game's own ``render()``, e.g. mpe2's); default: ``"batched"`` for the particle
        tasks, ``"pettingzoo"`` otherwise. A factory is always rendered through PettingZoo
    :param deterministic: greedy actions of a model
    :param size: the longer side of a frame in pixels (particle frames are square)
    :param progress: a callable taking the number of frames drawn so far (a progress bar's ``update``)
    :param env_kwargs: game keywords (``make_vec_env``'s) when a task id or a factory is given
    :return: RGB frames, uint8 (size, size, 3) for the particle tasks
    """
    from sb3_magail.envs import get_agent_layout
    from sb3_magail.policy_adapters import as_policy_fn, check_same_game

    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    if size < 16:
        raise ValueError(f"size must be at least 16 pixels, got {size}")
    venv, backend, owned = _render_vec_env(task, seed, backend, env_kwargs)
    try:
        layout = get_agent_layout(venv)
        check_same_game(policy, layout)
        if backend == "pettingzoo" and getattr(venv, "render_mode", None) != "rgb_array":
            raise ValueError(
                f"the game renders with render_mode={getattr(venv, 'render_mode', None)!r}; frames need "
                "render_mode='rgb_array': let the factory take a render_mode keyword (render_episodes passes "
                "'rgb_array') or build the game with render_mode='rgb_array'"
            )
        act = as_policy_fn(policy, layout, deterministic=deterministic, seed=seed)
        batched = backend == "batched"

        def frame() -> np.ndarray:
            if batched:
                simulator = venv.unwrapped
                return draw_particle_frame(simulator.scenario, simulator.state, 0, size=size)
            image = venv.get_images()[0]
            if image is None:
                raise ValueError("the game's render() returned None; it must return an RGB array (rgb_array mode)")
            return _resize(np.asarray(image), size)

        horizon = getattr(venv, "env_kwargs", {}).get("max_cycles")
        obs = venv.reset()
        frames: list[np.ndarray] = []
        for _ in range(n_episodes):
            episode: list[np.ndarray] = []
            while True:
                episode.append(frame())
                if progress is not None:
                    progress(1)
                obs, _, dones, _ = venv.step(act(obs))
                if dones[0]:
                    break
            length = int(horizon) if horizon else len(episode)
            frames += [_timeline(f, t, length) for t, f in enumerate(episode)]
    finally:
        if owned:
            venv.close()
    return frames


def write_video(frames: list[np.ndarray], path: str | os.PathLike, fps: int = DEFAULT_FPS) -> str:
    """Write frames as a GIF (looping) or an MP4 (H.264 through imageio-ffmpeg), chosen by the file's suffix."""
    path = os.fspath(path)
    suffix = os.path.splitext(path)[1].lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"the video file must end in .gif or .mp4, got {path!r}")
    if not frames:
        raise ValueError("no frames to write")
    imageio = require("imageio.v2", CORE, "writing videos")
    if suffix == ".mp4":
        require("imageio_ffmpeg", "video", "writing .mp4 videos (a .gif needs nothing more)")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    if suffix == ".gif":
        imageio.mimwrite(path, frames, format="GIF", duration=1000 / fps, loop=0)
    else:
        imageio.mimwrite(path, frames, fps=fps, macro_block_size=2)
    return path


def write_strip(frames: list[np.ndarray], path: str | os.PathLike, n_frames: int = 6, gap: int = 4) -> str:
    """Write ``n_frames`` evenly spaced frames (first and last included) side by side as one PNG."""
    imageio = require("imageio.v2", CORE, "writing images")
    path = os.fspath(path)
    if os.path.splitext(path)[1].lower() != ".png":
        raise ValueError(f"a frame strip is written as PNG, got {path!r}")
    if not frames or n_frames < 1:
        raise ValueError("no frames to write")
    picks = np.unique(np.linspace(0, len(frames) - 1, min(n_frames, len(frames))).round().astype(int))
    height = frames[0].shape[0]
    spacer = np.full((height, gap, 3), 180, dtype=np.uint8)  # grey: the frames are white
    parts: list[np.ndarray] = []
    for i in picks:
        parts += [frames[i], spacer]
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    imageio.imwrite(path, np.concatenate(parts[:-1], axis=1))
    return path
