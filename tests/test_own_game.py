"""A newcomer's first hour (issue 36): your own game at evaluation, the install's promises, messages.

Each test goes through the public API as a user would call it.
"""

from __future__ import annotations

import configparser
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from sb3_magail import MACK, MAGAIL
from sb3_magail.envs import make_vec_env
from sb3_magail.envs.factory import resolve_factory
from sb3_magail.evaluation import TeamEvalCallback, cross_play, evaluate, policy_owners
from sb3_magail.render import render_episodes, write_video

ROOT = Path(__file__).resolve().parent.parent


def adversary_game(render_mode=None):
    """Your own game, as docs/your-own-game.md writes it: a factory that takes a render_mode keyword."""
    from mpe2 import simple_adversary_v3

    return simple_adversary_v3.parallel_env(max_cycles=6, continuous_actions=False, render_mode=render_mode)


def adversary_game_without_render_mode():
    from mpe2 import simple_adversary_v3

    return simple_adversary_v3.parallel_env(max_cycles=6, continuous_actions=False)


# --- "module:factory" ----------------------------------------------------------------------------------
def test_resolve_factory_finds_a_module_attribute_a_nested_one_and_a_file(tmp_path, monkeypatch):
    from mpe2 import simple_adversary_v3

    assert resolve_factory("mpe2.simple_adversary_v3:parallel_env") is simple_adversary_v3.parallel_env
    assert resolve_factory("test_own_game:adversary_game") is adversary_game  # tests/ is on sys.path
    (tmp_path / "my_tug_game.py").write_text(
        textwrap.dedent(
            """
            class Games:
                @staticmethod
                def tug():
                    from test_crossplay import TugGame

                    return TugGame()
            """
        )
    )
    build = resolve_factory(f"{tmp_path / 'my_tug_game.py'}:Games.tug")
    assert make_vec_env(build, n_envs=2).agent_layout.agent_ids == ("adversary_0", "agent_0")
    # a module of the current directory is found, as `python -m` would find it
    (tmp_path / "here_game.py").write_text("def make():\n    return None\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    assert resolve_factory("here_game:make").__name__ == "make"


@pytest.mark.parametrize(
    "spec, error, match",
    [
        ("mpe2.simple_adversary_v3", ValueError, r"expected 'module:factory'"),
        ("mpe2.simple_adversary_v3:", ValueError, r"expected 'module:factory'"),
        ("mpe2.simple_adversary_v3:parallel-env", ValueError, r"is not a Python name"),
        ("no_such_module_xyz:make", ModuleNotFoundError, r"no module named 'no_such_module_xyz'.*PYTHONPATH"),
        ("mpe2.simple_adversary_v3:paralel_env", AttributeError, r"has no attribute 'paralel_env'.*parallel_env"),
        ("mpe2.simple_adversary_v3:__name__", TypeError, r"names a str, not a callable"),
        ("missing/dir/game.py:make", FileNotFoundError, r"no Python file"),
    ],
)
def test_resolve_factory_says_what_is_wrong(spec, error, match):
    with pytest.raises(error, match=match):
        resolve_factory(spec)


def test_resolve_factory_shows_a_broken_modules_own_import_error(tmp_path, monkeypatch):
    (tmp_path / "broken_game.py").write_text("import not_installed_dependency_xyz\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ModuleNotFoundError, match="not_installed_dependency_xyz") as info:
        resolve_factory("broken_game:make")
    assert "PYTHONPATH" not in str(info.value)  # the module was found; its own import failed


# --- render_episodes and cross_play take a factory, as evaluate does -----------------------------------
def test_render_episodes_takes_your_own_game():
    frames = render_episodes("random", adversary_game, n_episodes=2, seed=0, size=48)
    assert len(frames) == 2 * 6 and frames[0].shape == (48, 48, 3) and frames[0].dtype == np.uint8
    venv = make_vec_env(adversary_game, n_envs=1, render_mode="rgb_array")
    assert len(render_episodes("random", venv, n_episodes=1, size=32)) == 6
    venv.close()


def test_render_episodes_explains_what_a_factory_needs():
    with pytest.raises(ValueError, match=r"render_mode=None; frames need render_mode='rgb_array'"):
        render_episodes("random", adversary_game_without_render_mode, size=32)
    # a factory without the keyword can still be given one explicitly
    frames = render_episodes("random", adversary_game, size=32, render_mode="rgb_array")
    assert len(frames) == 6
    with pytest.raises(ValueError, match="batched backend simulates the registered particle tasks only"):
        render_episodes("random", adversary_game, backend="batched")
    with pytest.raises(TypeError, match="render_episodes takes a task id, a callable"):
        render_episodes("random", 42)


def test_render_refuses_a_model_of_another_game():
    model = MACK("MlpPolicy", make_vec_env("coop-nav", n_envs=1, backend="batched"), n_steps=5)
    with pytest.raises(ValueError, match="cannot play a game with agents"):
        render_episodes(model, adversary_game, size=32)


def test_cross_play_takes_your_own_game():
    from test_crossplay import SIDES, Constant, TugGame

    cell = cross_play(Constant(1), Constant(0), TugGame, n_episodes=4, n_envs=2, sides=SIDES)
    venv = make_vec_env(TugGame, n_envs=2)
    same = cross_play(Constant(1), Constant(0), venv, n_episodes=4, sides=SIDES)
    venv.close()
    assert cell.agent_return == same.agent_return == pytest.approx(5.0)
    assert cell.expert_return is None  # no registered task, no references
    with pytest.raises(ValueError, match=r"not a registered task, so nothing declares its sides: pass sides="):
        cross_play(Constant(1), Constant(0), TugGame, n_episodes=2)
    with pytest.raises(TypeError, match="cross_play takes what evaluate takes"):
        cross_play(Constant(1), Constant(0), 3.5)


def test_cross_play_on_a_factory_plays_the_same_episodes_as_evaluate():
    sides = (("adversary",), ("agent",))
    cell = cross_play("random", "random", adversary_game, n_episodes=4, n_envs=2, seed=3, sides=sides)
    direct = evaluate({"adversary": "random", "agent": "random"}, adversary_game, n_episodes=4, n_envs=2, seed=3)
    np.testing.assert_array_equal(cell.evaluation.episode_returns, direct.episode_returns)


# --- roles and agent ids --------------------------------------------------------------------------------
def test_predator_prey_policies_by_role_or_by_agent_id():
    kw = dict(n_episodes=4, n_envs=2, backend="batched", seed=0)
    by_role = evaluate({"predator": "random", "prey": "random"}, "predator-prey", **kw)
    ids = {f"adversary_{i}": "random" for i in range(3)} | {"agent_0": "random"}
    by_id = evaluate(ids, "predator-prey", **kw)
    np.testing.assert_array_equal(by_role.episode_returns, by_id.episode_returns)
    mixed = evaluate({"predator": "random", "agent_0": "random"}, "predator-prey", **kw)
    np.testing.assert_array_equal(mixed.episode_returns, by_id.episode_returns)


def test_an_unknown_key_lists_agent_ids_and_roles():
    with pytest.raises(KeyError, match=r"'adversary' is neither an agent id nor a role of task 'predator-prey'") as e:
        evaluate({"adversary": "random", "agent": "random"}, "predator-prey", n_episodes=1, backend="batched")
    message = str(e.value)
    assert "'adversary_0', 'adversary_1', 'adversary_2', 'agent_0'" in message and "'predator', 'prey'" in message
    assert "adversary_0: predator" in message and "agent_0: prey" in message
    layout = make_vec_env("predator-prey", backend="batched").agent_layout
    with pytest.raises(ValueError, match=r"no policy given for agents \['agent_0'\].*agent_0: prey"):
        policy_owners(layout, ["predator"])
    assert policy_owners(layout, ["predator", "agent_0"]) == ("predator", "predator", "predator", "agent_0")


def test_zero_sum_without_sides_says_how_to_pass_them():
    venv = make_vec_env(adversary_game, n_envs=2)
    with pytest.raises(
        ValueError, match=r"not a registered task, so nothing declares its sides: pass disc_kwargs=\{\"sides"
    ):
        MAGAIL("MlpPolicy", venv, discriminator="zero-sum")
    with pytest.raises(ValueError, match=r"roles \['adversary', 'agent'\]"):
        MAGAIL("MlpPolicy", venv, discriminator="zero-sum")


# --- small defects --------------------------------------------------------------------------------------
def test_discriminator_reward_wrapper_defaults_to_magails_logd():
    import torch as th

    from sb3_magail.magail import DiscriminatorRewardWrapper
    from sb3_magail.magail.discriminators import CentralizedDiscriminator, JointSamples

    venv = make_vec_env("coop-comm", n_envs=2, backend="batched", seed=0)
    disc = CentralizedDiscriminator(venv.agent_layout)
    wrapped = DiscriminatorRewardWrapper(venv, disc)
    obs = wrapped.reset()
    actions = np.zeros(venv.num_envs, dtype=np.int64)
    _, rewards, _, _ = wrapped.step(actions)
    applied = venv.agent_layout.applied_actions(actions)
    logd = disc.reward(JointSamples(th.as_tensor(obs), th.as_tensor(applied)), "logd").numpy()
    np.testing.assert_allclose(rewards, logd, rtol=1e-6)
    assert (rewards <= 0).all()  # log D, bounded above by 0 (gail's -log(1 - D) is >= 0)
    assert MAGAIL("MlpPolicy", venv, demonstrations="coop-comm").reward_transform == "logd"


def test_team_eval_callback_prints_the_score_once(capsys):
    venv = make_vec_env("coop-nav", n_envs=2, backend="batched", seed=0)
    model = MACK("MlpPolicy", venv, n_steps=5, seed=0)
    model.learn(10, callback=TeamEvalCallback("coop-nav", n_eval_episodes=2, eval_freq=5, seed=0))
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("Eval ")]
    assert len(lines) == 1
    assert lines[0].count("team") == 1 and lines[0].count("+/-") == 1
    assert "over 2 episodes (per agent: agent_0 " in lines[0]


# --- the install's promises -----------------------------------------------------------------------------
def test_the_core_install_has_what_the_readme_promises():
    setup = configparser.ConfigParser()
    setup.read(ROOT / "setup.cfg")
    core = {line.split(">")[0].split("=")[0].strip() for line in setup["options"]["install_requires"].splitlines()}
    assert {"tensorboard", "tqdm", "rich", "matplotlib", "imageio"} <= core
    extras = setup["options.extras_require"]
    assert "imageio-ffmpeg" in extras["video"] and "pettingzoo[sisl]" in extras["sisl"]
    assert "myst-nb" in extras["docs"]


def test_tensorboard_log_and_progress_bar_work_out_of_the_box(tmp_path, capsys):
    venv = make_vec_env("coop-nav", n_envs=2, backend="batched", seed=0)
    model = MACK("MlpPolicy", venv, n_steps=5, tensorboard_log=str(tmp_path), seed=0)
    model.learn(20, progress_bar=True)
    assert list(tmp_path.rglob("events.out.tfevents.*"))


def test_mp4_without_imageio_ffmpeg_names_the_extra(tmp_path, monkeypatch):
    frames = [np.zeros((16, 16, 3), np.uint8)] * 2
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # as if it were not installed
    with pytest.raises(ImportError, match=r"writing \.mp4 videos .*pip install 'sb3-magail\[video\]'") as info:
        write_video(frames, tmp_path / "x.mp4")
    assert "``" not in str(info.value)
    assert write_video(frames, tmp_path / "x.gif").endswith("x.gif")  # a GIF needs nothing more


def test_multiwalker_without_box2d_names_the_sisl_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "Box2D", None)
    with pytest.raises(
        ImportError, match=r"the multiwalker tasks need\(s\) .*'Box2D'.*pip install 'sb3-magail\[sisl\]'"
    ):
        make_vec_env("multiwalker-easy")


