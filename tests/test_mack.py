"""MACK: learning on a game with a known optimum, centralized critics, sharing, save/load, SB3 conventions."""

from __future__ import annotations

import csv
import os

import numpy as np
import pytest
import torch as th
from conftest import load_benchmark
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import configure

from sb3_magail import MACK, MAGAIL
from sb3_magail.envs import get_task, make_vec_env
from sb3_magail.envs.toy import CoordinationGame
from sb3_magail.evaluation import evaluate


def coordination(n_envs=8, seed=0, **kwargs):
    kwargs.setdefault("episode_length", 10)
    return make_vec_env(lambda: CoordinationGame(**kwargs), n_envs=n_envs, seed=seed)


def test_solves_coordination_game():
    """Both agents must play the context's action: optimum 10 per 10-step episode, random ~1.1. Miscoordinated
    equilibria exist (seed 0 of 10 stops at 6.25 with Baselines' cold start), so 2 of 3 seeds."""
    solved, before = [], []
    for seed in range(3):
        model = MACK("MlpPolicy", coordination(), n_steps=10, seed=seed)
        before.append(evaluate(model, coordination(4, seed=100), n_episodes=20, deterministic=True).team_mean)
        model.learn(8_000)
        after = evaluate(model, coordination(4, seed=100), n_episodes=20, deterministic=True)
        solved.append(after.team_mean >= 9.5)
    assert max(before) < 8.0 and sum(solved) >= 2, (before, solved)


def test_solves_heterogeneous_coordination_without_sharing():
    """Separate networks for agents with different spaces; miscoordinated equilibria exist, so 2 of 3 seeds."""
    solved = []
    for seed in range(3):
        model = MACK("MlpPolicy", coordination(heterogeneous=True), n_steps=10, policy_sharing="none", seed=seed)
        assert len(model.policy.group_nets) == 2
        model.learn(8_000)
        result = evaluate(model, coordination(4, seed=7, heterogeneous=True), n_episodes=20, deterministic=True)
        solved.append(result.team_mean >= 9.5)
    assert sum(solved) >= 2, solved


def test_continuous_actions_learn():
    venv = coordination(continuous=True)
    model = MACK("MlpPolicy", venv, n_steps=10, seed=0)
    before = evaluate(model, coordination(4, seed=3, continuous=True), n_episodes=20, deterministic=True).team_mean
    model.learn(8_000)
    after = evaluate(model, coordination(4, seed=3, continuous=True), n_episodes=20, deterministic=True).team_mean
    assert after > before + 1.0, (before, after)


@pytest.mark.parametrize(
    "task, sharing, n_networks",
    [
        ("coop-nav", "task", 1),
        ("coop-comm", "task", 2),
        ("keep-away", "task", 2),
        ("predator-prey", "task", 2),
        ("predator-prey", "none", 4),
        ("coop-nav", "none", 3),
        ("coop-nav", "all", 1),
        ("predator-prey", [[0, 1], [2], [3]], 3),
    ],
)
def test_role_sharing_network_count(task, sharing, n_networks):
    model = MACK("MlpPolicy", make_vec_env(task, n_envs=1), policy_sharing=sharing, seed=0)
    assert len(model.policy.group_nets) == n_networks
    assert len(model.policy.optimizer.optimizers) == n_networks
    # the actor of each agent's network reads that agent's own observation size
    layout = model.agent_layout
    for i, agent in enumerate(layout.agent_ids):
        assert model.policy.group_networks(agent).actor[0].in_features == layout.obs_dims[i]


def test_critic_sees_other_agents_same_step_actions():
    venv = make_vec_env("predator-prey", n_envs=3, seed=0)
    model = MACK("MlpPolicy", venv, seed=0)
    policy = model.policy
    obs = th.as_tensor(venv.reset())
    actions, _ = policy.sample_actions(obs)
    base = policy.values(obs, actions).detach().view(3, 4)
    layout = model.agent_layout
    for changed in range(4):
        perturbed = actions.clone().view(3, 4)
        perturbed[:, changed] = (perturbed[:, changed] + 1) % 5
        v = policy.values(obs, perturbed.view(-1)).detach().view(3, 4)
        for i in range(4):
            if i == changed:  # an agent's own action is not an input of its own baseline V_i(s, a_-i)
                th.testing.assert_close(v[:, i], base[:, i])
            else:
                assert (v[:, i] - base[:, i]).abs().min() > 0, (layout.agent_ids[i], changed)
    # and the critic input is agent-centric: own observation first, then the others'
    inputs = policy.critic_inputs(obs, actions, 1).view(3, 1, -1)  # group 1 = the prey
    np.testing.assert_allclose(inputs[0, 0, :14].numpy(), obs[3, :14].numpy())


