"""Videos of episodes: frames of either backend, written as GIF or MP4, or a PNG strip (``sb3-magail render``).

The PettingZoo backend's frames are mpe2's own (``render_mode="rgb_array"``). The batched simulator has no
pygame world, so :func:`draw_particle_frame` draws its frames from its own state the way mpe2's
``SimpleEnv.draw`` does: a white canvas, the camera scaled to the farthest entity (``0.9 * pos / cam_range``),
``y`` pointing up, a circle of radius ``350 * size`` (on mpe2's 700-pixel canvas) per entity with a black
border, in mpe2's colours (``reset_world`` of each scenario, times 200). Agents are drawn before landmarks, as
mpe2 draws ``world.entities``. mpe2's text line for a speaking agent ("speaker_0 sends B") is not drawn.

>>> from sb3_magail.render import render_episodes
>>> frames = render_episodes("random", "coop-comm", n_episodes=1, backend="batched", size=64)
>>> len(frames), frames[0].shape  # one frame per step of a 50-step episode
(50, (64, 64, 3))
"""

from __future__ import annotations

import itertools
import os
from typing import Any

import numpy as np

#: mpe2's canvas (``SimpleEnv.width`` / ``height``)
MPE_CANVAS = 700
#: frames per second of a written video (mpe2's ``render_fps`` is 10)
DEFAULT_FPS = 10


def entity_colors(scenario: Any, state: Any, game: int) -> np.ndarray:
    """mpe2's colour of every entity (agents, then landmarks) of one game, RGB in [0, 1], (n_entities, 3)."""
    from sb3_magail.envs.batched.scenarios import SimplePush, SimpleSpeakerListener, SimpleSpread, SimpleTag

    n_agents, n_entities = scenario.n_agents, scenario.world.n_entities
    colors = np.full((n_entities, 3), 0.25)
    goal = int(state.goal[game])
    if isinstance(scenario, SimpleSpread):
        colors[:n_agents] = [0.35, 0.35, 0.85]  # simple_spread.reset_world; landmarks 0.25 grey
    elif isinstance(scenario, SimpleSpeakerListener):
        colors[n_agents:] = scenario.LANDMARK_COLORS
        colors[1] = scenario.LANDMARK_COLORS[goal] + 0.45  # the listener (goal_a) wears its goal's colour
    elif isinstance(scenario, SimplePush):
        colors[n_agents:] = scenario.landmark_colors
        colors[0] = [0.75, 0.25, 0.25]  # the adversary
        colors[1] = scenario.agent_colors[goal]
    elif isinstance(scenario, SimpleTag):
        n_adv = sum(a.startswith("adversary") for a in scenario.agent_ids)
        colors[:n_adv] = [0.85, 0.35, 0.35]
        colors[n_adv:n_agents] = [0.35, 0.85, 0.35]
    else:
        raise TypeError(f"no colours known for the batched scenario {type(scenario).__name__}")
    return colors


def draw_particle_frame(scenario: Any, state: Any, game: int = 0, size: int = MPE_CANVAS) -> np.ndarray:
    """One game of a batched particle world as an RGB frame, (size, size, 3) uint8 (see the module docstring)."""
    pos = np.asarray(state.pos[game], dtype=np.float64)
    cam_range = float(np.max(np.abs(pos)))
    cam_range = cam_range if cam_range > 0 else 1.0
    scale = size / MPE_CANVAS
    centres = np.empty_like(pos)
    centres[:, 0] = pos[:, 0] / cam_range * (size / 2) * 0.9 + size / 2
    centres[:, 1] = -pos[:, 1] / cam_range * (size / 2) * 0.9 + size / 2
    radii = scenario.world.size * 350 * scale
    colors = np.clip(entity_colors(scenario, state, game) * 200, 0, 255)
    frame = np.full((size, size, 3), 255, dtype=np.uint8)
    border = max(1.0, scale)
    for (cx, cy), r, color in zip(centres, radii, colors):
        # only the circle's bounding box is touched
        x0, x1 = max(int(cx - r) - 1, 0), min(int(cx + r) + 2, size)
        y0, y1 = max(int(cy - r) - 1, 0), min(int(cy + r) + 2, size)
        if x0 >= x1 or y0 >= y1:
            continue
        ys, xs = np.mgrid[y0:y1, x0:x1].astype(np.float64) + 0.5
        dist = np.hypot(xs - cx, ys - cy)
        box = frame[y0:y1, x0:x1]
        box[dist <= r] = color.astype(np.uint8)
        box[(dist <= r) & (dist > r - border)] = 0
    return frame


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


