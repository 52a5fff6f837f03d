"""Test-wide settings: one torch thread (small MLPs; several test processes may share the machine)."""

import torch

torch.set_num_threads(1)


def record_discriminator_actions(model, monkeypatch) -> list:
    """Spy on ``model.discriminator.loss``: the returned list gets ``(expert_actions, generator_actions)`` of every
    discriminator update, so a test can check which actions the discriminator saw."""
    seen = []
    loss = model.discriminator.loss

    def spy(expert, generator, **kwargs):
        seen.append((expert.actions.clone(), generator.actions.clone()))
        return loss(expert, generator, **kwargs)

    monkeypatch.setattr(model.discriminator, "loss", spy)
    return seen
