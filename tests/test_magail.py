"""MAGAIL: discriminators, reward transforms, the reward wrapper, zero-sum pairing, the algorithm."""

from __future__ import annotations

import csv
import json
import os
import zipfile

import numpy as np
import pytest
import torch as th
from conftest import load_benchmark, record_discriminator_actions
from stable_baselines3 import PPO
from stable_baselines3.common.logger import configure

from sb3_magail import MAGAIL
from sb3_magail.data import DemonstrationError, collect_demonstrations, load_demonstrations
from sb3_magail.envs import make_vec_env
from sb3_magail.envs.toy import CoordinationGame
from sb3_magail.magail import (
    CentralizedDiscriminator,
    DecentralizedDiscriminator,
    DiscriminatorRewardWrapper,
    JointSamples,
    WrappedRewardLogger,
    ZeroSumDiscriminator,
    make_discriminator,
    reward_from_logits,
)
from sb3_magail.magail.discriminators import SYMMETRIC_TRANSFORMS, task_sides


def toy_factory():
    return CoordinationGame(n_agents=2, n_actions=3, episode_length=5)


def toy_expert(obs):
    """Plays the context's action (the game's optimum)."""
    return np.argmax(obs[:, :3], axis=1)


@pytest.fixture(scope="module")
def toy_demos():
    return collect_demonstrations(toy_expert, toy_factory, n_episodes=40, seed=0, n_envs=4)


def samples(layout, n, action, seed=0):
    rng = np.random.default_rng(seed)
    obs = np.zeros((n * layout.n_agents, layout.observation_space.shape[0]), dtype=np.float32)
    for i in range(layout.n_agents):
        obs[i :: layout.n_agents, : layout.obs_dims[i]] = rng.normal(size=(n, layout.obs_dims[i]))
    actions = np.full(n * layout.n_agents, action, dtype=np.int64)
    return JointSamples(th.as_tensor(obs), th.as_tensor(actions))


# ---------------------------------------------------------------------------------------------------------
# reward transforms and discriminators
def test_reward_transforms_exact():
    logits = th.tensor([-2.0, 0.0, 3.0])
    d = th.sigmoid(logits)
    th.testing.assert_close(reward_from_logits(logits, "gail"), -th.log(1 - d))
    th.testing.assert_close(reward_from_logits(logits, "logd"), th.log(d))
    th.testing.assert_close(reward_from_logits(logits, "2d-1"), 2 * d - 1)
    th.testing.assert_close(reward_from_logits(logits, "logit"), th.log(d) - th.log(1 - d))
    for kind in ("gail", "logd", "2d-1", "logit"):
        r = reward_from_logits(logits, kind)
        assert (r[1:] > r[:-1]).all(), kind  # more expert-like -> more reward
    with pytest.raises(ValueError, match="unknown reward transform 'exp'"):
        reward_from_logits(logits, "exp")
    with pytest.raises(ValueError, match="'airl' was the raw logit and is now called 'logit'"):
        reward_from_logits(logits, "airl")
    for kind in SYMMETRIC_TRANSFORMS:  # -f(l) = f(-l): what zero-sum side 2 receives is its own transform
        th.testing.assert_close(-reward_from_logits(logits, kind), reward_from_logits(-logits, kind))


@pytest.mark.parametrize("kind", ["centralized", "decentralized", "zero-sum"])
def test_discriminator_loss_decreases_on_fixed_samples(kind):
    venv = make_vec_env("keep-away", n_envs=1)
    layout = venv.agent_layout
    th.manual_seed(0)
    disc = make_discriminator(kind, layout, sides=task_sides(layout))
    expert, generator = samples(layout, 256, 0), samples(layout, 256, 1, seed=1)

    def policy_sampler(obs):
        return th.full((obs.shape[0],), 1, dtype=th.long)

    opt = th.optim.Adam(disc.parameters(), lr=1e-3)
    first, last = None, None
    for _ in range(100):
        loss, metrics = disc.loss(expert, generator, policy_sampler=policy_sampler)
        opt.zero_grad()
        loss.backward()
        opt.step()
        first = first if first is not None else metrics["disc_loss"]
        last = metrics
    assert last["disc_loss"] < 0.5 * first
    assert last["disc_acc_expert"] > 0.95 and last["disc_acc_gen"] > 0.95
    assert 0 <= last["disc_entropy"] < 0.5


def test_centralized_shares_reward_decentralized_does_not():
    layout = make_vec_env("coop-comm").agent_layout
    batch = samples(layout, 8, 2)
    central = CentralizedDiscriminator(layout)
    r = central.reward(batch, "gail").view(8, 2)
    th.testing.assert_close(r[:, 0], r[:, 1])
    decentral = DecentralizedDiscriminator(layout)
    assert len(decentral.nets) == 2 and decentral.nets[0][0][0].in_features == 3 + 3  # speaker: obs 3 + one-hot 3
    assert decentral.nets[1][0][0].in_features == 11 + 5
    # agent i's decentralized reward depends only on (o_i, a_i)
    changed = JointSamples(batch.obs.clone(), batch.actions.clone())
    changed.obs[1::2] += 1.0  # listener observations
    r1, r2 = decentral.reward(batch, "gail").view(8, 2), decentral.reward(changed, "gail").view(8, 2)
    th.testing.assert_close(r1[:, 0], r2[:, 0])
    assert not th.allclose(r1[:, 1], r2[:, 1])


