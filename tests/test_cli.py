"""The ``sb3-magail`` command line: every sub-command on tiny budgets, its outputs, and one-line user errors."""

from __future__ import annotations

import json
import zipfile

import imageio.v2 as imageio
import numpy as np
import pytest
from torch import nn

from sb3_magail import MAGAIL, cli
from sb3_magail.common.hyperparams import parse_hyperparams
from sb3_magail.experts import CHECKPOINT_DIR

#: a tiny MACK/MAGAIL configuration in zoo_configs' format (schedule and policy_kwargs strings as the zoo writes)
TINY = """
coop-comm:
  backend: batched
  n_envs: 2
  n_timesteps: 100
  policy: MlpPolicy
  n_steps: 5
  learning_rate: lin_0.25
  bc_pretrain_steps: 20
  policy_kwargs: "dict(net_arch=dict(pi=[16], vf=[16]))"
"""
TINY_MACK = """
coop-comm:
  backend: batched
  n_envs: 2
  n_timesteps: 100
  policy: MlpPolicy
  n_steps: 5
  policy_kwargs: "dict(net_arch=dict(pi=[16], vf=[16]))"
"""


def run(capsys, *argv: str) -> tuple[int, str, str]:
    """``sb3-magail argv`` in-process: (exit status, stdout, stderr); argparse's exits are caught."""
    try:
        code = cli.main(list(argv))
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code: int, err: str, match: str) -> None:
    assert code == 2
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert match in lines[0], lines[0]


@pytest.fixture()
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture(scope="module")
def magail_run(tmp_path_factory):
    """One tiny `sb3-magail train --algo magail` run: (run folder, model path)."""
    root = tmp_path_factory.mktemp("run")
    config = root / "tiny.yml"
    config.write_text(TINY)
    run_dir = root / "magail"
    code = cli.main(
        [
            *("train", "--algo", "magail", "--task", "coop-comm", "--hyperparams", str(config)),
            *("--run-dir", str(run_dir), "--timesteps", "300", "--no-progress"),
        ]
    )
    assert code == 0
    return run_dir, run_dir / "model.zip"


# ------------------------------------------------------------------------------------------------------
# the parser: --version, help text with defaults and an example everywhere
def test_version(capsys):
    import sb3_magail

    code, out, _ = run(capsys, "--version")
    assert code == 0
    assert out.strip() == f"sb3-magail {sb3_magail.__version__}"


@pytest.mark.parametrize("name", sorted(cli.COMMANDS))
def test_every_option_has_help_and_shown_default(name):
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices[name]
    for action in sub._actions:
        if action.dest == "help":
            continue
        assert action.help, f"{name} {action.option_strings or action.dest} has no help text"
    text = sub.format_help()
    assert "example:\n  sb3-magail " + name in text
    for action in sub._actions:
        if action.option_strings and action.default not in (None, False, "==SUPPRESS=="):
            assert f"(default: {action.default})" in " ".join(text.split()), (name, action.option_strings)


# ------------------------------------------------------------------------------------------------------
# issue 18 item 7: one-line errors everywhere, outputs where the user runs the command
@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["demo", "--task", "nonsense"], "unknown task 'nonsense'"),
        (["train", "--algo", "mack", "--task", "nonsense"], "unknown task 'nonsense'"),
        (["train", "--algo", "mack", "--task", "coop-comm", "--timesteps", "-5"], "positive whole number"),
        (["train", "--algo", "ppo", "--task", "coop-comm"], "invalid choice: 'ppo'"),
        (["evaluate", "random", "--task", "coop-comm", "--episodes", "0"], "positive whole number"),
        (["evaluate", "missing.zip", "--task", "coop-comm"], "no model file 'missing.zip'"),
        (["render", "random", "--task", "coop-comm", "--out", "x.jpg"], "must end in .gif or .mp4"),
        (
            ["render", "random", "--task", "multiwalker-easy", "--out", "x.gif", "--backend", "batched"],
            "particle tasks",
        ),
        (["plot", "no-such-run"], "no SB3 log"),
        (["evaluate", "adversary=expert", "--task", "keep-away"], "missing ['agent']"),
        (["evaluate", "hunter=expert", "agent=random", "--task", "keep-away"], "has roles"),
        (["random-scores", "--tasks", "nonsense"], "unknown task"),
    ],
)
def test_user_errors_are_one_line(capsys, in_tmp, argv, match):
    code, _, err = run(capsys, *argv)
    assert_one_line_error(code, err, match)


