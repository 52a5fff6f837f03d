"""Symmetry augmentation: coop-nav's D4 x landmark x agent relabellings, coop-comm's D4 x landmark-and-message
relabellings."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from sb3_magail import MAGAIL
from sb3_magail.data import load_demonstrations, to_flat_arrays
from sb3_magail.envs import make_vec_env
from sb3_magail.experts import make_expert
from sb3_magail.magail import JointSamples, SpeakerListenerSymmetries, SpreadSymmetries, task_symmetries


@pytest.fixture(scope="module")
def nav_samples():
    demos = load_demonstrations("coop-nav", n_episodes=20)
    return demos.layout(), JointSamples.from_flat(to_flat_arrays(demos))


@pytest.fixture(scope="module")
def comm_samples():
    demos = load_demonstrations("coop-comm", n_episodes=20)
    return demos.layout(), JointSamples.from_flat(to_flat_arrays(demos))


def entities(obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """Absolute agent and landmark positions, (B, 3, 2) each, as every agent sees them: (B, viewer, ...)."""
    o = obs.reshape(-1, 3, 18)
    pos = o[:, :, 2:4]
    landmarks = pos[:, :, None, :] + o[:, :, 4:10].reshape(-1, 3, 3, 2)
    others = pos[:, :, None, :] + o[:, :, 10:14].reshape(-1, 3, 2, 2)
    return pos, landmarks, others


def test_transformed_samples_are_consistent_games(nav_samples):
    """Every agent of a transformed sample sees the same landmarks and the others where they are; distances kept."""
    layout, samples = nav_samples
    th.manual_seed(0)
    out = SpreadSymmetries(layout)(samples)
    assert out.obs.shape == samples.obs.shape and out.actions.shape == samples.actions.shape
    pos, landmarks, others = entities(out.obs)
    th.testing.assert_close(landmarks, landmarks[:, :1].expand_as(landmarks), atol=1e-5, rtol=0)
    expected_others = th.stack([pos[:, [1, 2]], pos[:, [0, 2]], pos[:, [0, 1]]], dim=1)
    th.testing.assert_close(others, expected_others, atol=1e-5, rtol=0)
    # an isometry: the multiset of agent-landmark distances of each sample is unchanged
    p0, l0, _ = entities(samples.obs)

    def distances(p, lm):
        return th.cdist(p, lm[:, 0]).reshape(len(p), -1).sort(dim=1).values

    th.testing.assert_close(distances(pos, landmarks), distances(p0, l0), atol=1e-5, rtol=0)
    assert not th.allclose(out.obs, samples.obs)  # something moved


@pytest.mark.parametrize("task", ["coop-nav", "coop-comm"])
def test_analytic_expert_is_equivariant(request, task):
    """The expert's action on a transformed observation is the transformed expert action, for every agent."""
    layout, samples = request.getfixturevalue("nav_samples" if task == "coop-nav" else "comm_samples")
    expert = make_expert(task)
    assert (expert(samples.obs.numpy()) == samples.actions.numpy()).all()  # the demonstrations are the expert's
    th.manual_seed(1)
    out = task_symmetries(layout)(samples)
    agree = (expert(out.obs.numpy()) == out.actions.numpy()).reshape(-1, layout.n_agents).mean(axis=0)
    assert (agree > 0.99).all(), agree


def test_communication_transforms_keep_the_game(comm_samples):
    """coop-comm: the listener's speed, its landmark distances and its distance to the goal are unchanged; the
    speaker still sees a landmark colour; a message heard names the same landmark as before, relabelled."""
    layout, samples = comm_samples
    th.manual_seed(3)
    out = SpeakerListenerSymmetries(layout)(samples)
    before, after = samples.obs.reshape(-1, 2, 11), out.obs.reshape(-1, 2, 11)
    spk, lis = before[:, 0, :3], before[:, 1]
    spk2, lis2 = after[:, 0, :3], after[:, 1]
    th.testing.assert_close(lis2[:, :2].norm(dim=1), lis[:, :2].norm(dim=1))
    dist, dist2 = lis[:, 2:8].reshape(-1, 3, 2).norm(dim=2), lis2[:, 2:8].reshape(-1, 3, 2).norm(dim=2)
    th.testing.assert_close(dist2.sort(dim=1).values, dist.sort(dim=1).values)
    rows = th.arange(len(dist))
    th.testing.assert_close(dist2[rows, spk2.argmax(1)], dist[rows, spk.argmax(1)])  # the goal's distance
    th.testing.assert_close(spk2.sort(dim=1).values, spk.sort(dim=1).values)  # still 0.15, 0.15, 0.65
    heard, heard2 = lis[:, 8:11], lis2[:, 8:11]
    spoken = heard.max(dim=1).values > 0.5
    th.testing.assert_close(
        dist2[rows, heard2.argmax(1)][spoken], dist[rows, heard.argmax(1)][spoken]
    )  # the landmark a message names moved with its relabelling
    th.testing.assert_close(after[:, 0, 3:], before[:, 0, 3:])  # the speaker's padding stays zero
    assert not th.allclose(out.obs, samples.obs)


