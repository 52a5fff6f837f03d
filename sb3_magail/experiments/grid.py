"""The reproduction grid: its cells, the methods they train and the configuration each cell records.

A *cell* is one unit of work with one JSON result: the expert and random references of a (task, expert, seed),
one training run of a method (task, expert, demonstrations, method, seed), or one cross-play evaluation of a
competitive task's trained models. Budgets and hyperparameters come from ``zoo_configs/`` through
:func:`sb3_magail.training.load_hyperparams` (one source of truth); ``--quick`` scales them down by the fixed
rules of :data:`QUICK` and the budgets of ``zoo_configs/magail.yml``'s :data:`QUICK_ENTRY`, recorded in every quick
cell's configuration.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from sb3_magail.envs import get_task

#: the paper's particle tasks, cooperative then competitive
COOPERATIVE_TASKS = ("coop-nav", "coop-comm")
COMPETITIVE_TASKS = ("keep-away", "predator-prey")
TASKS = COOPERATIVE_TASKS + COMPETITIVE_TASKS
#: nested demonstration counts (the bundled sets hold 400 episodes)
DEMOS = (100, 200, 300, 400)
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


@dataclass(frozen=True)
class Method:
    """One imitation method of the grid.

    :param name: its name on the command line and in the results (``bc``, ``gail``, ``centralized``, ...)
    :param label: its name in tables and figures
    :param kind: ``"magail"``, ``"bc"`` or ``"gail"`` (which trainer builds it)
    :param discriminator: MAGAIL's discriminator for ``kind="magail"``
    :param competitive_only: only run on the two-sided (competitive) tasks
    :param train: ``train(task, demonstrations, seed, hyperparams) -> (model, info)`` (``info["env_steps"]``:
        environment steps of training); ``None`` uses the trainer of ``kind`` in :mod:`sb3_magail.experiments.cells`
    :param load: ``load(path) -> model`` for a model this method saved; ``None`` uses the class of ``kind``
    """

    name: str
    label: str
    kind: str
    discriminator: str | None = None
    competitive_only: bool = False
    train: Callable[..., Any] | None = field(default=None, compare=False)
    load: Callable[[Any], Any] | None = field(default=None, compare=False)

    @property
    def is_magail(self) -> bool:
        return self.kind == "magail"


METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("bc", "BC", "bc"),
        Method("gail", "GAIL", "gail"),
        Method("centralized", "Centralized MAGAIL", "magail", "centralized"),
        Method("decentralized", "Decentralized MAGAIL", "magail", "decentralized"),
        Method("zero-sum", "Zero-sum MAGAIL", "magail", "zero-sum", competitive_only=True),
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
    """

    kind: str
    task: str
    expert: str
    seed: int
    demos: int | None = None
    method: str | None = None
    config: Mapping[str, Any] = field(default_factory=dict, compare=False)
    deps: tuple[str, ...] = ()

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
    from sb3_magail.training import load_hyperparams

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
        raise ValueError(
            f"{file} needs a {QUICK_ENTRY!r} entry with the --quick grid's MAGAIL budgets: n_timesteps and optionally "
            f"bc_pretrain_steps (whole numbers), got {entry!r}"
        )
    budgets = {}
    for key, value in entry.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 1 or value != int(value):
            raise ValueError(f"{file}: {QUICK_ENTRY}.{key} must be a positive whole number, got {value!r}")
        budgets[key] = int(value)
    return budgets


def method_hyperparams(method: Method, task: str, quick: bool) -> dict[str, Any]:
    """The keywords a method is trained with on a task: its zoo entry, scaled down for ``--quick``."""
    if method.kind == "magail":
        hp = zoo_entry("magail", task)
        if not hp:
            raise ValueError(f"zoo_configs/magail.yml has no entry for {task!r}: MAGAIL's budget would be a guess")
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


def experts_for(task: str, experts: Iterable[str]) -> list[str]:
    """The expert protocols that exist for a task: competitive tasks only have their MACK experts."""
    return ["mack"] if is_competitive(task) else list(experts)


def build_grid(
    tasks: Sequence[str] = COOPERATIVE_TASKS,
    demos: Sequence[int] = DEMOS,
    methods: Sequence[str] = ("bc", "gail", "centralized", "decentralized", "zero-sum"),
    seeds: Sequence[int] = SEEDS,
    experts: Sequence[str] = EXPERTS,
    quick: bool = False,
    registry: Mapping[str, Method] | None = None,
    crossplay_demos: Sequence[int] | None = None,
) -> list[Cell]:
    """Every cell of a grid, references first, then training runs, then cross-play.

    :param tasks: task ids (aliases resolve)
    :param demos: demonstration episodes
    :param methods: method names of ``registry``; competitive-only methods are skipped on cooperative tasks
    :param seeds: seeds
    :param experts: expert protocols for the cooperative tasks
    :param quick: scale budgets and episodes down (:data:`QUICK`)
    :param registry: the methods (default :data:`METHODS`)
    :param crossplay_demos: demonstration counts at which competitive models are cross-played (default: 200
        if it is in ``demos``, else every count)
    """
    registry = METHODS if registry is None else registry
    unknown = [m for m in methods if m not in registry]
    if unknown:
        raise ValueError(f"unknown methods {unknown}; expected some of {sorted(registry)}")
    bad_experts = [e for e in experts if e not in EXPERTS]
    if bad_experts:
        raise ValueError(f"unknown expert protocols {bad_experts}; expected some of {EXPERTS}")
    bad_demos = [d for d in demos if not 1 <= int(d) <= 400]
    if bad_demos:
        raise ValueError(
            f"demonstration counts must be in 1..400 (the bundled sets hold 400 episodes), got {bad_demos}"
        )
    task_ids = [get_task(t).task_id for t in tasks]
    episodes = QUICK["eval_episodes"] if quick else EVAL_EPISODES
    recovery = QUICK["recovery_episodes"] if quick else RECOVERY_EPISODES
    eval_config = {"eval_episodes": episodes, "eval_backend": "batched", "quick": quick}
    if crossplay_demos is None:
        crossplay_demos = [CROSSPLAY_DEMOS] if CROSSPLAY_DEMOS in demos else list(demos)
    refs: list[Cell] = []
    trains: list[Cell] = []
    plays: list[Cell] = []
    for task in task_ids:
        competitive = is_competitive(task)
        for expert in experts_for(task, experts):
            for seed in seeds:
                refs.append(Cell("reference", task, expert, int(seed), config=eval_config))
            for n in demos:
                configs = {}
                for name in methods:
                    method = registry[name]
                    if method.competitive_only and not competitive:
                        continue
                    configs[name] = {
                        **eval_config,
                        "hyperparams": method_hyperparams(method, task, quick),
                        "recovery_episodes": recovery if method.is_magail else 0,
                        "save_model": competitive,
                    }
                # seed-major: an interrupted grid has whole seeds (every method) for the paired statistics
                for seed in seeds:
                    for name, config in configs.items():
                        trains.append(Cell("train", task, expert, int(seed), int(n), name, config))
                if not competitive or n not in crossplay_demos or "bc" not in methods:
                    continue
                for name in methods:
                    for seed in seeds:
                        deps = tuple(
                            Cell("train", task, expert, int(seed), int(n), m).key for m in dict.fromkeys(("bc", name))
                        )
                        plays.append(Cell("crossplay", task, expert, int(seed), int(n), name, eval_config, deps))
    return refs + trains + plays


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