def test_a_missing_core_dependency_says_reinstall():
    from sb3_magail.common.optional import require

    with pytest.raises(
        ImportError, match=r"need\(s\) the dependency 'no_such_core_module_xyz'.*it is a core dependency"
    ):
        require("no_such_core_module_xyz", "core", "a test")


# --- learning curves ------------------------------------------------------------------------------------
def _fake_run(folder: Path, config: str | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    lines = ["time/total_timesteps,rollout/ep_rew_mean,rollout/ep_rew_wrapped_mean"]
    lines += [f"{100 * k},{-30 + k},{-40 - 10 * k}" for k in range(1, 6)]
    (folder / "progress.csv").write_text("\n".join(lines) + "\n")
    if config is not None:
        (folder / "config.yml").write_text(config)
    return folder


@pytest.fixture
def drawn(monkeypatch):
    """The figure titles and y labels plot_run sets."""
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    texts: dict[str, list[str]] = {"suptitle": [], "title": [], "ylabel": []}
    for cls, name, key in (
        (Figure, "suptitle", "suptitle"),
        (Axes, "set_title", "title"),
        (Axes, "set_ylabel", "ylabel"),
    ):
        original = getattr(cls, name)

        def spy(self, text, *args, _original=original, _key=key, **kwargs):
            texts[_key].append(text)
            return _original(self, text, *args, **kwargs)

        monkeypatch.setattr(cls, name, spy)
    return texts


def test_plot_run_leaves_the_users_backend_and_figures_alone(tmp_path):
    import matplotlib
    import matplotlib.pyplot as plt

    from sb3_magail.plotting import plot_run

    before = matplotlib.get_backend()
    matplotlib.use("svg")  # the user's choice, which a library must not change
    try:
        open_figures = plt.get_fignums()
        out = plot_run(_fake_run(tmp_path / "run"))
        assert matplotlib.get_backend() == "svg" and plt.get_fignums() == open_figures
        assert Path(out).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    finally:
        matplotlib.use(before)


def test_plot_titles_name_the_run_not_a_temporary_folder(tmp_path, monkeypatch, drawn):
    from sb3_magail.plotting import plot_run

    plot_run(_fake_run(tmp_path / "tmpab12cd"))  # a temporary folder's generated name says nothing
    plot_run(_fake_run(tmp_path / "trained", "algo: magail\ntask: coop-comm\nseed: 3\nhyperparams: {}\n"))
    monkeypatch.setattr("tempfile.tempdir", str(ROOT / "no-such-temp-root"))
    plot_run(_fake_run(tmp_path / "my-run"))  # a folder of the user's: its own name
    plot_run(_fake_run(tmp_path / "given"), title="MAGAIL (centralized) on coop-comm")
    assert drawn["suptitle"] == ["learning curves", "MAGAIL on coop-comm, seed 3", "my-run", drawn["suptitle"][3]]
    assert drawn["suptitle"][3] == "MAGAIL (centralized) on coop-comm"


def test_the_discriminator_reward_panel_says_how_to_read_it(tmp_path, drawn):
    from sb3_magail.plotting import plot_run

    plot_run(_fake_run(tmp_path / "a"))  # MAGAIL's default transform
    assert "sum of log D per episode (at most 0)" in drawn["ylabel"]
    assert any("falls as the discriminator" in t and "gets better" in t for t in drawn["title"])
    plot_run(_fake_run(tmp_path / "b", "algo: magail\ntask: keep-away\nhyperparams: {reward: 2d-1}\n"))
    assert "sum of 2D - 1 per episode" in drawn["ylabel"]
    with pytest.raises(ValueError, match="unknown reward transform 'log'"):
        plot_run(_fake_run(tmp_path / "c"), reward="log")


# --- the demo -------------------------------------------------------------------------------------------
def test_the_demo_table_says_why_magail_can_sit_below_a_saturated_bc():
    from sb3_magail.demo import DemoRow, format_table
    from sb3_magail.evaluation import EvaluationResult

    def row(name, value):
        result = EvaluationResult(("a",), np.full((2, 1), value), np.full(2, 50))
        return DemoRow(name, result, value)

    saturated = format_table([row("expert", 1.0), row("MAGAIL (centralized)", 0.983), row("BC", 0.997)], 2)
    assert "MAGAIL below BC (0.983 < 0.997) is expected here" in saturated and "docs/generator.md" in saturated
    assert "sampled actions" in saturated
    below = format_table([row("expert", 1.0), row("MAGAIL (centralized)", 0.9), row("BC", 0.5)], 2)
    assert "is expected here" not in below and "docs/reproduction.md" in below


def test_the_demo_never_overwrites_an_earlier_run(tmp_path):
    from sb3_magail.demo import run_demo

    (tmp_path / "curves.png").write_bytes(b"an earlier run")
    with pytest.raises(FileExistsError, match=r"already holds \['curves.png'\] of an earlier run"):
        run_demo(out_dir=str(tmp_path), timesteps=100, verbose=0)
    assert (tmp_path / "curves.png").read_bytes() == b"an earlier run"
    assert "/sb3-magail-demo/" in (ROOT / ".gitignore").read_text().splitlines()
