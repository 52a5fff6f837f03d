"""MAGAIL on observation-only demonstrations (issue 37): a state-only discriminator learns from them, never reads an
action, and saves and loads with them; what needs actions (BC, a state-action or zero-sum discriminator) is refused
before any training, with the keyword to change."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
import torch as th
from conftest import record_discriminator_actions

from sb3_magail import MAGAIL
from sb3_magail.common.joint import joint_rows
from sb3_magail.data import collect_demonstrations, load_demonstrations, subsample_demonstrations
from sb3_magail.envs import make_vec_env
from sb3_magail.envs.toy import CoordinationGame
from sb3_magail.errors import UsageError

STATE_ONLY = {"use_actions": False}
SMALL = dict(n_steps=5, seed=0, disc_batch_size=64, n_disc_updates=2, vf_warmup_updates=0)


def toy_factory():
    return CoordinationGame(n_agents=2, n_actions=3, episode_length=5)


@pytest.fixture(scope="module")
def obs_only():
    demos = collect_demonstrations(lambda obs: np.argmax(obs[:, :3], axis=1), toy_factory, n_episodes=20, seed=0)
    return demos.without_actions()


def _model(demos, **kwargs):
    venv = make_vec_env(toy_factory, n_envs=4, seed=0)
    return MAGAIL("MlpPolicy", venv, demonstrations=demos, **{**SMALL, **kwargs})


@pytest.mark.parametrize("discriminator", ["centralized", "decentralized"])
def test_state_only_discriminator_learns_from_observations_and_never_reads_actions(
    monkeypatch, obs_only, discriminator
):
    model = _model(obs_only, discriminator=discriminator, disc_kwargs=STATE_ONLY, bc_pretrain_steps=0)
    seen = record_discriminator_actions(model, monkeypatch)
    before = [p.detach().clone() for p in model.discriminator.parameters()]
    model.learn(300)
    assert model.num_timesteps >= 300 and seen  # it trained, and its discriminator was updated
    assert any(not th.equal(a, p) for a, p in zip(before, model.discriminator.parameters()))
    expert = model._resolve_demonstrations()
    assert not expert.has_actions and all((e == 0).all() for e, _ in seen)  # the expert side: placeholders only
    # the network's input is the observations alone ...
    layout = model.agent_layout
    first = model.discriminator.net[0][0] if discriminator == "centralized" else model.discriminator.nets[0][0][0]
    obs_size = sum(layout.obs_dims) if discriminator == "centralized" else layout.obs_dims[0]  # one net per agent
    assert first.in_features == obs_size
    # ... so the logits have no gradient with respect to any action feature of a joint row
    batch = expert.select(th.arange(16), layout.n_agents)
    rows = joint_rows(batch.obs, batch.actions, model.discriminator.layout).requires_grad_(True)
    model.discriminator._logits_from_rows(rows).sum().backward()
    action_columns = rows.shape[1] - layout.n_agents * layout.action_feature_size
    assert rows.grad[:, :action_columns].abs().sum() > 0
    assert rows.grad[:, action_columns:].abs().sum() == 0


def test_observation_only_demonstrations_travel_in_the_zip(tmp_path, obs_only):
    model = _model(obs_only, disc_kwargs=STATE_ONLY, bc_pretrain_steps=0)
    model.learn(100)
    model.save(tmp_path / "magail.zip")
    with zipfile.ZipFile(tmp_path / "magail.zip") as zf:
        assert "demonstrations.npz" in zf.namelist()
    venv = make_vec_env(toy_factory, n_envs=4, seed=0)
    loaded = MAGAIL.load(tmp_path / "magail.zip", env=venv)
    assert not loaded.demonstrations.has_actions and loaded.demonstrations.equals(obs_only)
    assert loaded.disc_kwargs == STATE_ONLY
    obs = venv.reset()
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    for a, b in zip(model.discriminator.state_dict().values(), loaded.discriminator.state_dict().values()):
        th.testing.assert_close(a, b)
    loaded.learn(100, reset_num_timesteps=False)
    assert loaded.num_timesteps == 200


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (
            {"bc_pretrain_steps": 0},
            r'discriminator reads \(observation, action\) pairs.*disc_kwargs=\{"use_actions": False\}',
        ),
        ({"disc_kwargs": STATE_ONLY}, "bc_pretrain_steps=10000: behaviour cloning needs the demonstrated actions"),
        ({"disc_kwargs": STATE_ONLY, "bc_pretrain_steps": 0, "bc_coef": 0.1}, "bc_coef=0.1: behaviour cloning needs"),
    ],
)
def test_what_needs_actions_is_refused_before_training(obs_only, kwargs, match):
    model = _model(obs_only, **kwargs)
    with pytest.raises(UsageError, match=match):
        model.learn(100)
    assert model.num_timesteps == 0


def test_pretrain_bc_and_zero_sum_refuse_observation_only_demonstrations(obs_only):
    model = _model(obs_only, disc_kwargs=STATE_ONLY, bc_pretrain_steps=0)
    with pytest.raises(UsageError, match="pretrain_bc: behaviour cloning needs the demonstrated actions"):
        model.pretrain_bc(5)
    keep_away = load_demonstrations("keep-away", n_episodes=2).without_actions()
    zero_sum = MAGAIL("MlpPolicy", make_vec_env("keep-away"), demonstrations=keep_away, discriminator="zero-sum")
    with pytest.raises(UsageError, match="zero-sum discriminator pairs the expert's actions"):
        zero_sum.learn(10)


def test_subsampled_demonstrations_train_magail_with_bc():
    """A subsampled set (every 2nd step) is an ordinary set for MAGAIL and its BC: the same episodes, fewer samples."""
    demos = collect_demonstrations(lambda obs: np.argmax(obs[:, :3], axis=1), toy_factory, n_episodes=5, seed=1)
    model = _model(subsample_demonstrations(demos, 2), bc_pretrain_steps=5)
    assert len(model._resolve_demonstrations()) == 5 * 3 * 2  # 5 episodes of ceil(5 / 2) steps, 2 agents
    model.learn(50)
    assert model.bc_done
