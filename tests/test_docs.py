"""The Sphinx API reference (docs/api) builds with warnings as errors, so the docstrings stay valid."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def html(tmp_path_factory):
    """The API reference, built once for this module's tests with warnings as errors."""
    pytest.importorskip("sphinx", reason="the docs extra (make test installs it)")
    pytest.importorskip("myst_nb", reason="the docs extra (make test installs it)")
    out = tmp_path_factory.mktemp("docs") / "html"
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", ROOT / "docs" / "api", out],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    assert proc.returncode == 0, f"sphinx-build -W failed:\n{proc.stderr[-6000:]}"
    return out


def test_api_reference_builds_without_warnings(html):
    out = html
    # the guide pages per algorithm, and one autodoc page per module of the package
    for page, text in [
        ("modules/mack.html", "Can I use?"),
        ("modules/magail.html", "Can I use?"),
        ("modules/magail.html", "n_disc_updates"),  # MAGAIL's :param: list rendered
        ("guide/configs.html", "SB3_MAGAIL_ZOO_CONFIGS"),
    ]:
        assert text in (out / page).read_text(), f"{page} lacks {text!r}"
    modules = sorted(  # the public ones: autosummary, like Python, leaves _private modules out
        ".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        for p in (ROOT / "sb3_magail").rglob("*.py")
        if not any(part.startswith("_") and part != "__init__.py" for part in p.relative_to(ROOT).parts)
    )
    pages = {p.stem for p in (out / "reference" / "_autosummary").glob("*.html")}
    assert set(modules) <= pages, f"modules without a reference page: {sorted(set(modules) - pages)}"
    assert "find_config" in (out / "reference" / "_autosummary" / "sb3_magail.training.html").read_text()


def test_public_api_first_then_guides_and_notebooks_then_internals(html):
    out = html
    index = (out / "index.html").read_text()
    captions = [index.index(c) for c in ("Public API", "Guides and notebooks", "Internals")]
    assert captions == sorted(captions), "the index must list the public API, then the guides, then the internals"
    public = (out / "reference" / "public.html").read_text()
    for name in ("make_vec_env", "evaluate", "cross_play", "resolve_factory", "load_demonstrations", "BC", "GAIL"):
        assert name in public, name
    # the notebooks are rendered with their committed outputs (the build does not run them)
    quickstart = (out / "tutorials" / "01_quickstart.html").read_text()
    assert "<img" in quickstart and "<table" in quickstart and "| expert |" not in quickstart  # plots, a real table
    assert "budget: full" in quickstart
    for name in ("02_competitive", "03_your_own_game"):
        assert "budget: full" in (out / "tutorials" / f"{name}.html").read_text()
    guide = (out / "tutorials" / "your-own-game.html").read_text()
    assert "Bring your own game" in guide and "make_vec_env" in guide
    # the MAGAIL page tells the results' one story and points at the generated page instead of copying numbers
    magail = (out / "modules" / "magail.html").read_text()
    assert "not reproduced" in magail and "docs/reproduction.md" in magail and "0.927" not in magail
