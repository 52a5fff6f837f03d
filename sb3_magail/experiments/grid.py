"""The reproduction grid: its cells, the methods they train and the configuration each cell records.

A *cell* is one unit of work with one JSON result: the expert and random references of a (task, expert, seed),
one training run of a method (task, expert, demonstrations, method, seed), or one cross-play evaluation of a
competitive task's trained models. The multiwalker experiment (:data:`CONTROL_TASKS`, the paper's section 5.2) is
part of the same grid with its own protocol (:data:`MULTIWALKER`): demonstrations from another task's bundled set,
deterministic evaluation by failure rate, its own demonstration counts. Budgets and hyperparameters come from
``zoo_configs/`` through :func:`sb3_magail.training.load_hyperparams` (one source of truth); ``--quick`` scales
them down by the fixed rules of :data:`QUICK` and the budgets of ``zoo_configs/magail.yml``'s :data:`QUICK_ENTRY`,
recorded in every quick cell's configuration.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from sb3_magail.envs import get_task
from sb3_magail.errors import InputNotFoundError, UsageError

#: the paper's particle tasks, cooperative then competitive
COOPERATIVE_TASKS = ("coop-nav", "coop-comm")
COMPETITIVE_TASKS = ("keep-away", "predator-prey")
#: the paper's cooperative-control task: imitation on bumpy ground from the expert's flat-ground demonstrations
CONTROL_TASKS = ("multiwalker-hard",)
TASKS = COOPERATIVE_TASKS + COMPETITIVE_TASKS + CONTROL_TASKS
#: names ``--tasks`` accepts for a grid task besides the task registry's ids and aliases
GRID_ALIASES = {"multiwalker": "multiwalker-hard"}
#: nested demonstration counts of the particle tasks (their bundled sets hold 400 episodes)
DEMOS = (100, 200, 300, 400)
#: episodes of each particle task's bundled demonstration sets
PARTICLE_BUNDLED_EPISODES = 400
SEEDS = (0, 1, 2, 3, 4)
#: expert protocols: "analytic" (the shipped analytic experts of the cooperative tasks) and "mack" (MACK experts
#: trained on the true reward, the paper's protocol; the only experts of the competitive tasks)
EXPERTS = ("analytic", "mack")
#: the evaluation seed of a run with seed ``s`` is ``EVAL_SEED_OFFSET + s`` (references use the same one)
EVAL_SEED_OFFSET = 10_000
#: seed of the held-out expert rollouts of reward recovery (disjoint from the demonstrations' collection)
RECOVERY_SEED_OFFSET = 20_000
#: evaluation episodes per run (the paper: 100)
EVAL_EPISODES = 100
#: held-out episodes (expert and policy, each) for the reward-recovery correlations
RECOVERY_EPISODES = 20
#: cross-play is reported at this number of demonstrations (the paper's Table 2)
CROSSPLAY_DEMOS = 200

#: the --quick grid: tasks, demonstration counts, seeds, and how budgets are scaled down
QUICK = {
    "tasks": ("coop-comm", "keep-away"),
    "demos": (100, 200),
    "seeds": (0, 1),
    "experts": ("analytic",),
    "eval_episodes": 50,
    "recovery_episodes": 10,
    # MAGAIL's budgets are the QUICK_ENTRY of zoo_configs/magail.yml; these are the budget keywords of BC and GAIL,
    # whose full-grid budgets are their classes' documented defaults (they have no zoo_configs file)
    "baseline_overrides": {
        "bc": {"n_batches": 1_000},
        "gail": {"total_timesteps": 5_000, "bc_kwargs": {"n_batches": 1_000}},
    },
}

#: the entry of zoo_configs/magail.yml that holds the --quick grid's MAGAIL budgets (not a task: no task reads it)
QUICK_ENTRY = "reproduce-quick"

#: the multiwalker experiment's protocol (``benchmarks/multiwalker.py run``'s, in the grid). The demonstrations are the
#: first ``n`` episodes of the bundled set its zoo_configs/magail.yml entry names (``demonstrations:``,
#: ``multiwalker-easy``), recorded by that task's expert, which the references also evaluate on both grounds.
#: Evaluation is deterministic (the actors' mean actions) and scored by failure rate and team return.
MULTIWALKER = {
    "expert": "ppo",  # the expert protocol: the bundled parameter-shared PPO expert of multiwalker-easy
    "demos": (10,),  # the paper's number of demonstrations
    "eval_episodes": 100,
    "recovery_episodes": 20,
    "eval_backend": "pettingzoo",  # the multiwalker games have no batched simulator
}


@dataclass(frozen=True)
class Method:
    """One imitation method of the grid.

    :param name: its name on the command line and in the results (``bc``, ``gail``, ``centralized``, ...)
    :param label: its name in tables and figures
    :param kind: ``"magail"``, ``"bc"`` or ``"gail"`` (which trainer builds it)
    :param discriminator: MAGAIL's discriminator for ``kind="magail"``
    :param competitive_only: only run on the two-sided (competitive) tasks
    :param cooperative_only: only run on the cooperative particle tasks
    :param trainer: ``"magail-bc"``: the cell is MAGAIL's own behaviour cloning (``pretrain_bc()`` with the
        centralized method's zoo entry, no adversarial stage), recorded as the configuration's ``trainer``
    :param train: ``train(task, demonstrations, seed, hyperparams) -> (model, info)`` (``info["env_steps"]``:
        environment steps of training); ``None`` uses the trainer of ``kind`` in :mod:`sb3_magail.experiments.cells`
    :param load: ``load(path) -> model`` for a model this method saved; ``None`` uses the class of ``kind``
    """

    name: str
    label: str
    kind: str
    discriminator: str | None = None
    competitive_only: bool = False
    cooperative_only: bool = False
    trainer: str | None = None
    train: Callable[..., Any] | None = field(default=None, compare=False)
    load: Callable[[Any], Any] | None = field(default=None, compare=False)

    @property
    def is_magail(self) -> bool:
        return self.kind == "magail"


#: the trainer of MAGAIL's behaviour cloning alone (:attr:`Method.trainer`, a cell configuration's ``trainer``)
MAGAIL_BC = "magail-bc"

METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("bc", "BC", "bc"),
        Method("gail", "GAIL", "gail"),
        Method("centralized", "Centralized MAGAIL", "magail", "centralized"),
        Method("decentralized", "Decentralized MAGAIL", "magail", "decentralized"),
        Method("zero-sum", "Zero-sum MAGAIL", "magail", "zero-sum", competitive_only=True),
        # the MAGAIL cells' own start: their actors right after BC (the same actors, bit for bit: share_bc), so that
        # MAGAIL - this is what the adversarial stage adds. On multiwalker the `bc` method already is this.
        Method("magail-bc", "MAGAIL's BC start", "bc", cooperative_only=True, trainer=MAGAIL_BC),
    )
}


@dataclass(frozen=True)
class Cell:
    """One unit of work of the grid and the configuration that defines its result.

    :param kind: ``"reference"``, ``"train"`` or ``"crossplay"``
    :param task: task id
    :param expert: expert protocol (``"analytic"`` or ``"mack"``)
    :param seed: the run's seed (training, and ``EVAL_SEED_OFFSET + seed`` for evaluation)
    :param demos: demonstration episodes (``None`` for references)
    :param method: method name (``None`` for references)
    :param config: everything else the result depends on (hyperparameters, budgets, episodes)
    :param deps: keys of the cells whose outputs this one needs (cross-play: the two trained models)
    :param bc_from: key of a MAGAIL cell whose behaviour-cloned actors this cell (another MAGAIL method, or MAGAIL's
        BC alone) starts from instead of running the same BC again (:func:`share_bc`). A soft dependency: the cell
        waits while that one is pending or running, and runs its own BC when that one failed or left no actors.
        Either way its result is the same, bit for bit (tests/test_experiments.py), so it is not part of the
        configuration.
    :param bc_from_hash: the configuration hash ``bc_from`` must have been recorded with: its saved actors are used
        only when its record is finished with this hash (a donor of another configuration, or one that failed
        after an earlier run left actors, is not used). ``None``: any finished record.
    """

    kind: str
    task: str
    expert: str
    seed: int
    demos: int | None = None
    method: str | None = None
    config: Mapping[str, Any] = field(default_factory=dict, compare=False)
    deps: tuple[str, ...] = ()
    bc_from: str | None = None
    bc_from_hash: str | None = None

    @property
    def key(self) -> str:
        """The cell's path below the results directory, without ``.json``."""
        parts = [self.kind, self.task, self.expert]
        if self.demos is not None:
            parts.append(f"{self.demos}-demos")
        if self.method is not None:
            parts.append(self.method)
        return "/".join([*parts, f"seed-{self.seed}"])

    def full_config(self) -> dict[str, Any]:
        """The configuration recorded with the result (and compared when a grid is rerun)."""
        return {
            "kind": self.kind,
            "task": self.task,
            "expert": self.expert,
            "demos": self.demos,
            "method": self.method,
            "seed": self.seed,
            **_plain(self.config),
        }

    def config_hash(self) -> str:
        return config_hash(self.full_config())


