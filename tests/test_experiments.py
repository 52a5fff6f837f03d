"""The reproduction harness (``sb3-magail reproduce``): resumable cells, failures, backends, the report."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from conftest import write_done_record
from scipy import stats

from sb3_magail.experiments import build_grid, reproduce, write_report
from sb3_magail.experiments.backends import LocalBackend, ray_runtime_env, run_cells
from sb3_magail.experiments.cells import train_magail
from sb3_magail.experiments.grid import METHODS, Cell, Method
from sb3_magail.experiments.report import Results, cells_by_command, paired, render, timing_table, unique_runs
from sb3_magail.experiments.store import ConfigMismatchError, ResultsDir

MARKER = "SB3_MAGAIL_TEST_MARKER"


# ---------------------------------------------------------------------------------------------------------
# toy methods (module level: the local backend's spawned workers import them by reference)
class ToyModel:
    """Acts uniformly at random from its own seeded generator (so its score depends on the seed only)."""

    def __init__(self, seed: int):
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def predict(self, obs, deterministic=False):
        return self.rng.integers(0, 2, size=len(obs)), None

    def save(self, path, include_optimizer=False):
        Path(path).write_text(json.dumps({"seed": self.seed}))


def toy_load(path):
    return ToyModel(json.loads(Path(path).read_text())["seed"])


def toy_train(task, demos, seed, hyperparams):
    return ToyModel(seed), {"env_steps": 7}


def boom_train(task, demos, seed, hyperparams):
    raise RuntimeError("boom: this method always fails")


def dies_once_train(task, demos, seed, hyperparams):
    """Kills its own worker process the first time (a marker file remembers), then trains like ``toy_train``."""
    marker = Path(os.environ[MARKER])
    if not marker.exists():
        marker.write_text("killed once")
        os.kill(os.getpid(), signal.SIGKILL)
    return toy_train(task, demos, seed, hyperparams)


def slow_train(task, demos, seed, hyperparams):
    time.sleep(2.0)
    return toy_train(task, demos, seed, hyperparams)


def tiny_magail_train(task, demos, seed, hyperparams):
    return train_magail(task, demos, seed, {**hyperparams, "n_timesteps": 400, "bc_pretrain_steps": 20})


TOY = {
    "bc": Method("bc", "BC", "bc", train=toy_train, load=toy_load),
    "boom": Method("boom", "Boom", "gail", train=boom_train, load=toy_load),
    "dies": Method("dies", "Dies once", "gail", train=dies_once_train, load=toy_load),
    "centralized": Method("centralized", "Centralized MAGAIL", "magail", "centralized", train=tiny_magail_train),
    "slow": Method("slow", "Slow", "gail", train=slow_train, load=toy_load),
}


def run(out, methods, tasks=("coop-comm",), registry=TOY, **kw):
    kw.setdefault("progress", False)
    kw.setdefault("jobs", 2)
    return reproduce(
        out,
        tasks=list(tasks),
        demos=[100],
        seeds=[0],
        methods=methods,
        experts=["analytic"],
        quick=True,
        registry=registry,
        **kw,
    )


def records(out) -> dict[str, dict]:
    return {r["key"]: r for r in ResultsDir(out).records()}


# ---------------------------------------------------------------------------------------------------------
def test_grid_shape():
    cells = build_grid(
        tasks=["coop-nav", "keep-away"], demos=[100, 200], methods=list(METHODS), seeds=[0, 1], experts=["analytic"]
    )
    kinds = {k: [c for c in cells if c.kind == k] for k in ("reference", "train", "crossplay")}
    # references: (coop-nav analytic, keep-away mack) x 2 seeds; zero-sum only on the competitive task
    assert len(kinds["reference"]) == 4
    # MAGAIL's BC start (magail-bc) only on the cooperative task, zero-sum only on the competitive one
    assert len(kinds["train"]) == 2 * 2 * 5 + 2 * 2 * 5
    assert not [c for c in kinds["train"] if c.task == "coop-nav" and c.method == "zero-sum"]
    assert not [c for c in kinds["train"] if c.task == "keep-away" and c.method == "magail-bc"]
    # MAGAIL's BC start: the centralized cell's keywords without its adversarial budget, BC alone, no recovery
    start = next(c for c in kinds["train"] if c.method == "magail-bc" and c.seed == 0 and c.demos == 100)
    central = next(c for c in kinds["train"] if c.method == "centralized" and c.key == start.bc_from)
    assert start.config["trainer"] == "magail-bc" and start.config["recovery_episodes"] == 0
    assert start.config["hyperparams"] == {k: v for k, v in central.config["hyperparams"].items() if k != "n_timesteps"}
    assert central.config["recovery_episodes"] > 0 and "trainer" not in central.config
    # cross-play at 200 demonstrations only, each cell needing the BC model and its own method's model
    assert {c.demos for c in kinds["crossplay"]} == {200} and len(kinds["crossplay"]) == 5 * 2
    play = next(c for c in kinds["crossplay"] if c.method == "gail" and c.seed == 1)
    assert play.deps == ("train/keep-away/mack/200-demos/bc/seed-1", "train/keep-away/mack/200-demos/gail/seed-1")
    # budgets come from zoo_configs/magail.yml
    from sb3_magail.training import load_hyperparams

    nav = next(c for c in kinds["train"] if c.task == "coop-nav" and c.method == "centralized")
    assert nav.config["hyperparams"]["n_timesteps"] == int(float(load_hyperparams("magail", "coop-nav")["n_timesteps"]))
    with pytest.raises(ValueError, match="unknown methods"):
        build_grid(methods=["bc", "dagger"])
    with pytest.raises(ValueError, match="1..400"):
        build_grid(demos=[500])


def test_quick_magail_budgets_come_from_zoo_configs_and_pass_the_critic_warm_up(tmp_path, monkeypatch):
    """--quick's MAGAIL budgets are zoo_configs/magail.yml's reproduce-quick entry; on every quick task they run
    adversarial updates after the critic-only warm-up (vf_warmup_updates updates of n_envs x n_steps joint steps)."""
    import inspect

    import yaml

    from sb3_magail import MAGAIL
    from sb3_magail.experiments.configs import QUICK, QUICK_ENTRY, quick_magail_budgets
    from sb3_magail.training import find_config

    entry = yaml.safe_load(find_config("magail").read_text())[QUICK_ENTRY]
    common = {k: int(v) for k, v in entry.items() if not isinstance(v, dict)}
    assert quick_magail_budgets() == quick_magail_budgets("predator-prey") == common
    # a task's sub-entry replaces the common budgets for that task only
    for task in ("coop-comm", "keep-away"):
        assert quick_magail_budgets(task) == {**common, **{k: int(v) for k, v in entry[task].items()}}
    defaults = {k: p.default for k, p in inspect.signature(MAGAIL.__init__).parameters.items()}
    cells = [c for c in build_grid(quick=True, **{k: QUICK[k] for k in ("tasks", "demos", "seeds", "experts")})]
    magail = [c for c in cells if c.kind == "train" and METHODS[c.method].kind == "magail"]
    assert {c.task for c in magail} == set(QUICK["tasks"])
    for cell in magail:
        hp = cell.config["hyperparams"]
        warmup = hp.get("vf_warmup_updates", defaults["vf_warmup_updates"]) * hp.get("n_steps", defaults["n_steps"])
        assert hp["n_timesteps"] >= 2 * warmup * hp["n_envs"], (cell.key, hp)  # as many adversarial steps as warm-up
        quick = quick_magail_budgets(cell.task)
        assert hp["n_timesteps"] <= quick["n_timesteps"] and hp["bc_pretrain_steps"] <= quick["bc_pretrain_steps"]
    # another file (SB3_MAGAIL_ZOO_CONFIGS) without the entry is refused, naming what is missing
    own = tmp_path / "magail.yml"
    own.write_text(
        yaml.safe_dump({k: v for k, v in yaml.safe_load(find_config("magail").read_text()).items() if k != QUICK_ENTRY})
    )
    monkeypatch.setenv("SB3_MAGAIL_ZOO_CONFIGS", str(own))
    with pytest.raises(ValueError, match="reproduce-quick"):
        build_grid(["coop-comm"], [100], ["centralized"], [0], ["analytic"], quick=True)
    # a key the quick entry cannot cap, at the top or in a task's sub-entry, is refused by name
    for bad in ({**entry, "learning_rate": 0.1}, {**entry, "coop-comm": {"n_envs": 4}}):
        own.write_text(yaml.safe_dump({**yaml.safe_load(find_config("magail").read_text()), QUICK_ENTRY: bad}))
        with pytest.raises(ValueError, match=r"unknown keys \['(learning_rate|coop-comm.n_envs)'\]"):
            quick_magail_budgets("coop-comm")
    # a misspelt task's sub-entry would never apply: it is refused by name
    own.write_text(
        yaml.safe_dump({**yaml.safe_load(find_config("magail").read_text()), QUICK_ENTRY: {**entry, "coop-com": {}}})
    )
    with pytest.raises(ValueError, match=r"unknown tasks \['coop-com'\]"):
        quick_magail_budgets("coop-comm")


def test_failing_cell_is_recorded_and_the_grid_goes_on(tmp_path):
    out = tmp_path / "grid"
    summary = run(out, ["bc", "boom"], tasks=("coop-comm", "keep-away"))
    recs = records(out)
    boom = recs["train/coop-comm/analytic/100-demos/boom/seed-0"]
    assert boom["status"] == "failed" and "boom: this method always fails" in boom["error"]
    assert "RuntimeError" in boom["traceback"]
    assert recs["train/coop-comm/analytic/100-demos/bc/seed-0"]["status"] == "done"
    assert recs["reference/keep-away/mack/seed-0"]["status"] == "done"
    # keep-away at 100 demonstrations: cross-play needs 200 unless the grid has no 200 (then every count)
    play_bc = recs["crossplay/keep-away/mack/100-demos/bc/seed-0"]
    assert play_bc["status"] == "done"
    assert "a cell it needs did not finish" in recs["crossplay/keep-away/mack/100-demos/boom/seed-0"]["error"]
    assert summary["failed"] == 3 and summary["done"] == len(recs) - 3  # 2 trainings + 1 cross-play
    # every record names the run that wrote it, the one the scheduler failed for a missing dependency too
    run_id = ResultsDir(out).sessions()[-1]["run"]
    assert {r.get("run") for r in recs.values()} == {run_id}
    report = (out / "report.md").read_text()
    assert "## Failed cells" in report and "boom: this method always fails" in report
    # a rerun retries the failed cells only (still failing) and keeps the finished ones
    done_before = {k: r["started"] for k, r in recs.items() if r["status"] == "done"}
    again = run(out, ["bc", "boom"], tasks=("coop-comm", "keep-away"))
    assert again["skipped"] == len(done_before) and again["failed"] == 3
    assert {k: r["started"] for k, r in records(out).items() if r["status"] == "done"} == done_before


def test_killed_cell_is_rerun_and_finished_cells_are_kept(tmp_path, monkeypatch):
    out = tmp_path / "grid"
    monkeypatch.setenv(MARKER, str(tmp_path / "marker"))
    # no retry: the killed cell is recorded as failed, its neighbour finishes
    summary = run(out, ["bc", "dies"], max_retries=0)
    recs = records(out)
    killed = recs["train/coop-comm/analytic/100-demos/dies/seed-0"]
    assert killed["status"] == "failed" and "died" in killed["error"] and "-9" in killed["error"]
    assert recs["train/coop-comm/analytic/100-demos/bc/seed-0"]["status"] == "done"
    assert summary["failed"] == 1
    kept = {k: r["started"] for k, r in recs.items() if r["status"] == "done"}
    # the rerun resumes: only the killed cell runs again, and now finishes
    summary = run(out, ["bc", "dies"], max_retries=0)
    recs = records(out)
    assert summary == {**summary, "done": 1, "failed": 0, "skipped": len(kept)}
    assert recs["train/coop-comm/analytic/100-demos/dies/seed-0"]["status"] == "done"
    assert {k: recs[k]["started"] for k in kept} == kept


def test_killed_worker_is_retried_within_the_run(tmp_path, monkeypatch):
    out = tmp_path / "grid"
    monkeypatch.setenv(MARKER, str(tmp_path / "marker"))
    summary = run(out, ["dies"], max_retries=1, jobs=1)
    assert (tmp_path / "marker").exists()  # it was killed once
    assert summary["failed"] == 0
    assert records(out)["train/coop-comm/analytic/100-demos/dies/seed-0"]["status"] == "done"


def test_changed_config_is_refused(tmp_path):
    out = tmp_path / "grid"
    run(out, ["bc"])
    with pytest.raises(ConfigMismatchError, match="eval_episodes: 50 -> 100"):
        reproduce(
            out,
            tasks=["coop-comm"],
            demos=[100],
            seeds=[0],
            methods=["bc"],
            experts=["analytic"],
            registry=TOY,
            progress=False,
        )  # not quick: other evaluation episodes
    # an unfinished cell left by a killed run (its temporary file) does not count as finished
    cell = next(
        c
        for c in build_grid(["coop-comm"], [100], ["bc"], [1], ["analytic"], quick=True, registry=TOY)
        if c.kind == "train"
    )
    tmp = ResultsDir(out).record_path(cell.key).with_name(".seed-1.json.123.tmp")
    tmp.parent.mkdir(parents=True, exist_ok=True)
    tmp.write_text("{partial")
    assert ResultsDir(out).status(cell.key) is None


def test_local_backend_writes_the_same_record_as_execute(tmp_path):
    from sb3_magail.experiments.cells import execute

    cell = next(
        c
        for c in build_grid(["coop-comm"], [100], ["bc"], [3], ["analytic"], quick=True, registry=TOY)
        if c.kind == "train"
    )
    store = ResultsDir(tmp_path)
    run_cells([cell], store, LocalBackend(store, 1, TOY), progress=False)
    record, _ = execute(cell, registry=TOY)
    stored = store.record(cell.key)["result"]
    assert stored == json.loads(json.dumps(record["result"])) | _timing(stored)


def test_ray_and_local_agree_and_a_killed_ray_worker_loses_only_its_cell(tmp_path, monkeypatch):
    ray = pytest.importorskip("ray")
    from ray import cloudpickle  # Ray's own copy serializes the tasks' arguments

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import this test module
    monkeypatch.setenv(MARKER, str(tmp_path / "marker"))
    methods = ["bc", "centralized"]
    run(tmp_path / "local", methods, jobs=2)
    runtime_env = ray_runtime_env()
    runtime_env["env_vars"][MARKER] = str(tmp_path / "marker")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, runtime_env=runtime_env)
    try:
        run(tmp_path / "ray", methods, backend="ray", jobs=2)
        # a worker killed mid-cell: only that cell is rerun, the other one finishes once
        summary = run(tmp_path / "ray", ["bc", "centralized", "dies"], backend="ray", jobs=2, max_retries=1)
    finally:
        ray.shutdown()
    local, remote = records(tmp_path / "local"), records(tmp_path / "ray")
    assert set(local) <= set(remote)
    for key, record in local.items():
        assert record["status"] == "done", record.get("error")
        assert remote[key]["result"] == record["result"] | _timing(remote[key]["result"]), key
    assert (tmp_path / "marker").exists() and summary["failed"] == 0 and summary["done"] == 1
    assert remote["train/coop-comm/analytic/100-demos/dies/seed-0"]["status"] == "done"
    # the MAGAIL cell measured reward recovery on held-out expert and policy rollouts
    recovery = local["train/coop-comm/analytic/100-demos/centralized/seed-0"]["result"]["reward_recovery"]
    assert set(recovery) >= {"expert", "policy"} and -1 <= recovery["policy"]["episode"]["pearson"] <= 1


def _free_ports(n: int) -> list[int]:
    sockets = [socket.socket() for _ in range(n)]
    for sock in sockets:
        sock.bind(("127.0.0.1", 0))
    ports = [sock.getsockname()[1] for sock in sockets]
    for sock in sockets:
        sock.close()
    return ports


@contextmanager
def ray_head(num_cpus: int = 1):
    """A separate one-node Ray cluster (``ray start --head --block`` in its own process group, every port chosen
    free), yielding its address ``127.0.0.1:PORT``; the group is terminated on exit."""
    port, client, node, objects, agent, agent_grpc, metrics, runtime_env, dashboard, *workers = _free_ports(24)
    temp_dir = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short: Ray's unix socket paths are length-limited
    command = [
        sys.executable,
        "-c",
        "import sys; from ray.scripts.scripts import main; sys.exit(main())",
        "start",
        "--head",
        "--block",
        f"--port={port}",
        f"--num-cpus={num_cpus}",
        "--include-dashboard=false",
        f"--dashboard-port={dashboard}",
        "--disable-usage-stats",
        f"--temp-dir={temp_dir}",
        f"--ray-client-server-port={client}",
        f"--node-manager-port={node}",
        f"--object-manager-port={objects}",
        f"--dashboard-agent-listen-port={agent}",
        f"--dashboard-agent-grpc-port={agent_grpc}",
        f"--metrics-export-port={metrics}",
        f"--runtime-env-agent-port={runtime_env}",
        f"--worker-port-list={','.join(map(str, workers))}",
    ]
    log = open(Path(temp_dir) / "head.log", "w")
    head = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while "Ray runtime started" not in Path(log.name).read_text():
            if head.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"ray start failed:\n{Path(log.name).read_text()[-3000:]}")
            time.sleep(0.5)
        yield f"127.0.0.1:{port}"
    finally:
        for sig in (signal.SIGTERM, signal.SIGKILL):  # SIGKILL: whatever SIGTERM left running (raylet, GCS)
            try:
                os.killpg(head.pid, sig)  # the head and every process it started (one process group)
            except ProcessLookupError:
                break
            try:
                head.wait(5)
            except subprocess.TimeoutExpired:
                pass
        log.close()
        shutil.rmtree(temp_dir, ignore_errors=True)


def test_a_separate_ray_cluster_at_an_address_gives_the_local_results(tmp_path):
    """``--backend ray --address 127.0.0.1:PORT`` on a cluster started apart (``ray start --head``): the package is
    shipped to its workers (``py_modules``) and the records equal the local backend's."""
    pytest.importorskip("ray", reason="the ray extra is not installed")
    from ray import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import this test module
    methods = ["bc", "centralized"]
    run(tmp_path / "local", methods, jobs=1)
    with ray_head(num_cpus=1) as address:
        summary = run(tmp_path / "ray", methods, backend="ray", address=address)
    local, remote = records(tmp_path / "local"), records(tmp_path / "ray")
    assert summary["done"] == len(local) == len(remote) == 3 and summary["failed"] == 0  # 1 reference + 2 trained
    for key, record in local.items():
        assert record["status"] == "done" and remote[key]["status"] == "done", (key, remote[key].get("error"))
        assert remote[key]["result"] == record["result"] | _timing(remote[key]["result"]), key
        assert remote[key]["pid"] != os.getpid()  # run by the cluster's workers, not the driver
    session = json.loads((tmp_path / "ray" / "sessions.jsonl").read_text().splitlines()[-1])
    assert session["backend"] == "ray"
    assert {r.get("run") for r in remote.values()} == {session["run"]}


