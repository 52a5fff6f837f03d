"""Analytic experts: quality against random, agent/landmark permutation consistency, controller, make_expert."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from sb3_magail.envs import make_vec_env
from sb3_magail.evaluation import evaluate
from sb3_magail.experts import EXPERTS, CoopCommExpert, CoopNavExpert, make_expert, plan_moves, task_layout
from sb3_magail.experts.analytic import DAMPING, DT, MOVE_DIRECTIONS, assign_targets

ANALYTIC = ["coop-nav", "coop-comm"]


def nav_observations(pos: np.ndarray, vel: np.ndarray, landmarks: np.ndarray) -> np.ndarray:
    """mpe2 simple_spread observations (G, N, 6N) built from absolute states, agents in the given order."""
    g, n, _ = pos.shape
    out = np.zeros((g, n, 6 * n), dtype=np.float32)
    for i in range(n):
        others = [j for j in range(n) if j != i]
        out[:, i, 0:2] = vel[:, i]
        out[:, i, 2:4] = pos[:, i]
        out[:, i, 4 : 4 + 2 * n] = (landmarks - pos[:, i : i + 1]).reshape(g, -1)
        out[:, i, 4 + 2 * n : 4 + 4 * n - 2] = (pos[:, others] - pos[:, i : i + 1]).reshape(g, -1)
    return out


def flat(obs: np.ndarray) -> np.ndarray:
    return obs.reshape(-1, obs.shape[-1])


@pytest.mark.parametrize("task", ANALYTIC)
def test_analytic_expert_beats_random_by_a_wide_margin(task):
    # fresh seed (the table in docs/ uses seed 0, tuning used 123); random measured on the same initial states
    seed = 20240611
    expert = evaluate(make_expert(task), task, n_episodes=40, seed=seed, n_envs=20)
    rand = evaluate("random", task, n_episodes=40, seed=seed, n_envs=20)
    gap = (expert.team_mean - rand.team_mean) / abs(rand.team_mean)
    assert gap > 0.8, (task, expert, rand)
    # and it is a per-episode statement, not only on average: the expert's worst episode beats random's mean
    assert expert.team_returns.min() > rand.team_mean


@pytest.mark.parametrize("task", ANALYTIC)
def test_expert_plays_the_same_on_the_batched_backend(task):
    expert = make_expert(task, backend="batched")
    a = evaluate(expert, task, n_episodes=6, seed=5, n_envs=3, backend="pettingzoo")
    b = evaluate(expert, task, n_episodes=6, seed=5, n_envs=3, backend="batched")
    np.testing.assert_allclose(a.episode_returns, b.episode_returns, rtol=1e-5, atol=1e-5)


def test_coop_nav_actions_follow_agent_permutations_and_ignore_landmark_order():
    rng = np.random.default_rng(0)
    g, n = 64, 3
    pos = rng.uniform(-1, 1, (g, n, 2))
    vel = rng.uniform(-1, 1, (g, n, 2))
    lm = rng.uniform(-1, 1, (g, n, 2))
    expert = CoopNavExpert(task_layout("coop-nav"))
    base = expert(flat(nav_observations(pos, vel, lm))).reshape(g, n)
    for perm in ([1, 2, 0], [2, 1, 0], [0, 2, 1]):
        permuted = expert(flat(nav_observations(pos[:, perm], vel[:, perm], lm))).reshape(g, n)
        np.testing.assert_array_equal(permuted, base[:, perm])
        relabelled = expert(flat(nav_observations(pos, vel, lm[:, perm]))).reshape(g, n)
        np.testing.assert_array_equal(relabelled, base)


def test_coop_nav_agents_agree_on_one_assignment():
    venv = make_vec_env("coop-nav", n_envs=16, seed=3)
    expert = make_expert("coop-nav")
    obs = venv.reset()
    for _ in range(10):
        joint = expert.layout.with_n_games(16).to_joint(obs)
        _, own = expert.targets(joint)  # (G, N, 2): each agent's own target, computed from its own view
        gaps = np.linalg.norm(own[:, :, None] - own[:, None, :], axis=-1)[:, ~np.eye(3, dtype=bool)]
        assert gaps.min() > 0.3, "two agents chose the same landmark"
        obs, *_ = venv.step(expert(obs))
    venv.close()


def test_assignment_is_optimal_and_deterministic():
    rng = np.random.default_rng(1)
    agents = rng.uniform(-1, 1, (200, 4, 2))
    landmarks = rng.uniform(-1, 1, (200, 4, 2))
    for cost in ("distance", "squared"):
        assignment = assign_targets(agents, landmarks, cost=cost)
        for g in range(len(agents)):
            d2 = ((agents[g][:, None] - landmarks[g][None]) ** 2).sum(-1)
            matrix = np.sqrt(d2) if cost == "distance" else d2
            rows, cols = linear_sum_assignment(matrix)
            assert matrix[np.arange(4), assignment[g]].sum() == pytest.approx(matrix[rows, cols].sum(), abs=1e-6)
    # exact ties (two agents on the same spot) are broken the same way every time
    tied = np.zeros((1, 3, 2))
    marks = np.array([[[0.0, 1.0], [1.0, 0.0], [-1.0, 0.0]]])
    np.testing.assert_array_equal(assign_targets(tied, marks), assign_targets(tied.copy(), marks.copy()))


def _closed_loop(p, v, goal, steps):
    """Positions under plan_moves with mpe2's integrator (p' = p + v dt; v' = (1 - damping) v + accel dt e(a))."""
    xs = []
    for _ in range(steps):
        a = plan_moves(p, v, goal)
        p = p + v * DT
        v = (1 - DAMPING) * v + MOVE_DIRECTIONS[a] * 0.5
        xs.append(p[0].copy())
    return np.array(xs)


