"""Demonstration transforms (issue 37): time subsampling (``subsample=K``) and observation-only sets
(``without_actions()``), their files, their refusals, and the grid's ``--demo-subsample``."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_magail.data import (
    DemonstrationError,
    Demonstrations,
    MultiAgentEpisode,
    load_demonstrations,
    save_demonstrations,
    subsample_demonstrations,
    to_flat_arrays,
    to_imitation_trajectories,
    to_imitation_transitions,
)
from sb3_magail.data.bundled import resolve_demonstrations
from sb3_magail.errors import UsageError
from sb3_magail.experiments import build_grid

AGENTS = ("a", "b")


def _episode(length: int, terminal: bool, start: float) -> MultiAgentEpisode:
    """Observation row t of agent a is (start + t, start + t), so a row's original step can be read back."""
    t = np.arange(length + 1, dtype=np.float32)[:, None]
    return MultiAgentEpisode(
        agent_ids=AGENTS,
        observations={a: np.repeat(start + t, 2, axis=1) for a in AGENTS},
        actions={a: (np.arange(length) % 3).astype(np.int64) for a in AGENTS},
        rewards={a: np.arange(length, dtype=np.float32) for a in AGENTS},
        terminal=terminal,
        info={"rank": int(start)},
    )


@pytest.fixture(scope="module")
def demos(comm_metadata) -> Demonstrations:
    # episodes of 50, 7, 1 and 20 steps: multiples of K, not, shorter than K, and terminated / truncated
    return Demonstrations(
        [_episode(50, False, 0.0), _episode(7, True, 100.0), _episode(1, True, 200.0), _episode(20, False, 300.0)],
        comm_metadata,
    )


@pytest.fixture(scope="module")
def comm_metadata():
    from sb3_magail.data import DemonstrationMetadata

    space = {"type": "Box", "shape": [2], "dtype": "float32", "low": ["-inf"] * 2, "high": ["inf"] * 2}
    action = {"type": "Discrete", "shape": [], "dtype": "int64", "n": 3, "start": 0}
    return DemonstrationMetadata(
        task_id=None,
        env_kwargs={},
        backend="test",
        agent_ids=AGENTS,
        roles=("r", "r"),
        observation_spaces=(space, space),
        action_spaces=(action, action),
        expert="test",
        seed=0,
        n_envs=1,
        version="0",
        n_episodes=0,
    )


