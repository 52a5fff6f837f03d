"""The reproduction grid: its cells, the methods they train and the configuration each cell records.

A *cell* is one unit of work with one JSON result: the expert and random references of a (task, expert, seed),
one training run of a method (task, expert, demonstrations, method, seed), or one cross-play evaluation of a
competitive task's trained models. The multiwalker experiment (:data:`CONTROL_TASKS`, the paper's section 5.2) is
part of the same grid with its own protocol (:data:`MULTIWALKER`): demonstrations from another task's bundled set,
deterministic evaluation by failure rate, its own demonstration counts. Budgets and hyperparameters come from
``zoo_configs/`` (:mod:`sb3_magail.experiments.configs`, one source of truth); ``--quick`` scales them down by the
fixed rules of :data:`~sb3_magail.experiments.configs.QUICK`, recorded in every quick cell's configuration.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from sb3_magail.data.transforms import check_subsample
from sb3_magail.envs import get_task
from sb3_magail.envs.sides import declared_sides
from sb3_magail.errors import UsageError
from sb3_magail.experiments.bundle import bundle_files, expert_keyword, unless_first_bundle
from sb3_magail.experiments.configs import (
    MAGAIL_BC,
    QUICK,
    magail_bc_hyperparams,
    method_hyperparams,
)
from sb3_magail.experiments.control import MULTIWALKER, bundled_episodes, control_configs, demo_set

#: the paper's particle tasks, cooperative then competitive
COOPERATIVE_TASKS = ("coop-nav", "coop-comm")
COMPETITIVE_TASKS = ("keep-away", "predator-prey")
#: the paper's cooperative-control task: imitation on harder ground from the expert's flat-ground demonstrations,
#: PettingZoo's obstacle course or the calibrated bumpy ground (docs/multiwalker-calibration.md)
CONTROL_TASKS = ("multiwalker-hard", "multiwalker-bumpy")
TASKS = COOPERATIVE_TASKS + COMPETITIVE_TASKS + CONTROL_TASKS
#: names ``--tasks`` accepts for a grid task besides the task registry's ids and aliases
GRID_ALIASES = {"multiwalker": "multiwalker-hard"}
#: nested demonstration counts of the particle tasks (their bundled sets hold 400 episodes)
DEMOS = (100, 200, 300, 400)
#: the low counts where BC is not saturated (issue 37), run with ``--demos 5 10 25 50`` (any count in 1..400 is valid)
LOW_DEMOS = (5, 10, 25, 50)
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


def expert_files(task: str, expert: str) -> dict[str, str]:
    """The bundled files a (task, expert protocol)'s cells read, with their digests
    (:func:`~sb3_magail.experiments.bundle.bundle_files`): a multiwalker cell's demonstration set is another task's
    (:func:`~sb3_magail.experiments.control.demo_set`), with that task's expert."""
    if is_control(task):
        return bundle_files(demo_set(task))
    return bundle_files(task, expert_keyword(task, expert))


def recorded_expert_files(task: str, expert: str) -> dict[str, str] | None:
    """:func:`expert_files` as a cell records them: ``None`` when they all are the first bundle's."""
    return unless_first_bundle(expert_files(task, expert))


def _plain(value: Any) -> Any:
    """JSON-able copy (tuples become lists, numbers stay numbers), so a config compares equal after a round trip."""
    return json.loads(json.dumps(value, default=str))


def _centralized(registry: Mapping[str, Method] | None) -> Method:
    """The method whose zoo entry MAGAIL's behaviour cloning alone takes (``magail-bc``)."""
    return (registry or METHODS).get("centralized", METHODS["centralized"])


# ---------------------------------------------------------------------------------------------------------
# the grid
def is_competitive(task: str) -> bool:
    return declared_sides(task) is not None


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
            f"demonstrations come from; the experiment imitates on {' or '.join(CONTROL_TASKS)}: --tasks "
            f"{' '.join(CONTROL_TASKS)} ({next(a for a, t in GRID_ALIASES.items() if t == CONTROL_TASKS[0])}: "
            f"{CONTROL_TASKS[0]})"
        )
    return task_id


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