def test_num_timesteps_counts_joint_steps_and_logs(tmp_path):
    venv = make_vec_env("coop-comm", n_envs=4, seed=0)
    model = MACK("MlpPolicy", venv, n_steps=50, seed=0, kfac_kwargs={"cold_iters": 1})
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(600)
    assert model.num_timesteps == 600  # 3 rollouts x 50 steps x 4 games (not x 8 slots)
    with open(os.path.join(tmp_path, "progress.csv")) as f:
        rows = list(csv.DictReader(f))
    keys = set(rows[-1])
    for key in (
        "rollout/ep_rew_mean",
        "rollout/speaker_0/ep_rew_mean",
        "rollout/listener_0/ep_rew_mean",
        "train/policy_loss",
        "train/value_loss",
        "train/entropy_loss",
        "train/explained_variance",
        "train/learning_rate",
        "train/kl",
        "train/kfac_step_scale",
        "time/fps",
    ):
        assert key in keys, key
    lrs = [float(r["train/learning_rate"]) for r in rows if r.get("train/learning_rate")]
    assert lrs == sorted(lrs, reverse=True) and lrs[-1] < lrs[0]  # linear decay by default


def test_truncation_bootstraps_and_termination_does_not():
    """At a time-limit end each slot's stored reward is r + gamma * V_i(terminal state, a_-i) with its own agent's
    critic, the *terminal* observation (not the reset one) and some action of the other agent; other steps and
    terminations store r alone."""
    for terminate in (False, True):
        venv = coordination(n_envs=4, seed=0, episode_length=3, terminate=terminate, heterogeneous=True)
        model = MACK("MlpPolicy", venv, n_steps=3, seed=0, gamma=0.9, policy_sharing="none")
        model._setup_learn(3, None)
        infos = []
        model.collect_rollouts(venv, _Recorder(infos), model.rollout_buffer, 3)
        stored = model.rollout_buffer.rewards
        for t in range(3):
            env_rewards = infos[t]["rewards"]
            if terminate or t < 2:
                np.testing.assert_array_equal(stored[t], env_rewards)
                continue
            terminal = np.stack([info["terminal_observation"] for info in infos[t]["infos"]]).astype(np.float32)
            reset = infos[t]["new_obs"]
            moved = ~np.isclose(terminal, reset).all(axis=1)  # slots whose new episode starts in another context
            assert moved.sum() >= 2

            def candidates(obs, model=model):
                """(n_slots, 3): V of every slot for each action the other agent of its game may take."""
                out = []
                for a_other in range(3):
                    actions = th.full((obs.shape[0],), a_other, dtype=th.long)
                    with th.no_grad():
                        out.append(model.policy.values(th.as_tensor(obs), actions).numpy())
                return np.stack(out, axis=1)

            at_terminal, at_reset = candidates(terminal), candidates(reset)
            bootstrap = (stored[t] - env_rewards) / 0.9
            for slot in range(8):
                assert np.abs(at_terminal[slot] - bootstrap[slot]).min() < 1e-5, (slot, bootstrap, at_terminal)
                other = slot ^ 1  # the other agent's critic (slots: agent 0, agent 1 of each game)
                assert np.abs(at_terminal[other] - bootstrap[slot]).min() > 1e-4
                if moved[slot]:
                    assert np.abs(at_reset[slot] - bootstrap[slot]).min() > 1e-4  # not the reset observation


class _Recorder:
    """Minimal callback recording the environment's rewards at each step."""

    def __init__(self, sink):
        self.sink = sink
        self.locals = {}

    def on_rollout_start(self):
        pass

    def on_rollout_end(self):
        pass

    def update_locals(self, locals_):
        self.locals = locals_

    def on_step(self):
        self.sink.append(
            {
                "rewards": np.array(self.locals["rewards"]).copy(),
                "infos": self.locals["infos"],
                "new_obs": np.array(self.locals["new_obs"]).copy(),
            }
        )
        return True


