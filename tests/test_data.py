"""Demonstrations: types and validation, collection, save/load and its refusals, conversions, bundled sets, CLI."""

from __future__ import annotations

import json
import pickle
import struct
import zipfile
import zlib
from dataclasses import replace

import numpy as np
import pytest
from conftest import load_benchmark
from gymnasium import spaces

from sb3_magail import cli
from sb3_magail.data import (
    DemonstrationError,
    Demonstrations,
    MultiAgentEpisode,
    bundled_path,
    check_compatible,
    collect_demonstrations,
    load_demonstrations,
    save_demonstrations,
    to_flat_arrays,
    to_imitation_trajectories,
    to_imitation_transitions,
)
from sb3_magail.envs import AgentLayout, make_vec_env
from sb3_magail.evaluation import evaluate
from sb3_magail.experts import make_expert, task_layout


@pytest.fixture(scope="module")
def comm_demos() -> Demonstrations:
    return collect_demonstrations(make_expert("coop-comm"), "coop-comm", 6, seed=7, n_envs=3)


@pytest.fixture(scope="module")
def nav_demos() -> Demonstrations:
    return collect_demonstrations(make_expert("coop-nav"), "coop-nav", 4, seed=8, n_envs=2)


@pytest.fixture()
def saved(tmp_path, comm_demos):
    return save_demonstrations(tmp_path / "comm.npz", comm_demos)


def rewrite(path, **changes):
    """Re-save an .npz with some arrays replaced (``None`` deletes one)."""
    with np.load(path, allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files}
    for key, value in changes.items():
        if value is None:
            arrays.pop(key)
        else:
            arrays[key] = value
    np.savez_compressed(path, **arrays)
    return path


def metadata_with(path, **fields):
    with np.load(path, allow_pickle=False) as f:
        meta = json.loads(str(f["metadata"][0]))
    meta.update(fields)
    return np.array([json.dumps(meta)])


# ------------------------------------------------------------------------------------------------------
# collection
def test_collected_episodes_have_the_game_shapes_and_protocol(comm_demos, nav_demos):
    assert len(comm_demos) == 6 and comm_demos.n_transitions == 300
    ep = comm_demos[0]
    assert ep.agent_ids == ("speaker_0", "listener_0")
    assert ep.observations["speaker_0"].shape == (51, 3) and ep.observations["listener_0"].shape == (51, 11)
    assert ep.actions["speaker_0"].dtype == np.int64 and ep.actions["speaker_0"].max() < 3  # unpadded
    assert ep.rewards["listener_0"].dtype == np.float32 and ep.terminal is False  # mpe2 ends by time limit
    m = comm_demos.metadata
    assert (m.task_id, m.backend, m.expert, m.seed, m.n_envs, m.n_episodes) == (
        "coop-comm",
        "pettingzoo",
        "analytic-coop-comm",
        7,
        3,
        6,
    )
    assert m.env_kwargs["max_cycles"] == 50
    assert m.observation_spaces[1] == {
        "type": "Box",
        "shape": [11],
        "dtype": "float32",
        "low": ["-inf"] * 11,
        "high": ["inf"] * 11,
    }
    assert m.action_spaces[0] == {"type": "Discrete", "shape": [], "dtype": "int64", "n": 3, "start": 0}
    assert nav_demos[0].observations["agent_2"].shape == (51, 18)


def test_collected_rewards_are_the_evaluated_returns():
    expert = make_expert("coop-nav")
    demos = collect_demonstrations(expert, "coop-nav", 4, seed=21, n_envs=2)
    result = evaluate(expert, "coop-nav", n_episodes=4, seed=21, n_envs=2)
    np.testing.assert_allclose(np.sort(demos.team_returns()), np.sort(result.team_returns), rtol=1e-5)


