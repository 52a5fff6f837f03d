"""The paper's expert protocol for the cooperative tasks: MACK experts and their stochastic demonstrations."""

import numpy as np
import pytest

from sb3_magail.data import DemonstrationError, bundled_path, check_compatible, load_demonstrations
from sb3_magail.envs import make_vec_env
from sb3_magail.evaluation import evaluate
from sb3_magail.experts import expert_spec, make_expert


def test_expert_keyword_errors_and_defaults():
    with pytest.raises(ValueError, match="has no 'ppo' expert; its experts are \\['analytic', 'mack'\\]"):
        load_demonstrations("coop-nav", expert="ppo")
    with pytest.raises(TypeError, match="pass a task id"):
        load_demonstrations(bundled_path("coop-nav"), expert="mack")
    # the competitive tasks' default experts are MACK already: expert="mack" is their bundled set
    a = load_demonstrations("keep-away", n_episodes=3, expert="mack")
    b = load_demonstrations("keep-away", n_episodes=3)
    assert all(x.equals(y) for x, y in zip(a, b))
    assert expert_spec("coop-comm").kind == "analytic" and expert_spec("coop-comm", "analytic").kind == "analytic"


def test_missing_mack_expert_names_the_command(monkeypatch, tmp_path):
    import sb3_magail.data.io as io
    import sb3_magail.experts as experts

    monkeypatch.setattr(experts, "CHECKPOINT_DIR", tmp_path)
    monkeypatch.setattr(io, "BUNDLED_DIR", tmp_path)
    assert not expert_spec("coop-nav", "mack").available
    with pytest.raises(FileNotFoundError, match="python benchmarks/mack_experts.py --tasks coop-nav"):
        make_expert("coop-nav", expert="mack")
    with pytest.raises(FileNotFoundError, match="python benchmarks/mack_experts.py --tasks coop-comm"):
        load_demonstrations("coop-comm", expert="mack")


@pytest.mark.parametrize("task", ["coop-nav", "coop-comm"])
def test_mack_expert_demonstrations_load_and_validate(task):
    demos = load_demonstrations(task, expert="mack")
    assert bundled_path(task, "mack").name == f"{task}-mack.npz"
    assert len(demos) == 400 and demos.metadata.expert == f"mack-{task}" and demos.metadata.task_id == task
    assert all(e.length == 50 for e in demos)
    venv = make_vec_env(task, n_envs=1)
    check_compatible(demos, venv)
    venv.close()
    # nested: the 100-episode set is the first 100 episodes of the full one
    first = load_demonstrations(task, n_episodes=100, expert="mack")
    assert all(a.equals(b) for a, b in zip(first, demos[:100]))
    # not the analytic expert's set
    analytic = load_demonstrations(task, n_episodes=5)
    assert not demos[0].equals(analytic[0])


@pytest.mark.parametrize("task", ["coop-nav", "coop-comm"])
def test_mack_expert_plays_better_than_random(task):
    expert = make_expert(task, expert="mack")
    assert expert.name == f"mack-{task}" == expert_spec(task, "mack").name
    kw = {"n_episodes": 20, "n_envs": 10, "backend": "batched", "seed": 3}
    assert evaluate(expert, task, **kw).team_mean > evaluate("random", task, **kw).team_mean + 10


def test_asking_for_more_episodes_than_bundled_is_refused():
    with pytest.raises(DemonstrationError, match="holds 400 episodes; 401 were requested"):
        load_demonstrations("coop-comm", n_episodes=401, expert="mack")


def test_stochastic_demonstrations_differ_from_the_deterministic_policy():
    demos = load_demonstrations("coop-comm", n_episodes=20, expert="mack")
    expert = make_expert("coop-comm", expert="mack")
    layout = demos.layout()
    obs = np.stack(
        [
            np.concatenate([layout.pad_observation(i, e.observations[a][:-1]) for e in demos])
            for i, a in enumerate(demos.agent_ids)
        ],
        axis=1,
    ).reshape(-1, layout.observation_space.shape[0])
    greedy, _ = expert.predict(obs, deterministic=True)
    taken = np.stack([np.concatenate([e.actions[a] for e in demos]) for a in demos.agent_ids], axis=1).reshape(-1)
    agreement = float((greedy == taken).mean())
    assert 0.3 < agreement < 1.0  # mostly the expert's choice, but sampled


def test_the_mack_experts_page_gives_the_normalized_score_and_the_speakers_information(monkeypatch):
    """``benchmarks/mack_experts.py``'s table (docs/experts.md): normalized = (R - R_random) / (R_analytic -
    R_random), the paper's gap, and on coop-comm what the speaker's messages say about the goal."""
    from conftest import load_benchmark

    bench = load_benchmark("mack_experts", monkeypatch)
    base = {"analytic": (-8.0, 2.0), "random": (-58.0, 16.0), "demonstrations": (-12.0, 6.0), "episodes": 200}
    rows = [
        {**base, "task": "coop-nav", "mack": (-13.0, 6.0), "curve": "docs/curves/mack-expert-coop-nav.csv"},
        {
            **base,
            "task": "coop-comm",
            "mack": (-8.5, 7.0),
            "curve": None,
            "timesteps": 5_000_000,
            "train_seconds": 600.0,
            "information": {"policy": 1.07, "demonstrations": 1.05},
        },
    ]
    text = bench.section(rows, {"command": "mack_experts.py", "date": "d", "commit": "c", "machine": "m"})
    nav, comm = (line.split(" | ") for line in text.splitlines() if line.startswith("| coop-"))
    assert nav[2] == "0.900" and nav[3] == f"{45 / 58:.3f}" and nav[8:10] == ["-", "-"]
    assert comm[2] == "0.990" and comm[8:10] == ["1.070", "1.050"]
    assert comm[-1] == "5.0e+06 steps, 10 min, n/a |"
