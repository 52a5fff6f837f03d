"""The batched particle backend against mpe2: step-for-step equivalence, resets, SB3 semantics, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3 import PPO

from sb3_magail.envs import PARTICLE_TASKS, get_task, layout_of_game, make_vec_env
from sb3_magail.envs.batched import BatchedParticleVecEnv, GameStreams, ParticleState, make_batched_vec_env

N_SEEDS = 20  # games per equivalence test, one mpe2 env each
OBS_TOL = {"atol": 1e-5, "rtol": 1e-5}  # float32 observations at their precision
REW_TOL = 1e-6


def own_random_actions(venv, rng) -> np.ndarray:
    """Uniform over each agent's own action space, as padded slot actions (n_slots,)."""
    layout = venv.agent_layout
    n = np.tile(np.asarray(layout.action_dims), layout.n_games)
    return (rng.random(layout.n_slots) * n).astype(np.int64)


def mpe_games(task: str, seeds, **overrides):
    spec = get_task(task)
    games = [spec.make_parallel_env(**overrides) for _ in seeds]
    first_obs = [game.reset(seed=int(s))[0] for game, s in zip(games, seeds)]
    return games, first_obs


def unpad(venv, obs_flat: np.ndarray) -> list[dict[str, np.ndarray]]:
    """Padded slot observations -> one {agent: true obs} dict per game."""
    layout = venv.agent_layout
    per_agent = layout.agent_observations(obs_flat)
    return [{a: per_agent[i][g] for i, a in enumerate(layout.agent_ids)} for g in range(layout.n_games)]


def assert_obs_close(mpe_obs: dict, ours: dict, where: str) -> None:
    for agent, expected in mpe_obs.items():
        assert ours[agent].shape == expected.shape, where
        np.testing.assert_allclose(ours[agent], expected, **OBS_TOL, err_msg=f"{where}, {agent}")


def cluster(venv: BatchedParticleVecEnv, games, scale: float) -> None:
    """Shrink every game's positions toward the origin (many overlapping entities: contact forces, speed caps)
    and push the same state into the mpe2 games."""
    for g, game in enumerate(games):
        state = venv.get_state(g)
        state.pos *= scale
        state.vel[:, : venv.n_agents] = np.random.default_rng(g).uniform(-2, 2, (venv.n_agents, 2))
        venv.set_state(g, state)
        venv.to_mpe(g, game)


# ------------------------------------------------------------------------------------------------------
# equivalence with mpe2
CONFIGS = [(task, {}) for task in PARTICLE_TASKS] + [
    ("coop-nav", {"N": 4, "local_ratio": 0.25}),
    ("predator-prey", {"num_good": 2, "num_adversaries": 2, "num_obstacles": 3}),
]


@pytest.mark.parametrize("start", ["reset", "clustered"])
@pytest.mark.parametrize(("task", "overrides"), CONFIGS, ids=[f"{t}{o or ''}" for t, o in CONFIGS])
def test_steps_match_mpe2(task, overrides, start):
    """Load N_SEEDS reset mpe2 worlds into one batched env, apply the same random actions for 50 steps and
    through the autoreset: observations, rewards, terminations, truncations and the terminal step agree."""
    seeds = np.arange(1000, 1000 + N_SEEDS)
    games, first_obs = mpe_games(task, seeds, **overrides)
    venv = make_vec_env(task, n_envs=N_SEEDS, seed=1000, backend="batched", **overrides)
    obs = venv.reset()
    # seeding: the batched game g seeded with 1000 + g starts exactly where mpe2's reset(seed=1000 + g) does
    for g, (game, expected) in enumerate(zip(games, first_obs)):
        assert_obs_close(expected, unpad(venv, obs)[g], f"reset of game {g}")
        fresh = BatchedParticleVecEnv(task, n_envs=1, env_kwargs=venv.env_kwargs)
        fresh.set_state_from_mpe(0, game)
        assert fresh.get_state(0).equals(venv.get_state(g))
    for g, game in enumerate(games):
        venv.set_state_from_mpe(g, game)
    if start == "clustered":
        cluster(venv, games, scale=0.05)
    for g, game in enumerate(games):
        assert_obs_close(
            {a: game.unwrapped.observe(a) for a in game.agents}, unpad(venv, venv.current_observations())[g], "load"
        )

    agents = venv.agent_layout.agent_ids
    rng = np.random.default_rng(7)
    max_cycles = venv.get_attr("max_cycles")[0]
    for t in range(1, max_cycles + 2):
        actions = own_random_actions(venv, rng)
        obs, rewards, dones, infos = venv.step(actions)
        ours = unpad(venv, obs)
        for g, game in enumerate(games):
            act = {a: int(actions[g * len(agents) + i]) for i, a in enumerate(agents)}
            m_obs, m_rew, m_term, m_trunc, _ = game.step(act)
            where = f"{task} game {g} step {t}"
            slots = range(g * len(agents), (g + 1) * len(agents))
            np.testing.assert_allclose(rewards[slots], [m_rew[a] for a in agents], atol=REW_TOL, rtol=0, err_msg=where)
            ended = all(m_term[a] or m_trunc[a] for a in agents)
            assert dones[slots].tolist() == [ended] * len(agents), where
            assert ended == (t % max_cycles == 0), where
            if not ended:
                assert_obs_close(m_obs, ours[g], where)
                continue
            # the time limit: every slot done, truncated (not terminated), terminal obs = mpe2's final obs
            for i, a in enumerate(agents):
                info = infos[slots[i]]
                assert info["TimeLimit.truncated"] is True and m_trunc[a] and not m_term[a], where
                np.testing.assert_allclose(info["terminal_observation"][: len(m_obs[a])], m_obs[a], **OBS_TOL)
                assert not info["terminal_observation"][len(m_obs[a]) :].any()
                assert info["episode"]["l"] == max_cycles and info["episode"]["agent"] == a
            # autoreset: the batched game continued its stream exactly as mpe2's unseeded reset does
            assert_obs_close(game.reset()[0], ours[g], f"{where} (autoreset)")