def test_observations_chain_and_final_observation_is_recorded():
    expert = make_expert("coop-comm")
    venv = make_vec_env("coop-comm", n_envs=2, seed=3)
    demos = collect_demonstrations(expert, venv, 2, seed=3)
    venv.seed(3)  # replay the same games by hand
    obs = venv.reset()
    seen, final = [obs], None
    for _ in range(50):
        obs, _, dones, infos = venv.step(expert(obs))
        seen.append(obs)
        if dones[0]:
            final = infos[1]["terminal_observation"]
    venv.close()
    listener = next(e for e in demos if e.info["game"] == 0).observations["listener_0"]
    np.testing.assert_array_equal(listener[:-1], np.stack(seen[:50])[:, 1, :11])  # pre-step observations
    np.testing.assert_array_equal(listener[-1], final[:11])  # the final one, not the reset observation
    assert not np.array_equal(listener[-1], seen[50][1, :11])


def test_collection_is_deterministic_given_the_seed_and_nested(comm_demos):
    again = collect_demonstrations(make_expert("coop-comm"), "coop-comm", 6, seed=7, n_envs=3)
    assert again.equals(comm_demos)
    fewer = collect_demonstrations(make_expert("coop-comm"), "coop-comm", 3, seed=7, n_envs=3)
    assert fewer.equals(comm_demos[:3])
    other = collect_demonstrations(make_expert("coop-comm"), "coop-comm", 6, seed=8, n_envs=3)
    assert not np.array_equal(other[0].observations["listener_0"], comm_demos[0].observations["listener_0"])


def test_random_policy_demonstrations_are_reproducible():
    a = collect_demonstrations("random", "coop-nav", 2, seed=1, n_envs=2)
    b = collect_demonstrations("random", "coop-nav", 2, seed=1, n_envs=2)
    assert a.equals(b) and a.metadata.expert == "random"


# ------------------------------------------------------------------------------------------------------
# types
def _episode(**overrides):
    fields = dict(
        agent_ids=("a", "b"),
        observations={"a": np.zeros((4, 2), np.float32), "b": np.zeros((4, 3), np.float32)},
        actions={"a": np.zeros(3, np.int64), "b": np.ones(3, np.int64)},
        rewards={"a": np.zeros(3, np.float32), "b": np.zeros(3, np.float32)},
        terminal=False,
    )
    fields.update(overrides)
    return MultiAgentEpisode(**fields)


def test_episode_validation_names_the_field_and_agent():
    ep = _episode()
    assert ep.length == 3 and not ep.observations["a"].flags.writeable
    with pytest.raises(DemonstrationError, match="observations of agent 'b' have 5 rows but the episode has 3 steps"):
        _episode(observations={"a": np.zeros((4, 2), np.float32), "b": np.zeros((5, 3), np.float32)})
    with pytest.raises(DemonstrationError, match="actions of agent 'a' have shape"):
        _episode(actions={"a": np.zeros(2, np.int64), "b": np.ones(3, np.int64)})
    with pytest.raises(DemonstrationError, match="discrete actions of agent 'b' must be int64"):
        _episode(actions={"a": np.zeros(3, np.int64), "b": np.ones(3, np.int32)})
    with pytest.raises(DemonstrationError, match="observations of agent 'a' must be a float32"):
        _episode(observations={"a": np.zeros((4, 2)), "b": np.zeros((4, 3), np.float32)})
    with pytest.raises(DemonstrationError, match="rewards of agent 'b' contain NaN"):
        _episode(rewards={"a": np.zeros(3, np.float32), "b": np.array([0, np.nan, 0], np.float32)})
    with pytest.raises(DemonstrationError, match=r"rewards has unknown agents \['c'\] and is missing agents \['b'\]"):
        _episode(rewards={"a": np.zeros(3, np.float32), "c": np.zeros(3, np.float32)})
    with pytest.raises(DemonstrationError, match="terminal must be a bool"):
        _episode(terminal=1)


def test_dataset_checks_actions_and_agents_against_the_metadata(comm_demos):
    ep = comm_demos[2]
    bad = replace(ep, actions={**ep.actions, "speaker_0": np.full(ep.length, 3, np.int64)})
    with pytest.raises(DemonstrationError, match=r"episode 1, agent 'speaker_0': action 3 at step 0 is outside"):
        Demonstrations([comm_demos[0], bad], comm_demos.metadata)
    with pytest.raises(DemonstrationError, match="episode 0 has agents"):
        Demonstrations([_episode()], comm_demos.metadata)