def config_hash(config: Mapping[str, Any]) -> str:
    """A short stable hash of a JSON-able configuration."""
    return hashlib.sha256(json.dumps(_plain(config), sort_keys=True).encode()).hexdigest()[:16]


def _plain(value: Any) -> Any:
    """JSON-able copy (tuples become lists, numbers stay numbers), so a config compares equal after a round trip."""
    return json.loads(json.dumps(value, default=str))


# ---------------------------------------------------------------------------------------------------------
# configuration from zoo_configs/
def zoo_entry(algo: str, task: str) -> dict[str, Any]:
    """``zoo_configs/<algo>.yml``'s entry for ``task``, or ``{}`` when there is no such file or entry (the class
    defaults are then used, and the empty entry is what the cell records)."""
    import os
    from pathlib import Path

    from sb3_magail.training import ALGOS, CONFIGS_ENV, load_hyperparams

    named = os.environ.get(CONFIGS_ENV)
    if algo not in ALGOS and named and not Path(named).expanduser().is_dir():
        # a single file named by $SB3_MAGAIL_ZOO_CONFIGS replaces the package's mack.yml / magail.yml; the
        # baselines have no package file, so only a folder's own bc.yml / gail.yml is theirs
        return {}
    try:
        return load_hyperparams(algo, task)
    except (FileNotFoundError, KeyError):
        return {}


