"""sb3-magail: Multi-Agent Generative Adversarial Imitation Learning for Stable-Baselines3."""

from sb3_magail.mack import MACK
from sb3_magail.magail import MAGAIL
from sb3_magail.version import __version__

__all__ = ["MACK", "MAGAIL", "__version__"]
