"""Frames of the batched particle simulator, drawn from its state (it has no pygame world).

:func:`draw_particle_frame` draws the way mpe2's ``SimpleEnv.draw`` does: a white canvas, the camera scaled to the
farthest entity (``0.9 * pos / cam_range``), ``y`` pointing up, a circle of radius ``350 * size`` (on mpe2's
700-pixel canvas) per entity with a black border, in mpe2's colours (``reset_world`` of each scenario, times 200).
Agents are drawn before landmarks, as mpe2 draws ``world.entities``. mpe2's text line for a speaking agent
("speaker_0 sends B") is not drawn. :mod:`sb3_magail.render` writes these frames as videos.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_magail.envs.batched.scenarios import SimplePush, SimpleSpeakerListener, SimpleSpread, SimpleTag

#: mpe2's canvas (``SimpleEnv.width`` / ``height``)
MPE_CANVAS = 700


def entity_colors(scenario: Any, state: Any, game: int) -> np.ndarray:
    """mpe2's colour of every entity (agents, then landmarks) of one game, RGB in [0, 1], (n_entities, 3)."""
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


__all__ = ["MPE_CANVAS", "draw_particle_frame", "entity_colors"]