def test_every_group_element_is_drawn(nav_samples):
    """Over many draws each of the 8 rotations/reflections and 6 x 6 relabellings shows up."""
    layout, samples = nav_samples
    one = JointSamples(samples.obs[:3].repeat(4000, 1), samples.actions[:3].repeat(4000))
    th.manual_seed(2)
    out = SpreadSymmetries(layout)(one)
    images = {tuple(np.round(row, 4)) for row in out.obs.reshape(4000, -1).numpy()}
    assert len(images) == 8 * 6 * 6


def test_every_communication_transform_is_drawn(comm_samples):
    """coop-comm: 8 rotations/reflections x 6 landmark relabellings, on a sample where the speaker has spoken."""
    layout, samples = comm_samples
    one = JointSamples(samples.obs[2:4].repeat(2000, 1), samples.actions[2:4].repeat(2000))
    assert one.obs[1, 8:11].max() > 0.5  # the listener hears a message here
    th.manual_seed(4)
    out = SpeakerListenerSymmetries(layout)(one)
    images = {tuple(np.round(row, 4)) for row in out.obs.reshape(2000, -1).numpy()}
    assert len(images) == 8 * 6


def test_layout_and_task_checks():
    with pytest.raises(ValueError, match="6N-dimensional observations"):
        SpreadSymmetries(make_vec_env("coop-comm").agent_layout)
    with pytest.raises(ValueError, match="need a speaker .observation 3, 3 discrete actions."):
        SpeakerListenerSymmetries(make_vec_env("coop-nav").agent_layout)
    with pytest.raises(ValueError, match="task 'keep-away'"):
        task_symmetries(make_vec_env("keep-away").agent_layout)
    with pytest.raises(ValueError, match="augment='symmetries' needs a task with declared symmetries"):
        MAGAIL("MlpPolicy", make_vec_env("keep-away"), augment="symmetries")
    with pytest.raises(ValueError, match="augment must be None or 'symmetries'"):
        MAGAIL("MlpPolicy", make_vec_env("coop-nav"), augment="flip")


def test_magail_trains_on_augmented_batches(tmp_path):
    """BC and discriminator minibatches go through the augmentation; the setting survives save/load."""
    venv = make_vec_env("coop-nav", n_envs=2, seed=0, backend="batched")
    demos = load_demonstrations("coop-nav", n_episodes=4)
    model = MAGAIL(
        "MlpPolicy", venv, demonstrations=demos, augment="symmetries", bc_pretrain_steps=3, n_steps=10, seed=0
    )
    seen = []
    inner = model._augment_fn

    def spy(samples, generator=None):
        seen.append(len(samples))
        return inner(samples, generator)

    model._augment_fn = spy
    model.learn(40)  # 3 BC steps, then 2 iterations of 5 discriminator steps (expert and generator each)
    assert len(seen) == 3 + 2 * 5 * 2
    path = tmp_path / "m.zip"
    model.save(path)
    loaded = MAGAIL.load(path, env=venv, demonstrations=demos)
    assert loaded.augment == "symmetries" and isinstance(loaded._augment_fn, SpreadSymmetries)


def test_augmented_bc_does_not_depend_on_the_discriminator():
    """BC's transforms come from its own generator: the same actors whichever discriminator is built first."""
    demos = load_demonstrations("coop-nav", n_episodes=4)

    def actors(kind):
        venv = make_vec_env("coop-nav", n_envs=2, seed=0, backend="batched")
        model = MAGAIL("MlpPolicy", venv, demonstrations=demos, discriminator=kind, augment="symmetries", seed=0)
        model.pretrain_bc(5)
        return model.policy.state_dict()

    a, b = actors("centralized"), actors("decentralized")
    for key in a:
        th.testing.assert_close(a[key], b[key], msg=key)
