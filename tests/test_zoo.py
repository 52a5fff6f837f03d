"""rl-zoo3 runs MACK and MAGAIL: ``python -m sb3_magail.zoo train|enjoy`` on tiny budgets, optuna, frequencies."""

from __future__ import annotations

import glob
import os

import numpy as np
import pytest

pytest.importorskip("rl_zoo3")

from sb3_magail import MACK, MAGAIL, zoo

#: a small network and few games, through the zoo's own -params (values are Python, as the zoo evaluates them)
TINY = ["n_envs:2", "n_steps:5", "policy_kwargs:dict(net_arch=dict(pi=[16],vf=[16]))"]


def zoo_train(folder, algo: str, *extra: str) -> None:
    argv = ["train", "--algo", algo, "--env", "coop-comm", "--seed", "0", "-f", str(folder), "-n", "200"]
    assert zoo.main([*argv, *extra]) == 0


@pytest.fixture(scope="module")
def mack_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("zoo")
    zoo_train(
        folder,
        "mack",
        *("--eval-freq", "100", "--eval-episodes", "2", "--save-freq", "100", "--tensorboard-log", str(folder / "tb")),
        *("-params", *TINY),
    )
    return folder, folder / "mack" / "coop-comm_1"


def test_train_saves_a_mack_model_with_checkpoints_and_team_score_evaluations(mack_run):
    _, run = mack_run
    model = MACK.load(run / "coop-comm.zip")
    assert model.num_timesteps == 200 and model.agent_layout.n_games == 2 and model.n_steps == 5
    # --save-freq and --eval-freq count joint environment steps (2 games: one VecEnv step = 2 joint steps)
    assert sorted(os.path.basename(p) for p in glob.glob(str(run / "rl_model_*_steps.zip"))) == [
        "rl_model_100_steps.zip",
        "rl_model_200_steps.zip",
    ]
    evaluations = np.load(run / "evaluations.npz")
    assert evaluations["timesteps"].tolist() == [100, 200]
    # the evaluation counts games and reports the team score: mean over agents of each agent's return
    assert evaluations["results"].shape == (2, 2)
    np.testing.assert_allclose(evaluations["results"], evaluations["agent_results"].mean(axis=2))
    assert (run / "progress.csv").exists() and (run / "coop-comm" / "config.yml").exists()
    assert glob.glob(str(run.parent.parent / "tb" / "coop-comm" / "MACK_1" / "events.out.tfevents.*"))


def test_enjoy_loads_the_run_and_prints_team_scores(mack_run, capsys):
    folder, _ = mack_run
    capsys.readouterr()
    assert zoo.main(["enjoy", "--algo", "mack", "--env", "coop-comm", "-f", str(folder), "-n", "120"]) == 0
    out = capsys.readouterr().out
    rewards = [float(line.split(":")[1]) for line in out.splitlines() if line.startswith("Episode Reward")]
    assert len(rewards) == 2  # 120 steps of one game: two 50-step episodes
    assert "Episode Length 50" in out


def test_train_and_enjoy_magail(tmp_path, capsys):
    zoo_train(tmp_path, "magail", "--eval-freq", "-1", "-params", *TINY, "bc_pretrain_steps:20")
    model = MAGAIL.load(tmp_path / "magail" / "coop-comm_1" / "coop-comm.zip")
    assert model.num_timesteps == 200 and model.bc_pretrain_steps == 20
    assert zoo.main(["enjoy", "--algo", "magail", "--env", "coop-comm", "-f", str(tmp_path), "-n", "60"]) == 0
    assert "Episode Reward" in capsys.readouterr().out


def test_optuna_two_trials(tmp_path):
    zoo_train(
        tmp_path,
        "mack",
        *("-optimize", "--n-trials", "2", "--n-evaluations", "1", "--eval-episodes", "2"),
        *("--sampler", "random", "--pruner", "none", "--no-optim-plots", "-params", *TINY),
    )
    (report,) = glob.glob(str(tmp_path / "mack" / "report_coop-comm_2-trials-200-random-none_*.csv"))
    rows = open(report).read().strip().splitlines()
    assert len(rows) == 3  # header + two trials
    assert all(",COMPLETE" in row for row in rows[1:])


def test_unknown_task_is_one_line(capsys):
    assert zoo.main(["train", "--algo", "mack", "--env", "nonsense"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "unknown task 'nonsense'" in err


def test_the_tasks_are_not_gymnasium_environments():
    import gymnasium as gym

    zoo.register()
    with pytest.raises(TypeError, match="make_vec_env"):
        gym.make("coop-comm")


def test_rl_zoo3_and_imitation_coexist():
    """The zoo extra leaves SB3 and Gymnasium at the versions imitation (installed --no-deps) runs on."""
    import gymnasium
    import imitation.algorithms.bc  # noqa: F401
    import rl_zoo3  # noqa: F401
    import stable_baselines3

    assert tuple(int(x) for x in stable_baselines3.__version__.split(".")[:2]) >= (2, 4)
    assert int(gymnasium.__version__.split(".")[0]) >= 1