def test_decentralized_reward_depends_on_the_agents_own_action():
    """Changing agent i's action changes agent i's decentralized reward and no one else's (each D_i scores only
    its own (o_i, a_i)); a centralized discriminator's shared reward changes for everyone."""
    layout = make_vec_env("predator-prey").agent_layout
    batch = samples(layout, 16, 1)
    for disc in (DecentralizedDiscriminator(layout), DecentralizedDiscriminator(layout, sharing="task")):
        before = disc.reward(batch, "logd").view(16, 4)
        for agent in range(4):
            changed = JointSamples(batch.obs, batch.actions.clone())
            changed.actions.view(16, 4)[:, agent] = 3
            after = disc.reward(changed, "logd").view(16, 4)
            others = [j for j in range(4) if j != agent]
            assert (after[:, agent] - before[:, agent]).abs().min() > 1e-6, agent
            th.testing.assert_close(after[:, others], before[:, others])
    central = CentralizedDiscriminator(layout)
    changed = JointSamples(batch.obs, batch.actions.clone())
    changed.actions.view(16, 4)[:, 0] = 3
    delta = (central.reward(changed, "logd") - central.reward(batch, "logd")).view(16, 4)
    assert delta.abs().min() > 1e-6 and th.allclose(delta[:, 1:], delta[:, :1].expand(16, 3))