def render_episodes(
    policy: Any,
    task: str,
    n_episodes: int = 1,
    seed: int = 0,
    backend: str = "batched",
    deterministic: bool = False,
    size: int = 350,
    progress: Any = None,
) -> list[np.ndarray]:
    """Frames of ``n_episodes`` episodes of one game, one per step: the state after each reset and after every
    step but the last (the VecEnv resets a game as it ends), so an episode of ``T`` steps gives ``T`` frames.
    A bar along the bottom of each frame shows the step within the episode.

    :param policy: anything :func:`sb3_magail.evaluation.evaluate` accepts (a model, ``"random"``, an expert, a
        ``{role: policy}`` mapping)
    :param task: a registered task (the batched backend draws the particle tasks; the PettingZoo backend
        renders any task whose game has an ``rgb_array`` render mode, e.g. multiwalker)
    :param n_episodes: episodes to draw
    :param seed: environment seed (and the random policy's)
    :param backend: ``"batched"`` (frames drawn from the simulator's state) or ``"pettingzoo"`` (mpe2's own)
    :param deterministic: greedy actions of a model
    :param size: the longer side of a frame in pixels (particle frames are square)
    :param progress: a callable taking the number of frames drawn so far (a progress bar's ``update``)
    :return: RGB frames, uint8 (size, size, 3) for the particle tasks
    """
    from sb3_magail.envs import get_task, make_vec_env
    from sb3_magail.evaluation import as_policy_fn

    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    if size < 16:
        raise ValueError(f"size must be at least 16 pixels, got {size}")
    spec = get_task(task)
    if backend == "batched" and not spec.batched:
        raise ValueError(
            f"the batched backend draws the particle tasks; render {spec.task_id!r} with backend='pettingzoo'"
        )
    kwargs = {"render_mode": "rgb_array"} if backend == "pettingzoo" else {}
    venv = make_vec_env(spec.task_id, n_envs=1, seed=seed, backend=backend, **kwargs)
    try:
        act = as_policy_fn(policy, venv.agent_layout, deterministic=deterministic, seed=seed)

        def frame() -> np.ndarray:
            if backend == "batched":
                return draw_particle_frame(venv.scenario, venv.state, 0, size=size)
            return _resize(np.asarray(venv.get_images()[0]), size)

        horizon = int(venv.env_kwargs.get("max_cycles", 500))
        obs = venv.reset()
        frames: list[np.ndarray] = []
        for _ in range(n_episodes):
            for t in itertools.count():
                frames.append(_timeline(frame(), t, horizon))
                if progress is not None:
                    progress(1)
                obs, _, dones, _ = venv.step(act(obs))
                if dones[0]:
                    break
    finally:
        venv.close()
    return frames


def write_video(frames: list[np.ndarray], path: str | os.PathLike, fps: int = DEFAULT_FPS) -> str:
    """Write frames as a GIF (looping) or an MP4 (H.264 through imageio-ffmpeg), chosen by the file's suffix."""
    try:
        import imageio.v2 as imageio
    except ImportError as exc:
        raise ImportError("writing videos needs imageio: pip install 'sb3-magail[notebooks]'") from exc
    path = os.fspath(path)
    suffix = os.path.splitext(path)[1].lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"the video file must end in .gif or .mp4, got {path!r}")
    if not frames:
        raise ValueError("no frames to write")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    if suffix == ".gif":
        imageio.mimwrite(path, frames, format="GIF", duration=1000 / fps, loop=0)
    else:
        imageio.mimwrite(path, frames, fps=fps, macro_block_size=2)
    return path


def write_strip(frames: list[np.ndarray], path: str | os.PathLike, n_frames: int = 6, gap: int = 4) -> str:
    """Write ``n_frames`` evenly spaced frames (first and last included) side by side as one PNG."""
    try:
        import imageio.v2 as imageio
    except ImportError as exc:
        raise ImportError("writing images needs imageio: pip install imageio") from exc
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