def test_dataset_indexing_and_slicing(comm_demos):
    head = comm_demos[:2]
    assert isinstance(head, Demonstrations) and len(head) == 2 and head.metadata.n_episodes == 2
    assert head[1] is comm_demos[1] and comm_demos[-1] is comm_demos[5]
    assert [e.info["game"] for e in comm_demos] == [0, 1, 2, 0, 1, 2]
    assert comm_demos.episode_returns().shape == (6, 2)


# ------------------------------------------------------------------------------------------------------
# save / load
def test_round_trip_is_exact(saved, comm_demos, nav_demos, tmp_path):
    loaded = load_demonstrations(saved)
    assert loaded.equals(comm_demos) and loaded.metadata == comm_demos.metadata
    nav = load_demonstrations(save_demonstrations(tmp_path / "nav", nav_demos))  # suffix added
    assert nav.equals(nav_demos)
    with np.load(saved, allow_pickle=False) as f:  # plain arrays only
        assert all(f[k].dtype != object for k in f.files)


def test_saving_never_overwrites_unless_asked(saved, comm_demos):
    with pytest.raises(FileExistsError, match="exists; pass overwrite=True"):
        save_demonstrations(saved, comm_demos[:1])
    assert len(load_demonstrations(saved)) == 6
    save_demonstrations(saved, comm_demos[:1], overwrite=True)
    assert len(load_demonstrations(saved)) == 1


def test_files_with_pickled_objects_are_refused(saved, tmp_path):
    rewrite(saved, obs_0=np.array([{"evil": 1}], dtype=object))
    with pytest.raises(DemonstrationError, match="'obs_0' contains pickled objects and is refused"):
        load_demonstrations(saved)
    plain_pickle = tmp_path / "demos.npz"
    plain_pickle.write_bytes(pickle.dumps({"obs": [1, 2, 3]}))
    with pytest.raises(DemonstrationError, match="pickle file: it contains pickled objects and is refused"):
        load_demonstrations(plain_pickle)


def test_nans_are_refused(saved):
    with np.load(saved, allow_pickle=False) as f:
        obs = f["obs_1"].copy()
    obs[60, 4] = np.nan  # episode 1 (rows 51..101), listener
    rewrite(saved, obs_1=obs)
    with pytest.raises(DemonstrationError, match="episode 1: observations of agent 'listener_0' contain NaN"):
        load_demonstrations(saved)


def test_mismatched_lengths_are_refused(saved):
    with np.load(saved, allow_pickle=False) as f:
        lengths = f["lengths"].copy()
        acts = f["acts_0"]
    lengths[0] += 1
    rewrite(saved, lengths=lengths)
    with pytest.raises(
        DemonstrationError, match="agent 'speaker_0' observations have 306 rows but the episode lengths"
    ):
        load_demonstrations(saved)
    rewrite(saved, lengths=lengths - np.eye(6, dtype=np.int64)[0], acts_0=acts[:-1])
    with pytest.raises(DemonstrationError, match="agent 'speaker_0' actions have 299 rows"):
        load_demonstrations(saved)


def test_unknown_agents_are_refused(saved, comm_demos):
    rewrite(saved, metadata=metadata_with(saved, agent_ids=["speaker_0", "ghost_0"]))
    ghost = load_demonstrations(saved)  # self-consistent, but not this game's agents
    with pytest.raises(DemonstrationError, match=r"unknown agents \['ghost_0'\], missing \['listener_0'\]"):
        check_compatible(ghost, "coop-comm")
    with pytest.raises(DemonstrationError, match=r"unknown agents \['ghost_0'\]"):
        load_demonstrations(saved, env=make_vec_env("coop-comm", n_envs=1))
    rewrite(saved, obs_2=np.zeros((306, 3), np.float32))
    with pytest.raises(DemonstrationError, match="per-agent arrays .* do not match the metadata's agents"):
        load_demonstrations(saved)


def test_another_tasks_metadata_is_refused(saved, comm_demos, nav_demos):
    with pytest.raises(DemonstrationError, match="for task 'coop-comm' but the environment is task 'coop-nav'"):
        load_demonstrations(saved, env="coop-nav")
    rewrite(saved, metadata=metadata_with(saved, task_id="keep-away"))
    with pytest.raises(DemonstrationError, match="for task 'keep-away' but the environment is task 'coop-comm'"):
        load_demonstrations(saved, env=make_vec_env("coop-comm", n_envs=2))
    with pytest.raises(DemonstrationError, match="for task 'coop-nav'"):
        check_compatible(nav_demos, task_layout("coop-comm"))


