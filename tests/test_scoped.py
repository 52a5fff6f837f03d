"""Process-wide settings a library call makes are its own: a grid cell, the demo and the local pool restore them."""

from __future__ import annotations

import os

import numpy as np
import torch as th

from sb3_magail.common.scoped import environment_defaults, global_random_state, torch_threads


def test_the_context_managers_restore_threads_generators_and_environment(monkeypatch):
    monkeypatch.delenv("SB3_MAGAIL_SCOPED_TEST", raising=False)
    monkeypatch.setenv("SB3_MAGAIL_SCOPED_KEPT", "mine")
    threads = th.get_num_threads()
    np.random.seed(5)  # noqa: NPY002
    th.manual_seed(5)
    expected = (np.random.rand(), float(th.rand(())))  # noqa: NPY002
    np.random.seed(5)  # noqa: NPY002
    th.manual_seed(5)
    with torch_threads(threads + 1), global_random_state():
        with environment_defaults({"SB3_MAGAIL_SCOPED_TEST": "1", "SB3_MAGAIL_SCOPED_KEPT": "theirs"}):
            assert os.environ["SB3_MAGAIL_SCOPED_TEST"] == "1" and os.environ["SB3_MAGAIL_SCOPED_KEPT"] == "mine"
        assert th.get_num_threads() == threads + 1
        np.random.seed(0)  # noqa: NPY002
        th.manual_seed(0)
    assert th.get_num_threads() == threads
    assert (np.random.rand(), float(th.rand(()))) == expected  # noqa: NPY002
    assert "SB3_MAGAIL_SCOPED_TEST" not in os.environ and os.environ["SB3_MAGAIL_SCOPED_KEPT"] == "mine"


def test_a_cell_leaves_the_callers_threads_and_generators(monkeypatch):
    from sb3_magail.experiments import cells
    from sb3_magail.experiments.grid import Cell

    def reference(cell):  # stands for a cell's work: one thread, seeded globals
        assert th.get_num_threads() == 1
        np.random.seed(cell.seed)  # noqa: NPY002
        th.manual_seed(cell.seed)
        return {"value": 1.0}

    monkeypatch.setattr(cells, "run_reference", reference)
    th.set_num_threads(2)
    try:
        np.random.seed(9)  # noqa: NPY002
        state = np.random.get_state()[1].copy()  # noqa: NPY002
        record, _ = cells.execute(Cell(kind="reference", task="coop-comm", expert="analytic", seed=3))
        assert record["status"] == "done", record.get("traceback")
        assert th.get_num_threads() == 2
        np.testing.assert_array_equal(np.random.get_state()[1], state)  # noqa: NPY002
    finally:
        th.set_num_threads(1)