PZ_CONFIGS = [(task, {}, 3, 151) for task in PARTICLE_TASKS] + [
    ("predator-prey", {"terminate_on_success": True}, 8, 120),  # early terminations
    ("coop-nav", {"terminate_on_success": True, "N": 1, "local_ratio": 0.0}, 8, 120),  # rarely succeeds
]


@pytest.mark.parametrize(
    ("task", "overrides", "n_games", "steps"), PZ_CONFIGS, ids=[f"{c[0]}{c[1] or ''}" for c in PZ_CONFIGS]
)
def test_same_trajectories_as_pettingzoo_backend(task, overrides, n_games, steps):
    """Same seed, same actions: identical observations, rewards, dones and episode infos over several episodes."""
    pz = make_vec_env(task, n_envs=n_games, seed=5, **overrides)
    bt = make_vec_env(task, n_envs=n_games, seed=5, backend="batched", **overrides)
    assert bt.agent_layout.same_game(pz.agent_layout)
    rng = np.random.default_rng(1)
    np.testing.assert_allclose(bt.reset(), pz.reset(), **OBS_TOL)
    lengths = []
    for t in range(steps):
        actions = rng.integers(0, bt.action_space.n, size=bt.num_envs)  # padded actions included
        o1, r1, d1, i1 = pz.step(actions)
        o2, r2, d2, i2 = bt.step(actions)
        np.testing.assert_allclose(o2, o1, **OBS_TOL, err_msg=f"step {t}")
        np.testing.assert_allclose(r2, r1, atol=REW_TOL, rtol=0)
        assert r2.dtype == np.float32 and o2.dtype == np.float32
        assert np.array_equal(d1, d2)
        for a, b in zip(i1, i2):
            assert set(a) == set(b)
            if "episode" in a:
                assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
                np.testing.assert_allclose(b["terminal_observation"], a["terminal_observation"], **OBS_TOL)
                assert b["episode"]["r"] == pytest.approx(a["episode"]["r"], abs=1e-4)
                assert (b["episode"]["l"], b["episode"]["agent"]) == (a["episode"]["l"], a["episode"]["agent"])
                lengths.append(b["episode"]["l"])
    if task == "predator-prey" and overrides.get("terminate_on_success"):
        assert min(lengths) < 50  # some games ended early, and both backends agreed on when


def test_state_round_trip_through_mpe2():
    venv = make_vec_env("keep-away", n_envs=2, seed=3, backend="batched")
    venv.reset()
    for _ in range(7):
        venv.step(own_random_actions(venv, np.random.default_rng(0)))
    game = get_task("keep-away").make_parallel_env()
    game.reset(seed=99)
    venv.to_mpe(1, game)
    other = make_vec_env("keep-away", n_envs=1, backend="batched")
    other.set_state_from_mpe(0, game)
    assert other.get_state(0).equals(venv.get_state(1))
    # mpe2 observes the loaded state exactly as the batched env does (colours included)
    np.testing.assert_array_equal(game.unwrapped.state(), venv.env_method("state_vector", indices=[2])[0])
    with pytest.raises(ValueError, match="agents"):
        venv.set_state_from_mpe(0, get_task("coop-nav").make_parallel_env())