def test_other_spaces_are_refused_but_not_another_backend(comm_demos):
    layout = task_layout("coop-comm")
    other = AgentLayout(
        layout.agent_ids,
        layout.roles,
        (layout.observation_spaces[0], spaces.Box(-1.0, 1.0, (11,), np.float32)),
        layout.action_spaces,
        task_id="coop-comm",
    )
    with pytest.raises(DemonstrationError, match="agent 'listener_0': the demonstrations' observation space"):
        check_compatible(comm_demos, other)
    fewer_words = AgentLayout(
        layout.agent_ids, layout.roles, layout.observation_spaces, (spaces.Discrete(2), spaces.Discrete(5))
    )
    with pytest.raises(DemonstrationError, match="agent 'speaker_0': the demonstrations' action space"):
        check_compatible(comm_demos, fewer_words)
    batched = make_vec_env("coop-comm", n_envs=2, backend="batched")
    check_compatible(comm_demos, batched)  # collected on pettingzoo: the backend is not compared
    check_compatible(replace_backend(comm_demos, "batched"), "coop-comm")


def replace_backend(demos, backend):
    return Demonstrations(list(demos), replace(demos.metadata, backend=backend))


def test_episode_count_and_corrupt_files(saved, tmp_path):
    assert len(load_demonstrations(saved, n_episodes=4)) == 4
    with pytest.raises(DemonstrationError, match="holds 6 episodes; 7 were requested"):
        load_demonstrations(saved, n_episodes=7)
    with pytest.raises(ValueError, match="n_episodes must be a positive integer"):
        load_demonstrations(saved, n_episodes=0)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(saved.read_bytes()[:2000])
    with pytest.raises(DemonstrationError, match="corrupt .npz file"):
        load_demonstrations(truncated)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"definitely not a zip archive")
    with pytest.raises(DemonstrationError, match="is not an .npz demonstration file"):
        load_demonstrations(junk)
    single = tmp_path / "single.npy"
    np.save(single, np.zeros(3))
    with pytest.raises(DemonstrationError, match="single .npy array"):
        load_demonstrations(single)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(DemonstrationError, match="lacks the arrays"):
        load_demonstrations(other)
    with pytest.raises(FileNotFoundError, match="no demonstration file"):
        load_demonstrations(tmp_path / "missing.npz")
    folder = tmp_path / "folder.npz"
    folder.mkdir()
    with pytest.raises(DemonstrationError, match="folder.npz cannot be read as a demonstration file"):
        load_demonstrations(folder)


def test_a_damaged_compressed_stream_is_a_corrupt_file(saved):
    """Flipped bytes inside one member's deflate stream make zlib fail while the archive itself still opens."""
    data = bytearray(saved.read_bytes())
    with zipfile.ZipFile(saved) as zf:
        offset = zf.getinfo("obs_1.npy").header_offset
    name_len, extra_len = struct.unpack("<HH", data[offset + 26 : offset + 30])  # the member's local header
    start = offset + 30 + name_len + extra_len
    data[start : start + 8] = bytes(b ^ 0xFF for b in data[start : start + 8])
    saved.write_bytes(bytes(data))
    with pytest.raises(zlib.error):  # what numpy raises: the case load_demonstrations must translate
        with np.load(saved, allow_pickle=False) as f:
            f["obs_1"]
    with pytest.raises(DemonstrationError, match=rf"{saved.name} is a corrupt .npz file: .*decompressing data"):
        load_demonstrations(saved)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        (
            "action_spaces",
            [{"type": "Discrete", "shape": []}, {"type": "Discrete", "n": 5}],
            r"agent 'speaker_0': action space: .*lacks the key 'n'",
        ),
        (
            "action_spaces",
            [{"type": "Discrete", "n": 3}],
            r"metadata field action_spaces has 1 entries for the 2 agents",
        ),
        ("observation_spaces", [{"type": "Torus"}, {}], r"agent 'speaker_0': observation space: unknown space type"),
        (
            "observation_spaces",
            [{"type": "Box", "shape": [3], "dtype": "float32", "low": [0.0], "high": [1.0, 1.0, 1.0]}, {}],
            r"agent 'speaker_0': observation space: malformed Box space record",
        ),
        (
            "observation_spaces",
            [[3], {}],
            r"malformed demonstration metadata",
        ),
        ("agent_ids", "speaker_0", r"metadata's 'agent_ids' must be a list, got 'speaker_0'"),
    ],
)
def test_malformed_space_metadata_names_the_file_agent_and_record(saved, field, value, message):
    rewrite(saved, metadata=metadata_with(saved, **{field: value}))
    with pytest.raises(DemonstrationError, match=rf"{saved.name}: .*{message}"):
        load_demonstrations(saved)