# ---------------------------------------------------------------------------------------------------------
# subsampling
@pytest.mark.parametrize("k", [1, 3, 20])
def test_subsample_keeps_every_kth_step_with_the_episode_boundaries(demos, k):
    sub = subsample_demonstrations(demos, k)
    assert isinstance(sub, Demonstrations) and len(sub) == len(demos)
    if k == 1:
        assert sub is demos
    for old, new in zip(demos, sub):
        kept = np.arange(0, old.length, k)
        assert new.length == len(kept) == -(-old.length // k)
        assert new.terminal == old.terminal
        for a in AGENTS:
            np.testing.assert_array_equal(new.observations[a][:-1], old.observations[a][kept])
            np.testing.assert_array_equal(new.observations[a][-1], old.observations[a][-1])  # the final observation
            np.testing.assert_array_equal(new.actions[a], old.actions[a][kept])
            np.testing.assert_array_equal(new.rewards[a], old.rewards[a][kept])
        if k > 1:
            assert new.info == {**old.info, "subsample": k, "subsampled_from": old.length}
    assert sub.subsample == k
    assert sub.n_transitions == sum(-(-e.length // k) for e in demos)
    # flattened: one done per episode, at its last kept step, and terminal where the episode terminated
    flat = to_flat_arrays(sub)
    assert flat.dones.sum() == len(demos)
    np.testing.assert_array_equal(flat.terminals[flat.dones], [e.terminal for e in demos])
    np.testing.assert_array_equal(np.bincount(flat.episode_index), [e.length for e in sub])


def test_subsampling_twice_multiplies_and_survives_a_file(tmp_path, demos):
    twice = subsample_demonstrations(subsample_demonstrations(demos, 2), 5)
    once = subsample_demonstrations(demos, 10)
    assert twice.subsample == 10 and twice.equals(once)
    path = save_demonstrations(tmp_path / "sub", demos)
    loaded = load_demonstrations(path, subsample=10)
    assert loaded.equals(once)
    assert load_demonstrations(path, n_episodes=2, subsample=10).equals(once[:2])  # first n, then subsampled
    again = load_demonstrations(save_demonstrations(tmp_path / "sub10", once))
    assert again.equals(once) and again.subsample == 10


def test_subsample_of_a_bundled_set():
    full = load_demonstrations("coop-comm", n_episodes=3)
    sub = load_demonstrations("coop-comm", n_episodes=3, subsample=20)
    assert [e.length for e in sub] == [3, 3, 3]  # 50 steps: 0, 20, 40
    np.testing.assert_array_equal(sub[0].observations["speaker_0"][1], full[0].observations["speaker_0"][20])
    layout = full.layout()
    resolved, _ = resolve_demonstrations(full, layout, "test", subsample=20)
    assert resolved.equals(sub)
    resolved, _ = resolve_demonstrations("coop-comm", layout, "test", subsample=20)
    assert resolved[:3].equals(sub)


@pytest.mark.parametrize(
    ("k", "error"), [(0, ValueError), (-2, ValueError), (2.0, TypeError), (True, TypeError), ("20", TypeError)]
)
def test_bad_subsample_is_refused(demos, k, error):
    with pytest.raises(error, match="subsample must be a positive integer K"):
        subsample_demonstrations(demos, k)
    with pytest.raises(error, match="subsample must be a positive integer K"):
        load_demonstrations("coop-comm", n_episodes=2, subsample=k)


def test_grid_demo_subsample_is_recorded_in_the_training_cells():
    grid = dict(
        tasks=["coop-comm"], demos=[5, 10, 25, 50], seeds=[0], experts=["analytic"], methods=["bc", "centralized"]
    )
    plain = [c for c in build_grid(**grid) if c.kind == "train"]
    sub = [c for c in build_grid(**grid, demo_subsample=20) if c.kind == "train"]
    assert sorted({c.demos for c in plain}) == [5, 10, 25, 50]
    assert all("demo_subsample" not in c.config for c in plain)  # the default grid's configurations are unchanged
    assert all(c.config["demo_subsample"] == 20 for c in sub)
    assert {c.config_hash() for c in sub}.isdisjoint({c.config_hash() for c in plain})
    with pytest.raises(UsageError, match="subsample must be a positive integer"):
        build_grid(**grid, demo_subsample=0)


# ---------------------------------------------------------------------------------------------------------
# observation-only sets
def test_without_actions_round_trips_without_pickle(tmp_path, demos):
    obs_only = demos.without_actions()
    assert not obs_only.has_actions and demos.has_actions
    assert all(e.actions is None and not e.has_actions for e in obs_only)
    for old, new in zip(demos, obs_only):
        for a in AGENTS:
            np.testing.assert_array_equal(new.observations[a], old.observations[a])
            np.testing.assert_array_equal(new.rewards[a], old.rewards[a])
        assert new.terminal == old.terminal and new.info == old.info
    assert not obs_only.equals(demos)
    path = save_demonstrations(tmp_path / "obs", obs_only)
    with np.load(path, allow_pickle=False) as f:
        assert not any(k.startswith("acts_") for k in f.files)
    loaded = load_demonstrations(path)
    assert loaded.equals(obs_only) and not loaded.has_actions
    assert "observation-only" in repr(loaded)
    # subsampling an observation-only set keeps it observation-only
    assert not load_demonstrations(path, subsample=3).has_actions
    flat = to_flat_arrays(loaded)
    assert flat.actions is None and flat.joint_observations().shape == (loaded.n_transitions, 4)
    with pytest.raises(DemonstrationError, match="observation-only"):
        flat.joint_actions()


def test_what_needs_actions_refuses_an_observation_only_set(demos):
    obs_only = demos.without_actions()
    for convert in (lambda: to_imitation_trajectories(obs_only, 0), lambda: to_imitation_transitions(obs_only, 0)):
        with pytest.raises(DemonstrationError, match="has no actions .*without_actions"):
            convert()
    with pytest.raises(DemonstrationError, match="lacks actions and episode 0 does not"):
        Demonstrations([demos[0], obs_only[1]], demos.metadata)


def test_the_bc_baseline_refuses_an_observation_only_set():
    pytest.importorskip("imitation")
    from sb3_magail.baselines import BC

    obs_only = load_demonstrations("coop-comm", n_episodes=5).without_actions()
    with pytest.raises(DemonstrationError, match="the BC baseline needs the demonstrated actions"):
        BC("coop-comm", demonstrations=obs_only, n_batches=1).learn()


def test_reproduce_demo_subsample_on_the_command_line(tmp_path, capsys):
    from sb3_magail.cli import main
    from sb3_magail.experiments.cells import demonstrations

    out = str(tmp_path / "grid")
    argv = ["reproduce", "--tasks", "coop-comm", "--demos", "5", "10", "--seeds", "0", "--dry-run", "--out", out]
    assert main([*argv, "--demo-subsample", "20", "--jobs", "1"]) == 0
    assert "cells, 0 already finished" in capsys.readouterr().out
    assert main([*argv, "--demo-subsample", "0"]) != 0
    assert "subsample must be a positive integer" in capsys.readouterr().err
    # what a cell with demo_subsample=20 trains on
    assert [e.length for e in demonstrations("coop-comm", "analytic", 5, 20)] == [3] * 5
