"""The Sphinx API reference (docs/api) builds with warnings as errors, so the docstrings stay valid."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.slow


def test_api_reference_builds_without_warnings(tmp_path):
    pytest.importorskip("sphinx", reason="the docs extra (make test installs it)")
    out = tmp_path / "html"
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", ROOT / "docs" / "api", out],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    assert proc.returncode == 0, f"sphinx-build -W failed:\n{proc.stderr[-6000:]}"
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