def test_controller_brakes_instead_of_overshooting_and_holds_at_the_target():
    # moving right at 1.5 with the target 0.3 ahead: coasting alone would stop at 0.6 (0.3 past the target)
    xs = _closed_loop(np.zeros((1, 2)), np.array([[1.5, 0.0]]), np.array([[0.3, 0.0]]), 30)
    assert xs[:, 0].max() < 0.3 + 0.12
    assert np.abs(xs[15:] - [0.3, 0.0]).max() < 0.06
    # at rest on the target: do nothing
    assert plan_moves(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)))[0] == 0
    # from rest, a far target off both axes: reached and held
    xs = _closed_loop(np.zeros((1, 2)), np.zeros((1, 2)), np.array([[1.3, -0.8]]), 40)
    assert np.linalg.norm(xs[20:] - [1.3, -0.8], axis=1).max() < 0.08


def test_coop_comm_speaker_names_the_goal_and_listener_heads_for_it():
    venv = make_vec_env("coop-comm", n_envs=8, seed=11)
    expert = make_expert("coop-comm")
    obs = venv.reset()
    layout = venv.agent_layout
    goals = np.array(
        [game.unwrapped.world.landmarks.index(game.unwrapped.world.agents[0].goal_b) for game in venv._local.games]
    )
    actions = layout.to_joint(expert(obs))
    np.testing.assert_array_equal(actions[:, layout.agent_index("speaker_0")], goals)
    venv.close()


def test_coop_comm_listener_is_invariant_to_landmark_order():
    rng = np.random.default_rng(2)
    g = 50
    layout = task_layout("coop-comm")
    expert = CoopCommExpert(layout)
    vel = rng.uniform(-1, 1, (g, 2))
    rel = rng.uniform(-2, 2, (g, 3, 2))
    goal = rng.integers(0, 3, g)
    colours = np.array([[0.65, 0.15, 0.15], [0.15, 0.65, 0.15], [0.15, 0.15, 0.65]])

    def act(perm):
        inverse = np.argsort(perm)  # landmark k of the original order is at position inverse[k]
        listener = np.concatenate([vel, rel[:, perm].reshape(g, 6), np.eye(3)[inverse[goal]]], axis=1)
        joint = np.zeros((g, 2, 11), dtype=np.float32)
        joint[:, layout.agent_index("speaker_0"), :3] = colours[inverse[goal]]
        joint[:, layout.agent_index("listener_0")] = listener
        return layout.with_n_games(g).to_joint(expert(flat(joint))), inverse

    base, _ = act(np.arange(3))
    for perm in ([1, 2, 0], [2, 0, 1], [0, 2, 1]):
        out, inverse = act(np.array(perm))
        np.testing.assert_array_equal(out[:, 1], base[:, 1])  # the listener moves the same way
        np.testing.assert_array_equal(out[:, 0], inverse[goal])  # the speaker names the goal's new index


def test_expert_predict_matches_call_for_any_number_of_games():
    expert = make_expert("coop-nav")
    for n_envs in (1, 5):
        venv = make_vec_env("coop-nav", n_envs=n_envs, seed=0)
        obs = venv.reset()
        actions, state = expert.predict(obs, deterministic=True)
        assert state is None and actions.shape == (3 * n_envs,) and actions.dtype == np.int64
        np.testing.assert_array_equal(actions, expert(obs))
        venv.close()
    with pytest.raises(ValueError, match="not a multiple of the game's 3 agents"):
        expert(np.zeros((4, 18), dtype=np.float32))


def test_make_expert_errors():
    assert set(EXPERTS) == {"coop-nav", "coop-comm", "keep-away", "predator-prey", "multiwalker-easy"}
    for task in ("keep-away", "predator-prey"):
        if not EXPERTS[task].available:
            with pytest.raises(FileNotFoundError, match=f"sb3-magail train-expert {task}"):
                make_expert(task)
    with pytest.raises(FileNotFoundError, match="sb3-magail train-expert keep-away"):
        make_expert("keep-away", checkpoint="/nonexistent/keep-away.zip")
    with pytest.raises(KeyError, match="no expert is registered"):
        make_expert("multiwalker-hard")  # the multiwalker expert plays the easy variant only
    with pytest.raises(FileNotFoundError, match="benchmarks/multiwalker_expert.py"):
        make_expert("multiwalker-easy", checkpoint="/nonexistent/multiwalker-easy")
    with pytest.raises(ValueError, match="unknown backend"):
        make_expert("coop-nav", backend="vmas")
    with pytest.raises(ValueError, match="partial-observability"):
        make_expert("coop-nav", env_kwargs={"num_agent_neighbors": 1})
    assert isinstance(make_expert("simple_spread_v4"), CoopNavExpert)  # aliases resolve
