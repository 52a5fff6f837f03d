"""What a new user trips over (issue 18): each test uses the public API the way the issue's examples do."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3.common.vec_env import VecNormalize

from sb3_magail import MACK, MAGAIL
from sb3_magail.data import load_demonstrations
from sb3_magail.envs import get_task, make_vec_env
from sb3_magail.envs.toy import CoordinationGame
from sb3_magail.evaluation import TeamEvalCallback, evaluate, predict_game

ROOT = Path(__file__).resolve().parent.parent
TINY_MAGAIL = dict(bc_pretrain_steps=20, n_steps=5, disc_batch_size=50, n_disc_updates=1, vf_warmup_updates=0)


def toy_factory():
    return CoordinationGame(n_agents=2, n_actions=3, episode_length=5)


def adversary_factory():
    from mpe2 import simple_adversary_v3

    return simple_adversary_v3.parallel_env(max_cycles=10)


@pytest.fixture(scope="module")
def comm_demos():
    return load_demonstrations("coop-comm", n_episodes=10)


@pytest.fixture(scope="module")
def mack_zip(tmp_path_factory):
    path = tmp_path_factory.mktemp("mack") / "mack-predator-prey.zip"
    model = MACK("MlpPolicy", make_vec_env("predator-prey", n_envs=2, backend="batched", seed=0), n_steps=5, seed=0)
    model.learn(20).save(path)
    return path


@pytest.fixture(scope="module")
def magail_zip(tmp_path_factory):
    path = tmp_path_factory.mktemp("magail") / "magail-predator-prey.zip"
    venv = make_vec_env("predator-prey", n_envs=2, backend="batched", seed=0)
    model = MAGAIL("MlpPolicy", venv, demonstrations=load_demonstrations("predator-prey", 4), seed=0, **TINY_MAGAIL)
    model.learn(20).save(path)
    return path


# 1. VecNormalize --------------------------------------------------------------------------------------
def test_magail_plain_vecenv_still_trains(comm_demos):
    venv = make_vec_env("coop-comm", n_envs=2, backend="batched", seed=0)
    model = MAGAIL("MlpPolicy", venv, demonstrations=comm_demos, seed=0, **TINY_MAGAIL).learn(20)
    assert model.num_timesteps >= 20 and model.bc_done


@pytest.mark.parametrize("norm_obs, norm_reward", [(True, True), (True, False), (False, True)])
def test_magail_refuses_vecnormalize(comm_demos, tmp_path, norm_obs, norm_reward):
    venv = make_vec_env("coop-comm", n_envs=2, backend="batched", seed=0)
    wrapped = VecNormalize(venv, norm_obs=norm_obs, norm_reward=norm_reward)
    with pytest.raises(TypeError, match="MAGAIL does not train under VecNormalize: the demonstrations are raw"):
        MAGAIL("MlpPolicy", wrapped, demonstrations=comm_demos, **TINY_MAGAIL)
    # nor by the other doors: set_env and load(env=...)
    model = MAGAIL("MlpPolicy", venv, demonstrations=comm_demos, **TINY_MAGAIL)
    with pytest.raises(TypeError, match="VecNormalize"):
        model.set_env(wrapped)
    model.save(tmp_path / "m.zip")
    with pytest.raises(TypeError, match="VecNormalize"):
        MAGAIL.load(tmp_path / "m.zip", env=wrapped)


# 2. budgets -------------------------------------------------------------------------------------------
@pytest.fixture
def tiny_zoo(monkeypatch, tmp_path_factory):
    """coop-comm's zoo entry with a 40-step budget (the real one is 1e6)."""
    import yaml

    from sb3_magail.common.config import CONFIGS_ENV

    entry = {"backend": "batched", "n_envs": 2, "n_timesteps": 40, "policy": "MlpPolicy", **TINY_MAGAIL}
    folder = tmp_path_factory.mktemp("zoo")
    (folder / "magail.yml").write_text(yaml.safe_dump({"coop-comm": entry}))
    monkeypatch.setenv(CONFIGS_ENV, str(folder))


def test_learn_without_budget_on_a_task_id_runs_the_zoo_budget_and_says_so(tiny_zoo, comm_demos, capsys):
    model = MAGAIL("MlpPolicy", "coop-comm", demonstrations=comm_demos, verbose=1).learn()
    assert 40 <= model.num_timesteps < 60
    assert "zoo_configs/magail.yml budget of 40 joint environment steps" in capsys.readouterr().out