# ------------------------------------------------------------------------------------------------------
# resets
@pytest.mark.parametrize("task", PARTICLE_TASKS)
def test_reset_distribution_matches_mpe2(task):
    """2000 batched resets vs 2000 mpe2 resets (other seeds): initial positions and goal frequencies agree."""
    n = 2000
    venv = make_vec_env(task, n_envs=n, seed=0, backend="batched")
    venv.reset()
    ours = venv.state
    spec = get_task(task)
    game = spec.make_parallel_env()
    world = game.unwrapped.world
    theirs = ParticleState.zeros(n, len(world.entities), len(world.agents), world.dim_c)
    probe = BatchedParticleVecEnv(spec, n_envs=1)
    for k in range(n):
        game.reset(seed=10_000 + k)
        probe.set_state_from_mpe(0, game)
        theirs.assign(k, probe.get_state(0))
    pos_ours, pos_theirs = ours.pos.reshape(n, -1), theirs.pos.reshape(n, -1)
    se = pos_theirs.std(axis=0) / np.sqrt(n)
    assert np.all(np.abs(pos_ours.mean(axis=0) - pos_theirs.mean(axis=0)) < 5 * np.sqrt(2) * se)
    np.testing.assert_allclose(pos_ours.std(axis=0), pos_theirs.std(axis=0), atol=0.04)
    assert np.all(np.abs(pos_ours) <= 1.0) and not ours.vel.any() and not ours.comm.any()
    n_goals = venv.scenario.n_goals
    if n_goals:
        f_ours = np.bincount(ours.goal, minlength=n_goals) / n
        f_theirs = np.bincount(theirs.goal, minlength=n_goals) / n
        np.testing.assert_allclose(f_ours, f_theirs, atol=0.05)
        np.testing.assert_allclose(f_ours, 1 / n_goals, atol=0.05)
    if task == "predator-prey":  # obstacles are drawn in [-0.9, 0.9]
        assert np.abs(ours.pos[:, venv.n_agents :]).max() <= 0.9


def test_streams_match_numpy_generator():
    streams = GameStreams(3, buffer_size=16)  # small buffer: refills happen mid-sequence
    streams.seed([4, 5, 6])
    gens = [np.random.Generator(np.random.PCG64(s)) for s in (4, 5, 6)]
    games = np.arange(3)
    for episode in range(40):
        high = (2, 3, 7, 2**32)[episode % 4]
        got_int = streams.integers(games, high)
        got_uni = GameStreams.uniform(streams.random(games, 5), -0.9, 0.9)
        for g, gen in enumerate(gens):
            assert got_int[g] == gen.integers(high)
            np.testing.assert_array_equal(got_uni[g], gen.uniform(-0.9, 0.9, 5))
    # Lemire's rejection branch (a zero 32-bit draw) redraws, as numpy's buffered_bounded_lemire_uint32
    streams.seed([0, None, None])
    streams._refill(0)
    streams._raw_gb[0, 0] = np.uint64(0x7FFFFFFF_00000000)  # low half 0 -> rejected; high half -> accepted
    assert streams.integers(np.array([0]), 3)[0] == (0x7FFFFFFF * 3) >> 32
    with pytest.raises(ValueError, match="non-negative"):
        streams.seed([-1, None, None])


# ------------------------------------------------------------------------------------------------------
# SB3 semantics
@pytest.mark.parametrize("task", PARTICLE_TASKS)
def test_layout_and_attributes(task):
    spec = get_task(task)
    venv = make_vec_env(task, n_envs=3, backend="batched")
    expected = layout_of_game(spec.make_parallel_env(), task=spec, n_games=3)
    layout = venv.agent_layout
    assert layout.same_game(expected)
    assert (layout.roles, layout.share_groups, layout.task_id, layout.n_games) == (
        expected.roles,
        expected.share_groups,
        expected.task_id,
        3,
    )
    assert venv.observation_space == expected.observation_space and venv.action_space == expected.action_space
    assert venv.backend == "batched" and venv.env_kwargs == spec.env_kwargs()
    assert venv.get_attr("max_cycles") == [50] * venv.num_envs
    assert isinstance(venv.env_method("get_state", indices=[0])[0], ParticleState)
    assert len(venv.reset_infos) == venv.num_envs


