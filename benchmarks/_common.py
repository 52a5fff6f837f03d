"""Helpers shared by the benchmark scripts (imported as a sibling module: ``python benchmarks/<script>.py``)."""

from __future__ import annotations

import argparse
import json
import os
import platform
import threading
import time
from pathlib import Path


def cpu_name() -> str:
    """The CPU model from /proc/cpuinfo (or what ``platform`` knows)."""
    try:
        return next(
            line.split(":", 1)[1].strip()
            for line in Path("/proc/cpuinfo").read_text().splitlines()
            if line.startswith("model name")
        )
    except (OSError, StopIteration):
        return platform.processor() or "unknown CPU"


def json_object(text: str) -> dict:
    """``argparse`` type of a ``--magail-kwargs``-style option: a JSON object, with a clear error otherwise."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"not valid JSON ({error}): {text!r}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object, got {text!r}")
    return value


def exit_with_parent(parent_pid: int, period: float = 5.0) -> None:
    """Process-pool initializer: the worker exits once the benchmark that started it is gone.

    A killed benchmark otherwise leaves its workers running as orphans: they hold the cores, and nobody
    records what they compute.
    """

    def watch() -> None:
        while True:
            time.sleep(period)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="exit-with-parent").start()