def _timing(result: dict) -> dict:
    """The wall-clock fields of a result (they differ between runs; everything else must not)."""
    return {
        k: v for k, v in result.items() if k in ("train_seconds", "bc_seconds", "learn_seconds", "steps_per_second")
    }


# ---------------------------------------------------------------------------------------------------------
# MAGAIL cells that differ only in their discriminator run one BC
def test_magail_cells_of_one_seed_share_the_first_ones_bc():
    cells = build_grid(["coop-nav", "keep-away"], [100], list(METHODS), [0, 1], ["analytic"])
    trains = {c.key: c for c in cells if c.kind == "train"}
    for c in trains.values():
        donor = f"train/{c.task}/{c.expert}/100-demos/centralized/seed-{c.seed}"
        assert c.bc_from == (donor if c.method in ("decentralized", "zero-sum", "magail-bc") else None), c.key
        assert c.bc_from is None or c.bc_from in trains
    # not part of the configuration: the results are the same either way (next test)
    c = next(c for c in trains.values() if c.bc_from)
    assert Cell(c.kind, c.task, c.expert, c.seed, c.demos, c.method, c.config).config_hash() == c.config_hash()
    # a grid without the donor method still names it, with the configuration its record must have (next tests)
    alone = [c for c in build_grid(["coop-nav"], [100], ["decentralized"], [0], ["analytic"]) if c.kind == "train"]
    donor = trains["train/coop-nav/analytic/100-demos/centralized/seed-0"]
    assert [(c.bc_from, c.bc_from_hash) for c in alone] == [(donor.key, donor.config_hash())]
    assert trains["train/coop-nav/analytic/100-demos/magail-bc/seed-0"].bc_from_hash == donor.config_hash()
    # other BC-relevant keywords: no sharing
    from sb3_magail.experiments.grid import share_bc

    base = {"hyperparams": {"bc_pretrain_steps": 100, "discriminator": "centralized"}}
    other = {"hyperparams": {"bc_pretrain_steps": 200, "discriminator": "decentralized"}}
    same = {"hyperparams": {"bc_pretrain_steps": 100, "discriminator": "decentralized", "reward": "gail"}}
    methods = {n: METHODS[n] for n in ("centralized", "decentralized")}
    assert share_bc(methods, {"centralized": base, "decentralized": other}) == {}
    assert share_bc(methods, {"centralized": base, "decentralized": same}) == {"decentralized": "centralized"}
    no_bc = {"hyperparams": {"bc_pretrain_steps": 0, "discriminator": "decentralized"}}
    assert share_bc(methods, {"centralized": {"hyperparams": {**no_bc["hyperparams"]}}, "decentralized": no_bc}) == {}
    # MAGAIL's BC alone takes the actors of a MAGAIL run with its BC keywords, and never gives its own
    methods = {n: METHODS[n] for n in ("magail-bc", "centralized")}
    run = {"recovery_episodes": 20, "hyperparams": {**base["hyperparams"], "n_timesteps": 1000}}
    alone = {"trainer": "magail-bc", "recovery_episodes": 0, "hyperparams": base["hyperparams"]}
    assert share_bc(methods, {"magail-bc": alone, "centralized": run}) == {"magail-bc": "centralized"}
    longer = {**alone, "hyperparams": {**alone["hyperparams"], "bc_pretrain_steps": 200}}
    assert share_bc(methods, {"magail-bc": longer, "centralized": run}) == {}
    assert share_bc({"magail-bc": METHODS["magail-bc"]}, {"magail-bc": alone}) == {}