def test_wrong_model_files_are_named(capsys, in_tmp):
    (in_tmp / "notes.txt").write_text("not a model")
    np.savez(in_tmp / "arrays.npz", x=np.zeros(2))  # a zip, but no SB3 'data'
    with zipfile.ZipFile(in_tmp / "ppo.zip", "w") as z:
        z.writestr("data", json.dumps({"policy_class": {"__module__": "stable_baselines3.common.policies"}}))
    for name, match in (
        ("notes.txt", "is not a saved model"),
        ("arrays.npz", "not a saved Stable-Baselines3 model"),
        ("ppo.zip", "expected a MACK or MAGAIL model"),
    ):
        code, _, err = run(capsys, "evaluate", name, "--task", "coop-comm")
        assert_one_line_error(code, err, match)


def test_tables_write_in_the_current_folder_not_docs(capsys, in_tmp):
    code, out, _ = run(capsys, "random-scores", "--tasks", "coop-comm", "--episodes", "2", "--backend", "batched")
    assert code == 0
    assert (in_tmp / "random-scores.md").exists() and (in_tmp / "random-scores.json").exists()
    code, _, _ = run(
        capsys, "experts-table", "--tasks", "coop-comm", "--episodes", "2", "--random-json", "random-scores.json"
    )
    assert code == 0
    assert json.loads((in_tmp / "experts.json").read_text())["coop-comm"]["random"]["source"] == "random-scores.json"
    assert not (in_tmp / "docs").exists()
    # a second run refuses to overwrite, in one line
    code, _, err = run(capsys, "random-scores", "--tasks", "coop-comm", "--episodes", "2")
    assert_one_line_error(code, err, "random-scores.md exists; pass --overwrite")


def test_experts_table_overwrite_keeps_hand_written_sections(capsys, in_tmp):
    run(capsys, "random-scores", "--tasks", "coop-comm", "--episodes", "2", "--backend", "batched")
    argv = ["experts-table", "--tasks", "coop-comm", "--episodes", "2", "--random-json", "random-scores.json"]
    assert run(capsys, *argv)[0] == 0
    page = in_tmp / "experts.md"
    by_hand = "\n".join(
        [
            "<!-- multiwalker-expert:begin (kept by hand) -->",
            "## walkers",
            "by a person",
            "<!-- multiwalker-expert:end -->",
        ]
    )
    other = "<!-- mack-experts: begin -->\nfrom another script\n<!-- mack-experts: end -->"
    page.write_text(page.read_text().replace("| coop-comm |", "| stale-row |") + "\n" + by_hand + "\nloose\n" + other)
    assert run(capsys, *argv, "--overwrite")[0] == 0
    text = page.read_text()
    assert "stale-row" not in text and "| coop-comm |" in text  # the generated part is regenerated
    assert text.count(by_hand) == 1 and text.count(other) == 1  # both sections survive, once, in order
    assert text.index(by_hand) < text.index(other)
    assert "loose" not in text  # text outside the marked sections belongs to the generator
    assert run(capsys, *argv, "--overwrite")[0] == 0
    assert page.read_text().count(by_hand) == 1  # idempotent


def test_tasks_lists_the_registry(capsys):
    code, out, _ = run(capsys, "tasks")
    from sb3_magail.envs import TASKS

    assert code == 0
    assert [line.split()[0] for line in out.splitlines()] == list(TASKS)


