"""Smoke test of an installed sb3-magail (run by tests/test_release.py inside a fresh virtualenv, outside the
checkout; not collected by pytest). Exits non-zero, with the failing check, when something is wrong.

Usage: ``python release_smoke.py`` from any folder that is not a checkout.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import torch

torch.set_num_threads(1)


def run_cli(*args: str) -> str:
    exe = Path(sys.executable).with_name("sb3-magail")
    proc = subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"sb3-magail {' '.join(args)} exited {proc.returncode}: {proc.stderr[-2000:]}"
    return proc.stdout


def main() -> None:
    import sb3_magail
    from sb3_magail import MAGAIL
    from sb3_magail.data import BUNDLED_DIR, bundled_path, load_demonstrations
    from sb3_magail.envs import make_vec_env
    from sb3_magail.experts import ALTERNATIVE_EXPERTS, EXPERTS, make_expert
    from sb3_magail.training import find_config

    installed = Path(sb3_magail.__file__).resolve().parent
    assert "site-packages" in installed.parts, f"sb3_magail imported from {installed}, not an installed wheel"
    assert not (installed.parent / "setup.cfg").exists(), f"{installed} sits in a checkout"
    print(f"sb3_magail {sb3_magail.__version__} from {installed}")
    for algo in ("mack", "magail"):
        config = Path(str(find_config(algo)))
        assert config.is_relative_to(installed), f"{algo} configs read from {config}, outside the package"

    tasks = run_cli("tasks")
    for task in ("coop-comm", "coop-nav", "keep-away", "predator-prey"):
        assert task in tasks, f"`sb3-magail tasks` does not list {task}:\n{tasks}"
    usage = run_cli("demo", "--help")
    assert "usage: sb3-magail demo" in usage, usage
    print("cli: tasks, demo --help")

    model = MAGAIL("MlpPolicy", "coop-comm", seed=0).learn(2000)
    assert model.num_timesteps >= 2000, model.num_timesteps
    assert model.bc_done, "the task's BC pretraining did not run"
    print(f"MAGAIL('MlpPolicy', 'coop-comm').learn(2000): {model.num_timesteps} joint steps")

    # every expert that ships (the default one of each task and the alternative kinds), with its bundled set
    experts = [(task, None) for task, spec in EXPERTS.items() if spec.available]
    experts += [(task, kind) for (task, kind), spec in ALTERNATIVE_EXPERTS.items() if spec.available]
    covered = set()
    for task, kind in experts:
        done = []
        bundled = bundled_path(task, expert=kind)
        if bundled.exists():
            demos = load_demonstrations(task, n_episodes=5, env=task, expert=kind)
            assert len(demos) == 5, (task, kind, len(demos))
            covered.add(bundled.name)
            done.append("load_demonstrations (5 of the bundled episodes)")
        expert = make_expert(task, expert=kind)
        venv = make_vec_env(task, n_envs=2, seed=0)
        obs = venv.reset()
        actions = expert.predict(obs, deterministic=True)[0] if hasattr(expert, "predict") else expert(obs)
        actions = np.asarray(actions)
        assert actions.shape[0] == venv.num_envs, (task, kind, actions.shape, venv.num_envs)
        venv.step(actions)
        venv.close()
        done.append(f"make_expert ({type(expert).__name__}) acts")
        print(f"{task} ({kind or 'default'} expert): " + ", ".join(done))
    shipped = {p.name for p in BUNDLED_DIR.glob("*.npz")}
    assert shipped and shipped <= covered, f"bundled sets without a shipped expert: {sorted(shipped - covered)}"
    print("release smoke test: ok")


if __name__ == "__main__":
    main()