def test_episode_end_infos_and_autoreset():
    venv = make_vec_env("predator-prey", n_envs=4, seed=2, backend="batched")
    venv.set_attr("max_cycles", 10)
    venv.reset()
    rng = np.random.default_rng(0)
    total = np.zeros(venv.num_envs)
    for t in range(1, 11):
        obs, rewards, dones, infos = venv.step(own_random_actions(venv, rng))
        total += rewards
        assert dones.all() == (t == 10) and dones.any() == (t == 10)
    assert venv.state.steps.tolist() == [0] * 4  # autoreset
    for slot, info in enumerate(infos):
        agent = venv.agent_layout.agent_ids[slot % 4]
        assert info["TimeLimit.truncated"] is True
        assert info["episode"]["agent"] == agent and info["episode"]["l"] == 10
        assert info["episode"]["r"] == pytest.approx(total[slot], abs=1e-4)
        assert info["terminal_observation"].shape == venv.observation_space.shape
        assert not np.array_equal(info["terminal_observation"], obs[slot])
    with pytest.raises(ValueError, match="every slot"):
        venv.set_attr("max_cycles", 5, indices=[0])


def test_termination_is_not_truncation():
    venv = make_vec_env("predator-prey", n_envs=64, seed=0, backend="batched", terminate_on_success=True)
    venv.reset()
    rng = np.random.default_rng(0)
    seen = False
    for _ in range(200):
        _, _, dones, infos = venv.step(own_random_actions(venv, rng))
        for slot in np.flatnonzero(dones):
            if infos[slot]["episode"]["l"] < 50:  # caught before the time limit: a termination
                assert infos[slot]["TimeLimit.truncated"] is False
                seen = True
    assert seen


def test_padded_actions_map_to_action_zero():
    a = make_vec_env("coop-comm", n_envs=4, seed=1, backend="batched")
    b = make_vec_env("coop-comm", n_envs=4, seed=1, backend="batched")
    a.reset(), b.reset()
    rng = np.random.default_rng(0)
    for _ in range(20):
        actions = rng.integers(0, 5, size=8)
        mapped = actions.copy()
        mapped[0::2] = np.where(actions[0::2] >= 3, 0, actions[0::2])  # the speaker's 3 and 4 are padding
        oa, ra, _, _ = a.step(actions)
        ob, rb, _, _ = b.step(mapped)
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)


def test_seeding_reproducible():
    def run(seed):
        venv = make_vec_env("coop-nav", n_envs=2, seed=seed, backend="batched")
        rng = np.random.default_rng(0)
        obs = [venv.reset()]
        obs += [venv.step(own_random_actions(venv, rng))[0] for _ in range(120)]
        return np.stack(obs)

    first = run(3)
    np.testing.assert_array_equal(first, run(3))
    assert not np.allclose(first[0], run(4)[0])
    venv = make_vec_env("coop-nav", n_envs=2, backend="batched")
    assert venv.seed(10) == [10, 10, 10, 11, 11, 11]
    # game g is seeded with seed + g whatever the number of games
    one = make_vec_env("coop-nav", n_envs=1, seed=11, backend="batched").reset()
    np.testing.assert_array_equal(one, venv.reset()[3:])
    assert not np.array_equal(venv.reset(), venv.reset())  # unseeded resets continue the streams


@pytest.mark.parametrize("task", PARTICLE_TASKS)
def test_sb3_ppo_smoke(task):
    venv = make_vec_env(task, n_envs=8, seed=0, backend="batched")
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=256, n_epochs=2, seed=0).learn(1024)
    assert model.num_timesteps >= 1024
    assert len(model.ep_info_buffer) > 0  # per-agent episode statistics reached SB3


# ------------------------------------------------------------------------------------------------------
# bad input
@pytest.mark.parametrize(
    ("task", "kwargs", "match"),
    [
        ("coop-nav", {"continuous_actions": True}, "continuous_actions"),
        ("coop-comm", {"render_mode": "rgb_array"}, "render_mode"),
        ("predator-prey", {"curriculum": True}, "curriculum"),
        ("keep-away", {"num_agent_neighbors": 1}, "num_agent_neighbors"),
        ("coop-nav", {"benchmark_data": True}, "benchmark_data"),
        ("coop-comm", {"N": 3}, "takes no keyword"),
        ("coop-nav", {"local_ratio": 1.5}, "local_ratio"),
        ("coop-nav", {"max_cycles": 0}, "max_cycles"),
    ],
)
def test_unsupported_kwargs_rejected(task, kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_vec_env(task, n_envs=2, backend="batched", **kwargs)


def test_rendering_only_kwargs_accepted_and_bad_batches_rejected():
    venv = make_batched_vec_env("coop-nav", n_envs=2, env_kwargs={"dynamic_rescaling": False, "max_cycles": 7})
    assert venv.max_cycles == 7
    venv.reset()
    with pytest.raises(ValueError, match="slots"):
        venv.step(np.zeros(5, dtype=np.int64))
    with pytest.raises(ValueError, match="only the particle tasks"):
        make_vec_env("multiwalker-easy", backend="batched")