@pytest.mark.parametrize("continuous", [False, True])
def test_save_load_round_trip(tmp_path, continuous):
    if continuous:
        venv = coordination(n_envs=2, continuous=True, heterogeneous=True)
    else:
        venv = make_vec_env("coop-comm", n_envs=2, seed=0)
    model = MACK("MlpPolicy", venv, n_steps=20, seed=0, kfac_kwargs={"cold_iters": 1})
    model.learn(200)
    path = tmp_path / "mack.zip"
    model.save(path)
    loaded = MACK.load(path, env=venv)
    obs = venv.reset()
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    for a, b in zip(model.policy.state_dict().values(), loaded.policy.state_dict().values()):
        th.testing.assert_close(a, b)
    # the K-FAC state (factors, steps) came along, so resumed training takes the same steps
    sd_a, sd_b = model.policy.optimizer.state_dict(), loaded.policy.optimizer.state_dict()
    assert [g["kfac"]["steps"] for g in sd_a["groups"]] == [g["kfac"]["steps"] for g in sd_b["groups"]]
    loaded_no_env = MACK.load(path)
    assert loaded_no_env.agent_layout.same_game(model.agent_layout)
    np.testing.assert_array_equal(
        loaded_no_env.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    )


def test_resume_is_exact(tmp_path):
    def run(split):
        venv = make_vec_env("coop-comm", n_envs=2, seed=0)
        model = MACK("MlpPolicy", venv, n_steps=10, seed=0, kfac_kwargs={"cold_iters": 1})
        model.learn(40)
        if split:
            model.save(tmp_path / "m.zip")
            model = MACK.load(tmp_path / "m.zip", env=venv)
            model.set_random_seed(1)
        else:
            model.set_random_seed(1)
        model._last_obs = venv.reset()
        model.learn(40, reset_num_timesteps=False)
        return [p.detach().clone() for p in model.policy.parameters()]

    for a, b in zip(run(False), run(True)):
        assert th.equal(a, b)  # bit-identical (the K-FAC eigenbases are recomputed on load)


def test_predict_works_with_sb3_evaluate_policy():
    venv = make_vec_env("coop-nav", n_envs=2, seed=0)
    model = MACK("MlpPolicy", venv, seed=0)
    mean, _ = evaluate_policy(model, venv, n_eval_episodes=4, warn=False)
    assert np.isfinite(mean)
    with pytest.raises(ValueError, match=r"flat VecEnv batch of shape \(n_games \* 3, 18\)"):
        model.predict(np.zeros((4, 18), dtype=np.float32))


def test_task_id_env_and_progress_bar():
    pytest.importorskip("tqdm")
    pytest.importorskip("rich")
    from sb3_magail.common.config import load_task_config

    entry = load_task_config("mack", "coop-comm")
    model = MACK("MlpPolicy", "coop-comm", n_steps=5, seed=0)  # the zoo entry's games and keywords, n_steps passed
    assert model.agent_layout.task_id == "coop-comm" and model.n_games == entry.env.n_envs
    assert model.gamma == entry.keywords["gamma"] and "n_steps" not in model.task_keywords
    model.learn(5 * model.n_games, progress_bar=True)
    assert model.num_timesteps == 5 * model.n_games
    with pytest.raises(ValueError, match="learn\\(\\) needs total_timesteps"):
        MACK("MlpPolicy", make_vec_env("coop-comm")).learn()


def test_bad_arguments():
    with pytest.raises(ValueError, match="unknown policy_sharing 'roles'"):
        MACK("MlpPolicy", make_vec_env("coop-nav"), policy_sharing="roles")
    with pytest.raises(TypeError, match="not a multi-agent VecEnv"):
        MACK("MlpPolicy", sb3_make_vec_env("CartPole-v1", n_envs=2))
    with pytest.raises(TypeError, match="multi-agent VecEnv"):
        MACK("MlpPolicy", object())
    with pytest.raises(ValueError, match="same spaces"):
        MACK("MlpPolicy", make_vec_env("keep-away"), policy_sharing="all")
    with pytest.raises(ValueError, match="lr_decay"):
        MACK("MlpPolicy", make_vec_env("coop-nav"), lr_decay="cosine")
    model = MACK("MlpPolicy", make_vec_env("coop-nav"))
    with pytest.raises(ValueError, match="differ from the model's"):
        model.set_env(make_vec_env("coop-comm"))
    with pytest.raises(TypeError, match="not a multi-agent VecEnv"):
        model.set_env(sb3_make_vec_env("CartPole-v1"))


