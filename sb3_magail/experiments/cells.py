"""Running one cell: references, a training run (with its evaluation and reward recovery), or cross-play.

:func:`execute` never raises for an error of the cell itself: the returned record then has ``status="failed"``
and the traceback, so that the grid goes on. Everything a result depends on is seeded by the cell's seed, and
torch runs on one thread, so the same cell gives the same numbers in a local worker and on a Ray worker. The
thread count and the global generators the cell sets are restored when it ends (:mod:`sb3_magail.common.scoped`),
so a caller's process is left as it was.
"""

from __future__ import annotations

import io
import os
import socket
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np

from sb3_magail.common.config import split_env_keys
from sb3_magail.common.scoped import global_random_state, torch_threads
from sb3_magail.experiments.bundle import FIRST_BUNDLE, expert_keyword
from sb3_magail.experiments.grid import EVAL_SEED_OFFSET, MAGAIL_BC, METHODS, RECOVERY_SEED_OFFSET, Cell, Method
from sb3_magail.experiments.provenance import git_commit, versions


def execute(
    cell: Cell,
    inputs: dict[str, bytes] | None = None,
    registry: dict[str, Method] | None = None,
    run: str | None = None,
):
    """Run a cell and return ``(record, artifacts)``.

    :param cell: the cell
    :param inputs: the artifacts of the cell's dependencies (cross-play: the two models' zip files, by key)
    :param registry: the methods (default :data:`~sb3_magail.experiments.grid.METHODS`)
    :param run: the id of the ``reproduce`` run that started the cell (its line in ``sessions.jsonl``), kept in the
        record so that the report credits the cell to its command without comparing clocks
    :return: the JSON record and ``{name: bytes}`` files to store next to it (a trained model)
    """
    registry = METHODS if registry is None else registry
    start = time.perf_counter()
    record: dict[str, Any] = {
        "key": cell.key,
        "config": cell.full_config(),
        "config_hash": cell.config_hash(),
        "versions": versions(),
        "commit": git_commit(),
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "started": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
    }
    if run is not None:
        record["run"] = run
    artifacts: dict[str, bytes] = {}
    try:
        with torch_threads(1), global_random_state():  # the cell's own settings, restored when it ends
            check_expert_files(cell)
            if cell.kind == "reference":
                result = run_reference(cell)
            elif cell.kind == "train":
                result, artifacts = run_train(cell, registry[cell.method], inputs)
            elif cell.kind == "crossplay":
                result = run_crossplay(cell, inputs or {}, registry)
            else:
                raise ValueError(f"unknown cell kind {cell.kind!r}")
        record.update(status="done", result=result, env_steps=int(result.pop("env_steps", 0)))
    except Exception as exc:  # the grid records the failure and goes on
        record.update(status="failed", error=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc())
    record["wall_seconds"] = round(time.perf_counter() - start, 2)
    return record, artifacts


# ---------------------------------------------------------------------------------------------------------
# experts, demonstrations, evaluation
def check_expert_files(cell: Cell) -> None:
    """Refuse to run a cell on other expert files than the grid recorded for it (a Ray worker or a checkout whose
    bundled demonstrations or expert checkpoint differ from the machine that planned the grid).

    :raises RuntimeError: naming the files whose digests differ
    """
    from sb3_magail.experiments.grid import expert_files

    actual = expert_files(cell.task, cell.expert)
    planned = cell.config.get("expert_files") or {name: FIRST_BUNDLE.get(name) for name in actual}
    wrong = [
        f"{n} (planned {planned.get(n)}, here {actual.get(n)})"
        for n in sorted(set(planned) | set(actual))
        if planned.get(n) != actual.get(n)
    ]
    if wrong:
        raise RuntimeError(
            f"cell {cell.key} was planned on other expert files than this installation of sb3_magail has: "
            + "; ".join(wrong)
            + ". Install the same sb3-magail (with its bundled data) on every machine that runs the grid."
        )


def expert_policy(task: str, expert: str) -> Any:
    """The expert of a protocol, as a policy :func:`~sb3_magail.evaluation.evaluate` accepts."""
    from sb3_magail.experts import make_expert

    return make_expert(task, backend="batched", expert=expert_keyword(task, expert))


