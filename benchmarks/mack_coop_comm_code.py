"""Search for a coop-comm MACK expert whose speaker names the goal: train, then read the speaker's code.

    python benchmarks/mack_coop_comm_code.py --seeds 0                       # benchmarks/mack_coop_comm_fast.yml
    python benchmarks/mack_coop_comm_code.py --seeds 0 --ent-coef 0.01       # with an entropy bonus
    python benchmarks/mack_coop_comm_code.py --seeds 0 --reward fork         # rewarded -d, as the authors' fork

The bundled coop-comm MACK expert's speaker says nothing about the goal (docs/experts.md), and larger natural steps
(``benchmarks/mack_coop_comm_fast.yml``) reach only a two-message code. This trains MACK on coop-comm with a YAML's
settings (``--hyperparams``, default that file), optionally with another entropy coefficient (``--ent-coef``) or
with the reward of the authors' environment fork in place of mpe2's (``--reward fork``: each step's ``-d**2`` becomes
``-d``, ``d`` the listener's distance to the goal landmark; the fork also ends episodes on success, which this does
not), through the same :func:`sb3_magail.training.train_mack` as ``sb3-magail train-expert``. For each seed it
saves the model under ``--out`` and prints the speaker's message distribution given each goal with I(goal;
message) (``benchmarks/speaker_information.py``: ln 3 = 1.099 nats for a full code, 0.637 at most for a
two-message one) and the trained team's score on the true reward (100 games, evaluation seed 10000 + seed).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # python benchmarks/X.py and python -m benchmarks.X
from benchmarks.speaker_information import goal_observations, information, policy_table
from sb3_magail.evaluation import evaluate
from sb3_magail.experiments.grid import EVAL_SEED_OFFSET
from sb3_magail.training import load_hyperparams, train_mack

TASK = "coop-comm"
FAST = Path(__file__).with_name("mack_coop_comm_fast.yml")


class ForkReward(VecEnvWrapper):
    """Every agent's reward ``-d**2`` (mpe2's speaker-listener) replaced by ``-d`` (the authors' fork)."""

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        if np.any(rewards > 1e-9):
            raise ValueError(f"a speaker-listener reward is -d**2 <= 0, got {rewards.max()}: not coop-comm's reward")
        return obs, -np.sqrt(np.maximum(-rewards, 0.0)), dones, infos


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", nargs="+", type=int, default=[0])
    p.add_argument("--timesteps", type=float, default=2e6, help="joint steps per run")
    p.add_argument("--hyperparams", default=str(FAST), help="YAML with a coop-comm entry (default: %(default)s)")
    p.add_argument("--ent-coef", type=float, default=None, help="override the YAML's entropy coefficient")
    p.add_argument("--reward", default="true", choices=("true", "fork"), help="mpe2's -d**2, or the fork's -d")
    p.add_argument("--out", default="runs/mack-coop-comm-code", help="folder for the trained models")
    args = p.parse_args()
    if args.timesteps < 1:
        raise SystemExit(f"--timesteps must be >= 1, got {args.timesteps}")
    hp = load_hyperparams("mack", TASK, args.hyperparams)
    if args.ent_coef is not None:
        hp["ent_coef"] = args.ent_coef
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tag = f"{args.reward}-ent{hp.get('ent_coef', 0.0)}-{args.timesteps:.0e}"
    goals = goal_observations()
    print(f"MACK on {TASK}: {args.hyperparams}, ent_coef {hp.get('ent_coef', 0.0)}, reward {args.reward}")
    for seed in args.seeds:
        path = out / f"{tag}-seed-{seed}.zip"
        if path.exists():
            raise SystemExit(f"{path} exists; move it away or choose another --out (nothing is overwritten)")
        model, _ = train_mack(
            TASK,
            seed=seed,
            n_timesteps=int(args.timesteps),
            hyperparams=dict(hp),
            wrap_env=ForkReward if args.reward == "fork" else None,
        )
        model.save(path)
        table = policy_table(model, goals)
        mi, h = information(table)
        score = evaluate(model, TASK, n_episodes=100, seed=EVAL_SEED_OFFSET + seed, backend="batched")
        codes = ", ".join(f"goal {g} -> " + "/".join(f"{x:.2f}" for x in row * 3) for g, row in enumerate(table))
        print(
            f"seed {seed}: I(goal; message) = {mi:.4f} nats, H(message | goal) = {h:.4f}; team score on the true "
            f"reward {score.team_mean:.2f} +- {score.team_std:.2f}; messages given the goal: {codes}; {path}",
            flush=True,
        )


if __name__ == "__main__":
    main()