def test_demo_writes_curves_and_gif_and_says_where(capsys, in_tmp):
    argv = ["demo", "--timesteps", "2000", "--demos", "10", "--episodes", "2", "--bc-steps", "50"]
    code, out, _ = run(capsys, *argv)
    assert code == 0
    assert "| MAGAIL (centralized) |" in out and "sb3-magail-demo/curves.png" in out
    # 2000 joint steps are one update of coop-comm's entry, inside its critic-only warm-up: the demo says so, and the
    # unchanged actors score exactly their BC start (every row samples from the same random stream)
    assert "within MAGAIL's critic-only warm-up" in out
    scores = {line.split(" | ")[0]: line.split(" | ")[1:] for line in out.splitlines() if line.startswith("| ")}
    assert scores["| MAGAIL (centralized)"] == scores["| BC"]
    assert imageio.imread(in_tmp / "sb3-magail-demo" / "curves.png").ndim == 3
    assert len(imageio.mimread(in_tmp / "sb3-magail-demo" / "episodes.gif")) == 3 * 50
    code, out, _ = run(capsys, *argv)
    assert code == 0 and "sb3-magail-demo-2/curves.png" in out  # the first run's files are kept


def test_train_expert_writes_here_and_says_how_to_bundle(capsys, in_tmp):
    """coop-comm's default expert is analytic, so its MACK checkpoint is the `expert="mack"` one, and the printed
    `make_expert` call is one that loads it; the curve is named after the checkpoint, so seeds do not collide."""
    from sb3_magail.experts import make_expert

    before = sorted(p.name for p in CHECKPOINT_DIR.iterdir())
    (in_tmp / "tiny.yml").write_text(TINY_MACK)
    code, out, _ = run(capsys, "train-expert", "coop-comm", "--timesteps", "200", "--hyperparams", "tiny.yml")
    assert code == 0
    assert (in_tmp / "mack-coop-comm.zip").exists() and (in_tmp / "mack-coop-comm.csv").exists()
    assert sorted(p.name for p in CHECKPOINT_DIR.iterdir()) == before
    assert "to make it the bundled MACK expert of coop-comm (make_expert('coop-comm', expert='mack')" in out
    assert str(CHECKPOINT_DIR / "coop-comm-mack.zip") in out
    call = "make_expert('coop-comm', expert='mack', checkpoint='mack-coop-comm.zip')"
    assert call in out and make_expert("coop-comm", expert="mack", checkpoint="mack-coop-comm.zip") is not None
    for seed in ("0", "1"):
        argv = ["train-expert", "coop-comm", "--timesteps", "200", "--hyperparams", "tiny.yml", "--seed", seed]
        code, _, _ = run(capsys, *argv, "--out", f"runs/s-{seed}.zip")
        assert code == 0 and (in_tmp / "runs" / f"s-{seed}.csv").exists()
    # a task whose default expert is MACK: the default checkpoint
    (in_tmp / "tiny-keep-away.yml").write_text(TINY_MACK.replace("coop-comm:", "keep-away:"))
    code, out, _ = run(capsys, "train-expert", "keep-away", "--timesteps", "200", "--hyperparams", "tiny-keep-away.yml")
    assert code == 0 and str(CHECKPOINT_DIR / "keep-away.zip") in out and "make_expert('keep-away', checkpoint=" in out


# ------------------------------------------------------------------------------------------------------
# train / evaluate / render / plot
def test_train_magail_from_a_zoo_format_file(magail_run):
    run_dir, model_path = magail_run
    model = MAGAIL.load(model_path)
    assert model.num_timesteps >= 300
    assert model.n_steps == 5 and model.bc_pretrain_steps == 20
    assert model.learning_rate(1.0) == pytest.approx(0.25) and model.learning_rate(0.5) == pytest.approx(0.125)
    assert (run_dir / "progress.csv").exists() and (run_dir / "config.yml").exists()
    header = (run_dir / "progress.csv").read_text().splitlines()[0]
    assert "time/total_timesteps" in header and "rollout/ep_rew_mean" in header


def test_train_refuses_to_overwrite(capsys, magail_run):
    run_dir, _ = magail_run
    code, _, err = run(capsys, "train", "--algo", "magail", "--task", "coop-comm", "--run-dir", str(run_dir))
    assert_one_line_error(code, err, "exists; pass --overwrite")