def test_a_reused_bc_gives_the_same_result_bit_for_bit():
    """The decentralized cell started from the centralized cell's BC actors ends exactly where its own BC leads;
    actors that do not fit are refused with the reason, and the cell clones its own."""
    from sb3_magail.experiments.cells import execute
    from sb3_magail.experiments.grid import method_hyperparams
    from sb3_magail.experiments.store import BC_ACTORS, bc_input_key

    def cell(method, bc_from=None):
        hp = {**method_hyperparams(METHODS[method], "coop-comm", quick=True), "n_timesteps": 400}
        hp["bc_pretrain_steps"] = 30
        config = {"eval_episodes": 4, "eval_backend": "batched", "quick": True, "hyperparams": hp}
        return Cell("train", "coop-comm", "analytic", 0, 100, method, config, bc_from=bc_from)

    donor = cell("centralized")
    donor_record, artifacts = execute(donor)
    assert donor_record["status"] == "done", donor_record.get("traceback")
    assert set(artifacts) == {BC_ACTORS}
    shared = cell("decentralized", bc_from=donor.key)
    reused, reused_artifacts = execute(shared, {bc_input_key(donor.key): artifacts[BC_ACTORS]})
    own, own_artifacts = execute(shared)  # no input: its own BC
    assert reused["status"] == own["status"] == "done", (reused.get("traceback"), own.get("traceback"))
    assert reused["result"]["bc_reused_from"] == donor.key and "bc_reused_from" not in own["result"]
    assert own_artifacts[BC_ACTORS] == artifacts[BC_ACTORS] and BC_ACTORS not in reused_artifacts
    strip = {"bc_reused_from", *_timing(own["result"])}
    assert {k: v for k, v in reused["result"].items() if k not in strip} == {
        k: v for k, v in own["result"].items() if k not in strip
    }
    # a file that is not the model's actors: refused, said why, and BC runs
    for bad, reason in ((b"not an npz", "readable .npz"), (_npz(w=np.zeros(3, np.float32)), "hold")):
        broken, _ = execute(shared, {bc_input_key(donor.key): bad})
        assert broken["status"] == "done" and reason in broken["result"]["bc_reuse_error"]
        assert broken["result"]["score"] == own["result"]["score"]
    # MAGAIL's BC start: the donor's actors evaluated as they are, the same as cloning them again; no learn()
    hp = {k: v for k, v in donor.config["hyperparams"].items() if k != "n_timesteps"}
    config = {**donor.config, "hyperparams": hp, "trainer": "magail-bc"}
    start = Cell("train", "coop-comm", "analytic", 0, 100, "magail-bc", config, bc_from=donor.key)
    from_donor, _ = execute(start, {bc_input_key(donor.key): artifacts[BC_ACTORS]})
    cloned, cloned_artifacts = execute(start)
    assert from_donor["status"] == cloned["status"] == "done", (from_donor.get("traceback"), cloned.get("traceback"))
    assert from_donor["result"]["bc_reused_from"] == donor.key and cloned_artifacts[BC_ACTORS] == artifacts[BC_ACTORS]
    assert from_donor["result"]["score"] == cloned["result"]["score"] and from_donor["env_steps"] == 0
    assert from_donor["result"]["bc_nll"] == cloned["result"]["bc_nll"] == donor_record["result"]["bc_nll"]