def demonstrations(task: str, expert: str, n_episodes: int, subsample: int = 1):
    """The first ``n_episodes`` bundled demonstrations of the protocol's expert (nested: 100 of 200 of 400), every
    ``subsample``-th transition of each (a cell configuration's ``demo_subsample``)."""
    from sb3_magail.data import load_demonstrations

    return load_demonstrations(task, n_episodes=n_episodes, expert=expert_keyword(task, expert), subsample=subsample)


def _score(result) -> dict[str, Any]:
    score = {
        "team_mean": result.team_mean,
        "team_std": result.team_std,
        "per_agent": result.per_agent_mean,
        "episodes": result.n_episodes,
    }
    if np.isfinite(result.failure_rate):  # games with a failure notion (multiwalker: a walker or the package fell)
        score["failure_rate"] = result.failure_rate
        score["mean_length"] = float(np.mean(result.episode_lengths))
    return score


def _evaluate(policy: Any, cell: Cell, task: str | None = None) -> dict[str, Any]:
    from sb3_magail.evaluation import evaluate

    result = evaluate(
        policy,
        cell.task if task is None else task,
        n_episodes=int(cell.config["eval_episodes"]),
        seed=EVAL_SEED_OFFSET + cell.seed,
        backend=cell.config.get("eval_backend", "batched"),
        deterministic=bool(cell.config.get("eval_deterministic", False)),
    )
    return _score(result)


def _expert_task(cell: Cell) -> str:
    """The task whose expert the cell's protocol uses (multiwalker: the flat-ground task it was trained on)."""
    return str(cell.config.get("expert_task", cell.task))


def run_reference(cell: Cell) -> dict[str, Any]:
    """The expert's and the random policy's scores on the cell's evaluation seed; when the expert belongs to another
    task (multiwalker), also the expert on its own task (``expert_on_demo_task``)."""
    expert = expert_policy(_expert_task(cell), cell.expert)
    result = {"expert": _evaluate(expert, cell), "random": _evaluate("random", cell)}
    if _expert_task(cell) != cell.task:
        result["expert_on_demo_task"] = {"task": _expert_task(cell), **_evaluate(expert, cell, _expert_task(cell))}
    return result


# ---------------------------------------------------------------------------------------------------------
# training
def _bc_parameters(model: Any) -> dict[str, Any]:
    """What behaviour cloning changes in a MAGAIL model (its ``_actor_parameters`` of every policy group), by
    ``group<g>/<index>``."""
    return {
        f"group{g}/{i}": param
        for g, nets in enumerate(model.policy.group_nets)
        for i, param in enumerate(model._actor_parameters(nets))
    }


#: the entry of a BC-actors file that holds BC's final negative log-likelihood per actor (not a parameter)
_BC_NLL = "bc_nll"


def bc_actors_bytes(model: Any, nll: Any = None) -> bytes:
    """A MAGAIL model's behaviour-cloned actors (and BC's final loss per actor, ``nll``) as an ``.npz`` without
    pickles, for the cells that share its BC."""
    arrays = {k: p.detach().cpu().numpy() for k, p in _bc_parameters(model).items()}
    if nll is not None:
        arrays[_BC_NLL] = np.atleast_1d(np.asarray(nll, dtype=np.float64))
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def load_bc_actors(model: Any, data: bytes) -> list[float] | None:
    """Put actors saved by :func:`bc_actors_bytes` into ``model`` (exact copies) and mark its BC done; returns the
    BC loss saved with them.

    :raises ValueError: when the file is not such an ``.npz`` or its arrays do not match the model's actors
    """
    import torch as th

    params = _bc_parameters(model)
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
        nll = arrays.pop(_BC_NLL, None)
    except Exception as exc:  # zipfile.BadZipFile, ValueError (pickled arrays), OSError
        reason = f"{type(exc).__name__}: {exc}"
        raise ValueError(f"the BC actors are not a readable .npz without pickles ({reason})") from None
    if set(arrays) != set(params):
        raise ValueError(f"the BC actors hold {sorted(arrays)}, the model's actors are {sorted(params)}")
    for key, param in params.items():
        if tuple(arrays[key].shape) != tuple(param.shape) or arrays[key].dtype != np.dtype(str(param.dtype)[6:]):
            raise ValueError(
                f"BC actor {key}: saved {arrays[key].dtype} {arrays[key].shape}, the model has {param.dtype} "
                f"{tuple(param.shape)}"
            )
    with th.no_grad():
        for key, param in params.items():
            param.copy_(th.as_tensor(arrays[key]))
    model.policy.set_training_mode(True)  # what pretrain_bc leaves (the MLPs have no mode-dependent layers)
    model.bc_done = True
    return None if nll is None else [float(x) for x in nll]


