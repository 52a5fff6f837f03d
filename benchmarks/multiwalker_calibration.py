"""Multiwalker: how hard the imitation ground is, read off the failure rates of the expert and of BC on it.

python benchmarks/multiwalker_calibration.py --bumps 1 2 3 4 --densities 0.5 1.0 --seeds 0 1 2 --episodes 50 \
    --doc docs/multiwalker-calibration.md

The paper's section 5.2 imitates a flat-ground expert on bumpy ground, where its BC fails in 39.8% of the
episodes and its MAGAIL in 26.2%. PettingZoo's obstacle course (``hardcore``: stumps, stairs, pits) is much
harder: the bundled expert falls there in nearly nine episodes of ten and every imitator copies that gait, so an
experiment on it has no room to show adaptation. This script measures grounds in between: the stock game's flat
ground has random slope changes (``uniform(-1, 1) / SCALE`` per terrain step) that ``bumps=b`` scales by ``b``
(``multiwalker_parallel_env(bumps=...)``), with or without the obstacles (``--hardcore``), for each package
density.

On every ground, the expert (the bundled PPO expert of ``multiwalker-easy``) and BC are evaluated with
deterministic (mean) actions on ``--episodes`` games, environment seed 10000 + the BC seed (the grid's evaluation
seeds). BC is the grid's multiwalker BC: MAGAIL's own pretraining (``pretrain_bc()``) with the keywords of
``zoo_configs/magail.yml``'s ``multiwalker-hard`` entry, from the first ``--demos`` episodes of the bundled
``multiwalker-easy`` demonstrations, one model per seed, evaluated on every ground. The target band is the
issue's: BC fails in 30-60% of the episodes (the paper's 39.8%) while the expert, on its own flat ground, does not.
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # python benchmarks/X.py and python -m benchmarks.X
from benchmarks._common import run_stamp
from sb3_magail.common.pages import replace_section
from sb3_magail.common.stats import mean_interval

#: the task whose BC keywords (its zoo entry) and demonstrations (its entry's ``demonstrations``) are the grid's
TASK = "multiwalker-hard"
#: the band of BC failure rates asked for (the paper's BC: 0.398)
BAND = (0.30, 0.60)
SECTION = "multiwalker calibration"


def bc_models(seeds: list[int], demos: int) -> dict[int, object]:
    """MAGAIL's BC, as the grid's multiwalker cells train it, one model per seed."""
    from sb3_magail.experiments.cells import demonstrations, train_magail
    from sb3_magail.experiments.configs import magail_bc_hyperparams
    from sb3_magail.experiments.control import MULTIWALKER, demo_set
    from sb3_magail.experiments.grid import METHODS

    hp = magail_bc_hyperparams(TASK, quick=False, centralized=METHODS["centralized"])
    hp.pop("demonstrations", None)
    demo = demonstrations(demo_set(TASK), MULTIWALKER["expert"], demos)
    models = {}
    for seed in seeds:
        models[seed], _ = train_magail(TASK, demo, seed, hp, learn=False)
        print(f"BC seed {seed} trained", flush=True)
    return models


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--bumps", type=float, nargs="+", default=[1.0, 2.0, 3.0, 4.0])
    parser.add_argument("--densities", type=float, nargs="+", default=[0.5, 1.0], help="package densities")
    parser.add_argument("--hardcore", type=int, nargs="+", choices=[0, 1], default=[0], help="obstacles: 0 and/or 1")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="BC seeds")
    parser.add_argument("--demos", type=int, default=10, help="multiwalker-easy episodes BC clones")
    parser.add_argument("--episodes", type=int, default=50, help="evaluation episodes per policy and ground")
    parser.add_argument("--doc", type=Path, default=None, help="markdown page to put the table into")
    args = parser.parse_args(argv)
    if any(b < 0 for b in args.bumps) or any(d <= 0 for d in args.densities):
        parser.error(f"bumps must be >= 0 and densities > 0, got {args.bumps} and {args.densities}")
    if args.episodes < 1 or args.demos < 1:
        parser.error("--episodes and --demos must be >= 1")

    import torch as th

    from sb3_magail.evaluation import evaluate
    from sb3_magail.experiments.cells import expert_policy
    from sb3_magail.experiments.control import MULTIWALKER, demo_set

    th.set_num_threads(1)
    stamp = run_stamp("multiwalker_calibration.py", argv)
    expert = expert_policy(demo_set(TASK), MULTIWALKER["expert"])
    models = bc_models(args.seeds, args.demos)

    def run(policy, seed: int, ground: dict):
        return evaluate(
            policy, TASK, n_episodes=args.episodes, seed=10_000 + seed, deterministic=True, n_envs=10, **ground
        )

    header = (
        "| obstacles | bumps | package density | expert failure rate | expert team return | BC failure rate, mean "
        "[95%] | BC per seed | BC team return | in the band |"
    )
    lines = [header, "| --- | ---: | ---: | ---: | ---: | --- | --- | ---: | --- |"]
    for hardcore, bumps, density in itertools.product(args.hardcore, args.bumps, args.densities):
        ground = {"hardcore": bool(hardcore), "bumps": bumps, "package_density": density}
        ex = run(expert, args.seeds[0], ground)
        bc = [run(models[s], s, ground) for s in args.seeds]
        fails = [r.failure_rate for r in bc]
        ci = mean_interval(fails)
        inside = "yes" if BAND[0] <= ci.mean <= BAND[1] else "no"
        line = (
            f"| {'yes' if hardcore else 'no'} | {bumps:g} | {density:g} | {ex.failure_rate:.2f} | {ex.team_mean:.1f} | "
            f"{ci.mean:.2f}{f' [{ci.low:.2f}, {ci.high:.2f}]' if math.isfinite(ci.low) else ''} | "
            f"{' / '.join(f'{f:.2f}' for f in fails)} | "
            f"{sum(r.team_mean for r in bc) / len(bc):.1f} | {inside} |"
        )
        print(line, flush=True)
        lines.append(line)
    body = "\n".join(
        [
            f"Generated by `{stamp['command']}` ({stamp['date']}, commit {stamp['commit']}, {stamp['machine']}); "
            "do not edit by hand.",
            "",
            f"BC: MAGAIL's pretraining with the `{TASK}` zoo entry's keywords from the first {args.demos} "
            f"`multiwalker-easy` episodes, seeds {', '.join(map(str, args.seeds))}; expert: the bundled PPO expert "
            f"of `multiwalker-easy` (environment seed 10000 + {args.seeds[0]}); {args.episodes} deterministic "
            f"episodes per policy and ground. Band: BC failure rate {BAND[0]:.2f}-{BAND[1]:.2f} (the paper's BC: "
            "0.398). The interval is a 95% t-interval over BC seeds (none when every seed has the same rate).",
            "",
            *lines,
        ]
    )
    print(body)
    if args.doc is not None:
        replace_section(args.doc, SECTION, body)
        print(f"wrote {args.doc}")


if __name__ == "__main__":
    main()