def test_train_mack_then_evaluate_and_wrong_task(capsys, in_tmp):
    (in_tmp / "tiny.yml").write_text(TINY_MACK)
    code, out, _ = run(
        capsys, "train", "--algo", "mack", "--task", "coop-comm", "--hyperparams", "tiny.yml", "--out", "m.zip"
    )
    assert code == 0 and (in_tmp / "m.zip").exists()
    assert (in_tmp / "runs" / "mack-coop-comm-seed0" / "progress.csv").exists()
    code, out, _ = run(capsys, "evaluate", "m.zip", "--task", "coop-comm", "--episodes", "2", "--json", "r.json")
    assert code == 0 and "| team |" in out
    assert json.loads((in_tmp / "r.json").read_text())["episodes"] == 2
    code, _, err = run(capsys, "evaluate", "m.zip", "--task", "coop-nav", "--episodes", "2")
    assert_one_line_error(code, err, "was trained on task 'coop-comm', not 'coop-nav'")


def test_evaluate_expert_random_and_cross_play(capsys, in_tmp):
    code, expert, _ = run(capsys, "evaluate", "expert", "--task", "coop-comm", "--episodes", "4")
    assert code == 0
    code, random, _ = run(capsys, "evaluate", "random", "--task", "coop-comm", "--episodes", "4")
    assert code == 0

    def team(text: str) -> float:
        return float(next(line for line in text.splitlines() if line.startswith("| team |")).split("|")[2])

    assert team(expert) > team(random) + 20  # the analytic expert is far better than random
    code, out, _ = run(capsys, "evaluate", "adversary=expert", "agent=random", "--task", "keep-away", "--episodes", "2")
    assert code == 0 and "adversary_0" in out and "agent_0" in out


@pytest.mark.parametrize("backend", ["batched", "pettingzoo"])
def test_render_writes_a_readable_gif_with_one_frame_per_step(capsys, in_tmp, magail_run, backend):
    _, model_path = magail_run
    argv = ["render", str(model_path), "--task", "coop-comm", "--out", "run.gif", "--episodes", "2", "--size", "64"]
    code, out, _ = run(capsys, *argv, "--backend", backend)
    assert code == 0
    frames = imageio.mimread(in_tmp / "run.gif")
    assert len(frames) == 2 * 50  # two 50-step episodes
    assert frames[0].shape[:2] == (64, 64)
    code, _, err = run(capsys, *argv)
    assert_one_line_error(code, err, "run.gif exists")


def test_render_mp4(capsys, in_tmp):
    code, _, _ = run(capsys, "render", "random", "--task", "coop-nav", "--out", "r.mp4", "--episodes", "1")
    assert code == 0
    assert len(imageio.mimread(in_tmp / "r.mp4", memtest=False)) == 50


def test_render_png_strip(capsys, in_tmp):
    argv = ["render", "expert", "--task", "coop-nav", "--out", "s.png", "--episodes", "1", "--size", "40"]
    code, _, _ = run(capsys, *argv, "--strip", "3")
    assert code == 0
    assert imageio.imread(in_tmp / "s.png").shape == (40, 3 * 40 + 2 * 4, 3)  # three frames, two gaps


def test_plot_writes_a_png(capsys, magail_run, tmp_path):
    run_dir, _ = magail_run
    out = tmp_path / "curves.png"
    code, text, _ = run(capsys, "plot", str(run_dir), "--out", str(out))
    assert code == 0
    image = imageio.imread(out)
    assert image.ndim == 3 and image.shape[1] > image.shape[0] > 100  # two panels side by side


# ------------------------------------------------------------------------------------------------------
# the zoo format of zoo_configs/*.yml
def test_zoo_format_values():
    hp = parse_hyperparams(
        {
            "n_timesteps": 1e5,
            "learning_rate": "lin_0.1",
            "policy_kwargs": "dict(net_arch=dict(pi=[64, 64], vf=[128]), activation_fn=nn.ReLU, ortho_init=False)",
            "kfac_kwargs": {"kl_clip": 0.1},
        }
    )
    assert hp["n_timesteps"] == 100_000 and isinstance(hp["n_timesteps"], int)
    assert hp["learning_rate"](1.0) == pytest.approx(0.1) and hp["learning_rate"](0.0) == pytest.approx(0.0)
    assert hp["policy_kwargs"] == {
        "net_arch": {"pi": [64, 64], "vf": [128]},
        "activation_fn": nn.ReLU,
        "ortho_init": False,
    }
    assert hp["kfac_kwargs"] == {"kl_clip": 0.1}
    assert parse_hyperparams({"learning_rate": 0.5})["learning_rate"] == 0.5  # a number stays a number


