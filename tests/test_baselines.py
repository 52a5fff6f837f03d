"""The imitation-based baselines: BC and per-agent GAIL, their single-agent view, checkpoints and errors."""

import os
import subprocess
import sys
import warnings
import zipfile

import numpy as np
import pytest
import torch as th
from gymnasium.utils.env_checker import check_env

from sb3_magail.baselines import BC, GAIL, SingleAgentView
from sb3_magail.baselines.bc import ShuffledMinibatches, group_transitions
from sb3_magail.data import load_demonstrations
from sb3_magail.envs import make_vec_env
from sb3_magail.evaluation import cross_play, evaluate, normalized_score
from sb3_magail.experts import make_expert


@pytest.fixture(scope="module")
def comm_bc():
    return BC("coop-comm", seed=0, n_batches=300).learn()


def test_bc_beats_random_on_coop_comm(comm_bc):
    demos = load_demonstrations("coop-comm", n_episodes=200)
    bc = evaluate(comm_bc, "coop-comm", n_episodes=50, backend="batched", seed=1)
    random = evaluate("random", "coop-comm", n_episodes=50, backend="batched", seed=1)
    score = normalized_score(bc.team_mean, random.team_mean, float(demos.team_returns().mean()))
    assert score > 0.6, (bc, random)
    # one imitation BC per policy group, and each fits its own demonstrated actions
    assert len(comm_bc.policies) == 2 and all(loss < 1.0 for loss in comm_bc.final_loss)


def test_bc_training_does_not_pass_on_imitations_logging_warning():
    """imitation 1.0.1 logs its loss terms with ``float()`` of tensors that require grad, which torch warns about on
    every log line; the warning says nothing about the user's run, so BC keeps it out of their output."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        BC("coop-comm", seed=0, n_batches=2).learn()
    assert not [w for w in caught if "requires_grad=True to a scalar" in str(w.message)]


def test_bc_and_gail_train_on_fewer_transitions_than_a_batch():
    """A few demonstrations thinned in time hold fewer transitions than the default batches (BC's 256, GAIL's
    1024): every minibatch is then all of them, as in MAGAIL's own BC, instead of an error (the low-count grid)."""
    demos = load_demonstrations("coop-comm", n_episodes=2, subsample=10)  # 2 x 5 transitions per agent
    assert demos.n_transitions == 10
    bc = BC("coop-comm", demonstrations=demos, seed=0, n_batches=3).learn()
    assert len(bc.final_loss) == 2 and all(np.isfinite(bc.final_loss))
    batches = ShuffledMinibatches(group_transitions(demos, ["speaker_0"]), 256, np.random.default_rng(0))
    drawn = list(batches)
    assert (
        batches.batch_size == 10
        and len(drawn) == 1
        and sorted(drawn[0]["obs"][:, 0]) == sorted(np.asarray(group_transitions(demos, ["speaker_0"]).obs)[:, 0])
    )
    gail = GAIL("coop-comm", demonstrations=demos, seed=0, bc=bc, n_envs=1, n_steps=64, demo_batch_size=1024)
    gail.learn(total_timesteps=64)
    assert gail.num_timesteps == 2 * 64


def test_bc_groups_follow_the_task_sharing():
    bc = BC("predator-prey", n_batches=1)
    assert bc.groups == ((0, 1, 2), (3,))
    assert BC("predator-prey", policy_sharing="none").groups == ((0,), (1,), (2,), (3,))


def test_predict_acts_for_each_agent_in_its_own_space(comm_bc):
    venv = make_vec_env("coop-comm", n_envs=3, seed=0)
    obs = venv.reset()
    actions, state = comm_bc.predict(obs)
    assert state is None and actions.shape == (6,)
    speaker = actions[venv.agent_layout.slots_of("speaker_0")]
    assert ((speaker >= 0) & (speaker < 3)).all()
    # the listener's slots get the listener policy's deterministic choice on its own (unpadded) observation
    listener_obs = obs[venv.agent_layout.slots_of("listener_0")]
    expected, _ = comm_bc.agent_policy("listener_0").predict(listener_obs, deterministic=True)
    got, _ = comm_bc.predict(obs, deterministic=True)
    np.testing.assert_array_equal(got[venv.agent_layout.slots_of("listener_0")], expected)
    with pytest.raises(ValueError, match="slot observations"):
        comm_bc.predict(obs[:, :5])
    venv.close()