def _npz(**arrays) -> bytes:
    import io

    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def test_saved_bc_actors_are_used_only_from_a_finished_donor_of_the_expected_configuration(tmp_path):
    from sb3_magail.experiments.store import BC_ACTORS, bc_input_key

    store = ResultsDir(tmp_path)
    donor = Cell("train", "coop-nav", "analytic", 0, 100, "centralized", {"hyperparams": {"bc_pretrain_steps": 5}})
    other = Cell("train", "coop-nav", "analytic", 0, 100, "centralized", {"hyperparams": {"bc_pretrain_steps": 6}})

    def recipient(expected):
        return Cell("train", "coop-nav", "analytic", 0, 100, "magail-bc", bc_from=donor.key, bc_from_hash=expected)

    write_done_record(store, donor, {"score": {"team_mean": 0.0}})
    store.write(json.loads(store.record_path(donor.key).read_text()), {BC_ACTORS: b"actors"})
    key = bc_input_key(donor.key)
    assert store.inputs(recipient(donor.config_hash())) == {key: b"actors"}
    assert store.inputs(recipient(None)) == {key: b"actors"}
    # actors left by a donor recorded with another configuration (a changed zoo entry) are not used
    assert store.inputs(recipient(other.config_hash())) == {}
    # nor those of a donor whose latest run failed (the file is an earlier run's)
    failed = json.loads(store.record_path(donor.key).read_text())
    store.record_path(donor.key).write_text(json.dumps({**failed, "status": "failed", "error": "boom"}))
    assert store.inputs(recipient(donor.config_hash())) == {}