@pytest.mark.parametrize(
    ("entry", "match"),
    [
        ({"learning_rate": "exp_0.1"}, "lin_<initial value>"),
        ({"policy_kwargs": "__import__('os').system('true')"}, "only dict"),
        ({"policy_kwargs": "dict(net_arch=[64"}, "not a Python expression"),
        ({"policy_kwargs": "[64, 64]"}, "must be a dict"),
        ({"policy_kwargs": "dict(activation_fn=os.system)"}, "not a torch.nn class"),
        ({"n_envs": 0}, "positive whole number"),
    ],
)
def test_zoo_format_rejects(entry, match):
    with pytest.raises(ValueError, match=match):
        parse_hyperparams(entry)


def test_zoo_configs_parse():
    from sb3_magail.envs import PARTICLE_TASKS
    from sb3_magail.training import load_hyperparams

    for task in PARTICLE_TASKS:
        for algo in ("mack", "magail"):
            hp = load_hyperparams(algo, task)
            assert isinstance(hp["n_timesteps"], int) and isinstance(hp.get("policy_kwargs", {}), dict)


# ------------------------------------------------------------------------------------------------------
# issue 36: --threads, --env, and the small CLI defects of item 7
def test_threads_default_is_one_and_sets_torch(capsys):
    import torch

    parser = cli.build_parser()
    assert parser.parse_args(["tasks"]).threads == 1
    assert parser.parse_args(["evaluate", "random", "--task", "coop-comm", "--threads", "0"]).threads == 0
    before = torch.get_num_threads()
    try:
        assert run(capsys, "tasks", "--threads", "2")[0] == 0
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
    code, _, err = run(capsys, "tasks", "--threads", "-1")
    assert_one_line_error(code, err, "expected a whole number >= 0, got '-1'")


def test_a_bad_hyperparameter_key_is_one_line(capsys, in_tmp):
    (in_tmp / "bad.yml").write_text(TINY.replace("n_steps: 5", "n_stepz: 5"))
    code, _, err = run(capsys, "train", "--algo", "magail", "--task", "coop-comm", "--hyperparams", "bad.yml")
    assert_one_line_error(code, err, "has keys that are not MAGAIL keywords: ['n_stepz']")
    assert not (in_tmp / "runs").exists()  # refused before anything is written
    code, _, err = run(capsys, "train-expert", "coop-comm", "--hyperparams", "bad.yml")
    assert_one_line_error(code, err, "not MACK keywords: ['bc_pretrain_steps', 'n_stepz']")
    code, _, err = run(capsys, "train", "--algo", "mack", "--task", "coop-nav", "--hyperparams", "bad.yml")
    assert_one_line_error(code, err, "has no entry for task 'coop-nav'")


