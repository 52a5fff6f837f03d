"""The paper's expert protocol for the cooperative tasks: MACK experts and their stochastic demonstrations."""

import pytest

from sb3_magail.data import bundled_path, load_demonstrations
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