def train_magail(
    task: str, demos, seed: int, hyperparams: dict[str, Any], learn: bool = True, bc_actors: bytes | None = None
):
    """MAGAIL with a zoo entry's keywords on its own games; returns ``(model, info)`` (env steps, times and BC's
    final negative log-likelihood per actor).

    :param learn: ``False``: BC alone (``pretrain_bc()``, no adversarial stage; the multiwalker experiment's BC)
    :param bc_actors: actors another cell cloned with the same BC (:func:`bc_actors_bytes`; ``Cell.bc_from``): they
        replace this run's BC. When they do not fit, the run clones its own and ``info["bc_reuse_error"]`` says why.
    """
    from sb3_magail import MAGAIL

    env, keywords = split_env_keys(hyperparams)
    venv = env.make_vec_env(task, seed=seed)
    model = MAGAIL(env.policy, venv, demonstrations=demos, seed=seed, **keywords)
    info: dict[str, Any] = {}
    nll = None
    start = time.perf_counter()
    if bc_actors is not None and model.bc_pretrain_steps > 0:
        try:
            nll = load_bc_actors(model, bc_actors)
            info["bc_reused"] = True
        except ValueError as exc:
            info["bc_reuse_error"] = str(exc)
    if not model.bc_done and model.bc_pretrain_steps > 0:
        nll = model.pretrain_bc()
        info["bc_actors"] = bc_actors_bytes(model, nll)
    info["bc_seconds"] = time.perf_counter() - start
    if model.bc_done and nll is not None:
        info["bc_nll"] = [float(x) for x in np.atleast_1d(nll)]
    if learn:
        start = time.perf_counter()
        if env.n_timesteps is None:
            raise ValueError(f"the cell's hyperparameters give MAGAIL no n_timesteps: {sorted(hyperparams)}")
        model.learn(env.n_timesteps)
        info["learn_seconds"] = time.perf_counter() - start
    info["env_steps"] = int(model.num_timesteps)
    return model, info


def train_baseline(kind: str, task: str, demos, seed: int, hyperparams: dict[str, Any]):
    """``sb3_magail.baselines.BC`` or ``GAIL`` with a zoo entry's keywords; returns ``(model, info)``."""
    from sb3_magail import baselines

    env, keywords = split_env_keys(hyperparams)  # the baselines build their own games: only the budget is kept
    budget = env.n_timesteps
    cls = {"bc": baselines.BC, "gail": baselines.GAIL}[kind]
    model = cls(task, demonstrations=demos, seed=seed, **keywords)
    start = time.perf_counter()
    model = model.learn() if budget is None else model.learn(budget)
    info: dict[str, Any] = {"learn_seconds": time.perf_counter() - start}
    info["env_steps"] = int(getattr(model, "num_timesteps", 0) or 0)  # GAIL: over all agents' views; BC: 0
    return model, info


def _train(
    method: Method,
    task: str,
    demos,
    seed: int,
    hyperparams: dict[str, Any],
    trainer: str | None = None,
    bc_actors: bytes | None = None,
):
    if method.train is not None:
        return method.train(task, demos, seed, hyperparams)
    if trainer == MAGAIL_BC:  # MAGAIL's own pretraining, no learn() (magail-bc; multiwalker's bc)
        return train_magail(task, demos, seed, hyperparams, learn=False, bc_actors=bc_actors)
    if trainer is not None:
        raise ValueError(f"unknown trainer {trainer!r} in the cell's configuration")
    if method.kind == "magail":
        return train_magail(task, demos, seed, hyperparams, bc_actors=bc_actors)
    return train_baseline(method.kind, task, demos, seed, hyperparams)