def test_single_policy_baseline_still_runs_on_same_venv():
    """The VecEnv stays a plain SB3 VecEnv: PPO with one shared policy trains on it beside MACK, gets one
    episode record per slot at MPE's 50-step time limit, and bootstraps there (SB3 sees the truncation)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class EnvRewards(BaseCallback):
        def __init__(self):
            super().__init__()
            self.rewards = []

        def _on_step(self):
            self.rewards.append(np.array(self.locals["rewards"]).copy())  # before SB3 adds gamma * V(terminal)
            return True

    venv = make_vec_env("coop-nav", n_envs=2, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0)
    recorder = EnvRewards()
    model.learn(6 * 64, callback=recorder)
    assert model.num_timesteps == 384 and len(recorder.rewards) == 64
    assert [e["l"] for e in model.ep_info_buffer] == [50] * 6
    stored = model.rollout_buffer.rewards
    np.testing.assert_array_equal(stored[:49], np.stack(recorder.rewards[:49]))
    assert np.all(np.abs(stored[49] - recorder.rewards[49]) > 1e-6)  # + gamma * V(terminal observation)


def test_vf_warmup_freezes_actors_only():
    venv = make_vec_env("coop-comm", n_envs=2, seed=0)
    model = MACK(
        "MlpPolicy", venv, n_steps=10, seed=0, vf_warmup_updates=3, lr_decay="constant", kfac_kwargs={"cold_iters": 0}
    )
    nets = model.policy.group_nets[1]
    actor = [p.detach().clone() for p in [*nets.actor.parameters(), *nets.action_head.parameters()]]
    critic = [p.detach().clone() for p in nets.critic.parameters()]
    model.learn(60)  # 3 updates: critics only
    for a, b in zip(actor, [*nets.actor.parameters(), *nets.action_head.parameters()]):
        th.testing.assert_close(a, b.detach())
    assert any(not th.allclose(a, b.detach()) for a, b in zip(critic, nets.critic.parameters()))
    model.learn(20, reset_num_timesteps=False)  # the 4th update moves the actor
    assert any(
        not th.allclose(a, b.detach())
        for a, b in zip(actor, [*nets.actor.parameters(), *nets.action_head.parameters()])
    )


def test_critic_updates_refit_the_critics_and_leave_the_actors_step_alone():
    """critic_updates=4: the actors take the same step as with 1 (their K-FAC state is untouched by the refits), the
    critics take three more steps on the same rollout and fit its returns better."""

    def one_update(critic_updates):
        venv = make_vec_env("coop-comm", n_envs=4, seed=0)
        model = MACK(
            "MlpPolicy",
            venv,
            n_steps=10,
            seed=0,
            critic_updates=critic_updates,
            lr_decay="constant",
            kfac_kwargs={"cold_iters": 0},
        )
        model.set_logger(configure(None, [""]))
        model.learn(40)
        buf = model.rollout_buffer
        obs, actions = model.rollout_samples()
        with th.no_grad():
            values = model.policy.values(obs, actions).numpy().reshape(buf.returns.shape)
        actor = th.cat([p.detach().flatten() for nets in model.policy.group_nets for p in nets.actor_parameters()])
        return actor, float(((values - buf.returns) ** 2).mean()), model.logger.name_to_value

    actor_1, error_1, logs_1 = one_update(1)
    actor_4, error_4, logs_4 = one_update(4)
    th.testing.assert_close(actor_1, actor_4)
    assert error_4 < 0.9 * error_1
    assert "train/value_loss_refit" in logs_4 and "train/value_loss_refit" not in logs_1
    with pytest.raises(ValueError, match="critic_updates"):
        MACK("MlpPolicy", make_vec_env("coop-comm", n_envs=2, seed=0), critic_updates=0)


def test_critic_refits_on_a_subsample_fit_that_many_rows_and_leave_the_actors_alone():
    """critic_refit_batch_size=k: every refit's value loss is a forward pass over k of a group's rows, drawn anew per
    refit; the actors' step is the whole-rollout one's, the critics' is not."""

    def model_with(**kwargs):
        venv = make_vec_env("coop-comm", n_envs=4, seed=0)
        model = MACK(
            "MlpPolicy", venv, n_steps=10, seed=0, lr_decay="constant", kfac_kwargs={"cold_iters": 0}, **kwargs
        )
        model.set_logger(configure(None, [""]))
        model.learn(40)
        return model

    whole, sub = model_with(critic_updates=4), model_with(critic_updates=4, critic_refit_batch_size=16)
    actor = [
        th.cat([p.detach().flatten() for nets in m.policy.group_nets for p in nets.actor_parameters()])
        for m in (whole, sub)
    ]
    th.testing.assert_close(actor[0], actor[1])
    critic = [th.cat([p.detach().flatten() for p in m.policy.group_nets[0].critic_parameters()]) for m in (whole, sub)]
    assert not th.allclose(critic[0], critic[1])

    obs, actions = sub.rollout_samples()
    ins = [sub.policy.critic_inputs(obs, actions, g) for g in range(len(sub.policy.groups))]
    n_agents = sub.agent_layout.n_agents
    returns = th.as_tensor(sub.rollout_buffer.returns.reshape(-1, n_agents), dtype=th.float32)
    seen, inputs = [], []
    for nets in sub.policy.group_nets:
        value = nets.value

        def recording(x, value=value):
            seen.append(x.shape[0])
            inputs.append(x.detach().clone())
            return value(x)

        nets.value = recording
    sub._critic_step(ins, returns)
    sub._critic_step(ins, returns)
    assert set(seen) == {16}  # (the Fisher pass, when due, draws its rows from the same 16)
    assert not th.equal(inputs[0], inputs[-1])  # a fresh draw per refit
    with pytest.raises(ValueError, match="critic_refit_batch_size"):
        MACK("MlpPolicy", make_vec_env("coop-comm", n_envs=2, seed=0), critic_refit_batch_size=0)


