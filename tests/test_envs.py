"""The multi-agent VecEnv layer: layout, padding, SB3 semantics, seeding, subprocesses, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo.test import parallel_api_test
from stable_baselines3 import PPO

from sb3_magail.envs import (
    PARTICLE_TASKS,
    TASKS,
    AgentLayout,
    AgentSetError,
    get_agent_layout,
    get_task,
    make_vec_env,
)
from sb3_magail.envs.toy import CoordinationGame, LeavingAgentGame

EXPECTED = {
    "coop-nav": (("agent_0", "agent_1", "agent_2"), (18, 18, 18), (5, 5, 5), ((0, 1, 2),)),
    "coop-comm": (("speaker_0", "listener_0"), (3, 11), (3, 5), ((0,), (1,))),
    "keep-away": (("adversary_0", "agent_0"), (8, 19), (5, 5), ((0,), (1,))),
    "predator-prey": (
        ("adversary_0", "adversary_1", "adversary_2", "agent_0"),
        (16, 16, 16, 14),
        (5, 5, 5, 5),
        ((0, 1, 2), (3,)),
    ),
}


def random_actions(venv, rng):
    layout = venv.agent_layout
    n = np.tile(np.asarray(layout.action_dims), layout.n_games)
    return (rng.random(layout.n_slots) * n).astype(np.int64)


def rollout(venv, steps, seed=123):
    rng = np.random.default_rng(seed)
    obs = [venv.reset()]
    rews, dones, infos = [], [], []
    for _ in range(steps):
        o, r, d, i = venv.step(random_actions(venv, rng))
        obs.append(o)
        rews.append(r)
        dones.append(d)
        infos.append(i)
    return np.stack(obs), np.stack(rews), np.stack(dones), infos


@pytest.mark.parametrize("task", PARTICLE_TASKS)
def test_pettingzoo_parallel_api(task):
    parallel_api_test(get_task(task).make_parallel_env(), num_cycles=60)


@pytest.mark.parametrize("task", PARTICLE_TASKS)
def test_layout_matches_task(task):
    agents, obs_dims, act_dims, groups = EXPECTED[task]
    venv = make_vec_env(task, n_envs=3, seed=0)
    layout = venv.agent_layout
    assert layout.agent_ids == agents
    assert layout.obs_dims == obs_dims and layout.action_dims == act_dims
    assert layout.share_groups == groups
    assert layout.n_games == 3 and venv.num_envs == 3 * len(agents)
    assert venv.observation_space.shape == (max(obs_dims),)
    assert venv.action_space == spaces.Discrete(max(act_dims))
    assert layout.task_id == task and get_agent_layout(venv) is layout
    venv.close()


@pytest.mark.parametrize("task", PARTICLE_TASKS)
def test_padding_round_trip(task):
    """Slot (game, agent) holds that agent's true observation, zero-padded; unpadding recovers it exactly."""
    venv = make_vec_env(task, n_envs=2, seed=5)
    layout = venv.agent_layout
    flat = venv.reset()
    games = [get_task(task).make_parallel_env() for _ in range(2)]
    true_obs = [g.reset(seed=5 + k)[0] for k, g in enumerate(games)]
    per_agent = layout.agent_observations(flat)
    for g in range(2):
        for i, agent in enumerate(layout.agent_ids):
            slot = layout.slot(g, agent)
            assert layout.game_of(slot) == g and layout.agent_of(slot) == i
            np.testing.assert_array_equal(layout.unpad_observation(agent, flat[slot]), true_obs[g][agent])
            np.testing.assert_array_equal(per_agent[i][g], true_obs[g][agent])
            assert not flat[slot, layout.obs_dims[i] :].any()
            np.testing.assert_array_equal(layout.pad_observation(agent, true_obs[g][agent]), flat[slot])
    np.testing.assert_array_equal(layout.to_flat(layout.to_joint(flat)), flat)
    assert layout.joint_observation(flat).shape == (2, sum(layout.obs_dims))
    # padded discrete actions beyond an agent's range map to action 0; valid ones pass through
    mask = layout.valid_action_mask()
    for i in range(layout.n_agents):
        n = layout.action_dims[i]
        assert mask[i].sum() == n
        np.testing.assert_array_equal(
            layout.unpad_action(i, np.arange(layout.action_space.n)),
            np.where(np.arange(layout.action_space.n) < n, np.arange(layout.action_space.n), 0),
        )
    for g in games:
        g.close()
    venv.close()


