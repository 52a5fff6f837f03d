"""Packaging: the zoo configs the package ships, and where hyperparameter files are found."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from sb3_magail.common import config
from sb3_magail.common.config import ALGOS, CONFIGS_ENV, find_config, load_hyperparams

ROOT = Path(__file__).resolve().parent.parent


def test_package_configs_are_the_top_level_configs():
    """zoo_configs/*.yml (the source of truth) and the package copy hold the same files, byte for byte."""
    top = {p.name: p.read_bytes() for p in (ROOT / "zoo_configs").glob("*.yml")}
    packaged = {p.name: p.read_bytes() for p in (ROOT / "sb3_magail" / "zoo_configs").glob("*.yml")}
    assert sorted(top) == sorted(packaged), "a file is in only one of zoo_configs/ and sb3_magail/zoo_configs/"
    stale = [name for name in top if top[name] != packaged[name]]
    assert not stale, f"sb3_magail/zoo_configs/{stale} differ from zoo_configs/: run `make zoo-configs`"
    assert sorted(top) == sorted(f"{algo}.yml" for algo in ALGOS)


def test_find_config_reads_the_package_data(monkeypatch):
    monkeypatch.delenv(CONFIGS_ENV, raising=False)
    assert config.checkout_configs() == ROOT / "zoo_configs"  # the guard below is live in a checkout
    for algo in ALGOS:
        file = find_config(algo)
        assert Path(str(file)) == ROOT / "sb3_magail" / "zoo_configs" / f"{algo}.yml"
    raw = yaml.safe_load((ROOT / "zoo_configs/mack.yml").read_text())["coop-nav"]
    assert raw["policy_kwargs"] == "dict(net_arch=dict(pi=[256, 256]))"  # the zoo's string form, parsed on load
    assert load_hyperparams("mack", "coop-nav") == {**raw, "policy_kwargs": {"net_arch": {"pi": [256, 256]}}}
    with pytest.raises(FileNotFoundError, match="no hyperparameter file for algo 'ppo'"):
        find_config("ppo")


def test_a_stale_package_copy_is_refused_in_a_checkout(tmp_path, monkeypatch):
    """An edit of zoo_configs/<algo>.yml that was not synced into the package is an error, not ignored."""
    monkeypatch.delenv(CONFIGS_ENV, raising=False)
    (tmp_path / "zoo_configs").mkdir()
    (tmp_path / "zoo_configs" / "mack.yml").write_text("coop-nav: {n_envs: 3}\n")
    monkeypatch.setattr(config, "checkout_configs", lambda: tmp_path / "zoo_configs")
    with pytest.raises(RuntimeError, match="make zoo-configs"):
        load_hyperparams("mack", "coop-nav")
    with pytest.raises(RuntimeError, match="differ"):  # magail.yml missing at the top level
        find_config("magail")


def test_a_users_own_file(tmp_path, monkeypatch):
    monkeypatch.delenv(CONFIGS_ENV, raising=False)
    own = tmp_path / "mine.yml"
    own.write_text("coop-comm:\n  n_envs: 3\n  n_timesteps: 1000\n")
    assert load_hyperparams("magail", "coop-comm", path=own) == {"n_envs": 3, "n_timesteps": 1000}
    assert load_hyperparams("magail", "coop-comm", path=str(tmp_path / "mine.yml"))["n_envs"] == 3
    with pytest.raises(KeyError, match="no entry for task 'coop-nav'"):
        load_hyperparams("magail", "coop-nav", path=own)
    # a folder holding <algo>.yml, named by the environment variable: every reader takes it
    (tmp_path / "magail.yml").write_text(own.read_text())
    monkeypatch.setenv(CONFIGS_ENV, str(tmp_path))
    assert load_hyperparams("magail", "coop-comm") == {"n_envs": 3, "n_timesteps": 1000}
    with pytest.raises(FileNotFoundError, match=rf"mack.yml \(\${CONFIGS_ENV}\)"):
        load_hyperparams("mack", "coop-comm")
    monkeypatch.setenv(CONFIGS_ENV, str(tmp_path / "missing.yml"))
    with pytest.raises(FileNotFoundError, match="expected a YAML file or a folder holding magail.yml"):
        load_hyperparams("magail", "coop-comm")


def test_magail_task_id_takes_the_users_file(tmp_path, monkeypatch):
    """MAGAIL("MlpPolicy", "<task>") reads its games and keywords from the file the variable names."""
    from sb3_magail import MAGAIL

    (tmp_path / "magail.yml").write_text(
        "coop-comm:\n  backend: batched\n  n_envs: 3\n  n_timesteps: 40\n  bc_pretrain_steps: 7\n"
    )
    monkeypatch.setenv(CONFIGS_ENV, str(tmp_path))
    model = MAGAIL("MlpPolicy", "coop-comm", seed=0)
    assert model.env.num_envs == 3 * 2  # 3 games x 2 agents
    assert model.bc_pretrain_steps == 7 and model.task_keywords == {"bc_pretrain_steps": 7}


def test_the_version_lives_in_one_place():
    """version.txt feeds setup.cfg, __version__ and the docs; CITATION.cff and CHANGELOG.md must agree with it."""
    import configparser

    import sb3_magail

    version = (ROOT / "sb3_magail" / "version.txt").read_text().strip()
    assert re.fullmatch(r"\d+\.\d+\.\d+", version), version
    assert sb3_magail.__version__ == version
    setup = configparser.ConfigParser()
    setup.read(ROOT / "setup.cfg")
    assert setup["metadata"]["version"] == "file: sb3_magail/version.txt"
    citation = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert str(citation["version"]) == version, "CITATION.cff's version differs from sb3_magail/version.txt"
    assert re.search(rf"^## {re.escape(version)}\b", (ROOT / "CHANGELOG.md").read_text(), re.M), (
        f"CHANGELOG.md has no '## {version}' section"
    )


def test_license_and_citation():
    import configparser

    setup = configparser.ConfigParser()
    setup.read(ROOT / "setup.cfg")
    assert setup["metadata"]["license"] == "MIT"
    assert setup["metadata"]["license_files"].strip() == "LICENSE"
    license_text = (ROOT / "LICENSE").read_text()
    assert license_text.startswith("MIT License") and "WITHOUT WARRANTY OF ANY KIND" in license_text
    citation = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert citation["cff-version"] == "1.2.0" and citation["type"] == "software" and citation["license"] == "MIT"
    paper = citation["preferred-citation"]
    assert paper["title"] == "Multi-Agent Generative Adversarial Imitation Learning" and paper["year"] == 2018
    assert [a["family-names"] for a in paper["authors"]] == ["Song", "Ren", "Sadigh", "Ermon"]
    assert "NeurIPS 2018" in paper["collection-title"]
    for key in ("title", "message", "authors"):
        assert citation[key], f"CITATION.cff lacks {key}"


def test_extras_cover_what_the_makefile_installs():
    """Every extra the Makefile's test set-up names exists in setup.cfg (a typo would install nothing)."""
    import configparser

    setup = configparser.ConfigParser()
    setup.read(ROOT / "setup.cfg")
    extras = set(setup["options.extras_require"])
    makefile = (ROOT / "Makefile").read_text()
    test_extras = re.search(r"^TEST_EXTRAS \?= (.+)$", makefile, re.M).group(1).split(",")
    assert set(test_extras) <= extras, f"the Makefile names extras setup.cfg lacks: {set(test_extras) - extras}"
    assert {"zoo", "ray", "baselines", "sisl", "docs", "dev"} <= extras
    assert re.search(r"--no-deps \"\$\(IMITATION_SPEC\)\"", makefile), "the Makefile installs imitation --no-deps"