def quick_magail_budgets() -> dict[str, int]:
    """The ``--quick`` grid's MAGAIL budgets: the :data:`QUICK_ENTRY` entry of ``zoo_configs/magail.yml`` (or of the
    file ``$SB3_MAGAIL_ZOO_CONFIGS`` names), ``n_timesteps`` and optionally ``bc_pretrain_steps``."""
    import yaml

    from sb3_magail.training import find_config

    file = find_config("magail")
    entry = (yaml.safe_load(file.read_text()) or {}).get(QUICK_ENTRY)
    if not isinstance(entry, dict) or "n_timesteps" not in entry or set(entry) - {"n_timesteps", "bc_pretrain_steps"}:
        raise UsageError(
            f"{file} needs a {QUICK_ENTRY!r} entry with the --quick grid's MAGAIL budgets: n_timesteps and optionally "
            f"bc_pretrain_steps (whole numbers), got {entry!r}"
        )
    budgets = {}
    for key, value in entry.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 1 or value != int(value):
            raise UsageError(f"{file}: {QUICK_ENTRY}.{key} must be a positive whole number, got {value!r}")
        budgets[key] = int(value)
    return budgets


def method_hyperparams(method: Method, task: str, quick: bool) -> dict[str, Any]:
    """The keywords a method is trained with on a task: its zoo entry, scaled down for ``--quick``."""
    if method.kind == "magail":
        hp = zoo_entry("magail", task)
        if not hp:
            raise UsageError(f"zoo_configs/magail.yml has no entry for {task!r}: MAGAIL's budget would be a guess")
        hp["discriminator"] = method.discriminator
        if quick:  # the quick entry's budgets, where they are smaller than the task's
            budgets = quick_magail_budgets()
            hp["n_timesteps"] = min(int(float(hp["n_timesteps"])), budgets["n_timesteps"])
            if "bc_pretrain_steps" in budgets:
                hp["bc_pretrain_steps"] = min(int(hp.get("bc_pretrain_steps", 10_000)), budgets["bc_pretrain_steps"])
        hp["n_timesteps"] = int(float(hp["n_timesteps"]))
        return hp
    hp = {**_baseline_defaults(method.kind), **zoo_entry(method.kind, task)}
    if quick:
        hp.update(QUICK["baseline_overrides"].get(method.kind, {}))
    return hp


