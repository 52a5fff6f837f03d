"""Test-wide settings: one torch thread (small MLPs; several test processes may share the machine), and
matplotlib's non-interactive backend (the library never chooses one: that is the user's)."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import torch

torch.set_num_threads(1)


def record_discriminator_actions(model, monkeypatch) -> list:
    """Spy on ``model.discriminator.loss``: the returned list gets ``(expert_actions, generator_actions)`` of every
    discriminator update, so a test can check which actions the discriminator saw."""
    seen = []
    loss = model.discriminator.loss

    def spy(expert, generator, **kwargs):
        seen.append((expert.actions.clone(), generator.actions.clone()))
        return loss(expert, generator, **kwargs)

    monkeypatch.setattr(model.discriminator, "loss", spy)
    return seen


def write_done_record(store, cell, result: dict, wall_seconds: float = 10.0, env_steps: int = 100) -> None:
    """Store a finished record of ``cell`` with ``result`` in a results directory (report fixtures)."""
    store.write(
        {
            "key": cell.key,
            "config": cell.full_config(),
            "config_hash": cell.config_hash(),
            "status": "done",
            "result": result,
            "wall_seconds": wall_seconds,
            "env_steps": env_steps,
            "commit": "abc1234",
        }
    )


def load_benchmark(name: str, monkeypatch):
    """``benchmarks/<name>.py`` as a module (the benchmarks are scripts, not a package). Its directory is put on
    ``sys.path`` for its sibling imports, the module is registered in ``sys.modules`` (dataclasses look it up there)
    and the thread variables a benchmark sets at import are restored after the test."""
    import importlib.util
    import os
    import sys
    from pathlib import Path

    bench_dir = Path(__file__).resolve().parents[1] / "benchmarks"
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
        monkeypatch.setenv(var, os.environ.get(var, ""))
    monkeypatch.syspath_prepend(str(bench_dir))
    if not (bench_dir / f"{name}.py").exists():  # a one-off study (studies/), not a performance script
        bench_dir = bench_dir.parent / "studies"
        monkeypatch.syspath_prepend(str(bench_dir))
    spec = importlib.util.spec_from_file_location(f"benchmark_{name}", bench_dir / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, module)
    spec.loader.exec_module(module)
    return module