def test_learn_without_budget_on_a_vecenv_needs_total_timesteps(tiny_zoo, comm_demos):
    venv = make_vec_env("coop-comm", n_envs=2, backend="batched")  # a registered task, but a VecEnv
    model = MAGAIL("MlpPolicy", venv, demonstrations=comm_demos, **TINY_MAGAIL)
    with pytest.raises(
        ValueError, match=r"needs total_timesteps: .*VecEnv, which gets the class defaults.*'coop-comm'"
    ):
        model.learn()
    assert model.num_timesteps == 0


# 3. loading -------------------------------------------------------------------------------------------
def test_load_across_classes_says_what_the_file_is(mack_zip, magail_zip):
    with pytest.raises(ValueError, match=r"is a MACK checkpoint .*MAGAIL\.load expects a MAGAIL checkpoint"):
        MAGAIL.load(mack_zip)
    with pytest.raises(ValueError, match=r"is a MAGAIL checkpoint .*MACK\.load expects a MACK checkpoint"):
        MACK.load(magail_zip)


def test_load_a_single_agent_sb3_zip_is_refused(tmp_path):
    from stable_baselines3 import PPO

    PPO("MlpPolicy", "CartPole-v1", n_steps=16, batch_size=16).save(tmp_path / "ppo.zip")
    with pytest.raises(ValueError, match="is not a sb3-magail checkpoint"):
        MACK.load(tmp_path / "ppo.zip")


def test_the_documented_transfer_between_mack_and_magail_works(mack_zip, magail_zip):
    venv = make_vec_env("predator-prey", n_envs=2, backend="batched", seed=1)
    obs = venv.reset()
    demos = load_demonstrations("predator-prey", 4)
    # MAGAIL from a MACK expert (the recipe of the error message)
    magail = MAGAIL("MlpPolicy", venv, demonstrations=demos, bc_pretrain_steps=0)
    magail.set_parameters({"policy": MACK.load(mack_zip).policy.state_dict()}, exact_match=False)
    expert = MACK.load(mack_zip)
    np.testing.assert_array_equal(
        magail.predict(obs, deterministic=True)[0], expert.predict(obs, deterministic=True)[0]
    )
    # MACK fine-tuning a MAGAIL policy
    mack = MACK("MlpPolicy", venv)
    mack.set_parameters({"policy": MAGAIL.load(magail_zip).policy.state_dict()}, exact_match=False)
    imitator = MAGAIL.load(magail_zip)
    np.testing.assert_array_equal(
        mack.predict(obs, deterministic=True)[0], imitator.predict(obs, deterministic=True)[0]
    )
    mack.learn(10)


def test_learn_after_load_without_env_says_so(magail_zip, mack_zip):
    with pytest.raises(ValueError, match=r"has no environment to learn in .*set_env"):
        MAGAIL.load(magail_zip).learn(100)
    with pytest.raises(ValueError, match=r"has no environment to learn in"):
        MACK.load(mack_zip).learn(100)
    model = MAGAIL.load(magail_zip, env=make_vec_env("predator-prey", n_envs=2, backend="batched"))
    model.learn(10, reset_num_timesteps=False)


def test_task_mismatch_is_named(mack_zip):
    model = MACK.load(mack_zip)
    with pytest.raises(ValueError, match=r"trained on task 'predator-prey' .* cannot play task 'coop-nav'"):
        evaluate(model, "coop-nav", n_episodes=2)
    with pytest.raises(ValueError, match=r"a model of task 'predator-prey' .*but env is task 'coop-nav'"):
        MACK.load(mack_zip, env=make_vec_env("coop-nav", n_envs=2))
    assert evaluate(model, "predator-prey", n_episodes=2, n_envs=2).n_episodes == 2


# 4. types and shapes ----------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [np.int64(2), np.int32(2), 2])
def test_make_vec_env_accepts_any_integral_count(n):
    venv = make_vec_env("coop-nav", n_envs=n, num_cpus=np.int64(0))
    assert venv.num_envs == 6 and type(venv.agent_layout.n_games) is int


@pytest.mark.parametrize("n", [2.0, True, np.float64(2), "2", 0])
def test_make_vec_env_rejects_non_integral_counts(n):
    with pytest.raises(ValueError, match="n_envs is the number of game copies and must be an integer >= 1"):
        make_vec_env("coop-nav", n_envs=n)


