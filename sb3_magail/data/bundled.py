"""How the bundled demonstration sets (``sb3_magail/data/bundled/<task>.npz``) were collected.

``sb3-magail collect-bundled`` regenerates them with these values; benchmarks that collect sets of their own
take the same protocol from here.
"""

from __future__ import annotations

#: collection seed of each bundled demonstration set
BUNDLED_SEEDS = {"coop-nav": 4000, "coop-comm": 4001, "keep-away": 4002, "predator-prey": 4003}
#: episodes (of 50 steps) in each bundled set of a particle task
BUNDLED_EPISODES = 400
#: game copies stepped together while collecting
BUNDLED_N_ENVS = 10

__all__ = ["BUNDLED_EPISODES", "BUNDLED_N_ENVS", "BUNDLED_SEEDS"]
