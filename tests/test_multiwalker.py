"""Multiwalker: task variants, the failure flag and failure rate, the PPO expert format, bundled demonstrations."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import record_discriminator_actions

pytest.importorskip("Box2D")

from sb3_magail.envs import get_task, make_vec_env
from sb3_magail.evaluation import EvaluationResult, evaluate

SHORT = {"max_cycles": 60}


def constant(value: float, walkers=None):
    """A scripted policy: every walker (or only ``walkers``) applies ``value`` to all four joints; others 0."""

    def act(obs: np.ndarray) -> np.ndarray:
        actions = np.zeros((obs.shape[0], 4), dtype=np.float32)
        slots = np.arange(obs.shape[0]) % 3
        chosen = np.ones_like(slots, dtype=bool) if walkers is None else np.isin(slots, walkers)
        actions[chosen] = value
        return actions

    return act


def test_task_variants_are_the_papers():
    easy = get_task("multiwalker-easy").make_parallel_env()
    hard = get_task("multiwalker-hard").make_parallel_env()
    easy.reset(seed=0)
    hard.reset(seed=0)
    e, h = easy.unwrapped.env, hard.unwrapped.env
    # flat ground + the stock (heavy) package vs bumpy ground + a package of half the mass
    assert not e.hardcore and h.hardcore
    assert e.package.fixtures[0].density == 1.0
    assert h.package.mass == pytest.approx(e.package.mass * 0.5)
    assert easy.unwrapped.metadata["name"] == "multiwalker_v10"
    assert get_task("multiwalker_v10").task_id == "multiwalker-easy"


def _ground(**kwargs) -> np.ndarray:
    from sb3_magail.envs.multiwalker import multiwalker_parallel_env

    env = multiwalker_parallel_env(n_walkers=3, max_cycles=500, **kwargs)
    env.reset(seed=3)
    return np.asarray(env.env.terrain_y)


def test_bumps_scale_the_grounds_slope_changes_only():
    stock = _ground()
    np.testing.assert_array_equal(_ground(bumps=1.0), stock)  # the stock game's ground, draw for draw
    # no slope changes at all: the random walk of slopes never starts, the ground stays at its start height
    np.testing.assert_array_equal(_ground(bumps=0.0), np.full_like(stock, stock[0]))
    steeper = _ground(bumps=3.0)
    assert np.std(np.diff(steeper)) > 2 * np.std(np.diff(stock))
    # the start pad (the first 20 terrain steps) is flat in every variant
    np.testing.assert_array_equal(steeper[:20], stock[:20])
    # the task's game keywords reach the factory, over the variant's own
    hilly = get_task("multiwalker-hard").make_parallel_env(hardcore=False, bumps=3.0)
    hilly.reset(seed=3)
    np.testing.assert_array_equal(np.asarray(hilly.unwrapped.env.terrain_y), steeper)
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="bumps must be"):
            _ground(bumps=bad)


def test_scripted_falls_are_failures():
    # all joints at -1: the walkers collapse within ~50 steps; a walker's fall ends the game (terminate_on_fall)
    falls = evaluate(constant(-1.0), "multiwalker-easy", n_episodes=2, n_envs=2, seed=0, **SHORT)
    assert falls.failure_rate == 1.0
    assert (falls.episode_lengths < SHORT["max_cycles"]).all()
    assert (falls.team_returns < -50).all()  # the -100 terminal penalty
    # standing still until the time limit is not a failure
    still = evaluate(constant(0.0), "multiwalker-easy", n_episodes=2, n_envs=2, seed=0, **SHORT)
    assert still.failure_rate == 0.0
    assert (still.episode_lengths == SHORT["max_cycles"]).all()
    # one walker falling is enough (walker_1 collapses, the others stand)
    one = evaluate(constant(-1.0, walkers=[1]), "multiwalker-hard", n_episodes=2, n_envs=2, seed=0, **SHORT)
    assert one.failure_rate == 1.0
    assert str(one).endswith("failure rate 1.000")


def test_failure_flag_in_infos():
    venv = make_vec_env("multiwalker-easy", n_envs=1, seed=0, **SHORT)
    venv.reset()
    act = constant(-1.0)
    for _ in range(SHORT["max_cycles"]):
        obs, _, dones, infos = venv.step(act(np.zeros((3, 31))))
        if dones.any():
            break
        assert all("failure" not in info for info in infos)
    assert dones.all() and all(info["failure"] is True for info in infos)
    venv.close()


def test_failure_rate_without_failure_notion():
    result = EvaluationResult(("a", "b"), np.zeros((3, 2)), np.full(3, 5))
    assert np.isnan(result.failure_rate)
    mixed = EvaluationResult(("a",), np.zeros((4, 1)), np.full(4, 5), np.array([1.0, 0.0, np.nan, 0.0]))
    assert mixed.failure_rate == pytest.approx(1 / 3)
    assert np.isnan(evaluate("random", "coop-comm", n_episodes=2, n_envs=2, seed=0).failure_rate)


def _scripted_demos(n_episodes: int = 4, seed: int = 0):
    from sb3_magail.data import collect_demonstrations

    rng = np.random.default_rng(seed)

    def wobble(obs: np.ndarray) -> np.ndarray:  # small joint torques: the walkers stand, mostly
        return np.clip(0.3 * rng.standard_normal((obs.shape[0], 4)), -1, 1).astype(np.float32)

    return collect_demonstrations(wobble, "multiwalker-easy", n_episodes=n_episodes, seed=seed, n_envs=2, **SHORT)


def test_easy_demonstrations_are_accepted_on_hard_ground_only():
    from sb3_magail.data import DemonstrationError, check_compatible

    demos = _scripted_demos(2)
    check_compatible(demos, "multiwalker-hard")  # variants of one game: the paper's protocol
    with pytest.raises(DemonstrationError, match="task 'multiwalker-easy'"):
        check_compatible(demos, "coop-nav")


def test_continuous_magail_end_to_end_sees_applied_actions(monkeypatch):
    """MAGAIL on multiwalker-hard from easy-ground demonstrations: BC, a few adversarial updates, evaluation; the
    discriminator gets in-bounds (env-applied, clipped) actions from both the demonstrations and the rollouts."""
    from sb3_magail.magail import MAGAIL

    demos = _scripted_demos(4)
    model = MAGAIL(
        "MlpPolicy",
        make_vec_env("multiwalker-hard", n_envs=2, seed=0, **SHORT),
        demonstrations=demos,
        bc_pretrain_steps=20,
        n_steps=5,
        n_disc_updates=1,
        disc_batch_size=16,
        policy_kwargs={"log_std_init": 0.5},  # wide Gaussian: samples leave [-1, 1]
        seed=0,
    )
    seen = record_discriminator_actions(model, monkeypatch)
    model.learn(30)
    assert len(seen) == 3
    assert model.rollout_policy_actions().abs().max() > 1.0
    for expert, generator in seen:
        assert expert.abs().max() <= 1.0 and generator.abs().max() <= 1.0
        assert (generator.abs() == 1.0).any()
    result = evaluate(model, "multiwalker-hard", n_episodes=2, n_envs=2, seed=0, deterministic=True, **SHORT)
    assert result.n_episodes == 2 and result.failure_rate in (0.0, 0.5, 1.0)


def test_ppo_expert_round_trip_uses_frozen_statistics(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_magail.experts.ppo import NormalizedPPOExpert, save_ppo_expert

    venv = VecNormalize(make_vec_env("multiwalker-easy", n_envs=1, seed=0, **SHORT))
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=24, n_epochs=1, seed=0)
    model.learn(24)  # moves the running statistics away from (0, 1)
    stem = save_ppo_expert(model, venv, tmp_path / "ckpt", command="python train.py")
    expert = NormalizedPPOExpert.load(stem)
    obs = venv.get_original_obs()
    expected = np.clip((obs - venv.obs_rms.mean) / np.sqrt(venv.obs_rms.var + venv.epsilon), -10, 10)
    np.testing.assert_allclose(expert.normalize(obs), expected, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(
        expert.predict(obs, deterministic=True)[0], model.predict(expected, deterministic=True)[0], atol=1e-5
    )
    (tmp_path / "ckpt.npz").unlink()
    with pytest.raises(FileNotFoundError, match="ckpt.npz is missing"):
        NormalizedPPOExpert.load(stem)


@pytest.mark.parametrize("task", ["multiwalker-easy", "multiwalker-hard"])
def test_direct_game_steps_exactly_like_pettingzoos_path(task):
    """The direct parallel game and PettingZoo's AEC-to-parallel path give identical observations, rewards,
    terminations, truncations and failure flags, across resets (random torques, actions out of bounds too)."""
    spec = get_task(task)
    kwargs = spec.env_kwargs(max_cycles=40)
    direct, stock = (spec.factory(direct=d, **kwargs) for d in (True, False))
    assert type(direct).__name__ == "DirectMultiwalker" and type(stock).__name__ != "DirectMultiwalker"
    rng = np.random.default_rng(0)
    ends = 0
    for episode in range(4):
        (o1, _), (o2, _) = direct.reset(seed=episode), stock.reset(seed=episode)
        for agent in direct.possible_agents:
            np.testing.assert_array_equal(o1[agent], o2[agent])
        while direct.agents:
            scale = 1.5 if episode % 2 else 0.4  # odd episodes: out of bounds (clipped), falls
            actions = {a: (scale * rng.standard_normal(4)).astype(np.float32) for a in direct.agents}
            r1, r2 = direct.step(actions), stock.step(dict(actions))
            for d1, d2 in zip(r1, r2):
                assert set(d1) == set(d2)
                for agent in d1:
                    np.testing.assert_array_equal(d1[agent], d2[agent])
            assert direct.agents == stock.agents
        ends += 1
    assert ends == 4


def test_bundled_expert_and_demonstrations_load_and_validate():
    from sb3_magail.data import DemonstrationError, load_demonstrations
    from sb3_magail.experts import make_expert

    full = load_demonstrations("multiwalker-easy")
    assert len(full) == 50
    meta = full.metadata
    assert meta.task_id == "multiwalker-easy" and meta.expert == "ppo-multiwalker-easy"
    ten = load_demonstrations("multiwalker-easy", n_episodes=10, env="multiwalker-hard")  # nested, validated
    five = load_demonstrations("multiwalker-easy", n_episodes=5)
    assert full[:10].equals(ten) and ten[:5].equals(five)
    for episode in ten:
        for agent in episode.agent_ids:
            assert episode.observations[agent].dtype == np.float32
            assert np.abs(episode.actions[agent]).max() <= 1.0  # applied (clipped) actions
    with pytest.raises(DemonstrationError, match="holds 50 episodes; 51 were requested"):
        load_demonstrations("multiwalker-easy", n_episodes=51)
    with pytest.raises(DemonstrationError, match="task 'multiwalker-easy'"):
        load_demonstrations("multiwalker-easy", n_episodes=1, env="coop-nav")
    # the expert keeps the package up on flat ground (a short episode; the full figures are in docs/multiwalker.md)
    result = evaluate(
        make_expert("multiwalker-easy"), "multiwalker-easy", n_episodes=2, n_envs=2, seed=0, deterministic=True, **SHORT
    )
    assert result.failure_rate == 0.0