def magail_bc_hyperparams(task: str, quick: bool, registry: Mapping[str, Method] | None = None) -> dict[str, Any]:
    """The keywords of MAGAIL's behaviour cloning alone (the :data:`MAGAIL_BC` trainer): the centralized method's
    (:func:`method_hyperparams`) without its adversarial budget ``n_timesteps``, and without ``demonstrations`` (the
    cell gives the first ``n`` episodes itself)."""
    centralized = (registry or METHODS).get("centralized", METHODS["centralized"])
    hp = method_hyperparams(centralized, task, quick)
    hp.pop("demonstrations", None)
    hp.pop("n_timesteps")
    return hp


def _baseline_defaults(kind: str) -> dict[str, Any]:
    """The documented default budget of a baseline class (recorded, so that a changed default is a changed config)."""
    if kind == "bc":
        from sb3_magail.baselines import DEFAULT_BC_BATCHES

        return {"n_batches": DEFAULT_BC_BATCHES}
    if kind == "gail":
        from sb3_magail.baselines import DEFAULT_BC_BATCHES, DEFAULT_GAIL_TIMESTEPS

        return {"total_timesteps": DEFAULT_GAIL_TIMESTEPS, "bc_kwargs": {"n_batches": DEFAULT_BC_BATCHES}}
    return {}


# ---------------------------------------------------------------------------------------------------------
# the grid
def is_competitive(task: str) -> bool:
    return get_task(task).sides is not None


def is_control(task: str) -> bool:
    """Whether a task is the multiwalker experiment's (:data:`CONTROL_TASKS`)."""
    return get_task(task).task_id in CONTROL_TASKS


def experts_for(task: str, experts: Iterable[str]) -> list[str]:
    """The expert protocols that exist for a task: competitive tasks only have their MACK experts, the multiwalker
    experiment only its PPO expert."""
    if is_control(task):
        return [MULTIWALKER["expert"]]
    return ["mack"] if is_competitive(task) else list(experts)


def grid_task(name: str) -> str:
    """The task id of a grid task name (registry ids and aliases, and :data:`GRID_ALIASES`); ``ValueError`` for a
    multiwalker variant other than the experiment's (the expert's flat-ground task is where demonstrations come
    from, not a task the grid imitates on)."""
    task_id = get_task(GRID_ALIASES.get(name, name)).task_id
    if get_task(task_id).game == "multiwalker" and task_id not in CONTROL_TASKS:
        raise UsageError(
            f"the grid has no protocol for task {name!r}: {task_id!r} is where the multiwalker expert walks and its "
            f"demonstrations come from; the experiment imitates on {CONTROL_TASKS[0]}: --tasks {CONTROL_TASKS[0]} "
            f"(or {next(a for a, t in GRID_ALIASES.items() if t == CONTROL_TASKS[0])})"
        )
    return task_id


def demo_set(task: str) -> str:
    """The bundled demonstration set a multiwalker cell imitates: its zoo_configs/magail.yml entry's
    ``demonstrations`` (a task id whose bundled set is read)."""
    name = zoo_entry("magail", task).get("demonstrations")
    if not isinstance(name, str):
        raise UsageError(
            f"zoo_configs/magail.yml's {task!r} entry needs `demonstrations: <task id>` naming the bundled set the "
            f"multiwalker experiment imitates (multiwalker-easy), got {name!r}"
        )
    return get_task(name).task_id


def bundled_episodes(demo_task: str) -> int:
    """Episodes in a task's bundled demonstration set (read from the file, which loads with allow_pickle=False)."""
    import numpy as np

    from sb3_magail.data.io import bundled_path

    path = bundled_path(demo_task)
    if not path.exists():
        raise InputNotFoundError(f"no bundled demonstrations for {demo_task!r} at {path}")
    with np.load(path, allow_pickle=False) as npz:
        return int(npz["lengths"].shape[0])