@pytest.mark.parametrize("continuous", [False, True])
def test_fast_sampling_matches_the_distribution(continuous):
    """The rollout's sampler (no torch Distribution) draws from, and scores with, the actor's distribution."""
    th.manual_seed(0)
    venv = make_vec_env("multiwalker-easy" if continuous else "coop-nav", n_envs=1, seed=0)
    nets = MACK("MlpPolicy", venv, seed=0).policy.group_nets[0]
    d = nets.actor[0].in_features
    obs = th.randn(4, d).repeat_interleave(5000, dim=0)
    if not continuous:
        with th.no_grad():  # sharper logits than the near-uniform initial head, so frequencies are informative
            nets.action_head.weight.mul_(300.0)
    with th.no_grad():
        actions, log_prob = nets.sample(obs)
        dist = nets.distribution(obs)
        th.testing.assert_close(log_prob, dist.log_prob(actions), rtol=1e-5, atol=1e-5)
        det, _ = nets.sample(obs, deterministic=True)
        th.testing.assert_close(det.float(), dist.get_actions(deterministic=True).float())
    if continuous:
        mean = dist.distribution.mean.view(4, 5000, -1)
        noise = (actions.view(4, 5000, -1) - mean) / dist.distribution.stddev.view(4, 5000, -1)
        assert noise.mean().abs() < 0.02 and (noise.std() - 1).abs() < 0.02
    else:
        probs = dist.distribution.probs.view(4, 5000, -1)[:, 0]
        freq = th.nn.functional.one_hot(actions.view(4, 5000), probs.shape[-1]).float().mean(1)
        assert probs.max() > 0.5  # the check below is not between two uniform distributions
        assert (freq - probs).abs().max() < 0.03


def test_rollout_values_are_the_same_step_centralized_values():
    """Values are computed once per rollout; each step's entry is V_i(s_t, a_-i,t) of that step's actions."""
    venv = make_vec_env("predator-prey", n_envs=3, seed=0)
    model = MACK("MlpPolicy", venv, n_steps=6, seed=0)
    _, callback = model._setup_learn(18, callback=None)
    assert model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=6)
    buf = model.rollout_buffer
    for t in range(6):
        obs = th.as_tensor(buf.observations[t])
        actions = th.as_tensor(buf.actions[t].reshape(-1)).long()
        with th.no_grad():
            expected = model.policy.values(obs, actions).numpy()
        np.testing.assert_allclose(buf.values[t], expected, rtol=1e-5, atol=1e-6)
    assert np.abs(buf.values).max() > 0


def test_fisher_subsample_estimates_the_full_batch_factors():
    venv = make_vec_env("coop-nav", n_envs=64, seed=0, backend="batched")
    factors = {}
    for size in (None, 1024, 16):
        model = MACK("MlpPolicy", venv, n_steps=25, fisher_batch_size=size, seed=0)
        model.learn(64 * 25)
        opt = model.policy.optimizer.optimizers[0]
        factors[size] = {name: opt.factors(name) for name in opt.layer_names}

    def relative_errors(size):
        errors = {}
        for name, (A_full, G_full) in factors[None].items():
            A_sub, G_sub = factors[size][name]
            errors[name] = (
                float(th.linalg.matrix_norm(A_sub - A_full) / th.linalg.matrix_norm(A_full)),
                float(th.linalg.matrix_norm(G_sub - G_full) / th.linalg.matrix_norm(G_full)),
            )
        return errors

    for name, (a_err, g_err) in relative_errors(1024).items():
        assert a_err < 0.2 and g_err < 0.35, (name, a_err, g_err)
    # the bounds discriminate: 16 samples per update miss them on every hidden layer's A
    tiny = relative_errors(16)
    assert all(tiny[name][0] > 0.2 for name in ("actor.0", "actor.2", "critic.0", "critic.2")), tiny
    with pytest.raises(ValueError, match="fisher_batch_size"):
        MACK("MlpPolicy", venv, fisher_batch_size=0)


