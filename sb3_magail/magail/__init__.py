"""MAGAIL: discriminators, the discriminator-reward VecEnv wrapper, and the algorithm."""

from sb3_magail.magail.discriminators import (
    REWARD_TRANSFORMS,
    CentralizedDiscriminator,
    DecentralizedDiscriminator,
    JointSamples,
    MultiAgentDiscriminator,
    ZeroSumDiscriminator,
    make_discriminator,
    reward_from_logits,
)
from sb3_magail.magail.magail import MAGAIL
from sb3_magail.magail.reward_wrapper import DiscriminatorRewardWrapper, WrappedRewardLogger, discriminator_reward_fn
from sb3_magail.magail.symmetries import TASK_SYMMETRIES, SpeakerListenerSymmetries, SpreadSymmetries, task_symmetries

__all__ = [
    "MAGAIL",
    "REWARD_TRANSFORMS",
    "TASK_SYMMETRIES",
    "CentralizedDiscriminator",
    "DecentralizedDiscriminator",
    "DiscriminatorRewardWrapper",
    "JointSamples",
    "MultiAgentDiscriminator",
    "SpeakerListenerSymmetries",
    "SpreadSymmetries",
    "WrappedRewardLogger",
    "ZeroSumDiscriminator",
    "discriminator_reward_fn",
    "make_discriminator",
    "reward_from_logits",
    "task_symmetries",
]