# ------------------------------------------------------------------------------------------------------
# bundled sets
@pytest.mark.parametrize("task", ["coop-nav", "coop-comm"])
def test_bundled_sets_are_nested_and_fit_their_task(task):
    full = load_demonstrations(task, env=task)
    assert len(full) == 400 and full.n_transitions == 400 * 50
    assert full.metadata.task_id == task and full.metadata.expert.startswith("analytic")
    assert bundled_path(task).stat().st_size < 5e6
    first_200 = load_demonstrations(task, n_episodes=200)
    first_100 = load_demonstrations(task, n_episodes=100)
    assert first_100.equals(first_200[:100]) and first_200.equals(full[:200])


def test_missing_bundled_set_names_the_command(monkeypatch, tmp_path):
    import sb3_magail.data.io as io

    monkeypatch.setattr(io, "BUNDLED_DIR", tmp_path)  # an installation without the keep-away set
    assert not bundled_path("keep-away").exists()
    with pytest.raises(FileNotFoundError, match=r"no bundled demonstrations for task 'keep-away'.*collect-bundled"):
        load_demonstrations("keep-away")


# ------------------------------------------------------------------------------------------------------
# conversions
def test_flat_arrays_preserve_every_transition(nav_demos):
    flat = to_flat_arrays(nav_demos)
    assert len(flat) == nav_demos.n_transitions == 200
    row = 0
    for k, ep in enumerate(nav_demos):
        for a in ep.agent_ids:
            np.testing.assert_array_equal(flat.observations[a][row : row + ep.length], ep.observations[a][:-1])
            np.testing.assert_array_equal(flat.next_observations[a][row : row + ep.length], ep.observations[a][1:])
            np.testing.assert_array_equal(flat.actions[a][row : row + ep.length], ep.actions[a])
            np.testing.assert_array_equal(flat.rewards[a][row : row + ep.length], ep.rewards[a])
        assert (flat.episode_index[row : row + ep.length] == k).all()
        assert flat.dones[row + ep.length - 1] and not flat.dones[row : row + ep.length - 1].any()
        row += ep.length
    assert not flat.terminals.any()  # time-limit ends
    assert flat.joint_observations().shape == (200, 54) and flat.padded_observations().shape == (200, 3, 18)
    assert flat.joint_actions().shape == (200, 3) and flat.joint_one_hot_actions().shape == (200, 15)
    np.testing.assert_array_equal(flat.joint_one_hot_actions()[:, 5:10].argmax(1), flat.actions["agent_1"])


def test_flat_arrays_pad_heterogeneous_agents(comm_demos):
    flat = to_flat_arrays(comm_demos)
    padded = flat.padded_observations()
    assert padded.shape == (300, 2, 11)
    np.testing.assert_array_equal(padded[:, 0, :3], flat.observations["speaker_0"])
    assert (padded[:, 0, 3:] == 0).all()
    assert flat.one_hot_actions()["speaker_0"].shape == (300, 3)