def test_interleaved_roles_give_every_member_of_a_group_the_same_column_order():
    """Roles A, B, A with the two A agents sharing a critic: each A agent must see the other A and the B in the
    same column blocks (others by group, then by offset), so identical role-coded inputs give identical rows."""
    roles = {"player_0": "A", "player_1": "B", "player_2": "A"}
    venv = make_vec_env(lambda: CoordinationGame(n_agents=3), n_envs=2, seed=0, roles=roles)
    model = MACK("MlpPolicy", venv, policy_sharing="role", seed=0)
    policy = model.policy
    assert policy.groups == ((0, 2), (1,))
    # every agent's observation and action say which role it has and which game it is in
    code = th.tensor([1.0, 2.0, 1.0])
    obs = (code[None, :, None] * th.arange(1, 3.0)[:, None, None]).expand(2, 3, 3).reshape(6, 3)
    actions = th.tensor([0, 1, 0, 0, 1, 0])
    rows = policy.critic_inputs(obs, actions, 0).view(2, 2, -1)  # (game, member, features)
    th.testing.assert_close(rows[:, 0], rows[:, 1])
    # and the rows are the role-ordered blocks [own A obs, other A obs, B obs, other A action, B action]
    expected = th.cat([obs.view(2, 3, 3)[:, [0, 2, 1]].reshape(2, -1), th.tensor([[1.0, 0, 0, 0, 1, 0]] * 2)], 1)
    th.testing.assert_close(rows[:, 0], expected)
    assert [policy.other_agents(i) for i in range(3)] == [[2, 1], [2, 0], [0, 1]]


def test_group_loss_is_the_mean_over_members_with_half_mse_and_undivided_lr():
    """A group shared by 3 agents: the gradient K-FAC receives is that of the mean over the concatenated rows of
    ``-A log pi + vf_coef * (V - R)^2 / 2`` (the authors' mse), and its learning rate is not divided by 3."""
    venv = coordination(n_envs=4, n_agents=3)
    model = MACK("MlpPolicy", venv, n_steps=5, lr_decay="constant", learning_rate=0.05, vf_coef=0.5, seed=0)
    policy = model.policy
    assert len(policy.groups) == 1 and len(policy.groups[0]) == 3
    opt = policy.optimizer.optimizers[0]
    nets = policy.group_nets[0]
    checked = []
    original_step = opt.step

    def checking_step(*args, **kwargs):
        buf = model.rollout_buffer
        obs, actions = model.rollout_samples()
        with th.enable_grad():
            dist = nets.distribution(policy.group_observations(obs, 0))
            log_prob = dist.log_prob(policy._group_actions(actions, 20, 0))
            values = nets.value(policy.critic_inputs(obs, actions, 0))
            adv = th.as_tensor(buf.advantages.reshape(-1))  # (step, game, agent) rows, like the group's
            ret = th.as_tensor(buf.returns.reshape(-1))
            loss = -(adv * log_prob).mean() + 0.5 * (0.5 * (values - ret) ** 2).mean()
            params = [p for p in nets.parameters() if p.grad is not None]
            expected = th.autograd.grad(loss, params)
        for p, g in zip(params, expected):
            th.testing.assert_close(p.grad, g, rtol=1e-4, atol=1e-6)
        assert all(group["lr"] == 0.05 for group in opt.param_groups)
        checked.append(True)
        return original_step(*args, **kwargs)

    opt.step = checking_step
    model.learn(40)
    assert len(checked) == 2