def test_predict_takes_whole_games_and_predict_game_takes_one(mack_zip):
    model = MACK.load(mack_zip)
    venv = make_vec_env("predator-prey", n_envs=3, backend="batched", seed=0)
    obs = venv.reset()
    assert model.predict(obs)[0].shape == (12,)  # 3 games x 4 agents
    with pytest.raises(ValueError, match=r"predict\(\) takes whole games: .*predict_game"):
        model.predict(obs[0])
    game = get_task("predator-prey").make_parallel_env()
    observations, _ = game.reset(seed=0)
    actions = predict_game(model, observations, deterministic=True)
    assert set(actions) == set(game.possible_agents)
    assert all(game.action_space(a).contains(np.int64(act)) for a, act in actions.items())
    padded = np.stack([model.agent_layout.pad_observation(a, observations[a]) for a in game.possible_agents])
    assert [actions[a] for a in game.possible_agents] == list(model.predict(padded, deterministic=True)[0])
    game.step(actions)
    with pytest.raises(KeyError, match=r"no observation for agents \['agent_0'\]"):
        predict_game(model, {a: o for a, o in observations.items() if a != "agent_0"})


def test_team_eval_callback_counts_games_and_logs_the_team_score(tmp_path, recwarn):
    venv = make_vec_env("coop-nav", n_envs=2, backend="batched", seed=0)
    model = MACK("MlpPolicy", venv, n_steps=5, seed=0)
    callback = TeamEvalCallback(
        "coop-nav", n_eval_episodes=3, eval_freq=5, log_path=str(tmp_path), best_model_save_path=str(tmp_path), seed=0
    )
    model.learn(20, callback=callback)  # 10 VecEnv steps: evaluations at calls 5 and 10
    logged = np.load(tmp_path / "evaluations.npz")
    assert logged["results"].shape == (2, 3)  # 3 games per evaluation, not 3 slot-episodes
    assert logged["agent_results"].shape == (2, 3, 3)
    np.testing.assert_allclose(logged["results"], logged["agent_results"].mean(axis=2))
    assert callback.last_mean_reward == pytest.approx(logged["results"][-1].mean())
    assert (tmp_path / "best_model.zip").exists()
    expected = evaluate(MACK.load(tmp_path / "best_model.zip"), "coop-nav", n_episodes=3, n_envs=3, deterministic=True)
    assert expected.team_mean == pytest.approx(callback.best_mean_reward)
    assert not [w for w in recwarn if "Monitor" in str(w.message)]


# 5. zero-sum sides on one's own game ------------------------------------------------------------------
@pytest.mark.parametrize(
    "sides",
    [[["adversary"], ["agent"]], [["adversary_0"], ["agent_0", "agent_1"]], [[0], [1, 2]], ["adversary", [1, 2]]],
)
def test_zero_sum_sides_by_role_id_or_index(sides):
    venv = make_vec_env(adversary_factory, n_envs=2, seed=0)
    model = MAGAIL("MlpPolicy", venv, discriminator="zero-sum", disc_kwargs={"sides": sides})
    assert model.discriminator.sides == [[0], [1, 2]]


@pytest.mark.parametrize("sides", [[["adversary"], ["agents"]], [["adversary"], ["adversary", "agent_0"]]])
def test_bad_sides_say_how_to_name_agents(sides):
    venv = make_vec_env(adversary_factory, n_envs=2, seed=0)
    with pytest.raises((KeyError, ValueError), match=r"role.*agent id.*index|agent index.*agent id.*role"):
        MAGAIL("MlpPolicy", venv, discriminator="zero-sum", disc_kwargs={"sides": sides})


# 6. evaluate accepts what make_vec_env accepts --------------------------------------------------------
def test_evaluate_accepts_a_pettingzoo_factory():
    result = evaluate("random", adversary_factory, n_episodes=4, n_envs=2, seed=0)
    assert result.agent_ids == ("adversary_0", "agent_0", "agent_1") and result.n_episodes == 4
    same = evaluate("random", make_vec_env(adversary_factory, n_envs=2), n_episodes=4, seed=0)
    np.testing.assert_array_equal(result.episode_returns, same.episode_returns)
    roles = evaluate("random", toy_factory, n_episodes=2, n_envs=2, roles={"player_0": "a", "player_1": "b"})
    assert roles.n_episodes == 2