def test_bc_save_load_round_trip(comm_bc, tmp_path):
    path = comm_bc.save(tmp_path / "bc")
    assert path.suffix == ".zip"
    loaded = BC.load(tmp_path / "bc")
    obs = make_vec_env("coop-comm", n_envs=2, seed=3).reset()
    np.testing.assert_array_equal(
        loaded.predict(obs, deterministic=True)[0], comm_bc.predict(obs, deterministic=True)[0]
    )
    assert loaded.n_batches == 300 and loaded.seed == 0
    with pytest.raises(ValueError, match="holds a BC baseline"):
        GAIL.load(path)
    with pytest.raises(ValueError, match="spaces"):
        BC.load(path, env="coop-nav")
    bad = tmp_path / "model.zip"
    with zipfile.ZipFile(bad, "w") as archive:
        archive.writestr("data", "{}")
    with pytest.raises(ValueError, match="not a sb3-magail baseline checkpoint"):
        BC.load(bad)
    with pytest.raises(RuntimeError, match="call learn"):
        BC("coop-comm").predict(obs)


def test_bc_refuses_demonstrations_of_another_task():
    from sb3_magail.data import DemonstrationError

    with pytest.raises(DemonstrationError, match="task"):
        BC("coop-comm", demonstrations=load_demonstrations("keep-away", n_episodes=5), n_batches=1).learn()


@pytest.mark.parametrize(("task", "agent"), [("coop-comm", "listener_0"), ("predator-prey", "agent_0")])
def test_single_agent_view_passes_check_env(comm_bc, task, agent):
    others = comm_bc if task == "coop-comm" else BC(task, n_batches=1, seed=0).learn()
    view = SingleAgentView(task, agent, others)
    check_env(view, skip_render_check=True)
    assert view.observation_space == view.layout.observation_spaces[view.agent_index]


def test_single_agent_view_episodes_depend_on_the_seed_only(comm_bc):
    def episode(seed):
        view = SingleAgentView("coop-comm", "listener_0", comm_bc)
        obs, _ = view.reset(seed=seed)
        total, steps, done = 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, _ = view.step(steps % 5)
            total, steps, done = total + reward, steps + 1, terminated or truncated
        return total, steps, obs

    a, b, c = episode(4), episode(4), episode(5)
    assert a[1] == 50 and a[0] == b[0] and np.array_equal(a[2], b[2])
    assert a[0] != c[0]


def test_gail_end_to_end_and_round_trip(comm_bc, tmp_path, capsys):
    rounds = []

    def after_round(agent, round_index, trainer):  # the true returns of the view's episodes are at hand
        assert trainer.gen_algo.get_env() is not None and trainer.gen_algo.num_timesteps == 128 * (round_index + 1)
        rounds.append((agent, round_index, len(trainer.gen_algo.ep_info_buffer)))

    gail = GAIL("coop-comm", seed=0, bc=comm_bc, n_envs=2, n_steps=64, demo_batch_size=64)
    gail.learn(total_timesteps=256, callback=after_round)
    # verbose=0 is silent: imitation's "round" progress bar is not drawn (it has no switch of its own)
    assert "round" not in capsys.readouterr().err
    assert gail.groups == ((0,), (1,)) and gail.num_timesteps == 2 * 256
    # one call per round (256 steps of 2 x 64) and agent; 2 views x 128 steps hold 2 x 2 whole 50-step episodes
    assert [(a, r) for a, r, _ in rounds] == [(0, 0), (0, 1), (1, 0), (1, 1)]
    assert [n for _, _, n in rounds] == [2, 4, 2, 4]
    # each generator started from its agent's BC policy and was then trained
    bc_params = th.nn.utils.parameters_to_vector(comm_bc.agent_policy("listener_0").parameters())
    gail_params = th.nn.utils.parameters_to_vector(gail.agent_policy("listener_0").parameters())
    assert gail_params.shape == bc_params.shape and not th.allclose(gail_params, bc_params)
    result = evaluate(gail, "coop-comm", n_episodes=4, backend="batched")
    assert result.episode_returns.shape == (4, 2)
    gail.save(tmp_path / "gail.zip")
    loaded = GAIL.load(tmp_path / "gail.zip")
    obs = make_vec_env("coop-comm", n_envs=2, seed=0).reset()
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], gail.predict(obs, deterministic=True)[0])
    assert loaded.n_steps == 64


