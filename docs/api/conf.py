"""Sphinx configuration of the sb3-magail API reference (``make docs``; ``tests/test_docs.py`` builds it with
warnings as errors). The layout follows sb3-contrib's docs: a guide, one page per algorithm, the reference.
No intersphinx: the build runs without network access."""

from __future__ import annotations

import importlib.util
import os
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))  # document this checkout's sources, whatever is installed
os.environ.setdefault("OMP_NUM_THREADS", "1")

project = "sb3-magail"
author = "the sb3-magail contributors"
copyright = "2026, the sb3-magail contributors"
release = (ROOT / "sb3_magail" / "version.txt").read_text().strip()  # the one place the version lives
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "myst_nb",  # the notebooks, with their committed outputs, and the Markdown guides (the `docs` extra)
]
templates_path = ["_templates"]
exclude_patterns = ["_build", "**.ipynb_checkpoints"]

# --- guides and notebooks -----------------------------------------------------------------------------
# They live where a reader of the repository finds them (notebooks/, docs/your-own-game.md); each build copies
# them into tutorials/ (git-ignored), so the pages and the files cannot drift apart. The notebooks are shown with
# the outputs they were committed with: the build never runs them (tests/test_notebooks.py executes them).
nb_execution_mode = "off"
nb_output_stderr = "remove"  # warnings a cell printed while it ran are not part of the walkthrough
nb_render_markdown_format = "myst"  # a cell's Markdown output (the evaluation tables) is parsed with its tables
myst_heading_anchors = 3  # "[Budgets and demonstrations](#budgets-and-demonstrations)" inside a guide
TUTORIALS = Path(__file__).parent / "tutorials"
GUIDES = {"your-own-game.md": ROOT / "docs" / "your-own-game.md"}
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def _copy_tutorials() -> None:
    """Copy the guides and notebooks into tutorials/. A guide's links to other pages of docs/ (which are not part
    of this site) become their repository paths; links within the page and to web addresses stay links."""
    import re

    shutil.rmtree(TUTORIALS, ignore_errors=True)
    TUTORIALS.mkdir()
    for name, source in GUIDES.items():
        text = source.read_text()
        text = re.sub(
            r"\[([^\]]+)\]\((?!https?:|#)([^)#\s]+\.md)(#[^)\s]*)?\)",
            lambda m: f"{m.group(1)} (`docs/{m.group(2)}`)",
            text,
        )
        (TUTORIALS / name).write_text(text)
    for notebook in NOTEBOOKS:
        shutil.copy(notebook, TUTORIALS / notebook.name)


_copy_tutorials()

autosummary_generate = True  # one page per module, generated into reference/_autosummary/ at build time
# regenerated from scratch at every build: a page left from a module that was since removed would fail the build
shutil.rmtree(Path(__file__).parent / "reference" / "_autosummary", ignore_errors=True)
autosummary_ignore_module_all = True  # modules: every submodule, found by walking the package
autodoc_default_options = {"members": True, "show-inheritance": True, "member-order": "bysource"}
autodoc_typehints = "signature"
autodoc_preserve_defaults = True
autoclass_content = "class"
# an override without a docstring shows none, rather than its base's (gymnasium's and SB3's are not reST-checked)
autodoc_inherit_docstrings = False
# imported only if installed: an optional backend's module documents itself without forcing the install
autodoc_mock_imports = [m for m in ("ray", "rl_zoo3", "imitation", "optuna") if importlib.util.find_spec(m) is None]

try:
    import sphinx_rtd_theme  # noqa: F401

    html_theme = "sphinx_rtd_theme"
except ImportError:  # the docs extra is not installed: the built-in theme still builds
    html_theme = "alabaster"
html_title = f"sb3-magail {release}"
html_static_path: list[str] = []