def test_a_cell_that_reuses_a_bc_waits_for_it_and_runs_when_it_failed(tmp_path):
    store = ResultsDir(tmp_path)
    config = {"eval_episodes": 2, "eval_backend": "batched"}

    def train(method, bc_from=None, seed=0):
        return Cell("train", "coop-comm", "analytic", seed, 100, method, config, bc_from=bc_from)

    slow, failing = train("slow"), train("boom", seed=1)
    waits, runs_anyway = train("bc", slow.key), train("bc", failing.key, seed=1)
    # two workers: without the soft dependency, `waits` would start at once beside `slow`
    summary = run_cells([slow, waits, failing, runs_anyway], store, LocalBackend(store, 2, TOY), progress=False)
    assert summary == {"done": 3, "failed": 1, "skipped": 0, "deferred": 0}
    recs = records(tmp_path)
    started = {k: time.mktime(time.strptime(r["started"], "%Y-%m-%d %H:%M:%S UTC")) for k, r in recs.items()}
    assert started[waits.key] >= started[slow.key] + 2
    assert recs[runs_anyway.key]["status"] == "done" and recs[failing.key]["status"] == "failed"


class InstantBackend:
    """One worker whose cells end at once, recorded as having taken ``wall[i]`` seconds (the i-th cell submitted)."""

    jobs, run = 1, None

    def __init__(self, store, wall):
        self.store, self.wall, self.cells = store, list(wall), []

    def free(self):
        return 1 - len(self.cells)

    def submit(self, cell):
        self.cells.append(cell)

    def wait(self, timeout):
        ended = []
        for cell in self.cells:
            write_done_record(self.store, cell, {"score": {"team_mean": 0.0}}, wall_seconds=self.wall.pop(0))
            ended.append((cell, {"written": True}, {}, ""))
        self.cells = []
        return ended

    def close(self):
        pass


def test_the_remaining_time_follows_the_pace_of_the_run(tmp_path, capsys):
    """Expected 600 s per cell. The first cell takes 1200 s (2x its estimate), so the other two show 40 min, not
    20; the second takes 600 s (pace 1.50x over both: 15 min for the last), the third 600 s (1.33x)."""
    store = ResultsDir(tmp_path)
    cells = [Cell("train", "coop-nav", "analytic", seed, 100, "bc") for seed in range(3)]
    run_cells(cells, store, InstantBackend(store, [1200.0, 600.0, 600.0]), estimate=lambda cell: 600.0)
    lines = [line for line in capsys.readouterr().out.splitlines() if "left (expected" in line]
    assert [line.split("; ")[-1] for line in lines] == [
        "~40 min left (expected, at this run's 2.00x pace)",
        "~15 min left (expected, at this run's 1.50x pace)",
        "~0 min left (expected, at this run's 1.33x pace)",
    ]


def test_the_pace_waits_for_enough_finished_work(tmp_path, capsys):
    """A first cell expected at 2 s that takes 6 s (process start-up) must not triple the hours left: the pace is
    applied once the finished cells were expected to take five minutes, here after the 600 s cell."""
    store = ResultsDir(tmp_path)
    cells = [Cell("train", "coop-nav", "analytic", seed, 100, "bc") for seed in range(3)]
    expected = {0: 2.0, 1: 600.0, 2: 600.0}
    run_cells(cells, store, InstantBackend(store, [6.0, 900.0, 600.0]), estimate=lambda c: expected[c.seed])
    lines = [line for line in capsys.readouterr().out.splitlines() if "left (expected" in line]
    assert [line.split("; ")[-1] for line in lines] == [
        "~20 min left (expected)",
        "~15 min left (expected, at this run's 1.50x pace)",
        "~0 min left (expected, at this run's 1.25x pace)",
    ]


class ClockedBackend(InstantBackend):
    """An :class:`InstantBackend` whose clock advances by each cell's wall seconds as it ends."""

    def __init__(self, store, wall):
        super().__init__(store, wall)
        self.now = 0.0

    def clock(self):
        return self.now

    def wait(self, timeout):
        self.now += sum(self.wall[: len(self.cells)])
        return super().wait(timeout)


def test_a_time_limit_starts_only_the_cells_that_fit_and_leaves_the_rest_for_a_rerun(tmp_path):
    """One worker, 600 s expected per cell, a 25-minute limit. The reference and the first BC fit (0 + 600 and
    600 + 600 <= 1500 s); the next would end at 1800 s, so it, the last BC and the cross-play cell that needs a
    deferred one are left unrecorded, not failed; a rerun without the limit does them and keeps the rest."""
    store = ResultsDir(tmp_path)
    ref = Cell("reference", "coop-nav", "analytic", 0)
    bcs = [Cell("train", "coop-nav", "analytic", seed, 100, "bc") for seed in range(3)]
    play = Cell("crossplay", "coop-nav", "analytic", 0, 100, "bc", deps=(bcs[2].key,))
    cells = [ref, *bcs, play]
    backend = ClockedBackend(store, [600.0] * 5)
    counts = run_cells(cells, store, backend, estimate=lambda c: 600.0, time_limit=1500.0, clock=backend.clock)
    assert counts == {"done": 2, "failed": 0, "skipped": 0, "deferred": 3}
    assert [store.status(c.key) for c in cells] == ["done", "done", None, None, None]
    # at a 2x pace (known after the first 600 s cell), a 600 s cell must have 1200 s to go
    store2 = ResultsDir(tmp_path / "slow")
    slow = ClockedBackend(store2, [1200.0] * 5)
    counts = run_cells(cells[1:4], store2, slow, estimate=lambda c: 600.0, time_limit=2399.0, clock=slow.clock)
    assert counts["done"] == 1 and counts["deferred"] == 2
    again = run_cells(cells, store, InstantBackend(store, [600.0] * 3), estimate=lambda c: 600.0, progress=False)
    assert again == {"done": 3, "failed": 0, "skipped": 2, "deferred": 0}
    # through reproduce and its session log: a limit no cell fits records nothing and logs what it left
    out = tmp_path / "grid"
    summary = run(out, ["bc"], time_limit=1e-3)
    assert summary["done"] == summary["failed"] == 0 and summary["deferred"] == 2 and not records(out)
    assert ResultsDir(out).sessions()[-1]["deferred"] == 2
    logged = ResultsDir(out).sessions()
    with pytest.raises(ValueError, match="time_limit must be > 0 seconds"):
        run(out, ["bc"], time_limit=0.0)
    assert ResultsDir(out).sessions() == logged  # refused before a session was logged
    with pytest.raises(ValueError, match="time_limit must be > 0 seconds"):
        run(tmp_path / "never", ["bc"], time_limit=-1.0)
    assert not (tmp_path / "never").exists()


# ---------------------------------------------------------------------------------------------------------
# the report, from a fixture results directory with known numbers