def task_demos(task: str, demos: Sequence[int] | None) -> list[int]:
    """The demonstration counts of a task: ``demos``, checked against its bundled set, or the task's default
    (:data:`DEMOS` for the particle tasks, ``MULTIWALKER["demos"]`` for multiwalker)."""
    if is_control(task):
        source = demo_set(task)
        total = bundled_episodes(source)
        if demos is None:
            return list(MULTIWALKER["demos"])
        bad = [d for d in demos if not 1 <= int(d) <= total]
        if bad:
            raise UsageError(
                f"{task}: demonstration counts must be in 1..{total} (the bundled {source} set it imitates holds "
                f"{total} episodes), got {bad}; its default is the paper's {', '.join(map(str, MULTIWALKER['demos']))} "
                f"(leave --demos out, or run multiwalker in a command of its own when the particle tasks take "
                f"other counts)"
            )
        return [int(d) for d in demos]
    if demos is None:
        return list(DEMOS)
    bad = [d for d in demos if not 1 <= int(d) <= PARTICLE_BUNDLED_EPISODES]
    if bad:
        raise UsageError(
            f"demonstration counts must be in 1..{PARTICLE_BUNDLED_EPISODES} (the bundled sets hold "
            f"{PARTICLE_BUNDLED_EPISODES} episodes), got {bad}"
        )
    return [int(d) for d in demos]


