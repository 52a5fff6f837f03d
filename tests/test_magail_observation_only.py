"""MAGAIL on observation-only demonstrations (issue 37): a state-only discriminator learns from them, never reads an
action, and saves and loads with them; what needs actions (BC, a state-action or zero-sum discriminator) is refused
before any training, with the keyword to change."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
import torch as th
from conftest import record_discriminator_actions
from test_magail import rewards_collected_and_trained

from sb3_magail import MAGAIL
from sb3_magail.common.joint import joint_rows
from sb3_magail.data import collect_demonstrations, load_demonstrations, subsample_demonstrations
from sb3_magail.envs import make_vec_env
from sb3_magail.envs.toy import CoordinationGame
from sb3_magail.errors import UsageError
from sb3_magail.magail import (
    CentralizedDiscriminator,
    DecentralizedDiscriminator,
    DiscriminatorRewardWrapper,
    JointSamples,
)

STATE_ONLY = {"use_actions": False}
SMALL = dict(n_steps=5, seed=0, disc_batch_size=64, n_disc_updates=2, vf_warmup_updates=0)


def toy_factory():
    return CoordinationGame(n_agents=2, n_actions=3, episode_length=5)


@pytest.fixture(scope="module")
def toy_demos():
    return collect_demonstrations(lambda obs: np.argmax(obs[:, :3], axis=1), toy_factory, n_episodes=20, seed=0)


@pytest.fixture(scope="module")
def obs_only(toy_demos):
    return toy_demos.without_actions()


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


# ---------------------------------------------------------------------------------------------------------
# (s, s') discriminators
S_NEXT = {"use_actions": False, "use_next_observations": True}


@pytest.mark.parametrize("cls", [CentralizedDiscriminator, DecentralizedDiscriminator])
def test_next_observation_discriminator_reads_s_and_s_prime_only(cls):
    layout = make_vec_env("coop-comm").agent_layout
    disc = cls(layout, **S_NEXT)
    first = disc.nets[0][0][0] if cls is DecentralizedDiscriminator else disc.net[0][0]
    assert first.in_features == (2 * 3 if cls is DecentralizedDiscriminator else 2 * (3 + 11))
    rng = np.random.default_rng(0)
    n, d = 8 * layout.n_agents, layout.observation_space.shape[0]
    obs, nxt = (th.as_tensor(rng.normal(size=(n, d)).astype(np.float32)) for _ in range(2))
    batch = JointSamples(obs, th.zeros(n, dtype=th.int64), next_obs=nxt)
    other_actions = JointSamples(obs, th.full((n,), 2, dtype=th.int64), next_obs=nxt)
    th.testing.assert_close(disc.logits(batch), disc.logits(other_actions))  # actions are not an input
    assert not th.allclose(disc.logits(batch), disc.logits(JointSamples(obs, batch.actions, next_obs=nxt + 1.0)))
    with pytest.raises(ValueError, match="reads next observations .* the samples carry none"):
        disc.logits(JointSamples(obs, batch.actions))
    loss, _ = disc.loss(batch, JointSamples(obs, batch.actions, next_obs=-nxt), gradient_penalty=1.0)
    assert th.isfinite(loss)


def test_the_wrapper_keeps_next_observations_with_the_terminal_one_at_episode_ends():
    venv = make_vec_env(toy_factory, n_envs=2, seed=0)
    wrapper = DiscriminatorRewardWrapper(venv, lambda obs, actions, next_obs: next_obs[:, 0], keep_next_obs=True)
    obs = wrapper.reset()
    for _ in range(6):  # episodes of 5 steps: one ends on the way
        nxt, rewards, dones, infos = wrapper.step(np.zeros(len(obs), dtype=np.int64))
        for i, done in enumerate(dones):
            expected = infos[i]["terminal_observation"] if done else nxt[i]
            np.testing.assert_array_equal(wrapper.last_next_obs[i], expected)
        np.testing.assert_array_equal(rewards, wrapper.last_next_obs[:, 0])
        obs = nxt
    assert not DiscriminatorRewardWrapper(venv, lambda o, a: o[:, 0]).keep_next_obs  # off unless asked


@pytest.mark.parametrize("discriminator", ["centralized", "decentralized"])
def test_next_observation_discriminator_learns_and_its_rollout_samples_line_up(monkeypatch, obs_only, discriminator):
    model = _model(obs_only, discriminator=discriminator, disc_kwargs=S_NEXT, bc_pretrain_steps=0, n_disc_updates=0)
    with th.no_grad():  # a discriminator that varies, so equal rewards below are not a coincidence
        for p in model.discriminator.parameters():
            p.mul_(5.0)
    # no discriminator step between collection and relabelling: the wrapper's rewards (computed from the games' next
    # observations at each step) equal the relabelled ones (from the rollout's kept next observations)
    collected, relabelled = rewards_collected_and_trained(model, monkeypatch, 60)
    for before, after in zip(collected, relabelled):
        np.testing.assert_allclose(after, before, rtol=1e-5, atol=1e-6)
        assert np.std(before) > 1e-4
    samples = model._generator_samples()
    n_slots = model.env.num_envs
    obs, nxt = samples.obs.reshape(5, n_slots, -1), samples.next_obs.reshape(5, n_slots, -1)
    starts = model.rollout_buffer.episode_starts  # (n_steps, n_slots): 1 where a new episode began
    same = ~starts[1:].astype(bool)
    th.testing.assert_close(nxt[:-1][same], obs[1:][same])  # inside an episode, s' of step t is s of step t + 1
    model.n_disc_updates = 2
    model.learn(200, reset_num_timesteps=False)
    expert = model._resolve_demonstrations()
    assert expert.next_obs is not None and not expert.has_actions


def test_next_observation_discriminator_saves_and_loads(tmp_path, obs_only):
    model = _model(obs_only, disc_kwargs=S_NEXT, bc_pretrain_steps=0)
    model.learn(100)
    model.save(tmp_path / "magail.zip")
    venv = make_vec_env(toy_factory, n_envs=4, seed=0)
    loaded = MAGAIL.load(tmp_path / "magail.zip", env=venv)
    assert loaded.discriminator.use_next_observations and loaded.env.keep_next_obs is not None
    for a, b in zip(model.discriminator.state_dict().values(), loaded.discriminator.state_dict().values()):
        th.testing.assert_close(a, b)
    loaded.learn(100, reset_num_timesteps=False)
    assert loaded.num_timesteps == 200


def test_next_observation_discriminator_refuses_subsampled_or_augmented_demonstrations(obs_only):
    with pytest.raises(UsageError, match="one step in 2 .subsample=2., so their next observations are 2 steps later"):
        _model(subsample_demonstrations(obs_only, 2), disc_kwargs=S_NEXT, bc_pretrain_steps=0).learn(10)
    nav = load_demonstrations("coop-nav", n_episodes=2).without_actions()
    model = MAGAIL("MlpPolicy", make_vec_env("coop-nav"), demonstrations=nav, augment="symmetries")
    model.disc_kwargs, model.bc_pretrain_steps = S_NEXT, 0
    model._setup_model()
    with pytest.raises(UsageError, match="augment='symmetries' does not transform next observations"):
        model.learn(10)


@pytest.mark.parametrize("disc_kwargs", [{}, S_NEXT])
def test_the_generator_fifo_and_the_gradient_penalty_carry_next_observations(obs_only, toy_demos, disc_kwargs):
    """``gen_buffer_freshness < 1`` mixes earlier rollouts' samples in (``JointSamples.cat``), with their next
    observations for an (s, s') discriminator; the gradient penalty reads the same rows as the logits."""
    demos = obs_only if disc_kwargs else toy_demos
    model = _model(demos, disc_kwargs=disc_kwargs, bc_pretrain_steps=0, gen_buffer_freshness=0.5)
    model.learn(100)
    assert len(model._gen_fifo) > 1
    assert all((s.next_obs is not None) == bool(disc_kwargs) for s in model._gen_fifo)
    disc = model.discriminator
    pos = model._resolve_demonstrations().select(th.arange(8), 2)
    neg = model._generator_samples().select(th.arange(8), 2)
    th.manual_seed(0)
    penalty = disc._gradient_penalty(pos, neg)
    th.manual_seed(0)
    alpha = th.rand(8, 1)
    mixed = (alpha * disc.rows(pos) + (1 - alpha) * disc.rows(neg)).requires_grad_(True)
    (grad,) = th.autograd.grad(disc._logits_from_rows(mixed).sum(), mixed)
    th.testing.assert_close(penalty, (grad.norm(dim=1) ** 2).mean())


@pytest.mark.parametrize("disc_kwargs", [{}, S_NEXT])
def test_reward_recovery_scores_next_observation_discriminators_too(disc_kwargs):
    from sb3_magail.experiments.recovery import reward_recovery
    from sb3_magail.experts import make_expert

    demos = load_demonstrations("coop-comm", n_episodes=2)
    demos = demos.without_actions() if disc_kwargs else demos
    model = MAGAIL("MlpPolicy", make_vec_env("coop-comm", n_envs=2), demonstrations=demos, disc_kwargs=disc_kwargs)
    out = reward_recovery(model, "coop-comm", make_expert("coop-comm"), n_episodes=2, seed=0)
    assert set(out) >= {"expert", "policy"} and out["expert"]["step"]["per_agent"]["speaker_0"]["n"] == 100


def test_returns_to_go_restart_at_every_episode_and_match_a_per_episode_loop():
    from sb3_magail.experiments.recovery import returns_to_go

    rng = np.random.default_rng(0)
    # two games, episodes of different lengths; game 1 stops after its second episode (-1 afterwards)
    ids = np.array([[0, 1], [0, 1], [0, 3], [2, 3], [2, 3], [2, -1], [4, -1]])
    rewards = rng.normal(size=ids.shape)
    got = returns_to_go(rewards, ids, 0.9)
    for game in range(2):
        for episode in set(ids[:, game]) - {-1}:
            steps = np.flatnonzero(ids[:, game] == episode)
            r = rewards[steps, game]
            expected = [sum(0.9**k * x for k, x in enumerate(r[t:])) for t in range(len(r))]
            np.testing.assert_allclose(got[steps, game], expected)
    with pytest.raises(ValueError, match=r"\(steps, n_games\)"):
        returns_to_go(rewards, ids[:, :1], 0.9)


def test_reward_recovery_reports_the_return_to_go_correlation_too():
    from sb3_magail.experiments.recovery import reward_recovery
    from sb3_magail.experts import make_expert

    model = MAGAIL(
        "MlpPolicy", make_vec_env("coop-comm", n_envs=2), demonstrations=load_demonstrations("coop-comm", n_episodes=2)
    )
    out = reward_recovery(model, "coop-comm", make_expert("coop-comm"), n_episodes=2, seed=0)
    for source in ("expert", "policy"):
        level = out[source]["return_to_go"]
        assert level["per_agent"]["speaker_0"]["n"] == 100 and -1 <= level["pearson"] <= 1
        # a discounted sum over the episode's remaining steps is not the per-step reward: the correlations differ
        assert level["pearson"] != out[source]["step"]["pearson"]