def fixture_dir(root: Path, magail_gain: dict[int, float]) -> ResultsDir:
    """coop-nav (analytic expert: 0 = random, 10 = expert score... shifted per seed), 5 seeds, BC and centralized
    MAGAIL at 100 and 200 demonstrations; keep-away cross-play."""
    store = ResultsDir(root)
    rng = np.random.default_rng(0)
    for seed in range(5):
        ref = {
            "expert": {"team_mean": -10.0 - seed, "per_agent": {}},
            "random": {"team_mean": -110.0 - seed, "per_agent": {}},
        }
        write_done_record(store, Cell("reference", "coop-nav", "analytic", seed), ref)
        for demos in (100, 200):
            bc_norm = 0.6 + 0.02 * seed
            for method, norm in (("bc", bc_norm), ("centralized", bc_norm + magail_gain[demos] + rng.normal(0, 0.01))):
                score = -110.0 - seed + 100.0 * norm
                write_done_record(
                    store, Cell("train", "coop-nav", "analytic", seed, demos, method), {"score": {"team_mean": score}}
                )
        ka = {
            "expert": {"team_mean": 0.0, "per_agent": {"adversary_0": 1.0, "agent_0": -5.0}},
            "random": {"team_mean": 0.0, "per_agent": {"adversary_0": 3.0, "agent_0": -60.0}},
        }
        write_done_record(store, Cell("reference", "keep-away", "mack", seed), ka)
        for method, (a, b) in (("bc", (-9.0, -9.0)), ("decentralized", (-10.0 - seed * 0.1, -7.0 + seed * 0.1))):
            play = {
                "bc_agent_vs_method_adversary": {"agent_return": a},
                "method_agent_vs_bc_adversary": {"agent_return": b},
            }
            write_done_record(store, Cell("crossplay", "keep-away", "mack", seed, 200, method), play)
    return store


def test_report_from_a_fixture_directory(tmp_path):
    store = fixture_dir(tmp_path, magail_gain={100: 0.1, 200: 0.0})
    text = render(store)
    png = tmp_path / "figure2.png"
    assert png.exists() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    results = Results(store)
    # normalized scores use each seed's own references
    per_seed = results.per_seed(("coop-nav", "analytic", 100, "bc"))
    assert [round(n, 6) for _, n in per_seed.values()] == [round(0.6 + 0.02 * s, 6) for s in range(5)]
    # the paired MAGAIL - BC row: the t-interval of scipy; "above" only where it excludes zero
    ours = [n for _, n in results.per_seed(("coop-nav", "analytic", 100, "centralized")).values()]
    bc = [n for _, n in per_seed.values()]
    diff = np.subtract(ours, bc)
    low, high = stats.t.interval(0.95, len(diff) - 1, loc=diff.mean(), scale=stats.sem(diff))
    stat = paired(ours, bc)
    assert stat["low"] == pytest.approx(low) and stat["high"] == pytest.approx(high)
    rows = {line.split("|")[3].strip(): line for line in text.splitlines() if "Centralized MAGAIL - BC" in line}
    assert rows["100"].rstrip(" |").endswith("above")
    assert "above" not in rows["200"] and "met" not in rows["200"]
    # the cooperative table: the paper's value and the interval verdict (0.62 at 100 demos: our BC is 0.64 +- 0.03)
    bc100 = next(line for line in text.splitlines() if line.startswith("| coop-nav | analytic | 100 | BC |"))
    assert "| 0.640 +- 0.032 | 0.62 |" in bc100 and "not shown" in bc100
    # Table 2 with the paper's values next to ours
    play = next(line for line in text.splitlines() if line.startswith("| keep-away | 200 | Decentralized MAGAIL |"))
    assert "| 23.56 |" in play and "| 28.73 |" in play and "above" in play
    assert "expert vs expert" in text and "random vs random" in text
    assert write_report(tmp_path).read_text().startswith("# Reproduction")


def test_a_panel_without_finished_cells_is_marked_not_given_an_empty_legend(tmp_path):
    """The figure is every protocol by every task: a pair with no training cell yet (here coop-comm under the mack
    protocol) is drawn as an empty panel saying so, without matplotlib's empty-legend warning."""
    store = fixture_dir(tmp_path, magail_gain={100: 0.1, 200: 0.0})
    write_done_record(store, Cell("train", "coop-nav", "mack", 0, 100, "bc"), {"score": {"team_mean": -50.0}})
    write_done_record(store, Cell("train", "coop-comm", "analytic", 0, 100, "bc"), {"score": {"team_mean": -50.0}})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        render(store)
    assert not [w for w in caught if "legend" in str(w.message)]
    assert (tmp_path / "figure2.png").stat().st_size > 10_000


def test_the_time_table_splits_protocols_and_gives_each_groups_range(tmp_path):
    """The same task and method under two expert protocols are two rows, each with its mean, its min - max and
    its mean on each UTC day its cells started."""
    store = ResultsDir(tmp_path)
    starts = ("2026-12-17 23:59:59 UTC", "2026-12-21 00:00:00 UTC", "2026-12-21 10:00:00 UTC")
    for seed, wall, started in zip(range(3), (100.0, 300.0, 500.0), starts):
        cell = Cell("train", "coop-nav", "analytic", seed, 100, "bc")
        write_done_record(store, cell, {"score": {"team_mean": -50.0}}, wall_seconds=wall)
        store.write({**store.record(cell.key), "started": started})
    write_done_record(
        store, Cell("train", "coop-nav", "mack", 0, 100, "bc"), {"score": {"team_mean": -50.0}}, wall_seconds=40.0
    )
    lines = timing_table(Results(store))
    assert lines[0].startswith("| task | expert | method | cells | wall time per cell | min - max |")
    assert lines[0].endswith("| mean by start day (cells) |")
    assert (
        "| coop-nav | analytic | BC | 3 | 300 s | 100 - 500 s | 100 | - | "
        "2026-12-17: 100 s (1); 2026-12-21: 400 s (2) |" in lines
    )
    assert "| coop-nav | mack | BC | 1 | 40 s | 40 - 40 s | 100 | - | - |" in lines  # no start time recorded


def test_the_page_counts_finished_cells_and_names_the_largest_logged_run_not_a_plan(tmp_path):
    """Runs may cover part of a grid: the page gives each logged run's size and never calls the largest "planned"."""
    store = fixture_dir(tmp_path, magail_gain={100: 0.1, 200: 0.0})
    done = len(Results(store).records)
    for command, started, cells in (("sb3-magail reproduce --demos 100", "t0", 7), ("sb3-magail reproduce", "t1", 70)):
        store.log_session({"command": command, "started": started, "cells": cells, "status": "running"})
    store.log_session({"command": "sb3-magail reproduce", "started": "t1", "cells": 70, "status": "finished"})
    lines = render(store).splitlines()
    assert f"- cells finished: {done}; 0 failed; the largest run logged here covered 70 cells" in lines
    assert "- last run logged: `sb3-magail reproduce` (t1, 70 cells, finished)" in lines
    assert "planned" not in "\n".join(lines)