def test_critics_and_bootstraps_see_the_applied_box_actions():
    """Box actions outside the bounds are clipped by the env; critic inputs (rollout values, the values of time-limit
    and last-step bootstraps) and rollout samples use the clipped ones, the log-probabilities the sampled ones."""
    venv = coordination(n_envs=3, continuous=True)
    model = MACK("MlpPolicy", venv, n_steps=6, seed=0, policy_kwargs={"log_std_init": 1.0})
    _, callback = model._setup_learn(18, callback=None)
    assert model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=6)
    buf = model.rollout_buffer
    raw = th.as_tensor(buf.actions.reshape(-1, 1))
    assert (raw.abs() > 1).float().mean() > 0.3
    obs, applied = model.rollout_samples()
    th.testing.assert_close(applied, raw.clamp(-1, 1))
    with th.no_grad():
        expected = model.policy.values(obs, raw.clamp(-1, 1)).numpy().reshape(buf.values.shape)
        unclipped = model.policy.values(obs, raw).numpy().reshape(buf.values.shape)
    np.testing.assert_allclose(buf.values, expected, rtol=1e-5, atol=1e-6)
    assert np.abs(unclipped - expected).max() > 1e-4
    # bootstraps: predict_values samples the others' actions and values them as the env would apply them
    obs_now = th.as_tensor(model._last_obs)
    with th.no_grad():
        th.manual_seed(5)
        values = model.policy.predict_values(obs_now).squeeze(-1)
        th.manual_seed(5)
        sampled, _ = model.policy.sample_actions(obs_now)
        th.testing.assert_close(values, model.policy.values(obs_now, sampled.clamp(-1, 1)))


def test_checkpoint_keeps_only_what_resuming_needs(tmp_path):
    """A predator-prey checkpoint past the cold start: K-FAC's state is the factors' upper triangles (2.70 MB) and
    the momentum buffers (0.85 MB), not the full factors and their eigenbases (11.6 MB before issue 18 item 9)."""
    import zipfile

    venv = make_vec_env("predator-prey", n_envs=2, seed=0, backend="batched")
    model = MACK("MlpPolicy", venv, n_steps=10, seed=0)
    model.learn(300)
    opt = model.policy.optimizer.optimizers[0]
    assert opt.steps > opt.cold_iters and all(layer.Q_A is not None for layer in opt._layers)
    model.save(tmp_path / "m.zip")
    sizes = {info.filename: info.file_size for info in zipfile.ZipFile(tmp_path / "m.zip").infolist()}
    assert sizes["policy.optimizer.pth"] < 3.7e6, sizes  # measured 3,553,363 bytes
    assert sizes["policy.optimizer.pth"] < 4.5 * sizes["policy.pth"]


def test_checkpoint_saved_before_critic_kl_clip_loads_with_the_joint_clip(tmp_path):
    """A zip written before ``critic_kl_clip`` existed has one K-FAC param group per policy group: it loads (with
    its optimizer state) as the joint clip it was trained with, while new models default to the critic's own block."""
    import json
    import zipfile

    venv = coordination(n_envs=2)
    model = MACK("MlpPolicy", venv, n_steps=5, seed=0, critic_kl_clip="joint")
    model.learn(20)
    model.save(tmp_path / "new.zip")
    with zipfile.ZipFile(tmp_path / "new.zip") as src, zipfile.ZipFile(tmp_path / "old.zip", "w") as dst:
        for item in src.infolist():
            payload = src.read(item.filename)
            if item.filename == "data":
                data = json.loads(payload)
                del data["critic_kl_clip"]
                data["policy_kwargs"] = {k: v for k, v in data["policy_kwargs"].items() if k != "critic_kl_clip"}
                payload = json.dumps(data).encode()
            dst.writestr(item, payload)
    loaded = MACK.load(tmp_path / "old.zip", env=venv)
    assert loaded.policy.critic_kl_clip == "joint" and len(loaded.policy.optimizer.param_groups) == 1
    assert MACK("MlpPolicy", venv).policy.critic_kl_clip == 0.1
    loaded.learn(10)


def test_one_forward_pass_serves_the_sampled_fisher_and_the_loss(monkeypatch):
    """When K-FAC's Fisher batch is the whole rollout (fisher_batch_size at least the group's rows), an update runs
    each group's networks once, for the sampled-Fisher loss and the loss alike; it trains bit for bit the networks
    that a separate Fisher forward pass over the same rows trains."""
    from sb3_magail.mack.policies import GroupNetworks

    def trained(separate: bool):
        model = MACK("MlpPolicy", coordination(), n_steps=10, seed=0)
        if separate:  # the Fisher pass on a "subset" that is every row, in order: its own forward pass
            monkeypatch.setattr(model, "_fisher_rows", lambda n, device: th.arange(n, device=device))
        model.learn(8 * 10 * 15)  # 15 updates: past K-FAC's 10 cold SGD steps
        calls = []
        original = GroupNetworks.value
        monkeypatch.setattr(GroupNetworks, "value", lambda nets, x: calls.append(len(x)) or original(nets, x))
        model.train()
        monkeypatch.setattr(GroupNetworks, "value", original)
        return [p.detach().clone() for p in model.policy.parameters()], calls

    shared, shared_calls = trained(separate=False)
    separate, separate_calls = trained(separate=True)
    assert shared_calls == [8 * 2 * 10] and separate_calls == [8 * 2 * 10] * 2  # one group of 2 agents x 80 rows
    assert all(th.equal(a, b) for a, b in zip(shared, separate))


