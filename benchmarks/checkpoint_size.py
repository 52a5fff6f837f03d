"""Size of a MACK predator-prey checkpoint and of its members (issue 18 item 9; docs/mack.md)::

python benchmarks/checkpoint_size.py               # n_steps 50 and 10, learn(3000) each
"""

from __future__ import annotations

import argparse
import os
import tempfile
import zipfile

import torch

from sb3_magail import MACK
from sb3_magail.envs import make_vec_env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--n-steps", type=int, nargs="+", default=[50, 10])
    parser.add_argument("--timesteps", type=int, default=3000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    for n_steps in args.n_steps:
        venv = make_vec_env("predator-prey", n_envs=8, seed=0, backend="batched")
        model = MACK("MlpPolicy", venv, n_steps=n_steps, seed=0)
        model.learn(args.timesteps)
        with tempfile.TemporaryDirectory() as folder:
            path = os.path.join(folder, "model.zip")
            model.save(path)
            members = {info.filename: info.file_size for info in zipfile.ZipFile(path).infolist()}
            size = os.path.getsize(path)
        updates = model.policy.optimizer.optimizers[0].steps
        print(f"n_steps {n_steps}: {updates} updates, zip {size:,} B, {members}")


if __name__ == "__main__":
    main()