@pytest.mark.parametrize("cls", [CentralizedDiscriminator, DecentralizedDiscriminator])
def test_state_only_discriminator_ignores_actions_and_learns_states(cls):
    layout = make_vec_env("coop-comm").agent_layout
    disc = cls(layout, use_actions=False)
    batch = samples(layout, 64, 0)
    other_actions = samples(layout, 64, 2)
    other_actions = JointSamples(batch.obs, other_actions.actions)
    th.testing.assert_close(disc.logits(batch), disc.logits(other_actions))  # actions are not an input
    first = disc.nets[0][0][0] if cls is DecentralizedDiscriminator else disc.net[0][0]
    assert first.in_features == (3 if cls is DecentralizedDiscriminator else 3 + 11)
    # expert and generator differ only in where they are: a state-only discriminator still separates them
    expert = JointSamples(batch.obs + 1.0, batch.actions)
    opt = th.optim.Adam(disc.parameters(), lr=1e-2)
    losses = []
    for _ in range(100):
        loss, metrics = disc.loss(expert, batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.5 * losses[0] and metrics["disc_acc_expert"] > 0.9


def test_decentralized_role_sharing_with_agent_indicator():
    layout = make_vec_env("predator-prey").agent_layout
    disc = DecentralizedDiscriminator(layout, sharing="task")
    assert len(disc.nets) == 2
    assert disc.nets[0][0][0].in_features == 16 + 5 + 3  # predators' obs + action + 3-way indicator
    batch = samples(layout, 4, 0)
    identical = JointSamples(batch.obs.clone(), batch.actions)
    identical.obs.view(4, 4, -1)[:, 1] = identical.obs.view(4, 4, -1)[:, 0]
    logits = disc.logits(identical)
    assert not th.allclose(logits[:, 0], logits[:, 1])  # same (o, a), different agents


def test_zero_sum_labels_and_signs():
    layout = make_vec_env("predator-prey").agent_layout
    sides = task_sides(layout)
    assert sides == [[0, 1, 2], [3]]
    disc = ZeroSumDiscriminator(layout, sides)
    expert = samples(layout, 5, 0)
    expert.actions[:] = 2  # expert plays 2 everywhere, the policy plays 4

    def policy_sampler(obs):
        return th.full((obs.shape[0],), 4, dtype=th.long)

    pos, neg = disc.classification_batches(expert, expert, policy_sampler)
    assert pos.actions.view(5, 4)[:, :3].eq(2).all() and pos.actions.view(5, 4)[:, 3].eq(4).all()
    assert neg.actions.view(5, 4)[:, :3].eq(4).all() and neg.actions.view(5, 4)[:, 3].eq(2).all()
    th.testing.assert_close(pos.obs, expert.obs)  # paired on expert states
    r = disc.reward(expert, "logit").view(5, 4)
    th.testing.assert_close(r[:, 3], -r[:, 0])
    th.testing.assert_close(r[:, 1], r[:, 0])
    with pytest.raises(ValueError, match="needs the policy"):
        disc.loss(expert, expert)
    with pytest.raises(ValueError, match="two non-empty sides"):
        ZeroSumDiscriminator(layout, [[0, 1], [3]])
    with pytest.raises(ValueError, match="task declares none"):
        make_discriminator("zero-sum", make_vec_env("coop-nav").agent_layout)


# ---------------------------------------------------------------------------------------------------------
# reward wrapper
def test_wrapper_rewards_timing_across_autoresets():
    """r_t = f(o_t, a_t) with o_t the pre-step observation; after an autoreset, the new episode's first."""
    venv = make_vec_env(lambda: CoordinationGame(n_agents=2, n_actions=3, episode_length=3), n_envs=2, seed=0)

    def reward_fn(obs, actions):
        return (10.0 * np.argmax(obs[:, :3], axis=1) + actions).astype(np.float32)

    wrapped = DiscriminatorRewardWrapper(venv, reward_fn)
    obs = wrapped.reset()
    rng = np.random.default_rng(0)
    wrapped_returns = np.zeros(4)
    true_returns = np.zeros(4)
    for t in range(7):
        actions = rng.integers(0, 3, size=4)
        expected = 10.0 * np.argmax(obs[:, :3], axis=1) + actions
        next_obs, rewards, dones, infos = wrapped.step(actions)
        np.testing.assert_array_equal(rewards, expected)
        wrapped_returns += rewards
        true_returns += [info["original_env_rew"] for info in infos]
        if dones.any():
            assert t == 2 or t == 5
            for i, info in enumerate(infos):
                assert info["episode_wrapped"]["r"] == pytest.approx(wrapped_returns[i])
                assert info["episode"]["r"] == pytest.approx(true_returns[i])  # the true return is untouched
            wrapped_returns[:] = 0
            true_returns[:] = 0
        obs = next_obs


def disc_rewards(disc, obs, actions, transform="logd"):
    return disc.reward(JointSamples(th.as_tensor(obs), th.as_tensor(actions)), transform).numpy()


def test_wrapper_scores_the_applied_action_of_a_padded_speaker():
    """coop-comm pads the speaker's Discrete(3) to the listener's 5: padded speaker actions 3 and 4 are applied as
    action 0, so the wrapper scores them as action 0 (not as an all-zero one-hot)."""
    venv = make_vec_env("coop-comm", n_envs=2, seed=0)
    disc = CentralizedDiscriminator(venv.agent_layout)
    with th.no_grad():  # make action features matter a lot, so that an all-zero one-hot changes the score
        disc.net[0][0].weight.mul_(20.0)
    wrapped = DiscriminatorRewardWrapper(venv, disc, transform="logd")
    for speaker_action in (3, 4):
        obs = wrapped.reset()
        padded = np.array([speaker_action, 2, speaker_action, 4], dtype=np.int64)  # slots: speaker, listener x 2
        _, rewards, _, _ = wrapped.step(padded)
        applied = np.array([0, 2, 0, 4], dtype=np.int64)
        np.testing.assert_allclose(rewards, disc_rewards(disc, obs, applied), rtol=1e-6)
        assert np.abs(rewards - disc_rewards(disc, obs, padded)).min() > 1e-3  # the padded one-hot scores otherwise
    applied = venv.agent_layout.applied_actions(np.arange(5).repeat(2))
    np.testing.assert_array_equal(applied, [0, 0, 1, 1, 2, 2, 0, 3, 0, 4])


def test_wrapper_with_a_discriminator_and_sb3_ppo(tmp_path):
    """A plain SB3 PPO (one padded Discrete(5) policy for speaker and listener) on the wrapped env: every step's
    reward is the discriminator's log D of the pre-step observation and the *applied* action, and the logged
    wrapped return is the sum of those rewards over each episode."""
    venv = make_vec_env("coop-comm", n_envs=2, seed=0)
    layout = venv.agent_layout
    disc = CentralizedDiscriminator(layout)
    with th.no_grad():
        disc.net[0][0].weight.mul_(20.0)
    wrapped = DiscriminatorRewardWrapper(venv, disc, transform="logd")

    class Check(WrappedRewardLogger):
        def __init__(self):
            super().__init__()
            self.n_steps = self.n_padded = 0
            self.running = np.zeros(4)
            self.finished: list[float] = []

        def _on_step(self):
            loc = self.locals
            obs, actions, rewards = loc["obs_tensor"].numpy(), loc["clipped_actions"], loc["rewards"]
            np.testing.assert_allclose(rewards, disc_rewards(disc, obs, layout.applied_actions(actions)), rtol=1e-5)
            self.n_steps += 1
            self.n_padded += int((actions[0::2] >= 3).sum())
            self.running += rewards
            for i, done in enumerate(loc["dones"]):
                if done:
                    assert loc["infos"][i]["episode_wrapped"]["r"] == pytest.approx(self.running[i], rel=1e-5)
                    self.finished.append(self.running[i])
                    self.running[i] = 0.0
            return super()._on_step()

    model = PPO("MlpPolicy", wrapped, n_steps=50, batch_size=100, n_epochs=1, seed=0)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    check = Check()
    model.learn(200, callback=check)
    assert check.n_steps == 50 and len(check.finished) == 4
    assert check.n_padded > 10  # the speaker did play padded actions
    with open(os.path.join(tmp_path, "progress.csv")) as f:
        row = list(csv.DictReader(f))[-1]
    assert float(row["rollout/ep_rew_wrapped_mean"]) == pytest.approx(np.mean(check.finished), rel=1e-5)
    assert float(row["rollout/ep_rew_mean"]) != float(row["rollout/ep_rew_wrapped_mean"])


def continuous_factory():
    return CoordinationGame(n_agents=2, n_actions=3, episode_length=5, continuous=True)


def continuous_expert(obs):
    """The continuous game's optimum: each context's target in [-1, 1]."""
    return (-1.0 + np.argmax(obs[:, :3], axis=1).astype(np.float32))[:, None]


def test_discriminator_sees_applied_continuous_actions(monkeypatch):
    """A Gaussian policy samples outside [-1, 1]; the env applies the clipped action and the demonstrations record
    applied actions, so the discriminator must get in-bounds actions on both sides (or the bound alone separates
    them), and the zero-sum pairing's policy actions too."""
    demos = collect_demonstrations(continuous_expert, continuous_factory, n_episodes=8, seed=0, n_envs=2)
    model = MAGAIL(
        "MlpPolicy",
        make_vec_env(continuous_factory, n_envs=4, seed=0),
        demonstrations=demos,
        bc_pretrain_steps=0,
        n_steps=5,
        n_disc_updates=2,
        disc_batch_size=20,
        policy_kwargs={"log_std_init": 0.5},
        seed=0,
    )
    seen = record_discriminator_actions(model, monkeypatch)
    model.learn(40)
    assert len(seen) == 4
    raw = model.rollout_policy_actions()
    assert raw.abs().max() > 1.2  # the sampled actions do leave the bounds
    for expert, gen in seen:
        assert expert.abs().max() <= 1.0 and gen.abs().max() <= 1.0
        assert (gen.abs() == 1.0).any()  # clipped samples sit on the bound
    np.testing.assert_array_equal(model._generator_samples().actions.numpy(), np.clip(raw.numpy(), -1.0, 1.0))
    obs = th.as_tensor(model._last_obs)
    assert model._policy_sampler(obs.repeat(20, 1)).abs().max() <= 1.0


def rewards_collected_and_trained(model, monkeypatch, steps: int) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """``model.learn(steps)``, recording each rollout's buffer rewards as collected (the wrapper's) and as MACK's
    K-FAC step receives them (after MAGAIL's relabelling, if any)."""
    from sb3_magail.mack.mack import MACK

    collected, trained = [], []

    class Collected(WrappedRewardLogger):
        def _on_rollout_end(self):
            collected.append(model.rollout_buffer.rewards.copy())

    train = MACK.train

    def spy(self):
        trained.append(self.rollout_buffer.rewards.copy())
        return train(self)

    with monkeypatch.context() as patch:
        patch.setattr(MACK, "train", spy)
        model.learn(steps, callback=Collected())
    return collected, trained


@pytest.mark.parametrize("continuous", [False, True])
def test_relabelled_rewards_equal_the_wrappers_for_an_unchanged_discriminator(monkeypatch, continuous):
    """With no discriminator step between collection and relabelling, the relabelled rewards (plus the time-limit
    bootstrap added back) are exactly what the wrapper paid during the rollout."""

    factory = continuous_factory if continuous else toy_factory
    expert = continuous_expert if continuous else toy_expert
    demos = collect_demonstrations(expert, factory, n_episodes=8, seed=0, n_envs=2)
    model = MAGAIL(
        "MlpPolicy",
        make_vec_env(factory, n_envs=4, seed=0),
        demonstrations=demos,
        bc_pretrain_steps=0,
        n_steps=5,
        n_disc_updates=0,
        policy_kwargs={"log_std_init": 0.5},
        seed=0,
    )
    with th.no_grad():
        model.discriminator.net[0][0].weight.mul_(20.0)
    collected, relabelled = rewards_collected_and_trained(model, monkeypatch, 60)
    assert len(collected) == len(relabelled) == 3
    assert np.abs(model._rollout_bootstrap).max() > 0  # the rollouts end episodes by the time limit
    for before, after in zip(collected, relabelled):
        np.testing.assert_allclose(after, before, rtol=1e-5, atol=1e-6)
        assert np.std(before) > 1e-3  # the rewards vary, so equal values are not a coincidence


def test_relabel_rewards_false_keeps_the_rollouts_rewards(monkeypatch, toy_demos):
    """relabel_rewards=False: the generator trains on what the wrapper paid, though the discriminator moved."""

    def run(relabel):
        model = MAGAIL(
            "MlpPolicy",
            make_vec_env(toy_factory, n_envs=4, seed=0),
            demonstrations=toy_demos,
            bc_pretrain_steps=0,
            n_steps=5,
            n_disc_updates=3,
            relabel_rewards=relabel,
            seed=0,
        )
        return rewards_collected_and_trained(model, monkeypatch, 60)

    collected, trained = run(False)
    for before, after in zip(collected, trained):
        np.testing.assert_array_equal(after, before)
    collected, trained = run(True)
    assert not all(np.allclose(a, b) for a, b in zip(collected, trained))  # relabelled by the updated discriminator


# ---------------------------------------------------------------------------------------------------------
# the algorithm
def action_probs(model, venv, seed=3):
    venv.seed(seed)
    obs = th.as_tensor(venv.reset())
    dist = model.policy.distributions(obs)[0].distribution
    expert = th.as_tensor(toy_expert(obs.numpy()))
    return dist.probs[th.arange(len(expert)), expert].mean().item()


def test_end_to_end_moves_policy_towards_expert(toy_demos):
    venv = make_vec_env(toy_factory, n_envs=8, seed=0)
    model = MAGAIL(
        "MlpPolicy",
        venv,
        demonstrations=toy_demos,
        bc_pretrain_steps=0,
        n_steps=5,
        seed=0,
        disc_batch_size=256,
        n_disc_updates=2,
        disc_learning_rate=1e-3,
        learning_rate=1.0,  # large natural steps (KL clip 0.1) so that a small budget shows the trend
        kfac_kwargs={"kl_clip": 0.1},
        vf_warmup_updates=0,  # no BC here, so no fitted actors to protect while the critic warms up
    )
    before = action_probs(model, make_vec_env(toy_factory, n_envs=16))
    model.learn(6_000)
    after = action_probs(model, make_vec_env(toy_factory, n_envs=16))
    assert before < 0.45 and after > before + 0.3, (before, after)


def toy_true_reward(samples: JointSamples, transform: str) -> th.Tensor:
    """The coordination game's own reward as a function of (obs, actions): 1 for every agent when all agents play
    the context's action (the context is the argmax of the first 3 observation features)."""
    n_agents = 2
    context = samples.obs[:, :3].argmax(dim=1).reshape(-1, n_agents)
    hit = (samples.actions.reshape(-1, n_agents) == context).all(dim=1).float()
    return hit.repeat_interleave(n_agents)


def test_env_reward_oracle_is_the_same_generator(tmp_path, toy_demos):
    """reward="env" trains on the environment's reward along MAGAIL's own path: when a discriminator's reward is the
    environment's reward, the two models hold the same parameters after the same updates; with the learned reward
    they differ."""

    def run(reward, patched):
        model = MAGAIL(
            "MlpPolicy",
            make_vec_env(toy_factory, n_envs=4, seed=0),
            demonstrations=toy_demos,
            reward=reward,
            bc_pretrain_steps=20,
            n_steps=5,
            vf_warmup_updates=2,
            seed=0,
        )
        if patched:
            model.discriminator.reward = toy_true_reward  # this discriminator's reward *is* the game's reward
        model.set_logger(configure(str(tmp_path / f"{reward}-{patched}"), ["csv"]))
        model.learn(4 * 5 * 6)  # 6 updates: 2 critic-only, then 4 with the actors
        return model

    oracle, same, learned = run("env", False), run("logd", True), run("logd", False)
    assert oracle.reward_source == "env" and oracle.reward_transform == "logd"
    for name, tensor in oracle.policy.state_dict().items():
        th.testing.assert_close(tensor, same.policy.state_dict()[name], msg=name)
    differs = [
        not th.allclose(tensor, learned.policy.state_dict()[name])
        for name, tensor in oracle.policy.state_dict().items()
    ]
    assert any(differs)
    with open(tmp_path / "env-False" / "progress.csv") as f:
        row = list(csv.DictReader(f))[-1]
    assert -1.0 <= float(row["train/reward_env_corr"]) <= 1.0  # the learned reward against the game's, logged
    assert 0.0 <= float(row["train/disc_reward_mean"]) <= 1.0  # the oracle trained on the game's 0/1 reward


def test_unknown_reward_names_the_oracle():
    with pytest.raises(ValueError, match="'env' \\(the environment's own reward"):
        MAGAIL("MlpPolicy", make_vec_env(toy_factory, n_envs=2), reward="true")


def test_bc_coef_pulls_the_actors_to_the_demonstrations(tmp_path, toy_demos):
    """With an untrained discriminator (no discriminator steps) only the BC term can move the actors to the expert."""

    def run(bc_coef):
        model = MAGAIL(
            "MlpPolicy",
            make_vec_env(toy_factory, n_envs=8, seed=0),
            demonstrations=toy_demos,
            bc_pretrain_steps=0,
            bc_coef=bc_coef,
            n_disc_updates=0,
            n_steps=5,
            seed=0,
            vf_warmup_updates=0,
        )
        model.set_logger(configure(str(tmp_path / str(bc_coef)), ["csv"]))
        model.learn(2_000)
        return model, action_probs(model, make_vec_env(toy_factory, n_envs=16))

    _, without = run(0.0)
    model, with_bc = run(1.0)
    assert with_bc > without + 0.3 and with_bc > 0.8, (without, with_bc)
    with open(tmp_path / "1.0" / "progress.csv") as f:
        row = list(csv.DictReader(f))[-1]
    assert float(row["train/bc_nll_group_0"]) < 0.5
    with pytest.raises(ValueError, match="bc_coef must be >= 0"):
        MAGAIL("MlpPolicy", make_vec_env(toy_factory, n_envs=2), bc_coef=-1.0)


def test_bc_pretraining_imitates(toy_demos):
    model = MAGAIL("MlpPolicy", make_vec_env(toy_factory, n_envs=4, seed=0), demonstrations=toy_demos, seed=0)
    nll = model.pretrain_bc(300)
    assert max(nll) < 0.2 and model.bc_done
    assert action_probs(model, make_vec_env(toy_factory, n_envs=16)) > 0.8


def test_the_release_style_bc_of_the_benchmark_takes_kl_clipped_kfac_steps_on_the_actors_only(monkeypatch):
    """``benchmarks/bc_steps.py --release-steps``: the release's cloning, K-FAC on the actors at 0.1 over the group's
    size (coop-nav: one group of 3), 1000 demonstrated rows per member, every preconditioned step within the KL
    clip of 0.001; the critic is not touched and the NLL falls."""
    from sb3_magail.common.kfac import KFAC

    bench = load_benchmark("bc_steps", monkeypatch)
    demos = load_demonstrations("coop-nav", n_episodes=20)
    model = MAGAIL("MlpPolicy", make_vec_env("coop-nav", n_envs=2, seed=0, backend="batched"), demonstrations=demos)
    nets = model.policy.group_nets[0]
    critic = [p.detach().clone() for p in nets.critic.parameters()]
    every = model._resolve_demonstrations()
    before = float(model._expert_nll(0, nets, every).detach())
    steps, rows, original, nll_of = [], [], KFAC.step, model._expert_nll

    def step(self, closure=None):
        out = original(self, closure)
        steps.append((self.param_groups[0]["lr"], self.last_kl, self.last_scale))
        return out

    def expert_nll(group, group_nets, batch):
        rows.append(len(batch))
        return nll_of(group, group_nets, batch)

    monkeypatch.setattr(KFAC, "step", step)
    monkeypatch.setattr(model, "_expert_nll", expert_nll)
    nll = bench.release_clone(model, 30)
    assert set(rows) == {3 * 1000}  # joint samples of 3 agents
    assert len(steps) == 30 and all(lr == pytest.approx(0.1 / 3) for lr, *_ in steps)
    kfac_steps = [(kl, scale) for _, kl, scale in steps if np.isfinite(kl)]  # NaN: the 10 cold SGD steps
    assert len(kfac_steps) == 20 and all(kl * scale**2 <= 0.001 * (1 + 1e-6) for kl, scale in kfac_steps)
    assert any(scale < 1.0 for _, scale in kfac_steps)  # the clip binds, so the bound is not met by accident
    assert all(th.equal(a, b) for a, b in zip(critic, nets.critic.parameters()))
    assert nll[0] < before and float(model._expert_nll(0, nets, every).detach()) < before and model.bc_done


@pytest.mark.parametrize("decay", ["constant", "linear"])
def test_bc_learning_rate_schedule(monkeypatch, toy_demos, decay):
    """``bc_lr_decay="linear"`` takes BC's Adam step size from ``bc_learning_rate`` down towards 0."""
    seen = []
    step = th.optim.Adam.step

    def spy(self, *args, **kwargs):
        seen.append(self.param_groups[0]["lr"])
        return step(self, *args, **kwargs)

    monkeypatch.setattr(th.optim.Adam, "step", spy)
    venv = make_vec_env(toy_factory, n_envs=2, seed=0)
    model = MAGAIL("MlpPolicy", venv, demonstrations=toy_demos, seed=0, bc_learning_rate=0.01, bc_lr_decay=decay)
    model.pretrain_bc(4)
    expected = [0.01, 0.0075, 0.005, 0.0025] if decay == "linear" else [0.01] * 4
    np.testing.assert_allclose(seen, expected * len(model.policy.group_nets))
    with pytest.raises(ValueError, match="bc_lr_decay must be 'linear' or 'constant', got 'cosine'"):
        MAGAIL("MlpPolicy", venv, bc_lr_decay="cosine")


def test_logs_and_true_return(tmp_path, toy_demos):
    model = MAGAIL(
        "MlpPolicy",
        make_vec_env(toy_factory, n_envs=4, seed=0),
        demonstrations=toy_demos,
        n_steps=5,
        seed=0,
        bc_pretrain_steps=10,
    )
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(200)
    with open(os.path.join(tmp_path, "progress.csv")) as f:
        row = list(csv.DictReader(f))[-1]
    for key in (
        "train/disc_loss",
        "train/disc_acc_expert",
        "train/disc_acc_gen",
        "train/disc_entropy",
        "rollout/ep_rew_mean",
        "rollout/ep_rew_wrapped_mean",
        "rollout/player_0/ep_rew_mean",
    ):
        assert key in row and row[key] != "", key
    assert 0 <= float(row["rollout/ep_rew_mean"]) <= 5  # the game's true return (0..5), not the wrapped one


def test_save_load_predicts_identically_and_resumes(tmp_path, toy_demos):
    venv = make_vec_env(toy_factory, n_envs=4, seed=0)
    model = MAGAIL("MlpPolicy", venv, demonstrations=toy_demos, n_steps=5, seed=0, bc_pretrain_steps=20)
    model.learn(100)
    path = tmp_path / "magail.zip"
    model.save(path)
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
        assert "discriminator.pth" in names and "disc_optimizer.pth" in names
        data = json.loads(zf.read("data"))
        assert "demonstrations" not in data and "_expert" not in data  # the dataset is not pickled into the zip
        assert len(zf.read("data")) < 100_000
    loaded = MAGAIL.load(path, env=venv, demonstrations=toy_demos)
    obs = venv.reset()
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    for a, b in zip(model.discriminator.state_dict().values(), loaded.discriminator.state_dict().values()):
        th.testing.assert_close(a, b)
    assert loaded.bc_done and isinstance(loaded.env, DiscriminatorRewardWrapper)
    loaded.learn(100, reset_num_timesteps=False)
    assert loaded.num_timesteps == 200


def test_in_memory_demonstrations_travel_in_the_zip(tmp_path, toy_demos):
    """The your-own-game flow: a Demonstrations object, save, load with only env=, learn again."""
    venv = make_vec_env(toy_factory, n_envs=4, seed=0)
    model = MAGAIL("MlpPolicy", venv, demonstrations=toy_demos, n_steps=5, seed=0, bc_pretrain_steps=5)
    model.learn(40)
    model.save(tmp_path / "magail")  # SB3 adds .zip
    with zipfile.ZipFile(tmp_path / "magail.zip") as zf:
        assert "demonstrations.npz" in zf.namelist()
    loaded = MAGAIL.load(tmp_path / "magail", env=venv)
    assert loaded.demonstrations.equals(toy_demos)
    loaded.learn(40, reset_num_timesteps=False)
    assert loaded.num_timesteps == 80
    # a set passed to load wins over the saved one; include_demonstrations=False leaves it out
    fewer = toy_demos[:10]
    assert len(MAGAIL.load(tmp_path / "magail.zip", env=venv, demonstrations=fewer).demonstrations) == 10
    model.save(tmp_path / "bare.zip", include_demonstrations=False)
    bare = MAGAIL.load(tmp_path / "bare.zip", env=venv)
    assert bare.demonstrations is None
    with pytest.raises(ValueError, match="MAGAIL needs demonstrations"):
        bare.learn(40)


def test_default_demonstrations_and_budget_for_registered_task():
    model = MAGAIL("MlpPolicy", "coop-comm", seed=0)
    expert = model._resolve_demonstrations()
    assert len(expert) == 200 * 50 * 2  # the bundled 200 episodes, 2 agents
    assert model.demonstrations == "coop-comm"
    from sb3_magail.common.config import load_task_config

    entry = load_task_config("magail", "coop-comm")
    assert model._task_budget == entry.env.n_timesteps > 0
    assert model.agent_layout.n_games == entry.env.n_envs


def test_task_id_takes_the_tasks_zoo_keywords(monkeypatch, tmp_path):
    """A task id fills the keywords not passed from its zoo_configs/magail.yml entry; a passed keyword wins."""
    from sb3_magail.training import load_hyperparams

    entry = load_hyperparams("magail", "keep-away")
    own = {k: v for k, v in entry.items() if k not in ("backend", "n_envs", "n_timesteps", "policy")}
    model = MAGAIL("MlpPolicy", "keep-away", seed=0)  # the file: keep-away trains a decentralized discriminator
    assert model.discriminator_kind == "decentralized" and model.task_keywords == own
    assert model.n_steps == entry["n_steps"] and model.gradient_penalty == entry["gradient_penalty"]
    model = MAGAIL("MlpPolicy", "keep-away", discriminator="centralized", n_steps=7, seed=0)
    assert model.discriminator_kind == "centralized" and "discriminator" not in model.task_keywords
    assert model.n_steps == 7 and "n_steps" not in model.task_keywords
    model = MAGAIL("MlpPolicy", make_vec_env("keep-away", n_envs=2, backend="batched"), seed=0)
    assert model.discriminator_kind == "centralized" and model.task_keywords == {}  # a VecEnv: class defaults
    from sb3_magail.common.config import CONFIGS_ENV

    (tmp_path / "magail.yml").write_text("coop-nav:\n  n_envs: 2\n  bc_coeff: 1.0\n  bc_coef: 0.5\n")
    monkeypatch.setenv(CONFIGS_ENV, str(tmp_path))
    with pytest.raises(ValueError, match=r"entry 'coop-nav' of .*bc_coeff"):
        MAGAIL("MlpPolicy", "coop-nav")


def test_bad_inputs(toy_demos):
    venv = make_vec_env(toy_factory, n_envs=2, seed=0)
    with pytest.raises(ValueError, match="needs demonstrations"):
        MAGAIL("MlpPolicy", venv).learn(100)
    with pytest.raises(ValueError, match="needs total_timesteps"):
        MAGAIL("MlpPolicy", venv, demonstrations=toy_demos).learn()
    with pytest.raises(DemonstrationError, match="task 'coop-nav' but the environment is task 'coop-comm'"):
        MAGAIL("MlpPolicy", make_vec_env("coop-comm"), demonstrations=load_demonstrations("coop-nav", 1)).learn(10)
    with pytest.raises(ValueError, match="unknown discriminator 'central'"):
        MAGAIL("MlpPolicy", venv, discriminator="central")
    with pytest.raises(ValueError, match="unknown reward transform"):
        MAGAIL("MlpPolicy", venv, reward="log")
    with pytest.raises(ValueError, match="task declares none"):
        MAGAIL("MlpPolicy", make_vec_env("coop-nav"), discriminator="zero-sum")
    with pytest.raises(TypeError, match="Demonstrations dataset"):
        MAGAIL("MlpPolicy", venv, demonstrations=42).learn(10)


def test_magail_takes_every_mack_keyword(toy_demos):
    """MAGAIL's generator is MACK: each of MACK's constructor keywords is accepted and reaches the model."""
    import inspect

    from sb3_magail import MACK

    mack_params = set(inspect.signature(MACK.__init__).parameters) - {"self"}
    magail_params = set(inspect.signature(MAGAIL.__init__).parameters)
    assert mack_params <= magail_params, sorted(mack_params - magail_params)
    venv = make_vec_env(toy_factory, n_envs=2, seed=0)
    model = MAGAIL(
        "MlpPolicy", venv, demonstrations=toy_demos, normalize_advantage=True, fisher_batch_size=32, vf_fisher_coef=0.5
    )
    assert model.normalize_advantage and model.fisher_batch_size == 32 and model.vf_fisher_coef == 0.5


def test_applied_actions_of_a_heterogeneous_box_layout():
    """Each agent's own bounds and size: clipped components, zeroed padding; numpy and torch forms agree."""
    from gymnasium import spaces

    from sb3_magail.common.joint import applied_actions
    from sb3_magail.envs.layout import AgentLayout

    obs = spaces.Box(-1.0, 1.0, (2,), np.float32)
    layout = AgentLayout(
        ("a", "b"),
        ("a", "b"),
        (obs, obs),
        (
            spaces.Box(-1.0, 1.0, (2,), np.float32),
            spaces.Box(np.array([0.0, -3.0, -1.0], np.float32), 2.0, (3,), np.float32),
        ),
    )
    padded = np.array([[1.5, -0.5, 7.0], [-1.0, -4.0, 0.5], [-2.0, 0.25, -7.0], [3.0, 1.0, -2.0]], np.float32)
    expected = np.array([[1.0, -0.5, 0.0], [0.0, -3.0, 0.5], [-1.0, 0.25, 0.0], [2.0, 1.0, -1.0]], np.float32)
    np.testing.assert_array_equal(layout.applied_actions(padded), expected)
    np.testing.assert_array_equal(layout.applied_actions(expected), expected)  # a fixed point
    np.testing.assert_array_equal(applied_actions(th.as_tensor(padded), layout).numpy(), expected)
    for slot in range(4):
        agent = slot % 2
        applied = layout.applied_actions(padded)[slot, : layout.action_dims[agent]]
        np.testing.assert_array_equal(applied, layout.unpad_action(agent, padded[slot]))
    discrete = make_vec_env("coop-comm", n_envs=1).agent_layout
    padded = th.tensor([4, 4, -1, 3, 2, 1])
    np.testing.assert_array_equal(applied_actions(padded, discrete).numpy(), [0, 4, 0, 3, 2, 1])
    np.testing.assert_array_equal(discrete.applied_actions(padded.numpy()), [0, 4, 0, 3, 2, 1])
    with pytest.raises(ValueError, match="whole games of 2 slots"):
        discrete.applied_actions(np.zeros(3))


@pytest.mark.parametrize("task", ["keep-away", "predator-prey"])
def test_zero_sum_learn_pays_opposite_bounded_rewards(monkeypatch, task):
    """learn() with the zero-sum discriminator: its default transform is 2D - 1, so side 1 gets 2D - 1 and side 2
    gets 1 - 2D (the same transform of its own probability): opposite signs, one reward per side, both in (-1, 1),
    in the wrapper's rewards and in the relabelled ones. With logd, side 2's -log D is positive and unbounded."""
    from sb3_magail.mack.mack import MACK

    venv = make_vec_env(task, n_envs=2, seed=0, backend="batched")
    layout = venv.agent_layout
    common = dict(
        demonstrations=load_demonstrations(task, 5),
        discriminator="zero-sum",
        bc_pretrain_steps=20,
        n_steps=10,
        vf_warmup_updates=0,
        disc_batch_size=64,
        seed=0,
    )
    model = MAGAIL("MlpPolicy", venv, **common)
    assert model.reward_transform == "2d-1"
    side1, side2 = task_sides(layout)
    paid, relabelled = [], []

    class Paid(WrappedRewardLogger):
        def _on_step(self):
            paid.append(np.array(self.locals["rewards"]).copy())
            return super()._on_step()

    train = MACK.train

    def spy(self):
        relabelled.append(self.rollout_buffer.rewards - self._rollout_bootstrap)
        return train(self)

    monkeypatch.setattr(MACK, "train", spy)
    model.learn(120, callback=Paid())
    assert len(relabelled) == 6 and len(paid) == 60  # 120 joint steps of 2 games: 6 rollouts of 10 steps
    for rewards in (np.concatenate(paid), np.concatenate(relabelled)):
        joint = rewards.reshape(-1, layout.n_agents)
        one = joint[:, side1]
        np.testing.assert_allclose(one, one[:, :1].repeat(len(side1), 1), atol=1e-5)  # one reward per side
        np.testing.assert_allclose(joint[:, side2], -one[:, :1].repeat(len(side2), 1), atol=1e-5)
        assert np.abs(joint).max() < 1.0 and np.std(one) > 0
    # the relabelled rewards are 2 sigmoid(l) - 1 of the updated discriminator on the rollout's applied actions
    logits = model.discriminator.logits(model._generator_samples()).detach().numpy().reshape(-1)
    last = relabelled[-1].reshape(-1, layout.n_agents)
    np.testing.assert_allclose(last[:, side1[0]], 2 / (1 + np.exp(-logits)) - 1, rtol=1e-4, atol=1e-6)
    with pytest.warns(UserWarning, match="side 2 is rewarded -logd"):
        logd = MAGAIL("MlpPolicy", venv, reward="logd", **common)
    rewards = logd.discriminator.reward(model._generator_samples(), "logd").numpy().reshape(-1, layout.n_agents)
    assert (rewards[:, side1] <= 0).all() and (rewards[:, side2] >= 0).all()


def test_measured_policy_kl_stays_finite_when_a_probability_underflows():
    """A near-deterministic actor (BC from a few demonstrations) has action probabilities near float32's smallest;
    a small step can take one of them to exactly 0. torch's categorical ``kl_divergence`` calls that KL ``inf`` (which
    made ``max_policy_kl`` undo every step); the measured KL is the float64 value, and Gaussians sum their dims."""
    from sb3_magail.mack.policies import policy_kl

    old_logits = th.tensor([[0.0, -103.0, -2.0], [0.0, -1.0, -2.0]])
    new_logits = th.tensor([[0.0, -104.5, -2.1], [0.0, -1.1, -2.0]])
    old = th.distributions.Categorical(logits=old_logits)
    new = th.distributions.Categorical(logits=new_logits)
    assert old.probs[0, 1] > 0 and new.probs[0, 1] == 0  # the underflow, in float32
    assert th.isinf(th.distributions.kl_divergence(old, new)[0])
    exact = th.distributions.kl_divergence(
        th.distributions.Categorical(logits=old_logits.double()),
        th.distributions.Categorical(logits=new_logits.double()),
    )
    measured = policy_kl(old, new)
    assert th.isfinite(measured).all()
    th.testing.assert_close(measured.double(), exact, rtol=1e-4, atol=1e-7)
    mean, std = th.zeros(4, 2), th.ones(4, 2)
    gauss = policy_kl(th.distributions.Normal(mean, std), th.distributions.Normal(mean + 1.0, std))
    th.testing.assert_close(gauss, th.full((4,), 1.0))  # 0.5 per dimension, two dimensions


def test_max_policy_kl_shrinks_a_step_along_its_segment(toy_demos):
    """K-FAC bounds a quadratic KL estimate; ``max_policy_kl`` bounds the KL measured on the rollout between the actors
    before and after an update: a step that moves a near-deterministic BC actor too far is shrunk along its own
    segment (parameters and momentum buffers scaled alike, by a power of 1/2), one within the bound is kept."""
    model = MAGAIL(
        "MlpPolicy",
        make_vec_env(toy_factory, n_envs=8, seed=0),
        demonstrations=toy_demos,
        bc_pretrain_steps=300,
        n_steps=5,
        n_disc_updates=0,
        max_policy_kl=0.01,
        seed=0,
    )
    model.set_logger(configure(None, [""]))
    model.learn(40)  # BC, then one rollout
    obs = model.rollout_samples()[0]
    nets, opt = model.policy.group_nets[0], model.policy.optimizer.optimizers[0]
    params = model._actor_parameters(nets)
    group_obs = model.policy.group_observations(obs, 0)

    def kl_to(old):
        with th.no_grad():
            return model._policy_kl(old, nets, group_obs)

    with th.no_grad():
        start = [p.detach().clone() for p in params]
        old = nets.distribution(group_obs).distribution
        assert float(old.entropy().mean()) < 0.1  # BC made the actor nearly deterministic
        gen = th.Generator().manual_seed(0)
        steps = [th.randn(p.shape, generator=gen) for p in params]
        for p, p0, step in zip(params, start, steps):  # a step that flips the BC actor
            p.copy_(p0 + step)
            opt.state[p]["momentum_buffer"] = 10.0 * step
    assert kl_to(old) > 1.0
    model._limit_policy_kl([(start, old)])
    fraction = model.logger.name_to_value["train/policy_step_fraction"]
    assert fraction in [0.5**k for k in range(1, 11)] and kl_to(old) <= 0.01
    for p, p0, step in zip(params, start, steps):
        th.testing.assert_close(p.detach(), p0 + fraction * step)
        th.testing.assert_close(opt.state[p]["momentum_buffer"], 10.0 * fraction * step)
    with th.no_grad():  # the largest power of 1/2 within the bound: twice the kept fraction exceeds it
        for p, p0, step in zip(params, start, steps):
            p.copy_(p0 + 2 * fraction * step)
    assert kl_to(old) > 0.01
    with th.no_grad():  # a small step is kept as it is
        kept = [p.detach().clone() for p in params]
        old = nets.distribution(group_obs).distribution
    model._limit_policy_kl([(kept, old)])
    assert model.logger.name_to_value["train/policy_step_fraction"] == 1.0
    for p, p0 in zip(params, kept):
        th.testing.assert_close(p.detach(), p0)
    with pytest.raises(ValueError, match="max_policy_kl must be > 0 or None"):
        MAGAIL("MlpPolicy", make_vec_env(toy_factory, n_envs=2), max_policy_kl=0.0)
