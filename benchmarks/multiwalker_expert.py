"""Train the multiwalker-easy expert: SB3 PPO with one policy shared by the three walkers, on the true reward.

Every VecEnv slot is one walker of one game (``make_vec_env("multiwalker-easy", n_envs=G)`` has ``3 G`` slots), so a
plain SB3 PPO over that VecEnv is parameter-shared PPO. Observations and rewards go through ``VecNormalize``
(as rl-zoo3's ``BipedalWalker-v3`` entry); the observation statistics are saved with every checkpoint so that the
expert plays on raw observations (:class:`sb3_magail.experts.ppo.NormalizedPPOExpert`)::

    python benchmarks/multiwalker_expert.py --timesteps 6e6 --out runs/mw-expert
    # then bundle a checkpoint:
    python benchmarks/multiwalker_expert.py --bundle runs/mw-expert/ckpt_003000000

Writes ``<out>/curve.csv`` (one row per PPO update: joint steps, episodes finished in the update, their mean team
return, mean length and failure share - a walker or the package fell) and ``<out>/ckpt_<joint steps>.zip`` +
``.npz`` (policy + observation statistics) every ``--save-every`` joint steps. Joint steps count game steps (one
joint step moves all three walkers of one game); PPO's own ``num_timesteps`` counts slots, three per joint step.
"""

from __future__ import annotations

import argparse
import csv
import os
import shlex
import sys
import time
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402
from stable_baselines3.common.vec_env import VecNormalize  # noqa: E402

from sb3_magail.envs import make_vec_env  # noqa: E402
from sb3_magail.experts.ppo import bundle_ppo_expert, save_ppo_expert  # noqa: E402

PPO_KWARGS = dict(
    n_steps=256,
    batch_size=512,
    n_epochs=10,
    gamma=0.99,
    gae_lambda=0.95,
    learning_rate=3e-4,
    clip_range=0.2,
    ent_coef=0.0,
    vf_coef=0.5,
    max_grad_norm=0.5,
)


class CurveAndCheckpoints(BaseCallback):
    """Writes the learning curve after every rollout and a checkpoint every ``save_every`` joint steps."""

    def __init__(self, out: Path, n_agents: int, n_games: int, save_every: int, command: str):
        super().__init__()
        self.out, self.n_agents, self.n_games = out, n_agents, n_games
        self.save_every, self.command = save_every, command
        self.next_save = save_every
        self.returns: list[float] = []
        self.lengths: list[int] = []
        self.falls: list[bool] = []
        self.start = time.time()
        self.curve = open(out / "curve.csv", "a", newline="")
        self.writer = csv.writer(self.curve)
        if self.curve.tell() == 0:
            self.writer.writerow(
                ["joint_steps", "seconds", "episodes", "team_return", "episode_length", "failure_rate"]
            )

    def _on_step(self) -> bool:
        dones, infos = self.locals["dones"], self.locals["infos"]
        for slot in np.flatnonzero(dones):
            if slot % self.n_agents:  # one record per game: its first slot
                continue
            episode = infos[slot].get("episode")
            if episode is None:
                continue
            self.returns.append(float(episode["r"]))
            self.lengths.append(int(episode["l"]))
            self.falls.append(bool(infos[slot].get("failure", False)))
        return True

    def _on_rollout_end(self) -> None:
        joint = self.num_timesteps // self.n_agents
        n = len(self.returns)
        row = [joint, round(time.time() - self.start, 1), n]
        if n:
            row += [np.mean(self.returns), np.mean(self.lengths), np.mean(self.falls)]
        else:
            row += ["", "", ""]
        self.writer.writerow(row)
        self.curve.flush()
        self.returns, self.lengths, self.falls = [], [], []
        if joint >= self.next_save:
            self.save(joint)
            self.next_save += self.save_every

    def save(self, joint: int) -> None:
        save_ppo_expert(self.model, self.training_env, self.out / f"ckpt_{joint:09d}", command=self.command)

    def _on_training_end(self) -> None:
        self.save(self.num_timesteps // self.n_agents)
        self.curve.close()


def bundle_curve(stem: Path) -> Path:
    """Copy the training curve of a checkpoint's run, up to the checkpoint, to ``docs/multiwalker/expert-curve.csv``."""
    steps = int(Path(stem).name.split("_")[-1])
    rows = (Path(stem).parent / "curve.csv").read_text().splitlines()
    kept = [rows[0]] + [r for r in rows[1:] if int(r.split(",")[0]) <= steps]
    out = Path(__file__).resolve().parents[1] / "docs" / "multiwalker" / "expert-curve.csv"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(kept) + "\n")
    print(f"wrote {out} ({len(kept) - 1} rows)")
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=float, default=6e6, help="joint steps (game steps) to train")
    parser.add_argument("--games", type=int, default=16, help="games stepped together (3 slots each)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--save-every", type=float, default=5e5, help="joint steps between checkpoints")
    parser.add_argument("--net", type=int, nargs="+", default=[64, 64], help="hidden widths of actor and critic")
    parser.add_argument("--out", type=Path, default=Path("runs/mw-expert"))
    parser.add_argument("--bundle", type=Path, help="copy this checkpoint (path without suffix) into the package")
    parser.add_argument("--overwrite", action="store_true", help="--bundle: replace the bundled expert")
    args = parser.parse_args(argv)
    if args.bundle is not None:
        print(bundle_ppo_expert(args.bundle, "multiwalker-easy", overwrite=args.overwrite))
        bundle_curve(args.bundle)
        return
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    command = "python benchmarks/multiwalker_expert.py " + shlex.join(sys.argv[1:] if argv is None else argv)
    venv = make_vec_env("multiwalker-easy", n_envs=args.games, seed=args.seed)
    n_agents = venv.agent_layout.n_agents
    venv = VecNormalize(venv, gamma=PPO_KWARGS["gamma"])
    model = PPO(
        "MlpPolicy",
        venv,
        seed=args.seed,
        policy_kwargs=dict(net_arch=dict(pi=args.net, vf=args.net)),
        verbose=0,
        **PPO_KWARGS,
    )
    callback = CurveAndCheckpoints(args.out, n_agents, args.games, int(args.save_every), command)
    model.learn(total_timesteps=int(args.timesteps * n_agents), callback=callback)


if __name__ == "__main__":
    main()
