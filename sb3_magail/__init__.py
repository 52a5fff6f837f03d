"""sb3-magail: Multi-Agent Generative Adversarial Imitation Learning for Stable-Baselines3."""

import os

from sb3_magail.mack import MACK
from sb3_magail.magail import MAGAIL

with open(os.path.join(os.path.dirname(__file__), "version.txt")) as _file_handler:
    __version__ = _file_handler.read().strip()

__all__ = ["MACK", "MAGAIL", "__version__"]