def test_imitation_conversions_preserve_every_transition(comm_demos):
    pytest.importorskip("imitation")
    from imitation.data.types import TrajectoryWithRew, Transitions, TransitionsWithRew

    for agent in comm_demos.agent_ids:
        trajectories = to_imitation_trajectories(comm_demos, agent)
        assert len(trajectories) == len(comm_demos)
        for traj, ep in zip(trajectories, comm_demos):
            assert isinstance(traj, TrajectoryWithRew) and traj.infos is None and traj.terminal == ep.terminal
            np.testing.assert_array_equal(traj.obs, ep.observations[agent])
            np.testing.assert_array_equal(traj.acts, ep.actions[agent])
            np.testing.assert_array_equal(traj.rews, ep.rewards[agent])
        transitions = to_imitation_transitions(comm_demos, agent)
        flat = to_flat_arrays(comm_demos)
        assert isinstance(transitions, Transitions) and len(transitions) == comm_demos.n_transitions
        np.testing.assert_array_equal(transitions.obs, flat.observations[agent])
        np.testing.assert_array_equal(transitions.next_obs, flat.next_observations[agent])
        np.testing.assert_array_equal(transitions.acts, flat.actions[agent])
        np.testing.assert_array_equal(transitions.dones, flat.terminals)  # imitation's dones are terminations
        with_rew = to_imitation_transitions(comm_demos, agent, with_rewards=True)
        assert isinstance(with_rew, TransitionsWithRew)
        np.testing.assert_array_equal(with_rew.rews, flat.rewards[agent])
    with pytest.raises(KeyError, match="unknown agent 'ghost'"):
        to_imitation_trajectories(comm_demos, "ghost")


# ------------------------------------------------------------------------------------------------------
# command line
def test_collect_command_refuses_to_overwrite(tmp_path, capsys):
    out = str(tmp_path / "c.npz")
    args = ["collect", "coop-comm", "--episodes", "2", "--n-envs", "2", "--seed", "3", "--out", out]
    assert cli.main(args) == 0
    demos = load_demonstrations(out, env="coop-comm")
    assert len(demos) == 2 and demos.metadata.seed == 3
    assert cli.main(args) == 2
    assert "exists; pass --overwrite" in capsys.readouterr().err
    assert cli.main([*args, "--overwrite", "--episodes", "4"]) == 0
    assert len(load_demonstrations(out)) == 4


def test_collect_command_skips_a_task_without_its_expert(monkeypatch, tmp_path, capsys):
    import sb3_magail.experts as experts

    monkeypatch.setattr(experts, "CHECKPOINT_DIR", tmp_path / "no-checkpoints")  # no shipped keep-away expert
    assert not experts.EXPERTS["keep-away"].available
    assert cli.main(["collect", "keep-away", "--episodes", "2", "--out", str(tmp_path / "k.npz")]) == 1
    assert "sb3-magail train-expert keep-away" in capsys.readouterr().err
    assert not (tmp_path / "k.npz").exists()


def test_the_bundled_speakers_name_the_goal(monkeypatch):
    """``benchmarks/speaker_information.py`` (docs/experts.md): the analytic coop-comm speaker's message is the goal
    (I = ln 3 up to the goals' frequencies, H(message | goal) = 0); the MACK expert bundled since 2026-12-25 names
    it as well (the issue's 0.9 nats; the first bundle's carried 0.0002), in its demonstrations and in its
    checkpoint's own stochastic policy; the plug-in estimate on known tables first."""
    bench = load_benchmark("speaker_information", monkeypatch)
    assert bench.information(np.eye(3) * 10) == pytest.approx((np.log(3), 0.0))
    assert bench.information(np.ones((3, 3))) == pytest.approx((0.0, np.log(3)))
    analytic = bench.information(bench.goal_message_table(load_demonstrations("coop-comm")))
    mack = bench.information(bench.goal_message_table(load_demonstrations("coop-comm", expert="mack")))
    assert analytic[0] > 0.99 * np.log(3) and analytic[1] == pytest.approx(0.0, abs=1e-9)
    assert mack[0] > 0.9 and mack[1] < np.log(3) - 0.9
    with pytest.raises(SystemExit, match="no 'speaker_0'"):
        bench.goal_message_table(load_demonstrations("coop-nav", n_episodes=1))
    # the bundled MACK checkpoint's own stochastic speaker, exactly, on the goal colours the game shows it
    np.testing.assert_allclose(bench.goal_observations(), 0.15 + 0.5 * np.eye(3), rtol=1e-6)
    from sb3_magail.experts import CHECKPOINT_DIR

    policy = bench.policy_table(cli.load_model(str(CHECKPOINT_DIR / "coop-comm-mack.zip")))
    assert policy.sum() == pytest.approx(1.0) and bench.information(policy)[0] > 0.9


