"""The one config path (``sb3_magail.common.config``): find, load, split the env keys, build the VecEnv."""

from __future__ import annotations

import pytest

from sb3_magail.common.config import (
    CONFIGS_ENV,
    DEFAULT_BACKEND,
    DEFAULT_N_ENVS,
    ENV_KEYS,
    EnvConfig,
    check_keywords,
    load_hyperparams,
    load_task_config,
    split_env_keys,
    task_config,
)
from sb3_magail.errors import ConfigError, UnknownNameError, UserError


def test_split_env_keys_separates_the_games_from_the_keywords_with_one_set_of_defaults():
    env, keywords = split_env_keys({"n_envs": 4.0, "backend": "batched", "n_steps": 5, "env_kwargs": {"N": 2}})
    assert env == EnvConfig(backend="batched", n_envs=4, env_kwargs={"N": 2})
    assert keywords == {"n_steps": 5}
    env, keywords = split_env_keys({"gamma": 0.9})
    assert (env.backend, env.n_envs, env.n_timesteps, env.policy) == (
        DEFAULT_BACKEND,
        DEFAULT_N_ENVS,
        None,
        "MlpPolicy",
    )
    assert keywords == {"gamma": 0.9}
    assert set(ENV_KEYS) == {"backend", "n_envs", "n_timesteps", "policy", "env_kwargs"}
    assert env.override(n_envs=3, backend=None).n_envs == 3 and env.override(backend=None).backend == DEFAULT_BACKEND
    with pytest.raises(ConfigError, match="env_kwargs must be a mapping"):
        split_env_keys({"env_kwargs": [1, 2]})


def test_the_entry_builds_its_own_games():
    config = load_task_config("magail", "coop-comm")
    assert config.env.backend == "batched" and config.env.n_envs == 512 and config.env.n_timesteps > 0
    venv = config.env.make_vec_env("coop-comm", seed=0)
    assert venv.num_envs == 512 * 2 and venv.agent_layout.task_id == "coop-comm"
    venv.close()


def test_unknown_keywords_are_named_with_what_is_accepted():
    def init(self, policy, env, gamma=0.99, _init_setup_model=True):
        pass

    check_keywords(["gamma"], init, "here")
    with pytest.raises(ConfigError, match=r"here has keys that are not init keywords: \['gama'\]; init takes "):
        check_keywords(["gama", "gamma"], init, "here")
    assert issubclass(ConfigError, UserError) and issubclass(ConfigError, ValueError)


def test_a_users_file_may_name_a_game_outside_the_registry(tmp_path):
    own = tmp_path / "own.yml"
    own.write_text('"mygame:parallel_env":\n  n_envs: 3\n')
    assert load_hyperparams("mack", "mygame:parallel_env", path=own) == {"n_envs": 3}
    with pytest.raises(UnknownNameError, match="has no entry for task 'other:factory'"):
        load_hyperparams("mack", "other:factory", path=own)
    with pytest.raises(KeyError, match="unknown task 'mygame:parallel_env'"):  # the package's files: tasks only
        load_hyperparams("mack", "mygame:parallel_env")
    own.write_text("coop-comm: [1, 2\n")
    with pytest.raises(ConfigError, match="is not valid YAML"):
        load_hyperparams("mack", "coop-comm", path=own)


class Algo:
    """A stand-in with an SB3-style constructor, decorated like MACK and MAGAIL can be."""

    @task_config("magail")
    def __init__(self, policy, env, n_steps=7, bc_pretrain_steps=0, seed=None, verbose=0):
        self.policy, self.env, self.n_steps, self.bc_pretrain_steps, self.seed = (
            policy,
            env,
            n_steps,
            bc_pretrain_steps,
            seed,
        )


def test_task_config_fills_what_the_caller_did_not_pass(monkeypatch, tmp_path):
    own = tmp_path / "magail.yml"
    own.write_text("coop-comm:\n  backend: batched\n  n_envs: 3\n  n_timesteps: 500\n  n_steps: 5\n")
    monkeypatch.setenv(CONFIGS_ENV, str(own))
    model = Algo("MlpPolicy", "coop-comm", seed=1)
    assert model.n_steps == 5 and model.task_keywords == {"n_steps": 5} and model._task_budget == 500
    assert model.env.num_envs == 3 * 2 and model.env.agent_layout.task_id == "coop-comm"
    assert Algo("MlpPolicy", "coop-comm", n_steps=9).n_steps == 9  # a passed keyword wins
    venv = model.env
    plain = Algo("MlpPolicy", venv)
    assert plain.env is venv and plain.n_steps == 7 and plain.task_keywords == {} and plain._task_budget is None
    own.write_text("coop-comm:\n  n_envs: 2\n  n_stepz: 5\n")
    with pytest.raises(ConfigError, match=r"not Algo keywords: \['n_stepz'\]"):
        Algo("MlpPolicy", "coop-comm")
