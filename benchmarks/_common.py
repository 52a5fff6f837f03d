"""Helpers shared by the benchmark scripts (``python -m benchmarks.<script>``, or imported as a sibling module by
``python benchmarks/<script>.py``). Provenance is the package's own (:func:`run_stamp` wraps it); pages are
spliced with :mod:`sb3_magail.common.pages`."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run as a script (python benchmarks/X.py) too, not only as python -m benchmarks.X

from sb3_magail.experiments.provenance import cpu_name, stamp  # noqa: E402

__all__ = ["FIRST_COOP_MACK", "ROOT", "add_earlier_defaults", "cpu_name", "json_object", "magail_keywords", "run_stamp"]


#: zoo_configs/mack.yml's cooperative entries until 2026-12-25 (the first bundled MACK experts trained with them, at
#: 2e6 steps): the configuration docs/results-mack.md (benchmarks/mack_vs_a2c.py) and the MACK section of
#: docs/performance.md (benchmarks/env_throughput.py) were measured on, kept so that their commands still rerun it
_FIRST_COOP = {
    "backend": "batched",
    "n_envs": 64,
    "n_timesteps": 5e6,
    "policy": "MlpPolicy",
    "n_steps": 25,
    "gamma": 0.95,
    "critic_kl_clip": "joint",
    "ent_coef": 0.0,
}
FIRST_COOP_MACK = {
    "coop-nav": {**_FIRST_COOP, "learning_rate": 1.0, "kfac_kwargs": {"kl_clip": 0.1}},
    "coop-comm": {**_FIRST_COOP, "learning_rate": 0.1},
}


def json_object(text: str) -> dict:
    """``argparse`` type of a ``--magail-kwargs``-style option: a JSON object, with a clear error otherwise."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"not valid JSON ({error}): {text!r}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object, got {text!r}")
    return value


def add_earlier_defaults(parser: argparse.ArgumentParser) -> None:
    """``--earlier-defaults``: MAGAIL's generator as its class defaults were until 2026-12-25
    (:data:`sb3_magail.magail.magail.DEFAULTS_BEFORE_2026_12_25`), under ``--magail-kwargs``: the rows that pages
    measured before then with the class defaults rerun with it."""
    parser.add_argument(
        "--earlier-defaults",
        action="store_true",
        help="MAGAIL's class defaults until 2026-12-25 (20 x 10 batches' generator) under --magail-kwargs",
    )


def magail_keywords(args: argparse.Namespace, keywords: dict) -> dict:
    """``keywords`` over the class defaults before 2026-12-25 when ``--earlier-defaults`` was passed."""
    from sb3_magail.magail.magail import DEFAULTS_BEFORE_2026_12_25

    return {**DEFAULTS_BEFORE_2026_12_25, **keywords} if args.earlier_defaults else dict(keywords)


def run_stamp(script: str, argv: list[str] | None) -> dict[str, str]:
    """What a generated page says of the run: the command line, the date, the commit and the machine
    (:func:`sb3_magail.experiments.provenance.stamp`, the one provenance of the project)."""
    record = stamp(f"python benchmarks/{script} " + " ".join(argv if argv is not None else sys.argv[1:]))
    return {key: record[key] for key in ("command", "date", "commit", "machine")}