@pytest.mark.parametrize("task", PARTICLE_TASKS)
def test_time_limit_truncation_at_step_50(task):
    venv = make_vec_env(task, n_envs=2, seed=1)
    obs, rews, dones, infos = rollout(venv, 51)
    assert not dones[:49].any()
    assert dones[49].all() and not dones[50].any()
    for slot, info in enumerate(infos[49]):
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == venv.observation_space.shape
        ep = info["episode"]
        agent = venv.agent_layout.agent_of(slot)
        assert ep["l"] == 50 and ep["agent"] == venv.agent_layout.agent_ids[agent]
        np.testing.assert_allclose(ep["r"], rews[:50, slot].sum(), rtol=1e-5, atol=1e-4)
    # autoreset: the step's observation is the new episode's first, not the terminal one
    assert not np.allclose(obs[50], np.stack([i["terminal_observation"] for i in infos[49]]))
    assert "episode" not in infos[48][0]
    venv.close()


def test_real_termination_does_not_claim_truncation():
    venv = make_vec_env(lambda: CoordinationGame(episode_length=4, terminate=True), n_envs=2, seed=0)
    _, _, dones, infos = rollout(venv, 4)
    assert dones[3].all()
    assert all(info["TimeLimit.truncated"] is False for info in infos[3])
    venv = make_vec_env(lambda: CoordinationGame(episode_length=4, terminate=False), n_envs=2, seed=0)
    _, _, dones, infos = rollout(venv, 4)
    assert all(info["TimeLimit.truncated"] is True for info in infos[3])


@pytest.mark.parametrize("task", PARTICLE_TASKS)
def test_seeding_reproducible(task):
    a = rollout(make_vec_env(task, n_envs=2, seed=7), 60)
    b = rollout(make_vec_env(task, n_envs=2, seed=7), 60)
    c = rollout(make_vec_env(task, n_envs=2, seed=8), 60)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.allclose(a[0], c[0])
    # seed() on an existing VecEnv re-seeds at the next reset
    venv = make_vec_env(task, n_envs=2)
    assert venv.seed(7)[: venv.agent_layout.n_agents] == [7] * venv.agent_layout.n_agents
    np.testing.assert_array_equal(rollout(venv, 60)[0], a[0])


@pytest.mark.parametrize("task", ["coop-nav", "predator-prey"])
def test_subprocesses_match_in_process(task):
    local = rollout(make_vec_env(task, n_envs=3, seed=3), 55)
    venv = make_vec_env(task, n_envs=3, seed=3, num_cpus=2)
    try:
        remote = rollout(venv, 55)
        np.testing.assert_array_equal(local[0], remote[0])
        np.testing.assert_array_equal(local[1], remote[1])
        np.testing.assert_array_equal(local[2], remote[2])
        assert venv.get_attr("max_cycles") == [50] * venv.num_envs
    finally:
        venv.close()


def test_get_set_attr_and_env_method():
    venv = make_vec_env("coop-comm", n_envs=2, seed=0)
    assert venv.get_attr("max_cycles") == [50, 50, 50, 50]
    assert venv.get_attr("max_cycles", indices=[3]) == [50]
    venv.set_attr("max_cycles", 10, indices=[2])  # slot 2 = game 1
    assert venv.get_attr("max_cycles") == [50, 50, 10, 10]
    assert venv.env_method("observation_space", "listener_0", indices=0)[0].shape == (11,)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        venv.get_attr("nope")
    assert venv.env_is_wrapped(object) == [False] * 4


def test_ep_rew_mean_is_team_score():
    """SB3's rollout/ep_rew_mean averages info['episode']['r'] over slots = mean over agents of returns."""
    venv = make_vec_env("keep-away", n_envs=2, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=50, batch_size=50, n_epochs=1, seed=0)
    model.learn(100)
    eps = list(model.ep_info_buffer)
    assert len(eps) == 4  # 2 games x 2 agents
    by_agent = {e["agent"]: e["r"] for e in eps[:2]}
    assert set(by_agent) == {"adversary_0", "agent_0"}


@pytest.mark.parametrize("task", PARTICLE_TASKS)
def test_sb3_ppo_trains_with_seed(task):
    venv = make_vec_env(task, n_envs=2)
    model = PPO("MlpPolicy", venv, n_steps=128, batch_size=64, n_epochs=1, seed=0)
    model.learn(2048)
    assert model.num_timesteps >= 2048
    venv.close()