def test_an_interrupted_run_does_not_block_its_rerun_but_a_finished_one_does(capsys, in_tmp, monkeypatch):
    import yaml
    from stable_baselines3.common.callbacks import BaseCallback

    from sb3_magail.mack.mack import MACK

    class Interrupt(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 60:
                raise KeyboardInterrupt
            return True

    (in_tmp / "tiny.yml").write_text(TINY_MACK)
    argv = ["train", "--algo", "mack", "--task", "coop-comm", "--hyperparams", "tiny.yml", "--no-progress"]
    learn = MACK.learn
    monkeypatch.setattr(MACK, "learn", lambda self, *a, **k: learn(self, *a, **{**k, "callback": Interrupt()}))
    code, _, err = run(capsys, *argv, "--timesteps", "200")
    assert code == 130 and "interrupted" in err
    run_dir = in_tmp / "runs" / "mack-coop-comm-seed0"
    assert (run_dir / "progress.csv").exists() and not (run_dir / "model.zip").exists()
    assert yaml.safe_load((run_dir / "config.yml").read_text())["status"] == "interrupted"
    monkeypatch.setattr(MACK, "learn", learn)
    code, out, _ = run(capsys, *argv, "--timesteps", "100")
    assert code == 0 and "replacing the partial log of an interrupted run" in out
    assert yaml.safe_load((run_dir / "config.yml").read_text())["status"] == "finished"
    code, _, err = run(capsys, *argv, "--timesteps", "100", "--out", "elsewhere.zip")
    assert_one_line_error(code, err, "progress.csv exists (a finished run); pass --overwrite")
    assert run(capsys, *argv, "--timesteps", "100", "--overwrite")[0] == 0


def test_render_help_says_what_backend_means(capsys):
    code, out, _ = run(capsys, "render", "--help")
    text = " ".join(out.split())
    assert code == 0
    assert (
        "--backend {pettingzoo,batched} whose frames: 'batched' draws the simulator's own state in mpe2's colours "
        "(the particle tasks), 'pettingzoo' records the game's own render(); default: batched for the particle "
        "tasks, else pettingzoo" in text
    )


def test_collect_takes_task_and_the_positional_still_works(capsys, in_tmp):
    code, out, err = run(capsys, "collect", "--task", "coop-comm", "--episodes", "2", "--n-envs", "2", "--out", "a.npz")
    assert code == 0 and (in_tmp / "a.npz").exists() and "deprecated" not in err
    code, _, err = run(capsys, "collect", "coop-comm", "--episodes", "2", "--n-envs", "2", "--out", "b.npz")
    assert code == 0 and (in_tmp / "b.npz").exists()
    assert "the positional TASK is deprecated; write `sb3-magail collect --task coop-comm`" in err
    code, _, err = run(capsys, "collect", "coop-comm", "--task", "coop-nav", "--out", "c.npz")
    assert_one_line_error(code, err, "give the game once")
    code, _, err = run(capsys, "collect", "--out", "c.npz")
    assert_one_line_error(code, err, "name the game: --task TASK")


GAME = "mpe2.simple_crypto_v3:parallel_env"


def test_a_game_outside_the_registry_end_to_end(capsys, in_tmp):
    (in_tmp / "own.yml").write_text(f'"{GAME}":\n  n_envs: 2\n  n_steps: 5\n')
    train = ["train", "--algo", "mack", "--env", GAME, "--hyperparams", "own.yml", "--timesteps", "50"]
    code, out, _ = run(capsys, *train, "--out", "own.zip", "--no-progress")
    assert code == 0 and f"next: sb3-magail evaluate own.zip --env {GAME}" in out
    assert (in_tmp / "runs" / "mack-mpe2.simple_crypto_v3-parallel_env-seed0" / "progress.csv").exists()
    code, out, _ = run(capsys, "evaluate", "own.zip", "--env", GAME, "--episodes", "2")
    assert code == 0 and "| team |" in out and "alice_0" in out
    code, out, _ = run(capsys, "collect", "--env", GAME, "--model", "own.zip", "--episodes", "2", "--out", "d.npz")
    assert code == 0 and (in_tmp / "d.npz").exists()
    code, _, err = run(capsys, "evaluate", "expert", "--env", GAME)
    assert_one_line_error(code, err, "'expert' plays the registered tasks")
    code, _, err = run(capsys, "collect", "--env", GAME)
    assert_one_line_error(code, err, "pass --model MODEL.zip")
    code, _, err = run(capsys, "evaluate", "random", "--env", "mpe2.simple_crypto_v3:no_such")
    assert_one_line_error(code, err, "has no attribute 'no_such'")
    code, _, err = run(capsys, "evaluate", "random", "--env", GAME, "--task", "coop-comm")
    assert code == 2 and "not allowed with argument" in err


def test_render_a_game_outside_the_registry(capsys, in_tmp):
    argv = ["render", "random", "--env", GAME, "--out", "own.gif", "--episodes", "1", "--size", "32"]
    code, out, _ = run(capsys, *argv)
    assert code == 0 and "(pettingzoo)" in out
    assert len(imageio.mimread(in_tmp / "own.gif")) == 25  # simple_crypto's 25-step episode, one frame per step
    code, _, err = run(capsys, *argv, "--overwrite", "--backend", "batched")
    assert_one_line_error(code, err, "the batched backend draws the particle tasks")