def control_configs(task: str, methods: Sequence[str], registry: Mapping[str, Method]) -> tuple[dict, dict]:
    """(evaluation config, {method: train config}) of the multiwalker experiment's cells (:data:`MULTIWALKER`).

    ``bc`` is MAGAIL's own behaviour cloning (``MAGAIL(...).pretrain_bc()``, the centralized cell's model before
    ``learn()``: the same actors, so the paired MAGAIL - BC difference isolates the adversarial stage); ``gail`` gets
    the MAGAIL entry's budget in game steps (``n_timesteps / n_agents`` steps per agent's view) after its class's
    default BC."""
    source = demo_set(task)
    eval_config = {
        "eval_episodes": MULTIWALKER["eval_episodes"],
        "eval_backend": MULTIWALKER["eval_backend"],
        "eval_deterministic": True,
        "quick": False,
        "demo_set": source,
        "expert_task": source,  # the expert plays (and is evaluated) on its own ground too
    }
    configs = {}
    for name in methods:
        method = registry[name]
        if method.competitive_only or method.cooperative_only:  # magail-bc: here `bc` is MAGAIL's own BC already
            continue
        extra: dict[str, Any] = {}
        if method.kind == "magail":
            hp = method_hyperparams(method, task, quick=False)
            hp.pop("demonstrations", None)  # given to the cell as the first n episodes of `demo_set`
        elif method.kind == "bc":
            hp = magail_bc_hyperparams(task, quick=False, registry=registry)  # BC alone: no adversarial stage
            extra["trainer"] = MAGAIL_BC
        elif method.kind == "gail":
            n_timesteps = int(float(zoo_entry("magail", task)["n_timesteps"]))
            own = zoo_entry("gail", task)
            hp = {**_baseline_defaults("gail"), "total_timesteps": n_timesteps // len(get_task(task).roles), **own}
        else:
            hp = method_hyperparams(method, task, quick=False)
        configs[name] = {
            **eval_config,
            **extra,
            "hyperparams": hp,
            "recovery_episodes": MULTIWALKER["recovery_episodes"] if method.is_magail else 0,
            "save_model": False,
        }
    return eval_config, configs


def build_grid(
    tasks: Sequence[str] = COOPERATIVE_TASKS,
    demos: Sequence[int] | None = None,
    methods: Sequence[str] | None = None,
    seeds: Sequence[int] = SEEDS,
    experts: Sequence[str] = EXPERTS,
    quick: bool = False,
    registry: Mapping[str, Method] | None = None,
    crossplay_demos: Sequence[int] | None = None,
) -> list[Cell]:
    """Every cell of a grid, references first, then training runs, then cross-play.

    :param tasks: task ids (aliases resolve, :data:`GRID_ALIASES` too)
    :param demos: demonstration episodes; ``None``: each task's default (:func:`task_demos`)
    :param methods: method names of ``registry`` (default: all of them); competitive-only methods are skipped on
        cooperative tasks, cooperative-only ones on the competitive tasks and multiwalker
    :param seeds: seeds
    :param experts: expert protocols for the cooperative tasks
    :param quick: scale budgets and episodes down (:data:`QUICK`)
    :param registry: the methods (default :data:`METHODS`)
    :param crossplay_demos: demonstration counts at which competitive models are cross-played (default: 200
        if it is in the task's counts, else every count)
    :raises ValueError: an unknown method, expert protocol or task, a demonstration count outside a task's bundled
        set, or ``quick`` with the multiwalker experiment (it has no quick budgets)
    """
    registry = METHODS if registry is None else registry
    methods = list(registry) if methods is None else list(methods)
    unknown = [m for m in methods if m not in registry]
    if unknown:
        raise UsageError(f"unknown methods {unknown}; expected some of {sorted(registry)}")
    bad_experts = [e for e in experts if e not in EXPERTS]
    if bad_experts:
        raise UsageError(f"unknown expert protocols {bad_experts}; expected some of {EXPERTS}")
    task_ids = list(dict.fromkeys(grid_task(t) for t in tasks))
    if quick and any(is_control(t) for t in task_ids):
        raise UsageError(
            "--quick has no multiwalker budgets (the quick grid is coop-comm and keep-away, <= 15 min on 2 cores); "
            "run the multiwalker experiment at its zoo_configs budgets without --quick: "
            "sb3-magail reproduce --tasks multiwalker-hard"
        )
    counts = {task: task_demos(task, demos) for task in task_ids}
    episodes = QUICK["eval_episodes"] if quick else EVAL_EPISODES
    recovery = QUICK["recovery_episodes"] if quick else RECOVERY_EPISODES
    particle_eval = {"eval_episodes": episodes, "eval_backend": "batched", "quick": quick}
    refs: list[Cell] = []
    trains: list[Cell] = []
    plays: list[Cell] = []
    for task in task_ids:
        competitive = is_competitive(task)
        control = is_control(task)
        eval_config, configs = control_configs(task, methods, registry) if control else (particle_eval, {})
        for name in [] if control else methods:
            if _runs_on(registry[name], competitive):
                configs[name] = _particle_config(registry, name, task, quick, particle_eval, recovery, competitive)
        # BC donors are looked for among every MAGAIL method of the registry, also those not run now: a finished
        # donor's saved actors serve a later run of its recipients (Cell.bc_from_hash checks them)
        pool = dict(configs)
        for name, method in registry.items():
            if name in pool or not method.is_magail or method.train is not None or not _runs_on(method, competitive):
                continue
            try:
                pool[name] = (
                    control_configs(task, [name], registry)[1][name]
                    if control
                    else _particle_config(registry, name, task, quick, particle_eval, recovery, competitive)
                )
            except ValueError:  # no zoo entry for it: it cannot be a donor
                continue
        donors = share_bc({n: registry[n] for n in registry if n in pool}, {n: pool[n] for n in registry if n in pool})
        plays_at = crossplay_demos
        if plays_at is None:
            plays_at = [CROSSPLAY_DEMOS] if CROSSPLAY_DEMOS in counts[task] else counts[task]
        for expert in experts_for(task, experts):
            for seed in seeds:
                refs.append(Cell("reference", task, expert, int(seed), config=eval_config))
            for n in counts[task]:
                # seed-major: an interrupted grid has whole seeds (every method) for the paired statistics
                for seed in seeds:
                    for name, config in configs.items():
                        donor = donors.get(name)
                        donor_cell = (
                            None
                            if donor is None
                            else Cell("train", task, expert, int(seed), int(n), donor, pool[donor])
                        )
                        trains.append(
                            Cell(
                                "train",
                                task,
                                expert,
                                int(seed),
                                int(n),
                                name,
                                config,
                                bc_from=None if donor_cell is None else donor_cell.key,
                                bc_from_hash=None if donor_cell is None else donor_cell.config_hash(),
                            )
                        )
                if not competitive or n not in plays_at or "bc" not in methods:
                    continue
                for name in (m for m in methods if m in configs):
                    for seed in seeds:
                        deps = tuple(
                            Cell("train", task, expert, int(seed), int(n), m).key for m in dict.fromkeys(("bc", name))
                        )
                        plays.append(Cell("crossplay", task, expert, int(seed), int(n), name, particle_eval, deps))
    return refs + trains + plays


#: MAGAIL keywords that do not touch behaviour cloning: cells that differ only in these clone the same actors
#: (``n_timesteps`` is the adversarial stage's budget, which starts after BC)
BC_NEUTRAL_KEYS = ("discriminator", "reward", "n_timesteps")
#: cell configuration entries that do not touch behaviour cloning (what is done after it, and with the result)
BC_NEUTRAL_CONFIG = ("recovery_episodes", "save_model", "trainer")


def _runs_on(method: Method, competitive: bool) -> bool:
    """Whether a method has cells on a particle task of this kind (competitive or cooperative)."""
    return not ((method.competitive_only and not competitive) or (method.cooperative_only and competitive))


def _particle_config(
    registry: Mapping[str, Method],
    name: str,
    task: str,
    quick: bool,
    particle_eval: Mapping[str, Any],
    recovery: int,
    competitive: bool,
) -> dict[str, Any]:
    """The configuration of a particle task's training cells of one method (every count and seed share it)."""
    method = registry[name]
    if method.trainer == MAGAIL_BC:
        hp, extra = magail_bc_hyperparams(task, quick, registry), {"trainer": MAGAIL_BC}
    elif method.trainer is not None:
        raise ValueError(f"method {name!r}: unknown trainer {method.trainer!r}")
    else:
        hp, extra = method_hyperparams(method, task, quick), {}
    return {
        **particle_eval,
        **extra,
        "hyperparams": hp,
        "recovery_episodes": recovery if method.is_magail else 0,
        "save_model": competitive,
    }


def share_bc(methods: Mapping[str, Method], configs: Mapping[str, Mapping[str, Any]]) -> dict[str, str]:
    """Which methods of one (task, expert, demonstrations, seed) can start from a MAGAIL method's BC: ``{method:
    donor}``. The donor is the first MAGAIL method of each configuration up to :data:`BC_NEUTRAL_KEYS` and
    :data:`BC_NEUTRAL_CONFIG`; the other MAGAIL methods, and the cells of MAGAIL's BC alone (the :data:`MAGAIL_BC`
    trainer), with that configuration take its actors.

    MAGAIL builds its actors before its discriminator and clones them with a generator of its own
    (:meth:`~sb3_magail.MAGAIL.pretrain_bc`), so such cells clone the very same actors; the grid runs that BC once.
    Methods with their own ``train`` are left out (their trainer is not MAGAIL's), and so are runs without BC.
    """

    def bc_part(config: Mapping[str, Any]) -> str:
        hp = {k: v for k, v in config.get("hyperparams", {}).items() if k not in BC_NEUTRAL_KEYS}
        rest = {k: v for k, v in config.items() if k not in BC_NEUTRAL_CONFIG}
        return json.dumps(_plain({**rest, "hyperparams": hp}), sort_keys=True)

    def clones(name: str) -> bool:
        method, config = methods[name], configs[name]
        if method.train is not None or int(config.get("hyperparams", {}).get("bc_pretrain_steps", 1)) <= 0:
            return False
        return (method.is_magail and config.get("trainer") is None) or config.get("trainer") == MAGAIL_BC

    first: dict[str, str] = {}
    for name in configs:
        if clones(name) and configs[name].get("trainer") is None:  # a MAGAIL run: it clones, then learns
            first.setdefault(bc_part(configs[name]), name)
    donors = {}
    for name in configs:
        donor = first.get(bc_part(configs[name])) if clones(name) else None
        if donor is not None and donor != name:
            donors[name] = donor
    return donors


def quick_grid(registry: Mapping[str, Method] | None = None, methods: Sequence[str] | None = None) -> list[Cell]:
    """The ``--quick`` grid: one cooperative and one competitive task, two demonstration counts, every method,
    two seeds, small budgets."""
    registry = METHODS if registry is None else registry
    return build_grid(
        tasks=QUICK["tasks"],
        demos=QUICK["demos"],
        methods=list(registry) if methods is None else methods,
        seeds=QUICK["seeds"],
        experts=QUICK["experts"],
        quick=True,
        registry=registry,
    )