def build_grid(
    tasks: Sequence[str] = COOPERATIVE_TASKS,
    demos: Sequence[int] | None = None,
    methods: Sequence[str] | None = None,
    seeds: Sequence[int] = SEEDS,
    experts: Sequence[str] = EXPERTS,
    quick: bool = False,
    registry: Mapping[str, Method] | None = None,
    crossplay_demos: Sequence[int] | None = None,
    method_kwargs: Mapping[str, Mapping[str, Any]] | None = None,
    demo_subsample: int = 1,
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
    :param method_kwargs: ``{method: {keyword: value}}`` laid over each method's zoo hyperparameters in every cell
        (a budget, MAGAIL's class defaults for a keyword, ...); recorded in the cells' configurations, so such cells
        are other cells than the default grid's (give them their own ``--out``)
    :param demo_subsample: every training cell keeps every ``K``-th transition of its demonstration episodes
        (``load_demonstrations(..., subsample=K)``); 1 (default) keeps all. ``K > 1`` is recorded in the cells'
        configurations (``demo_subsample``), so, as with ``method_kwargs``, such cells want a results directory of
        their own (the cell paths and the report's rows do not name it)
    :raises ValueError: an unknown method, expert protocol or task, a demonstration count outside a task's bundled
        set, or ``quick`` with the multiwalker experiment (it has no quick budgets)
    """
    registry = METHODS if registry is None else registry
    methods = list(registry) if methods is None else list(methods)
    unknown = [m for m in methods if m not in registry]
    if unknown:
        raise UsageError(f"unknown methods {unknown}; expected some of {sorted(registry)}")
    unknown = sorted(set(method_kwargs or {}) - set(registry))
    if unknown:
        raise UsageError(f"method keywords for unknown methods {unknown}; expected some of {sorted(registry)}")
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
    try:
        demo_subsample = check_subsample(demo_subsample)
    except (TypeError, ValueError) as exc:
        raise UsageError(f"demo_subsample (--demo-subsample): {exc}") from None
    episodes = QUICK["eval_episodes"] if quick else EVAL_EPISODES
    recovery = QUICK["recovery_episodes"] if quick else RECOVERY_EPISODES
    particle_eval = {"eval_episodes": episodes, "eval_backend": "batched", "quick": quick}
    refs: list[Cell] = []
    trains: list[Cell] = []
    plays: list[Cell] = []
    for task in task_ids:
        competitive = is_competitive(task)
        control = is_control(task)
        eval_config, configs = (
            control_configs(task, methods, registry, _centralized(registry)) if control else (particle_eval, {})
        )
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
                    control_configs(task, [name], registry, _centralized(registry))[1][name]
                    if control
                    else _particle_config(registry, name, task, quick, particle_eval, recovery, competitive)
                )
            except ValueError:  # no zoo entry for it: it cannot be a donor
                continue
        for name, keywords in (method_kwargs or {}).items():
            for table in (configs, pool):
                if name in table:
                    table[name] = {**table[name], "hyperparams": {**table[name]["hyperparams"], **keywords}}
        if demo_subsample != 1:  # not recorded at 1: the default grid's configurations (and hashes) stay as they were
            for table in (configs, pool):
                for name in table:
                    table[name] = {**table[name], "demo_subsample": demo_subsample}
        donors = share_bc({n: registry[n] for n in registry if n in pool}, {n: pool[n] for n in registry if n in pool})
        plays_at = crossplay_demos
        if plays_at is None:
            plays_at = [CROSSPLAY_DEMOS] if CROSSPLAY_DEMOS in counts[task] else counts[task]
        base_configs, base_pool, base_eval, base_play = configs, pool, eval_config, particle_eval
        for expert in experts_for(task, experts):
            files = recorded_expert_files(task, expert)
            if files is None:  # the first bundle's files: not recorded, so those records keep their hashes
                configs, pool, eval_config, play_config = base_configs, base_pool, base_eval, base_play
            else:
                configs = {name: {**config, "expert_files": files} for name, config in base_configs.items()}
                pool = {name: {**config, "expert_files": files} for name, config in base_pool.items()}
                eval_config = {**base_eval, "expert_files": files}
                play_config = {**base_play, "expert_files": files}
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
                        plays.append(Cell("crossplay", task, expert, int(seed), int(n), name, play_config, deps))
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
        hp, extra = magail_bc_hyperparams(task, quick, _centralized(registry)), {"trainer": MAGAIL_BC}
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
