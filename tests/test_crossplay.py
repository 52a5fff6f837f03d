"""Cross-play: each policy plays its own side, and the cell's number is the agent side's return."""

import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo import ParallelEnv

from sb3_magail.envs import make_vec_env
from sb3_magail.evaluation import cross_play, evaluate

EPISODE = 5


class TugGame(ParallelEnv):
    """Two sides, Discrete(2) each, constant observations. Per step the agent earns ``a_agent + 10 a_adversary``
    and the adversary ``-(that)``; every policy plays one fixed action, so each cell's return is known."""

    metadata = {"name": "tug_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self):
        self.possible_agents = ["adversary_0", "agent_0"]
        self.agents = []
        self.render_mode = None
        self._t = 0

    def observation_space(self, agent):
        return spaces.Box(-1.0, 1.0, (1 if agent == "agent_0" else 2,), np.float32)

    def action_space(self, agent):
        return spaces.Discrete(2)

    def _obs(self):
        return {a: np.zeros(self.observation_space(a).shape, np.float32) for a in self.agents}

    def reset(self, seed=None, options=None):
        self.agents, self._t = list(self.possible_agents), 0
        return self._obs(), {a: {} for a in self.agents}

    def step(self, actions):
        gain = float(int(actions["agent_0"]) + 10 * int(actions["adversary_0"]))
        self._t += 1
        done = self._t >= EPISODE
        obs = self._obs()
        rewards = {"agent_0": gain, "adversary_0": -gain}
        if done:
            self.agents = []
        return obs, rewards, dict.fromkeys(rewards, False), dict.fromkeys(rewards, done), {a: {} for a in rewards}


class Constant:
    """A whole-game policy that plays ``action`` in every slot (the way a jointly trained model acts)."""

    def __init__(self, action):
        self.action = action

    def predict(self, obs, deterministic=False):
        return np.full(len(obs), self.action, dtype=np.int64), None


SIDES = (("adversary",), ("agent",))


@pytest.mark.parametrize(("agent_action", "adversary_action"), [(0, 0), (1, 0), (0, 1), (1, 1)])
def test_each_policy_plays_its_own_side(agent_action, adversary_action):
    venv = make_vec_env(TugGame, n_envs=2)
    cell = cross_play(Constant(agent_action), Constant(adversary_action), venv, n_episodes=4, sides=SIDES)
    expected = EPISODE * (agent_action + 10 * adversary_action)
    assert cell.agent_return == pytest.approx(expected) and cell.agent_std == 0.0
    assert cell.adversary_return == pytest.approx(-expected)
    assert cell.agent_side == ("agent",) and cell.adversary_side == ("adversary",)
    venv.close()


def test_sides_must_be_known_and_split_the_game():
    venv = make_vec_env(TugGame, n_envs=1)
    with pytest.raises(ValueError, match="not a registered task, so nothing declares its sides"):
        cross_play(Constant(0), Constant(0), venv, n_episodes=1)
    with pytest.raises(ValueError, match="neither roles"):
        cross_play(Constant(0), Constant(0), venv, n_episodes=1, sides=(("predator",), ("agent",)))
    with pytest.raises(ValueError, match="split the agents"):
        cross_play(Constant(0), Constant(0), venv, n_episodes=1, sides=(("agent",), ("agent",)))
    venv.close()


def test_registered_task_uses_the_registry_sides_and_references():
    # predator-prey: the registry's sides are (predators, prey); the agent side is the prey
    cell = cross_play("expert", "random", "predator-prey", n_episodes=6, n_envs=3, backend="batched")
    assert cell.agent_side == ("prey",) and cell.adversary_side == ("predator",)
    from sb3_magail.experts import make_expert

    direct = evaluate(
        {"prey": make_expert("predator-prey"), "predator": "random"},
        "predator-prey",
        n_episodes=6,
        n_envs=3,
        backend="batched",
    )
    assert cell.agent_return == pytest.approx(direct.per_agent_mean["agent_0"])
    assert cell.expert_return is not None and cell.random_return is not None
    again = cross_play("random", "random", "predator-prey", n_episodes=6, n_envs=3, backend="batched")
    assert again.agent_return == pytest.approx(cell.random_return)


def test_competitive_orderings_hold_only_when_the_interval_says_so():
    """The grid report's check of the paper's Table 2 orderings (``sb3-magail reproduce``'s report)."""
    from sb3_magail.experiments.report.tables import paper_orderings

    rng = np.random.default_rng(0)
    cells = {}
    for s in (0, 1, 2):
        bc = -10.0 + rng.normal(0, 0.01)
        row = {"bc|BC": bc, "BC|bc": bc}
        for m in ("gail", "centralized", "decentralized", "zero-sum"):
            row[f"BC|{m}"] = row[f"{m}|BC"] = bc + rng.normal(0, 1.0)  # noise, nothing shown
        row["decentralized|BC"] = bc + 5.0 + rng.normal(0, 0.01)  # decentralized's agent clearly beats BC's
        row["BC|zero-sum"] = bc + 3.0 + rng.normal(0, 0.01)  # zero-sum's adversary clearly loses to BC's
        cells[s] = row
    text = "\n".join(paper_orderings("keep-away", cells, [0, 1, 2]))
    holds = next(line for line in text.splitlines() if line.startswith("Holds:"))
    reversed_ = next(line for line in text.splitlines() if line.startswith("Reversed:"))
    # the paper ranks decentralized first as an agent and zero-sum first as an adversary (keep-away)
    assert "Decentralized MAGAIL over BC as agent (+5.00" in holds
    assert "Zero-sum MAGAIL over BC as adversary (-3.00" in reversed_
    assert "20 orderings" in text
    # one seed gives no interval: nothing holds or is reversed
    one = "\n".join(paper_orderings("keep-away", {0: cells[0]}, [0]))
    assert "0 hold here, 0 are reversed and 20 are not shown on 1 seed(s)" in one
    # a method the grid did not cross-play is left out of the orderings
    fewer = {s: {k: v for k, v in row.items() if "gail" not in k} for s, row in cells.items()}
    assert "12 orderings" in "\n".join(paper_orderings("keep-away", fewer, [0, 1, 2]))
