"""Helpers shared by the benchmark scripts (imported as a sibling module: ``python benchmarks/<script>.py``)."""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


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


def run_stamp(script: str, argv: list[str] | None) -> dict[str, str]:
    """What a generated page says of the run: the command line, the date, the commit and the machine."""
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    return {
        "command": f"python benchmarks/{script} " + " ".join(argv if argv is not None else sys.argv[1:]),
        "date": time.strftime("%Y-%m-%d"),
        "commit": commit.stdout.strip() or "unknown",
        "machine": f"{cpu_name()}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
    }


def replace_section(doc: Path, begin: str, end: str, block: str) -> None:
    """Write ``block`` (which starts with ``begin`` and ends with ``end``) over the page's section between those
    markers, or append it when the page has none; the rest of the page is kept."""
    text = doc.read_text()
    pattern = re.compile(re.escape(begin) + ".*?" + re.escape(end), re.S)
    match = pattern.search(text)
    if match:
        text = text[: match.start()] + block + text[match.end() :]
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    doc.write_text(text)