def test_mack_vs_a2c_page_calls_the_score_target_met_only_when_the_paired_interval_says_so(monkeypatch):
    bench = load_benchmark("mack_vs_a2c", monkeypatch)

    def runs(mack_scores, a2c_scores):
        out = []
        for seed, (m, a) in enumerate(zip(mack_scores, a2c_scores)):
            for method, score in (("MACK", m), ("A2C", a)):
                out.append(bench.Run(method, seed, 1000, 1.0, 0.5, score, 1.0, (score + 60.0) / 50.0))
        return out

    def page(r):
        return bench.report(r, ["MACK", "A2C"], (-60.0, -10.0), ["# header"], n_episodes=10)

    # MACK's mean is higher, but one seed of three is far below A2C's: the interval holds zero
    noisy = page(runs([-20.0, -21.0, -45.0], [-30.0, -30.0, -30.0]))
    target = next(line for line in noisy.splitlines() if line.startswith(f"| {bench.SCORE_TARGET}"))
    assert target.endswith("| not shown |"), target
    diff_line = next(line for line in noisy.splitlines() if line.startswith("| MACK - A2C |"))
    # mean of the normalized per-seed differences (10, 9, -15) / 50 = 0.0267, computed here by hand
    assert "+0.027 [" in diff_line and diff_line.endswith("| not shown |"), diff_line

    # every seed above A2C with a small spread: shown
    clear = page(runs([-20.0, -21.0, -19.0], [-30.0, -31.0, -30.5]))
    target = next(line for line in clear.splitlines() if line.startswith(f"| {bench.SCORE_TARGET}"))
    assert target.endswith("| yes |"), target
    assert next(line for line in clear.splitlines() if line.startswith("| MACK - A2C |")).endswith("| above |")

    # every seed below: "no"
    worse = page(runs([-35.0, -36.0, -34.0], [-30.0, -31.0, -30.5]))
    target = next(line for line in worse.splitlines() if line.startswith(f"| {bench.SCORE_TARGET}"))
    assert target.endswith("| no |"), target

    # runs on different seeds cannot be paired: no verdict, and no paired row
    apart = [
        bench.Run("MACK", 0, 1000, 1.0, 0.5, -20.0, 1.0, 0.8),
        bench.Run("A2C", 1, 1000, 1.0, 0.5, -30.0, 1.0, 0.6),
    ]
    text = page(apart)
    assert "no seed that both ran | not shown |" in text and "| MACK - A2C |" not in text


def test_progress_bar_total_is_what_learn_runs(monkeypatch):
    """learn() runs whole rollouts, so the bar's total is the next multiple of n_steps * n_games and it ends full."""
    from stable_baselines3.common import callbacks as sb3_callbacks

    bars = []

    class FakeBar:
        def __init__(self, total):
            self.total, self.n = total, 0
            bars.append(self)

        def update(self, k):
            self.n += k

        def refresh(self):
            pass

        def close(self):
            pass

    monkeypatch.setattr(sb3_callbacks, "tqdm", FakeBar)
    model = MACK("MlpPolicy", make_vec_env("coop-nav", n_envs=8, backend="batched", seed=0), n_steps=10, seed=0)
    model.learn(2000, progress_bar=True)
    model.learn(1000, progress_bar=True, reset_num_timesteps=False)  # 13 rollouts of 8 games x 10 steps
    assert model.num_timesteps == 3040
    assert [(b.n, b.total) for b in bars] == [(2000, 2000), (1040, 1040)]


@pytest.mark.parametrize("cls", [MACK, MAGAIL])
def test_predict_of_a_pettingzoo_dict_points_at_predict_game(cls):
    model = cls("MlpPolicy", make_vec_env("predator-prey", n_envs=2, backend="batched"), n_steps=5)
    observations, _ = get_task("predator-prey").make_parallel_env().reset(seed=0)
    expected = r"not a dict .*use sb3_magail\.evaluation\.predict_game\(model, observations\)"
    with pytest.raises(TypeError, match=expected):
        model.predict(observations)