def test_the_fork_scoring_reads_the_goal_distance_the_game_has(monkeypatch):
    """``studies/fork_scoring.py`` (docs/reproduction.md, "Why numbers differ"): the listener's distance to the
    goal read off the observations is the one mpe2's world holds, step by step; the fork's return stops at the
    first step within 0.035; a cut episode ends there, as a terminal episode."""
    from types import SimpleNamespace

    from mpe2 import simple_speaker_listener_v4

    bench = load_benchmark("fork_scoring", monkeypatch)
    env = simple_speaker_listener_v4.parallel_env(max_cycles=50)
    rng, goals = np.random.default_rng(0), set()
    for seed in range(12):
        obs, _ = env.reset(seed=seed)
        world = env.unwrapped.world
        goals.add(world.landmarks.index(world.agents[0].goal_b))
        seen = {a: [obs[a]] for a in obs}
        truth = []
        for _ in range(20):
            obs, *_ = env.step({a: int(rng.integers(env.action_space(a).n)) for a in env.agents})
            for a in obs:
                seen[a].append(obs[a])
            speaker = world.agents[0]
            truth.append(np.linalg.norm(speaker.goal_a.state.p_pos - speaker.goal_b.state.p_pos))
        episode = SimpleNamespace(observations={a: np.array(v) for a, v in seen.items()})
        np.testing.assert_allclose(bench.goal_distances(episode), truth, rtol=1e-5)
    assert goals == {0, 1, 2}  # every goal landmark was read
    assert bench.success_step(np.array([0.5, 0.1, 0.03, 0.01])) == 3
    assert bench.success_step(np.array([0.5, 0.1, 0.04])) == 3  # never reached: every step
    demos = load_demonstrations("coop-comm", n_episodes=20)
    scored = bench.scores(demos)  # raises unless -sum(d**2) is each episode's recorded reward
    cut = bench.cut_at_success(demos)
    for full, short, fork in zip(demos, cut, scored["fork"]):
        d = bench.goal_distances(full)
        end = bench.success_step(d)
        assert len(short.actions["listener_0"]) == end and short.terminal == (end < 50)
        assert fork == pytest.approx(-d[:end].sum())
    assert bench.scores(cut)["fork"] == pytest.approx(scored["fork"])


def test_the_fork_reward_wrapper_pays_minus_the_distance_and_train_mack_trains_on_it(monkeypatch):
    """``benchmarks/mack_coop_comm_code.py --reward fork``: the reward MACK learns from is ``-d`` where the game
    pays ``-d**2`` (checked against the listener's distance read off the observations), and ``train_mack``'s
    ``wrap_env`` puts the wrapper between the game and MACK."""
    from sb3_magail.training import train_mack

    bench = load_benchmark("mack_coop_comm_code", monkeypatch)
    venv = bench.ForkReward(make_vec_env("coop-comm", n_envs=2, seed=0, backend="batched"))
    venv.reset()
    rng = np.random.default_rng(0)
    for _ in range(5):
        obs, rewards, _, _ = venv.step(rng.integers(0, 3, size=venv.num_envs))
        listener = obs[1::2]  # game-major slots: speaker, listener
        speaker_goal = obs[0::2, :3].argmax(axis=1)
        d = np.array([np.linalg.norm(row[2 + 2 * g : 4 + 2 * g]) for row, g in zip(listener, speaker_goal)])
        np.testing.assert_allclose(rewards.reshape(-1, 2), np.stack([-d, -d], axis=1), rtol=1e-4)
    venv.close()
    seen = []

    def wrap(v):
        seen.append(v)
        return bench.ForkReward(v)

    model, _ = train_mack("coop-comm", n_timesteps=400, hyperparams={"backend": "batched", "n_envs": 4}, wrap_env=wrap)
    assert len(seen) == 1 and isinstance(model.get_env(), bench.ForkReward)
