"""The multiwalker experiment in ``sb3-magail reproduce``: its cells, a tiny grid run end to end, its report table."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import write_done_record
from scipy import stats

pytest.importorskip("Box2D")

from sb3_magail.experiments import build_grid, reproduce
from sb3_magail.experiments.grid import MULTIWALKER, Cell, bundled_episodes
from sb3_magail.experiments.report import render
from sb3_magail.experiments.store import ConfigMismatchError, ResultsDir

TASK = "multiwalker-hard"


def test_multiwalker_cells_take_the_zoo_entry_and_the_papers_protocol():
    from sb3_magail.training import load_hyperparams

    cells = build_grid(["multiwalker"], seeds=[0, 1])  # the grid's alias of multiwalker-hard
    refs = [c for c in cells if c.kind == "reference"]
    trains = {(c.method, c.seed): c for c in cells if c.kind == "train"}
    assert [c.key for c in refs] == ["reference/multiwalker-hard/ppo/seed-0", "reference/multiwalker-hard/ppo/seed-1"]
    # the paper's 10 demonstrations by default; bc, gail and both MAGAIL discriminators; no zero-sum, no cross-play
    assert {c.demos for c in trains.values()} == {10} and len(cells) == 2 + 4 * 2
    assert {m for m, _ in trains} == {"bc", "gail", "centralized", "decentralized"}
    entry = load_hyperparams("magail", TASK)
    central, bc = trains[("centralized", 0)].config, trains[("bc", 0)].config
    assert central["hyperparams"]["n_timesteps"] == int(float(entry["n_timesteps"]))
    assert central["hyperparams"]["bc_pretrain_steps"] == entry["bc_pretrain_steps"]
    assert central["demo_set"] == entry["demonstrations"] == "multiwalker-easy"
    assert "demonstrations" not in central["hyperparams"]  # the cell passes the first n episodes of demo_set
    assert central["eval_deterministic"] is True and central["eval_episodes"] == MULTIWALKER["eval_episodes"]
    # BC is MAGAIL's pretraining of the centralized cell's model: the same keywords, no adversarial budget
    assert bc["trainer"] == "magail-bc"
    assert bc["hyperparams"] == {k: v for k, v in central["hyperparams"].items() if k != "n_timesteps"}
    assert trains[("decentralized", 0)].config["hyperparams"]["discriminator"] == "decentralized"
    # per-agent GAIL gets MAGAIL's budget in game steps: n_timesteps / 3 steps of each walker's view
    gail = trains[("gail", 0)].config["hyperparams"]
    assert gail["total_timesteps"] == int(float(entry["n_timesteps"])) // 3
    assert central["recovery_episodes"] > 0 and bc["recovery_episodes"] == 0
    assert trains[("gail", 0)].config["recovery_episodes"] == 0
    # the expected time counts BC's pretraining steps, not an adversarial budget
    from sb3_magail.experiments import budgets

    assert budgets(trains[("bc", 0)]) == (0.0, float(entry["bc_pretrain_steps"]))
    assert budgets(trains[("centralized", 0)]) == (float(entry["n_timesteps"]), float(entry["bc_pretrain_steps"]))
    # the bundled set the counts are checked against (the --demos help names its 50 episodes)
    assert bundled_episodes("multiwalker-easy") == 50


def test_the_calibrated_bumpy_ground_is_a_multiwalker_experiment_of_its_own():
    from sb3_magail.envs import get_task
    from sb3_magail.envs.multiwalker import CALIBRATED_BUMPS, LIGHT_PACKAGE_DENSITY
    from sb3_magail.training import load_hyperparams

    cells = build_grid(["multiwalker-bumpy"], methods=["bc", "centralized"], seeds=[0])
    assert sorted(c.key for c in cells) == [
        "reference/multiwalker-bumpy/ppo/seed-0",
        "train/multiwalker-bumpy/ppo/10-demos/bc/seed-0",
        "train/multiwalker-bumpy/ppo/10-demos/centralized/seed-0",
    ]
    central = next(c for c in cells if c.method == "centralized").config
    entry = load_hyperparams("magail", "multiwalker-bumpy")
    assert central["demo_set"] == "multiwalker-easy" and central["expert_task"] == "multiwalker-easy"
    assert central["hyperparams"]["n_timesteps"] == int(float(entry["n_timesteps"]))
    # its ground: no obstacles, the calibrated slopes, the light package
    game = get_task("multiwalker-bumpy").make_parallel_env()
    game.reset(seed=0)
    raw = game.unwrapped.env
    assert not raw.hardcore and raw.package.fixtures[0].density == LIGHT_PACKAGE_DENSITY
    stock = get_task("multiwalker-easy").make_parallel_env()
    stock.reset(seed=0)
    flat, bumpy = np.diff(stock.unwrapped.env.terrain_y), np.diff(raw.terrain_y)
    assert CALIBRATED_BUMPS > 1 and np.std(bumpy) > 1.5 * np.std(flat)


def test_invalid_multiwalker_demos_quick_and_tasks_are_refused_clearly(tmp_path, capsys):
    with pytest.raises(ValueError, match=r"multiwalker-hard: demonstration counts must be in 1\.\.50 .*paper's 10"):
        build_grid([TASK], demos=[100, 200])
    with pytest.raises(ValueError, match=r"1\.\.50"):
        build_grid([TASK], demos=[0])
    # the particle counts still apply to the particle tasks
    with pytest.raises(ValueError, match=r"1\.\.400"):
        build_grid(["coop-nav"], demos=[500])
    mixed = build_grid(["coop-comm", TASK], methods=["bc"], seeds=[0], experts=["analytic"])
    assert {(c.task, c.demos) for c in mixed if c.kind == "train"} == {
        *(("coop-comm", n) for n in (100, 200, 300, 400)),
        (TASK, 10),
    }
    with pytest.raises(ValueError, match="no multiwalker budgets"):
        build_grid([TASK], quick=True)
    with pytest.raises(ValueError, match="--tasks multiwalker-hard"):
        build_grid(["multiwalker-easy"])
    # on the command line: exit status 2 and the message
    from sb3_magail.cli import main

    out = str(tmp_path / "grid")
    assert main(["reproduce", "--tasks", "multiwalker", "--demos", "100", "--dry-run", "--out", out]) == 2
    err = capsys.readouterr().err
    assert "1..50" in err and "bundled multiwalker-easy set" in err
    assert main(["reproduce", "--tasks", "multiwalker", "--dry-run", "--jobs", "2", "--out", out]) == 0
    assert "25 cells, 0 already finished" in capsys.readouterr().out  # 5 references + 4 methods x 5 seeds
    assert not (tmp_path / "grid").exists()


# ---------------------------------------------------------------------------------------------------------
# a tiny grid, run for real
def tiny_configs(folder: Path, n_timesteps: int = 300) -> Path:
    """A zoo folder: the package's magail.yml with tiny multiwalker budgets, and a gail.yml for GAIL's."""
    from sb3_magail.training import find_config

    folder.mkdir(parents=True, exist_ok=True)
    table = yaml.safe_load(find_config("magail").read_text())
    table[TASK].update(n_envs=2, n_steps=10, vf_warmup_updates=5, n_timesteps=n_timesteps, bc_pretrain_steps=20)
    (folder / "magail.yml").write_text(yaml.safe_dump(table))
    gail = {"n_steps": 8, "total_timesteps": 64, "demo_batch_size": 64, "bc_kwargs": {"n_batches": 20}}  # 8 views
    (folder / "gail.yml").write_text(yaml.safe_dump({TASK: gail}))
    return folder


def test_a_tiny_multiwalker_grid_runs_end_to_end(tmp_path, monkeypatch):
    monkeypatch.setenv("SB3_MAGAIL_ZOO_CONFIGS", str(tiny_configs(tmp_path / "zoo")))
    monkeypatch.setitem(MULTIWALKER, "eval_episodes", 2)
    monkeypatch.setitem(MULTIWALKER, "recovery_episodes", 3)
    out = tmp_path / "grid"
    summary = reproduce(out, tasks=["multiwalker"], seeds=[0], jobs=2, progress=False)
    recs = {r["key"]: r for r in ResultsDir(out).records()}
    assert summary["failed"] == 0 and summary["done"] == len(recs) == 5, {k: r.get("error") for k, r in recs.items()}
    prefix = "train/multiwalker-hard/ppo/10-demos"
    ref = recs["reference/multiwalker-hard/ppo/seed-0"]["result"]
    assert ref["expert_on_demo_task"]["task"] == "multiwalker-easy"
    for score in (ref["expert"], ref["random"], ref["expert_on_demo_task"]):
        assert 0 <= score["failure_rate"] <= 1 and score["episodes"] == 2 and np.isfinite(score["team_mean"])
    for method in ("bc", "gail", "centralized", "decentralized"):
        record = recs[f"{prefix}/{method}/seed-0"]
        assert 0 <= record["result"]["score"]["failure_rate"] <= 1 and record["wall_seconds"] > 0
        assert record["config"]["hyperparams"] == build_config(method)["hyperparams"]
    assert recs[f"{prefix}/centralized/seed-0"]["env_steps"] == 300 and recs[f"{prefix}/bc/seed-0"]["env_steps"] == 0
    assert recs[f"{prefix}/gail/seed-0"]["env_steps"] == 3 * 64  # 64 steps of each walker's view
    # BC and both MAGAIL cells start from the same BC actors (same seed, same model before learn())
    nll = {m: recs[f"{prefix}/{m}/seed-0"]["result"]["bc_nll"] for m in ("bc", "centralized", "decentralized")}
    assert nll["bc"] == nll["centralized"] == nll["decentralized"]
    # reward recovery on held-out rollouts whose episodes end when a walker falls (different lengths per game)
    recovery = recs[f"{prefix}/centralized/seed-0"]["result"]["reward_recovery"]
    assert -1 <= recovery["policy"]["step"]["pearson"] <= 1 and -1 <= recovery["expert"]["step"]["pearson"] <= 1
    report = (out / "report.md").read_text()
    assert "## Multiwalker: imitation on bumpy ground (failure rate)" in report
    assert "| multiwalker-hard | 10 | Centralized MAGAIL | 1 |" in report and "| 0.262, 26.57 |" in report
    assert "expert (ppo) on multiwalker-easy, its own ground" in report
    assert "## Cooperative tasks" not in report and "## References" not in report  # no particle rows
    # a rerun with another budget in the zoo entry is refused, naming what changed
    monkeypatch.setenv("SB3_MAGAIL_ZOO_CONFIGS", str(tiny_configs(tmp_path / "zoo2", n_timesteps=400)))
    with pytest.raises(ConfigMismatchError, match="hyperparams"):
        reproduce(out, tasks=["multiwalker"], seeds=[0], jobs=1, progress=False)


def build_config(method: str) -> dict:
    cell = next(c for c in build_grid([TASK], seeds=[0], methods=[method]) if c.kind == "train")
    return dict(cell.config)


# ---------------------------------------------------------------------------------------------------------
# the table, from a fixture results directory with known numbers


def _score(failure: float, team: float) -> dict:
    return {"team_mean": team, "team_std": 1.0, "per_agent": {}, "episodes": 100, "failure_rate": failure}


BC_FAIL = [0.80, 0.85, 0.90, 0.75, 0.88]
CENTRAL_FAIL = [0.70, 0.72, 0.81, 0.62, 0.80]  # fewer failures than BC on every seed
DECENTRAL_FAIL = [0.82, 0.83, 0.92, 0.74, 0.87]  # +-0.02 around BC
GAIL_FAIL = [0.95, 0.97, 0.99, 0.90, 0.96]  # more failures than BC on every seed


def multiwalker_fixture(root: Path, with_particle: bool = False) -> ResultsDir:
    store = ResultsDir(root)
    config = {"eval_episodes": 100, "eval_deterministic": True, "demo_set": "multiwalker-easy"}
    for seed in range(5):
        ref = {
            "expert": _score(0.88 - 0.01 * seed, -78.0),
            "random": _score(1.0, -105.0),
            "expert_on_demo_task": {"task": "multiwalker-easy", **_score(0.06, 41.8)},
        }
        write_done_record(store, Cell("reference", TASK, "ppo", seed, config=config), ref)
        for method, fails in (("bc", BC_FAIL), ("centralized", CENTRAL_FAIL), ("decentralized", DECENTRAL_FAIL)):
            team = -80.0 + 100 * (0.9 - fails[seed])
            write_done_record(
                store, Cell("train", TASK, "ppo", seed, 10, method, config), {"score": _score(fails[seed], team)}
            )
        write_done_record(
            store, Cell("train", TASK, "ppo", seed, 10, "gail", config), {"score": _score(GAIL_FAIL[seed], -90.0)}
        )
        if with_particle:
            particle = {
                "expert": {"team_mean": -10.0, "per_agent": {}},
                "random": {"team_mean": -110.0, "per_agent": {}},
            }
            write_done_record(store, Cell("reference", "coop-nav", "analytic", seed), particle)
            write_done_record(
                store, Cell("train", "coop-nav", "analytic", seed, 100, "bc"), {"score": {"team_mean": -40.0}}
            )
    return store


def _rows(text: str, start: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith(start)]


def test_multiwalker_table_from_a_fixture_directory(tmp_path):
    text = render(multiwalker_fixture(tmp_path, with_particle=True))
    section = text.split("## Multiwalker: imitation on bumpy ground (failure rate)")[1].split("\n## ")[0]
    # the references measured in the grid: the expert on both grounds, random on hard ground
    expert = _rows(section, "| multiwalker-hard | - | expert (ppo) on multiwalker-hard |")[0]
    fails = [0.88 - 0.01 * s for s in range(5)]
    assert f"| 5 | {np.mean(fails):.3f} +- {np.std(fails, ddof=1):.3f} | -78.00 +- 0.00 | - |" in expert
    own_ground = _rows(section, "| multiwalker-hard | - | expert (ppo) on multiwalker-easy, its own ground |")
    assert "| 0.060 +- 0.000 | 41.80 +- 0.00 |" in own_ground[0]
    assert "| 1.000 +- 0.000 |" in _rows(section, "| multiwalker-hard | - | random on multiwalker-hard |")[0]
    # methods: mean +- sample std over seeds, the paper's figures alongside
    bc = _rows(section, "| multiwalker-hard | 10 | BC |")[0]
    assert f"| {np.mean(BC_FAIL):.3f} +- {np.std(BC_FAIL, ddof=1):.3f} |" in bc and bc.endswith("| 0.398, 1.26 |")
    assert _rows(section, "| multiwalker-hard | 10 | Centralized MAGAIL |")[0].endswith("| 0.262, 26.57 |")
    assert _rows(section, "| multiwalker-hard | 10 | Decentralized MAGAIL |")[0].endswith("| - |")
    # paired method - BC failure-rate differences: scipy's t-interval; lower failure is better
    diff = np.subtract(CENTRAL_FAIL, BC_FAIL)
    low, high = stats.t.interval(0.95, 4, loc=diff.mean(), scale=stats.sem(diff))
    central = _rows(section, "| multiwalker-hard | 10 | Centralized MAGAIL - BC | 5 |")[0]
    assert f"{diff.mean():+.3f} [{low:+.3f}, {high:+.3f}]" in central and high < 0
    assert "| below (fewer failures than BC) |" in central and central.endswith("| met |")
    gail = _rows(section, "| multiwalker-hard | 10 | GAIL - BC | 5 |")[0]
    assert "| above (more failures than BC) |" in gail and gail.endswith("| - |")  # the paper's claim is MAGAIL's
    decentral = _rows(section, "| multiwalker-hard | 10 | Decentralized MAGAIL - BC | 5 |")[0]
    assert "not shown" in decentral
    assert not any(word in decentral for word in ("met", "above", "below"))
    # the particle tables keep the particle tasks only
    cooperative = text.split("## Cooperative tasks")[1].split("\n## ")[0]
    references = text.split("## References")[1].split("\n## ")[0]
    assert "coop-nav" in cooperative and "multiwalker" not in cooperative + references
    assert (tmp_path / "figure2.png").exists()


def test_the_claim_is_not_met_when_centralized_magail_fails_more_often(tmp_path):
    store = multiwalker_fixture(tmp_path)
    for seed in range(5):  # centralized now fails more often than BC on every seed
        record = store.record(f"train/{TASK}/ppo/10-demos/centralized/seed-{seed}")
        record["result"]["score"]["failure_rate"] = BC_FAIL[seed] + 0.05 + 0.01 * seed
        store.write(record)
    row = _rows(render(store), "| multiwalker-hard | 10 | Centralized MAGAIL - BC | 5 |")[0]
    assert "| above (more failures than BC) |" in row and row.endswith("| not met |")
