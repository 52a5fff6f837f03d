"""``reproduce --method-kwargs``: keywords laid over the methods' zoo hyperparameters, recorded in the cells (what
the deleted one-off benchmark scripts varied: budgets, BC length, MAGAIL's keywords)."""

from __future__ import annotations

import pytest

from sb3_magail.cli import main
from sb3_magail.errors import UsageError
from sb3_magail.experiments import build_grid


def _trains(cells):
    return {c.method: c for c in cells if c.kind == "train"}


def test_method_kwargs_reach_the_cells_and_are_recorded():
    grid = dict(tasks=["coop-comm"], demos=[100], seeds=[0], experts=["analytic"])
    plain = _trains(build_grid(**grid, methods=["bc", "centralized", "magail-bc"]))
    kw = {"centralized": {"n_timesteps": 1234, "n_disc_updates": 3}, "bc": {"n_batches": 7}}
    changed = _trains(build_grid(**grid, methods=["bc", "centralized", "magail-bc"], method_kwargs=kw))
    assert changed["centralized"].config["hyperparams"]["n_timesteps"] == 1234
    assert changed["centralized"].config["hyperparams"]["n_disc_updates"] == 3
    assert changed["bc"].config["hyperparams"]["n_batches"] == 7
    assert changed["magail-bc"].config == plain["magail-bc"].config  # not named: untouched
    assert changed["centralized"].config_hash() != plain["centralized"].config_hash()  # another cell
    # the adversarial budget does not touch BC: MAGAIL's BC start still clones for the changed centralized cell
    assert changed["centralized"].bc_from == plain["centralized"].bc_from
    with pytest.raises(UsageError, match=r"method keywords for unknown methods \['dagger'\]"):
        build_grid(**grid, method_kwargs={"dagger": {"x": 1}})


def test_method_kwargs_on_the_command_line(tmp_path, capsys):
    out = str(tmp_path / "grid")
    argv = ["reproduce", "--tasks", "coop-comm", "--demos", "100", "--seeds", "0", "--dry-run", "--out", out]
    assert main([*argv, "--method-kwargs", '{"centralized": {"n_timesteps": 1000}}', "--jobs", "1"]) == 0
    assert "cells, 0 already finished" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_:
        main([*argv, "--method-kwargs", '{"centralized": 5}'])
    assert exit_.value.code == 2
    assert "expected {method: {keyword: value}}" in capsys.readouterr().err
    assert main([*argv, "--method-kwargs", '{"nope": {}}']) == 2
    assert "unknown methods ['nope']" in capsys.readouterr().err