def test_the_page_credits_every_finished_cell_to_the_run_that_started_before_it(tmp_path):
    """Each finished cell counts for the latest run logged at or before its start, over every run (not only the
    last few); a cell older than every logged run is counted apart, and failed cells are not credited."""
    store = ResultsDir(tmp_path)
    first, second = "sb3-magail reproduce --demos 100", "sb3-magail reproduce --demos 200"
    store.log_session({"command": first, "started": "2026-12-15 14:30 UTC", "cells": 3, "status": "running"})
    store.log_session({"command": second, "started": "2026-12-16 09:00 UTC", "cells": 1, "status": "running"})
    store.log_session({"command": first, "started": "2026-12-17 10:00 UTC", "cells": 3, "status": "finished"})
    starts = {0: "2026-12-15 14:30:05 UTC", 1: "2026-12-17 10:00:00 UTC", 2: "2026-12-14 23:59:59 UTC"}
    for seed, started in starts.items():
        cell = Cell("train", "coop-nav", "analytic", seed, 100, "bc")
        write_done_record(store, cell, {"score": {"team_mean": -50.0}})
        store.write({**store.record(cell.key), "started": started})
    cell = Cell("train", "coop-nav", "analytic", 0, 200, "bc")
    write_done_record(store, cell, {"score": {"team_mean": -50.0}})
    store.write({**store.record(cell.key), "started": "2026-12-16 09:01:00 UTC"})
    failed = Cell("train", "coop-nav", "analytic", 1, 200, "bc")
    write_done_record(store, failed, {})
    store.write({**store.record(failed.key), "status": "failed", "started": "2026-12-16 09:02:00 UTC"})
    groups, orphans = cells_by_command(store.sessions(), Results(store).records)
    assert orphans == 1
    assert groups == [
        {"command": first, "cells": 2, "first": "2026-12-15 14:30", "last": "2026-12-17 10:00"},
        {"command": second, "cells": 1, "first": "2026-12-16 09:01", "last": "2026-12-16 09:01"},
    ]
    lines = render(store).splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("- cells finished by each command"))
    assert lines[at + 1 : at + 4] == [
        f"  - `{first}`: 2 cells, 2026-12-15 to 2026-12-17",
        f"  - `{second}`: 1 cell, 2026-12-16",
        "  - no logged run before them: 1 cell",
    ]


def test_cells_keep_the_id_of_their_run_so_two_runs_in_one_minute_are_told_apart(tmp_path):
    """A run logs an id on both its lines and stamps it on every record it writes; the page credits cells by that id,
    so two runs started in the same minute (two processes on one directory) keep their own cells and stay two runs."""
    out = tmp_path / "grid"
    run(out, ["bc"], jobs=1)
    logged = ResultsDir(out).sessions()
    assert [s["status"] for s in logged] == ["running", "finished"] and logged[0]["run"] == logged[1]["run"]
    stamped = {r.get("run") for r in records(out).values()}
    assert stamped == {logged[0]["run"]}
    # two runs in one minute: by time alone every cell would count for the later one
    store = ResultsDir(tmp_path / "two")
    first, second = "sb3-magail reproduce --seeds 0", "sb3-magail reproduce --seeds 1"
    for command, ident in ((first, "a"), (second, "b")):
        for status in ("running", "finished"):
            store.log_session({"command": command, "started": "2026-12-21 23:30 UTC", "run": ident, "status": status})
    for seed, ident in ((0, "a"), (0, "b"), (1, "b")):
        cell = Cell("train", "coop-nav", "analytic", seed, 100 if ident == "a" else 200, "bc")
        write_done_record(store, cell, {"score": {"team_mean": -50.0}})
        store.write({**store.record(cell.key), "started": "2026-12-21 23:31:00 UTC", "run": ident})
    groups, orphans = cells_by_command(store.sessions(), Results(store).records)
    assert orphans == 0
    assert [(g["command"], g["cells"]) for g in groups] == [(first, 1), (second, 2)]
    assert [s["command"] for s in unique_runs(store.sessions())] == [first, second]
    assert "- last run logged: `sb3-magail reproduce --seeds 1` (2026-12-21 23:30 UTC, ?" in render(store)


def test_the_paired_table_compares_magail_with_its_own_bc_start_too(tmp_path):
    """MAGAIL - MAGAIL's BC start (the adversarial stage's gain) beside MAGAIL - BC, with scipy's t-interval."""
    store = fixture_dir(tmp_path, magail_gain={100: 0.1, 200: 0.0})
    centralized = Results(store).per_seed(("coop-nav", "analytic", 100, "centralized"))
    rng = np.random.default_rng(1)
    for seed, (score, _) in centralized.items():  # the start is 0.05 (normalized) below MAGAIL, +- 0.005
        start = {"score": {"team_mean": score - 5.0 + rng.normal(0, 0.5)}}
        write_done_record(store, Cell("train", "coop-nav", "analytic", seed, 100, "magail-bc"), start)
    text = render(store)
    results = Results(store)
    ours = [n for _, n in results.per_seed(("coop-nav", "analytic", 100, "centralized")).values()]
    start = [n for _, n in results.per_seed(("coop-nav", "analytic", 100, "magail-bc")).values()]
    diff = np.subtract(ours, start)
    low, high = stats.t.interval(0.95, len(diff) - 1, loc=diff.mean(), scale=stats.sem(diff))
    row = next(line for line in text.splitlines() if "| Centralized MAGAIL - MAGAIL's BC start |" in line)
    assert row.startswith("| coop-nav | analytic | 100 |") and row.rstrip(" |").endswith("above")
    assert f"{diff.mean():+.3f} [{low:+.3f}, {high:+.3f}]" in row
    assert not [line for line in text.splitlines() if "| 200 | Centralized MAGAIL - MAGAIL's BC start" in line]
    assert "| coop-nav | analytic | 200 | Centralized MAGAIL - BC |" in text  # the BC baseline's rows stay
    table = [line for line in text.splitlines() if line.startswith("| coop-nav | analytic | 100 |")]
    assert [line.split("|")[4].strip() for line in table][:3] == ["BC", "MAGAIL's BC start", "Centralized MAGAIL"]


def test_command_line(tmp_path, capsys):
    from sb3_magail.cli import main

    out = tmp_path / "full"
    assert main(["reproduce", "--dry-run", "--out", str(out), "--jobs", "2"]) == 0
    printed = capsys.readouterr().out
    # the full cooperative grid: 2 tasks x 2 experts x (5 references + 4 demos x 5 methods x 5 seeds), the methods
    # BC, MAGAIL's BC start, GAIL, centralized and decentralized MAGAIL
    assert "420 cells, 0 already finished" in printed and "expected time" in printed
    # and by task, protocol and method: every method of both tasks and protocols, and the references
    by_method = [line.split(":")[0].split() for line in printed.splitlines() if line.endswith("h of one worker")]
    assert len(by_method) == 2 * 2 * 6
    assert ["coop-nav", "mack", "magail-bc"] in by_method and ["coop-comm", "analytic", "reference"] in by_method
    assert not out.exists()  # a dry run writes nothing
    assert main(["reproduce", "--report-only", "--out", str(out)]) == 2
    assert "holds no results" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # argparse's choices reject an unknown method
        main(["reproduce", "--methods", "dagger"])
    assert main(["reproduce", "--time-limit", "0", "--out", str(out)]) == 2
    assert "--time-limit must be > 0 minutes, got 0.0" in capsys.readouterr().err


