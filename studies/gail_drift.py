"""How the per-agent GAIL baseline moves away from its BC start: each agent's true return, round by round.

The grid's ``gail`` cell (``sb3-magail reproduce``: the keywords of the grid's method table, the GAIL class's
documented defaults; the task's bundled demonstrations, one seed), with the BC it starts from trained first and
scored on its own, then GAIL from that BC. After every GAIL round it reads the true returns of the episodes the
agent's view finished in that round (the views' ``Monitor`` records the environment's reward, which the
generator never sees). At the end it scores BC and GAIL as the grid does (100 episodes on the evaluation seed,
batched backend), normalized with the expert and the random policy on the same episodes::

    python -m studies.gail_drift --task coop-nav --demos 200 --seed 0
    python -m studies.gail_drift --task coop-nav --demos 200 --seed 0 --verbose | grep disc_acc   # the discriminator
    python -m studies.gail_drift --task coop-nav --demos 200 --seed 0 --control zero-reward
    python -m studies.gail_drift --task coop-nav --demos 200 --seed 0 --reward logd   # GAIL(reward="logd")

``--control zero-reward`` is the control: the same run with the generator's reward replaced by 0 (imitation's
``RewardNetFromDiscriminatorLogit.forward``, which only the generator's reward goes through; the discriminator
still trains on its logits), so what is left is PPO moving a BC actor with no signal at all.

Torch, BLAS and OpenMP use one thread. Each run writes its record to ``studies/records/``. The numbers are in
docs/reproduction.md ("Why numbers differ").
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402
import torch as th  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # python studies/gail_drift.py too
from sb3_magail.baselines import BC, GAIL  # noqa: E402
from sb3_magail.baselines.gail import GAIL_REWARDS  # noqa: E402
from sb3_magail.common.config import split_env_keys  # noqa: E402
from sb3_magail.evaluation import evaluate, normalized_score  # noqa: E402
from sb3_magail.experiments.cells import demonstrations  # noqa: E402
from sb3_magail.experiments.grid import EVAL_SEED_OFFSET, METHODS, method_hyperparams  # noqa: E402
from sb3_magail.experts import expert_spec, make_expert  # noqa: E402
from studies._record import write_record  # noqa: E402


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--task", default="coop-nav")
    parser.add_argument("--demos", type=int, default=200, help="bundled demonstration episodes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=100, help="evaluation episodes of BC and GAIL")
    parser.add_argument("--every", type=int, default=8, help="print every k-th round")
    parser.add_argument("--control", choices=["none", "zero-reward"], default="none", help="see the docstring")
    parser.add_argument("--reward", choices=sorted(GAIL_REWARDS), default="gail", help="GAIL's reward= keyword")
    parser.add_argument("--verbose", action="store_true", help="imitation's training log (discriminator accuracy, ...)")
    parser.add_argument(
        "--out", help="the JSON record of the rounds and scores (default: a new file under studies/records/)"
    )
    args = parser.parse_args(argv)
    if args.out and os.path.exists(args.out):
        raise SystemExit(f"{args.out} exists; pass another --out (nothing is overwritten)")
    if args.control == "zero-reward" and args.reward != "gail":
        parser.error("--control zero-reward replaces imitation's reward (--reward gail) only")
    th.set_num_threads(1)
    if args.control == "zero-reward":
        from imitation.algorithms.adversarial import gail as imitation_gail

        def zero(self, state, action, next_state, done):
            return th.zeros(len(state), device=state.device)

        imitation_gail.RewardNetFromDiscriminatorLogit.forward = zero
    hp = method_hyperparams(METHODS["gail"], args.task, quick=False)
    env, hp = split_env_keys(hp)
    budget = env.n_timesteps  # the gail entries give total_timesteps, the constructor's keyword
    demos = demonstrations(args.task, expert_spec(args.task).kind, args.demos)
    start = time.perf_counter()
    bc = BC(args.task, demos, seed=args.seed, **hp.pop("bc_kwargs", {})).learn()
    rounds: list[dict[str, float]] = []
    seen: dict[int, int] = {}

    def after_round(agent: int, round_index: int, trainer) -> None:
        returns = [r for env in trainer.venv.env_method("get_episode_rewards") for r in env]
        new = returns[seen.get(agent, 0) :]
        seen[agent] = len(returns)
        rounds.append({"agent": agent, "round": round_index, "episodes": len(new), "true_return": float(np.mean(new))})

    gail = GAIL(args.task, demos, seed=args.seed, bc=bc, reward=args.reward, verbose=int(args.verbose), **hp)
    gail.learn(None if budget is None else int(float(budget)), callback=after_round)
    seconds = time.perf_counter() - start
    kw = {"n_episodes": args.episodes, "seed": EVAL_SEED_OFFSET + args.seed, "backend": "batched"}
    scores = {
        name: float(evaluate(policy, args.task, **kw).team_mean)
        for name, policy in (("expert", make_expert(args.task)), ("random", "random"), ("bc", bc), ("gail", gail))
    }
    normalized = {name: normalized_score(scores[name], scores["random"], scores["expert"]) for name in ("bc", "gail")}

    steps = gail.total_timesteps if budget is None else budget
    control = "" if args.control == "none" else f" (control: {args.control})"
    control += "" if args.reward == "gail" else f" (reward: {args.reward})"
    print(f"{args.task}, {args.demos} demos, seed {args.seed}{control}: GAIL {steps} steps per agent, {seconds:.0f} s")
    print("true return per agent, mean over the episodes its view finished in the round:")
    last = max(int(r["round"]) for r in rounds)
    shown = [r for r in rounds if int(r["round"]) % args.every == 0 or int(r["round"]) == last]
    print("| agent | " + " | ".join(f"round {r['round']}" for r in shown if r["agent"] == 0) + " |")
    for agent in sorted({r["agent"] for r in rounds}):
        own = [r for r in shown if r["agent"] == agent]
        print(f"| {gail.agent_layout.agent_ids[agent]} | " + " | ".join(f"{r['true_return']:.1f}" for r in own) + " |")
    print(
        f"team score ({args.episodes} episodes, evaluation seed): BC {scores['bc']:.2f} (normalized "
        f"{normalized['bc']:.3f}), GAIL {scores['gail']:.2f} ({normalized['gail']:.3f}); "
        f"random {scores['random']:.2f}, expert {scores['expert']:.2f}"
    )
    print(f"load average at the end: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    write_record("gail_drift", vars(args), {"rounds": rounds, "scores": scores, "normalized": normalized}, args.out)


if __name__ == "__main__":
    main()