# 8. subprocesses without a main guard -----------------------------------------------------------------
def test_num_cpus_without_main_guard_explains_the_guard(tmp_path):
    script = tmp_path / "no_guard.py"
    script.write_text(
        textwrap.dedent(
            """
            from sb3_magail.envs import make_vec_env
            venv = make_vec_env("coop-nav", n_envs=2, num_cpus=2)
            venv.close()
            """
        )
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    run = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120, env=env)
    assert run.returncode != 0
    last = run.stderr.strip().splitlines()[-1]
    assert last.startswith("RuntimeError: a worker process exited before building its games")
    assert 'if __name__ == "__main__":' in last and "SubprocVecEnv" in last
    # the guarded script works: tests/test_envs.py builds num_cpus=2 VecEnvs inside pytest


# 11. no Gymnasium-looking ids -------------------------------------------------------------------------
def test_no_gymnasium_style_aliases():
    from sb3_magail.envs import TASKS

    gym_like = re.compile(r"^[\w.-]+/[A-Z]\w*-v\d+$")
    for spec in TASKS.values():
        assert not [a for a in spec.aliases if gym_like.match(a)], spec.aliases
        for alias in spec.aliases:
            assert get_task(alias) is spec
    with pytest.raises(KeyError, match="unknown task 'sb3_magail/CoopNav-v0'"):
        get_task("sb3_magail/CoopNav-v0")


# 10. self-contained docs ------------------------------------------------------------------------------
_SKIP_DIRS = {".git", ".venv", "logs", "build", "dist", "__pycache__", ".pytest_cache", ".ruff_cache"}
_TEXT = {".py", ".md", ".cfg", ".toml", ".yml", ".yaml", ".txt", ".ipynb", ".cff", ".json", ".rst"}


def _project_text_files():
    for path in ROOT.rglob("*"):
        parts = set(path.relative_to(ROOT).parts)
        if parts & _SKIP_DIRS or any(p.endswith(".egg-info") for p in parts) or not path.is_file():
            continue
        if path.suffix in _TEXT or path.name in ("Makefile", "run"):
            yield path


def test_no_reference_to_files_outside_the_repository():
    # built from pieces so that this file does not match itself
    outside = re.compile("|".join([r"\bshared" + "/", "REFERENCE" + r"\.md", "/work" + "/", "seeds" + "/000_"]))
    files = list(_project_text_files())
    assert any(p.name == "README.md" for p in files) and any(p.name == "background.md" for p in files)
    hits = [
        f"{path.relative_to(ROOT)}:{n}: {line.strip()}"
        for path in files
        for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1)
        if outside.search(line)
    ]
    assert not hits, "files outside the repository are mentioned:\n" + "\n".join(hits)


# 12. bring your own game: docs/your-own-game.md runs as written -----------------------------------------
def test_your_own_game_page_runs(tmp_path, monkeypatch, capsys):
    page = (ROOT / "docs" / "your-own-game.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", page, flags=re.S)
    assert len(blocks) >= 8
    topics = ("roles=", "policy_sharing", "pad", "sides", "to_imitation_trajectories", "total_timesteps")
    for topic in (*topics, "render_episodes(imitator, make_game", "cross_play(imitator, expert, make_game"):
        assert topic in page, topic
    assert "docs/your-own-game.md" in (ROOT / "README.md").read_text()
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "your_own_game"}
    for k, block in enumerate(blocks):
        try:
            exec(compile(block, f"your-own-game.md block {k}", "exec"), namespace)
        except Exception as exc:
            raise AssertionError(f"block {k} of docs/your-own-game.md failed:\n{block}") from exc
    assert namespace["imitator"].discriminator.sides == [[0], [1, 2]]
    assert namespace["cell"].agent_side == ("agent",) and namespace["cell"].adversary_side == ("adversary",)
    assert (tmp_path / "simple-adversary.gif").exists()  # your own game, rendered
    assert namespace["game"].agents == []  # the raw-game loop played an episode to its end
    assert namespace["imitator"].num_timesteps > 1_000  # loaded, then trained again on the saved demonstrations
    assert "team" in capsys.readouterr().out
    # the command line on the same game, from a file that holds the guide's factory
    from sb3_magail.cli import main

    (tmp_path / "my_game.py").write_text(blocks[0])
    command = re.search(r"```bash\nsb3-magail (evaluate [^\n]*--env my_game\.py:make_game[^\n]*)\n```", page)
    assert command is not None
    assert main(command.group(1).split()) == 0
    assert "team" in capsys.readouterr().out