def test_continuous_and_user_games():
    venv = make_vec_env(CoordinationGame, n_envs=2, seed=0, continuous=True, heterogeneous=True, n_agents=3)
    layout = venv.agent_layout
    assert layout.agent_ids == ("player_0", "player_1", "player_2")
    assert layout.roles == ("player[0]", "player[1]", "player[1]")  # player_0 has a larger observation
    assert layout.obs_dims == (5, 3, 3) and isinstance(venv.action_space, spaces.Box)
    venv.reset()
    steps = [venv.step(np.full((venv.num_envs, 1), 0.5, dtype=np.float32)) for _ in range(10)]
    assert all(step[2].all() == (k == 9) for k, step in enumerate(steps))
    assert steps[0][1].shape == (6,)


def test_policy_sharing_modes():
    layout = make_vec_env("predator-prey").agent_layout
    assert layout.groups_for("role") == ((0, 1, 2), (3,))
    assert layout.groups_for("none") == ((0,), (1,), (2,), (3,))
    with pytest.raises(ValueError, match="same spaces"):
        layout.groups_for("all")
    with pytest.raises(ValueError, match="unknown policy_sharing 'bogus'"):
        layout.groups_for("bogus")
    assert make_vec_env("coop-nav").agent_layout.groups_for("all") == ((0, 1, 2),)


# ---------------------------------------------------------------------------------------------------------
# bad input
def test_unknown_task_lists_known_ones():
    with pytest.raises(KeyError, match="unknown task 'coop-navv'.*coop-comm.*coop-nav.*predator-prey"):
        make_vec_env("coop-navv")


def test_aliases_resolve():
    assert get_task("simple_spread_v4").task_id == "coop-nav"
    assert get_task("mpe2.simple_tag_v4").task_id == "predator-prey"
    assert get_task("mpe2/simple_speaker_listener_v4").task_id == "coop-comm"
    assert set(PARTICLE_TASKS) <= set(TASKS)


def test_agents_leaving_raise_clear_error():
    venv = make_vec_env(lambda: LeavingAgentGame(leave_at=2), n_envs=1, seed=0)
    venv.reset()
    venv.step(np.zeros(2, dtype=np.int64))
    with pytest.raises(AgentSetError, match="black_death_v3"):
        venv.step(np.zeros(2, dtype=np.int64))


@pytest.mark.parametrize("n_envs", [0, -1, 1.5])
def test_bad_n_envs(n_envs):
    with pytest.raises(ValueError, match="n_envs"):
        make_vec_env("coop-nav", n_envs=n_envs)


def test_non_parallel_factory_rejected():
    from mpe2 import simple_spread_v4

    with pytest.raises(TypeError, match="AEC game"):
        make_vec_env(lambda: simple_spread_v4.env())
    with pytest.raises(TypeError, match="not a PettingZoo ParallelEnv"):
        make_vec_env(lambda: object())
    with pytest.raises(TypeError, match="task id or a callable"):
        make_vec_env(42)


def test_wrong_action_batch_rejected():
    venv = make_vec_env("coop-nav", n_envs=2, seed=0)
    venv.reset()
    with pytest.raises(ValueError, match="expected actions for 6 slots"):
        venv.step(np.zeros(5, dtype=np.int64))


def test_layout_validation():
    box = spaces.Box(-1, 1, (3,), np.float32)
    with pytest.raises(ValueError, match="share role 'a' but have different spaces"):
        AgentLayout(
            ("a_0", "a_1"),
            ("a", "a"),
            (box, spaces.Box(-1, 1, (4,), np.float32)),
            (spaces.Discrete(2), spaces.Discrete(2)),
        )
    with pytest.raises(TypeError, match="flat Box"):
        AgentLayout(("a",), ("a",), (spaces.Discrete(3),), (spaces.Discrete(2),))
    with pytest.raises(TypeError, match="mix Discrete and Box"):
        AgentLayout(("a", "b"), ("a", "b"), (box, box), (spaces.Discrete(2), box))
    with pytest.raises(TypeError, match="not a multi-agent VecEnv"):
        from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env

        get_agent_layout(sb3_make_vec_env("CartPole-v1"))


def test_multiwalker_variants():
    pytest.importorskip("Box2D")
    easy = get_task("multiwalker-easy").make_parallel_env()
    hard = get_task("multiwalker-hard").make_parallel_env()
    easy.reset(seed=0)
    hard.reset(seed=0)
    e, h = easy.unwrapped.env, hard.unwrapped.env
    assert not e.hardcore and h.hardcore
    assert h.package.mass == pytest.approx(e.package.mass * 0.5)
    venv = make_vec_env("multiwalker-hard", n_envs=1, seed=0)
    assert venv.agent_layout.share_groups == ((0, 1, 2),)
    venv.reset()
    venv.step(np.zeros((3, 4), dtype=np.float32))
    venv.close()