def test_gail_reward_logd_pays_the_generator_log_d_and_trains_the_same_discriminator(comm_bc, tmp_path):
    """reward="logd": the generator's environment pays log sigmoid(logit) <= 0; imitation's default pays
    -log(1 - sigmoid(logit)) >= 0 from the same discriminator logits."""
    import torch.nn.functional as F

    seen, models = {}, {}

    def after_round(agent, round_index, trainer):
        obs = th.as_tensor(trainer.venv.reset(), dtype=th.float32)
        acts = th.as_tensor([trainer.venv.action_space.sample() for _ in range(len(obs))])
        state, action, next_state, done = trainer.reward_train.preprocess(obs, acts, obs, np.zeros(len(obs), bool))
        trainer.reward_train.eval()  # in training mode each call would move the input normalization's statistics
        logits = trainer._reward_net(state, action, next_state, done)
        paid = trainer.reward_train(state, action, next_state, done)
        # the environment the generator trains in pays that same reward
        assert trainer.venv_wrapped.reward_fn == trainer.reward_train.predict_processed
        seen[trainer.__class__.__name__] = (logits.detach(), paid.detach())

    for reward in ("logd", "gail"):
        models[reward] = GAIL("coop-comm", seed=0, bc=comm_bc, n_envs=2, n_steps=64, demo_batch_size=64, reward=reward)
        models[reward].learn(total_timesteps=128, callback=after_round)
    (logd_logits, logd_paid), (gail_logits, gail_paid) = seen["LogDGAIL"], seen["GAIL"]
    th.testing.assert_close(logd_paid, F.logsigmoid(logd_logits))
    th.testing.assert_close(gail_paid, -F.logsigmoid(-gail_logits))
    assert (logd_paid <= 0).all() and (gail_paid >= 0).all()
    assert GAIL.load(models["logd"].save(tmp_path / "g.zip")).reward == "logd"
    with pytest.raises(ValueError, match=r"unknown reward 'airl'.*'gail', 'logd'"):
        GAIL("coop-comm", bc=comm_bc, reward="airl")


def test_gail_trains_its_own_bc_when_none_is_given():
    gail = GAIL("keep-away", seed=1, bc_kwargs={"n_batches": 5}, n_envs=1, n_steps=64, demo_batch_size=32)
    gail.learn(total_timesteps=64)
    assert isinstance(gail.bc, BC) and gail.bc.trained and len(gail.policies) == 2
    with pytest.raises(ValueError, match="one GAIL round"):
        gail.learn(total_timesteps=10)
    # cross-play takes both baselines, each acting for its own side only
    kw = {"n_episodes": 4, "n_envs": 2, "backend": "batched", "seed": 3, "deterministic": True}
    expert = make_expert("keep-away")  # a very different adversary: a swap of the sides would show
    cell = cross_play(gail, expert, "keep-away", references=False, **kw)
    direct = evaluate({"agent": gail, "adversary": expert}, "keep-away", **kw)
    swapped = cross_play(gail.bc, gail, "keep-away", references=False, **kw)
    assert swapped.agent_return == pytest.approx(
        evaluate({"agent": gail.bc, "adversary": gail}, "keep-away", **kw).per_agent_mean["agent_0"]
    )
    assert cell.agent_return == pytest.approx(direct.per_agent_mean["agent_0"])
    assert cell.adversary_return == pytest.approx(direct.per_agent_mean["adversary_0"])


def test_missing_imitation_names_the_extra_and_the_no_deps_step(monkeypatch):
    monkeypatch.setitem(sys.modules, "imitation.algorithms.bc", None)
    with pytest.raises(ImportError, match=r"sb3-magail\[baselines\].*--no-deps imitation==1\.0\.1"):
        BC("coop-comm", n_batches=1).learn()


def test_imitation_loggers_share_one_temporary_folder_that_is_removed_at_exit(tmp_path):
    """imitation's logger needs a folder but BC and GAIL write no file there: no empty folder per model is left."""
    script = (
        "import os, tempfile\n"
        "from sb3_magail.baselines.bc import imitation_logger\n"
        "folders = {imitation_logger(v).default_logger.get_dir() for v in (0, 1, 0)}\n"
        "assert len(folders) == 1, folders\n"
        "folder = folders.pop()\n"
        "assert os.path.isdir(folder) and os.path.dirname(folder) == tempfile.gettempdir()\n"
        "print(folder)\n"
    )
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
    folder = out.stdout.strip().splitlines()[-1]
    assert folder.startswith(str(tmp_path)) and not os.path.exists(folder)
    assert list(tmp_path.iterdir()) == []