def run_train(
    cell: Cell, method: Method, inputs: dict[str, bytes] | None = None
) -> tuple[dict[str, Any], dict[str, bytes]]:
    """Train, evaluate on the evaluation seed, measure reward recovery (MAGAIL), keep the model if asked.

    :param inputs: may hold the BC actors of ``cell.bc_from`` (under :func:`~sb3_magail.experiments.store.bc_input_key`)
    """
    import torch as th

    from sb3_magail.experiments.store import BC_ACTORS, bc_input_key

    th.manual_seed(cell.seed)
    np.random.seed(cell.seed)  # noqa: NPY002  (code that draws from numpy's global generator)
    subsample = int(cell.config.get("demo_subsample", 1))
    demos = demonstrations(str(cell.config.get("demo_set", cell.task)), cell.expert, int(cell.demos), subsample)
    bc_actors = None if cell.bc_from is None else (inputs or {}).get(bc_input_key(cell.bc_from))
    start = time.perf_counter()
    hyperparams = dict(cell.config.get("hyperparams", {}))
    model, info = _train(method, cell.task, demos, cell.seed, hyperparams, cell.config.get("trainer"), bc_actors)
    train_seconds = time.perf_counter() - start
    env_steps = int(info.get("env_steps", 0))
    result = {"score": _evaluate(model, cell), "train_seconds": round(train_seconds, 2), "env_steps": env_steps}
    for name in ("bc_seconds", "learn_seconds"):
        if name in info:
            result[name] = round(float(info[name]), 2)
    if "bc_nll" in info:
        result["bc_nll"] = info["bc_nll"]
    if info.get("bc_reused"):
        result["bc_reused_from"] = cell.bc_from
    if "bc_reuse_error" in info:
        result["bc_reuse_error"] = info["bc_reuse_error"]
    learn_seconds = result.get("learn_seconds", train_seconds)
    if env_steps and learn_seconds > 0:
        result["steps_per_second"] = round(env_steps / learn_seconds, 1)
    n_recovery = int(cell.config.get("recovery_episodes", 0))
    if n_recovery and hasattr(model, "discriminator"):
        from sb3_magail.experiments.recovery import reward_recovery

        result["reward_recovery"] = reward_recovery(
            model,
            cell.task,
            expert_policy(_expert_task(cell), cell.expert),
            n_recovery,
            RECOVERY_SEED_OFFSET + cell.seed,
            backend=cell.config.get("eval_backend", "batched"),
            expert_deterministic=bool(cell.config.get("eval_deterministic", False)),
        )
    artifacts = {}
    if cell.config.get("save_model"):
        artifacts["model.zip"] = model_bytes(model)
    if "bc_actors" in info:
        artifacts[BC_ACTORS] = info["bc_actors"]
    return result, artifacts


def model_bytes(model: Any) -> bytes:
    """The model's ``save()`` zip, as bytes (so that a Ray worker can return it to the driver)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "model.zip"
        try:
            model.save(path, include_optimizer=False)
        except TypeError:  # a model whose save() has no include_optimizer
            model.save(path)
        return path.read_bytes()


def load_model(method: Method, data: bytes) -> Any:
    """Load a model saved by :func:`model_bytes`: with the method's own ``load``, else the class that saved it
    (:func:`sb3_magail.models.load_model`)."""
    from sb3_magail.models import load_model as load

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "model.zip"
        path.write_bytes(data)
        return method.load(path) if method.load is not None else load(path, device="cpu")


# ---------------------------------------------------------------------------------------------------------
# cross-play
def run_crossplay(cell: Cell, inputs: dict[str, bytes], registry: dict[str, Method]) -> dict[str, Any]:
    """The paper's Table 2 cell: the BC agent against this method's adversary and this method's agent against
    the BC adversary; the number is the agent side's mean episode return."""
    from sb3_magail.experiments.recovery import cross_play_score

    bc_key, method_key = cell.deps[0], cell.deps[-1]
    missing = [k for k in (bc_key, method_key) if k not in inputs]
    if missing:
        raise FileNotFoundError(f"cross-play needs the trained models of {missing}; rerun those cells")
    bc = load_model(registry["bc"], inputs[bc_key])
    other = load_model(registry[cell.method], inputs[method_key])
    kw = {"n_episodes": int(cell.config["eval_episodes"]), "seed": EVAL_SEED_OFFSET + cell.seed}
    return {
        "bc_agent_vs_method_adversary": cross_play_score(bc, other, cell.task, **kw),
        "method_agent_vs_bc_adversary": cross_play_score(other, bc, cell.task, **kw),
    }


__all__ = ["demonstrations", "execute", "expert_policy", "train_baseline", "train_magail"]
