"""The release check: build the sdist and the wheel, install the wheel (not editable) into a fresh virtualenv
outside the checkout and run ``tests/release_smoke.py`` there. ``make release-check`` runs only this file;
``make test`` runs it with the rest. Reuses pip's cache, so it takes a minute or two once the cache is warm.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
TORCH_SPEC = os.environ.get("TORCH_SPEC", "torch==2.13.0")  # the Makefile's pin: never an unpinned torch
#: tracked files an sdist need not carry (prefixes)
NOT_IN_SDIST: tuple[str, ...] = ()

pytestmark = pytest.mark.slow


def run(cmd: list[str], cwd: Path, timeout: float = 900, env: dict[str, str] | None = None) -> str:
    proc = subprocess.run(
        [str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env or os.environ.copy()
    )
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} exited {proc.returncode}:\n{output[-4000:]}"
    return output


def tracked_files() -> list[str] | None:
    """The checkout's tracked files that exist (``None`` outside a git checkout, e.g. in an unpacked sdist)."""
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        return None
    listed = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return sorted(f for f in listed.splitlines() if f and (ROOT / f).is_file())


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> tuple[Path, str]:
    """``python -m build`` (the sdist, then the wheel built from it) of a copy of this checkout, and its log.

    A copy: setuptools writes its egg-info and release tree into the source folder, so two builds of one folder
    (pytest-xdist workers) would collide; it also proves the build needs nothing that is not tracked."""
    src = tmp_path_factory.mktemp("src")
    files = tracked_files()
    if files is None:
        ignore = shutil.ignore_patterns(".venv", ".git", "build", "dist", "*.egg-info", "__pycache__", "_build")
        shutil.copytree(ROOT, src, ignore=ignore, dirs_exist_ok=True)
    else:
        for f in files:
            (src / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, src / f)
    out = tmp_path_factory.mktemp("dist")
    log = run([sys.executable, "-m", "build", "--outdir", out, src], cwd=src)
    return out, log


def test_build_is_clean(dist):
    out, log = dist
    warnings = [line for line in log.splitlines() if re.search(r"\bWARNING\b|Warning:|would be ignored", line)]
    assert not warnings, "python -m build warned:\n" + "\n".join(warnings)
    assert len(list(out.glob("sb3_magail-*.tar.gz"))) == 1 and len(list(out.glob("sb3_magail-*.whl"))) == 1


def test_wheel_carries_the_package_data(dist):
    """Every file of the package folder that is not Python source (configs, demonstrations, checkpoints) is in
    the wheel, and nothing from outside the package is."""
    out, _ = dist
    names = set(zipfile.ZipFile(next(out.glob("*.whl"))).namelist())
    files = tracked_files() or [p.relative_to(ROOT).as_posix() for p in (ROOT / "sb3_magail").rglob("*") if p.is_file()]
    expected = {
        f for f in files if f.startswith("sb3_magail/") and not f.endswith((".py", ".pyc")) and "__pycache__" not in f
    }
    assert {"sb3_magail/zoo_configs/magail.yml", "sb3_magail/version.txt"} <= expected
    assert expected <= names, f"the wheel lacks {sorted(expected - names)} (declare them in setup.cfg's package_data)"
    outside = [n for n in names if not n.startswith(("sb3_magail/", "sb3_magail-"))]
    assert not outside, f"the wheel ships files from outside the package: {outside[:10]}"


def test_sdist_carries_what_the_tests_need(dist):
    """Every tracked file (tests, configs, docs the tests read, notebooks, benchmarks) is in the sdist."""
    files = tracked_files()
    if files is None:
        pytest.skip("not a git checkout: no list of tracked files to compare with")
    out, _ = dist
    wanted = {f for f in files if not f.startswith(NOT_IN_SDIST)}
    with tarfile.open(next(out.glob("*.tar.gz"))) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    missing = sorted(wanted - names)
    assert not missing, f"the sdist lacks tracked files (add them to MANIFEST.in): {missing[:20]}"


def test_installed_wheel_outside_the_checkout(dist, tmp_path):
    """A fresh virtualenv outside the checkout: pinned torch, then the wheel (not editable), then the smoke test."""
    out, _ = dist
    assert not tmp_path.resolve().is_relative_to(ROOT)
    venv = tmp_path / "venv"
    run([sys.executable, "-m", "venv", venv], cwd=tmp_path)
    python = venv / "bin" / "python"
    pip = [python, "-m", "pip", "--disable-pip-version-check", "-q", "install"]
    run([*pip, TORCH_SPEC], cwd=tmp_path)
    run([*pip, f"sb3-magail[sisl] @ {next(out.glob('*.whl')).as_uri()}"], cwd=tmp_path)  # sisl: multiwalker
    work = tmp_path / "outside"
    work.mkdir()
    shutil.copy(ROOT / "tests" / "release_smoke.py", work)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SB3_MAGAIL_ZOO_CONFIGS")}
    env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    log = run([python, "release_smoke.py"], cwd=work, env=env)
    assert "release smoke test: ok" in log, log
    # `make test` installs the extras in editable mode; check that [ray] also resolves for a user of the wheel
    # (a dry run: nothing changes)
    wheel = next(out.glob("*.whl"))
    dry_run = [python, "-m", "pip", "--disable-pip-version-check", "install", "--dry-run"]
    report = run([*dry_run, f"sb3-magail[ray] @ {wheel.as_uri()}"], cwd=tmp_path)
    assert re.search(r"Would install .*\bray-\d", report), f"the [ray] extra resolved to nothing:\n{report[-2000:]}"