def test_expected_time_scales_the_measured_rates_by_the_budgets(tmp_path):
    from sb3_magail.experiments import estimator, time_by_method, time_finished
    from sb3_magail.experiments.backends import expected_seconds

    store = ResultsDir(tmp_path)
    hp = {"n_timesteps": 1000, "bc_pretrain_steps": 100, "discriminator": "centralized"}
    done = Cell("train", "coop-comm", "analytic", 0, 100, "centralized", {"hyperparams": hp})
    store.write(
        {
            "key": done.key,
            "config": done.full_config(),
            "config_hash": done.config_hash(),
            "status": "done",
            "result": {"learn_seconds": 10.0, "bc_seconds": 5.0},
            "wall_seconds": 20.0,
        }
    )
    bigger = Cell(
        "train",
        "coop-comm",
        "analytic",
        1,
        100,
        "centralized",
        {"hyperparams": {**hp, "n_timesteps": 2000, "bc_pretrain_steps": 200}},
    )
    estimate = estimator(store)
    assert estimate(bigger) == pytest.approx(5.0 + 2 * 10.0 + 2 * 5.0)  # overhead + steps + BC
    # two such cells on two workers run side by side; three take two rounds
    assert expected_seconds([bigger] * 2, estimate, jobs=2) == pytest.approx(35.0)
    assert expected_seconds([bigger] * 3, estimate, jobs=2) == pytest.approx(70.0)
    # a protocol with no finished cell of its own takes the other protocol's rates; once it has some, its own
    other = Cell("train", "coop-comm", "mack", 1, 100, "centralized", dict(bigger.config))
    assert estimate(other) == pytest.approx(35.0)
    slow = Cell("train", "coop-comm", "mack", 0, 100, "centralized", {"hyperparams": hp})
    slow_record = {**store.record(done.key), "key": slow.key, "config": slow.full_config()}
    slow_record.update(config_hash=slow.config_hash(), result={"learn_seconds": 30.0, "bc_seconds": 5.0})
    store.write({**slow_record, "wall_seconds": 40.0, "started": "2026-12-21 10:00:00 UTC"})
    estimate = estimator(store)
    assert estimate(other) == pytest.approx(5.0 + 2 * 30.0 + 2 * 5.0)
    assert estimate(bigger) == pytest.approx(35.0)
    # the dry run's account of what is finished, by protocol (unfinished cells count for nothing)
    store.write({**slow_record, "wall_seconds": 5400.0, "started": "2026-12-21 10:00:00 UTC"})
    later = Cell("train", "coop-comm", "mack", 2, 100, "centralized", {"hyperparams": hp})
    later_record = {**slow_record, "key": later.key, "config": later.full_config(), "config_hash": later.config_hash()}
    store.write({**later_record, "wall_seconds": 1800.0, "started": "2026-12-22 01:00:00 UTC"})
    assert time_finished([done, slow, later, bigger, other], store) == [
        "  finished, analytic experts: 1 cell, 0.0 h of one worker",
        "  finished, mack experts: 2 cells, 2.0 h of one worker (2026-12-21 to 2026-12-22)",
    ]
    # and where the expected time goes, by task, protocol and method, longest first (one cell is "1 cell")
    assert time_by_method([other, other, bigger], estimator(store)) == [
        "  coop-comm mack centralized: 2 cells, 2.0 h of one worker",
        "  coop-comm analytic centralized: 1 cell, 0.0 h of one worker",
    ]


def test_the_page_says_which_cells_trained_on_thinned_demonstrations(tmp_path):
    """Cells of ``--demo-subsample K`` keep every K-th transition: the page says so, since "demos" counts episodes."""
    store = ResultsDir(tmp_path)
    for seed, k in ((0, 10), (1, 10), (2, 2), (3, 1)):
        cell = Cell("train", "coop-comm", "mack", seed, 10, "bc")
        write_done_record(store, cell, {"score": {"team_mean": -40.0}})
        record = store.record(cell.key)
        config = record["config"] if k == 1 else {**record["config"], "demo_subsample": k}
        store.write({**record, "config": config})
    lines = render(store).splitlines()
    assert (
        "- demonstrations thinned in time (`--demo-subsample`): every 2nd transition in 1 of the 4 training cells; "
        'every 10th transition in 2 of the 4 training cells ("demos" counts episodes)' in lines
    )
    plain = ResultsDir(tmp_path / "plain")
    write_done_record(plain, Cell("train", "coop-comm", "mack", 0, 10, "bc"), {"score": {"team_mean": -40.0}})
    assert not [line for line in render(plain).splitlines() if "thinned" in line]


def test_a_rebundled_expert_is_recorded_and_refused_where_the_old_one_ran(tmp_path, monkeypatch):
    """Cells record the digests of their demonstration set and expert checkpoint when those are not the first
    bundle's: a directory holding the old expert's cells refuses a rerun on new files, and a worker with other files
    than the planner refuses to run a cell."""
    from sb3_magail.experiments import bundle, grid
    from sb3_magail.experiments.cells import check_expert_files

    out = tmp_path / "grid"
    run(out, ["bc"])
    # the files as shipped are the first bundle's: nothing recorded, so the older records keep their hashes
    assert grid.recorded_expert_files("coop-comm", "analytic") is None
    assert all("expert_files" not in r["config"] for r in records(out).values())
    files = grid.expert_files("coop-nav", "mack")
    assert set(files) == {"data/bundled/coop-nav-mack.npz", "experts/checkpoints/coop-nav-mack.zip"}
    assert all(len(d) == 16 for d in files.values())
    # a rebundled coop-comm set (its digest no longer the first bundle's)
    monkeypatch.setitem(bundle.FIRST_BUNDLE, "data/bundled/coop-comm.npz", "0" * 16)
    cells = build_grid(["coop-comm"], [100], ["bc"], [0], ["analytic"], quick=True, registry=TOY)
    assert {c.kind for c in cells} == {"reference", "train"}
    assert all(c.config["expert_files"] == grid.expert_files("coop-comm", "analytic") for c in cells)
    with pytest.raises(ConfigMismatchError, match=r"expert_files: None -> \{'data/bundled/coop-comm.npz'"):
        run(out, ["bc"])
    # a dry run there still estimates (from the old cells' rates), counting the refused cells as still to run
    summary = run(out, ["bc"], dry_run=True)
    assert summary["skipped"] == 0 and summary["expected_seconds"] > 0
    check_expert_files(cells[0])  # the files it was planned on are these
    stale = Cell("reference", "coop-comm", "analytic", 0, config={"expert_files": {"data/bundled/coop-comm.npz": "1"}})
    with pytest.raises(RuntimeError, match=r"planned on other expert files.*coop-comm.npz \(planned 1, here "):
        check_expert_files(stale)
    # the page says which cells ran on files other than the first bundle
    store = ResultsDir(tmp_path / "page")
    write_done_record(store, cells[-1], {"score": {"team_mean": -40.0}})
    old = Cell("train", "coop-nav", "mack", 0, 10, "bc")
    write_done_record(store, old, {"score": {"team_mean": -40.0}})
    digest = grid.expert_files("coop-comm", "analytic")["data/bundled/coop-comm.npz"]
    assert (
        "- expert files (demonstrations, checkpoint; SHA-256 prefixes): coop-comm / analytic: `coop-comm.npz` "
        f"{digest} | coop-nav / mack: the first bundle (2026-12-15)"
    ) in render(store).splitlines()
    plain = ResultsDir(tmp_path / "plain")
    write_done_record(plain, old, {"score": {"team_mean": -40.0}})
    assert not [line for line in render(plain).splitlines() if "expert files" in line]
