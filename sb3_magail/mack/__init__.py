"""MACK: multi-agent ACKTR with decentralized actors and centralized critics."""

from sb3_magail.mack.mack import MACK
from sb3_magail.mack.policies import MACKPolicy, MlpPolicy

__all__ = ["MACK", "MACKPolicy", "MlpPolicy"]
