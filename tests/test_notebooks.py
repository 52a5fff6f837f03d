"""The Jupyter walkthroughs in notebooks/ execute cleanly, with the small budgets (SB3_MAGAIL_NOTEBOOK_BUDGET=small).

They run through nbclient, the executor nbmake uses (``pytest --nbmake notebooks/`` runs them the same way), in a
fresh kernel whose working directory is a temporary folder and which imports this checkout's sb3_magail. The
committed notebooks carry the outputs of a run at the full budget, so that a reader on GitHub and the Sphinx docs
(which do not execute them) show the tables and plots.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def test_the_three_walkthroughs_exist():
    assert [p.name for p in NOTEBOOKS] == ["01_quickstart.ipynb", "02_competitive.ipynb", "03_your_own_game.ipynb"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_committed_with_the_outputs_of_a_full_budget_run(path):
    notebook = nbformat.read(path, as_version=4)
    code = [cell for cell in notebook.cells if cell.cell_type == "code"]
    counts = [cell.execution_count for cell in code]
    assert counts == list(range(1, len(code) + 1)), f"{path.name}: run every cell once, in order, then commit"
    outputs = [o for cell in code for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"], f"{path.name} was committed with an error"
    text = "".join(o.get("text", "") + str(o.get("data", {}).get("text/plain", "")) for o in outputs)
    assert "budget: full" in text, f"{path.name}: commit the outputs of the full budget (SB3_MAGAIL_NOTEBOOK_BUDGET)"
    assert "/tmp" not in text and "Traceback" not in text, f"{path.name}: an output shows a temporary path or error"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path, tmp_path, monkeypatch):
    monkeypatch.setenv("SB3_MAGAIL_NOTEBOOK_BUDGET", "small")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    notebook = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        notebook, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    errors = [o for c in notebook.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
