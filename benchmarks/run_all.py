"""Run every benchmark script of this folder in turn, with its default arguments (``make bench``).

Each ``benchmarks/*.py`` script (except this one) runs in its own Python process, in name order, and writes
its own output to ``docs/``. A failing script does not stop the others; the exit status is 1 if any failed::

    python benchmarks/run_all.py
    python benchmarks/run_all.py --only env_throughput
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def scripts() -> list[Path]:
    """The benchmark scripts, in name order."""
    return sorted(p for p in HERE.glob("*.py") if p.name != Path(__file__).name and not p.name.startswith("_"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--only", nargs="+", default=None, help="script names (without .py) to run")
    args = parser.parse_args(argv)
    available = scripts()
    unknown = sorted(set(args.only or []) - {p.stem for p in available})
    if unknown:
        parser.error(f"unknown benchmarks {unknown}; available: {[p.stem for p in available]}")
    selected = [p for p in available if args.only is None or p.stem in args.only]
    failed = []
    for script in selected:
        print(f"=== {script.name}", flush=True)
        start = time.perf_counter()
        code = subprocess.run([sys.executable, str(script)], cwd=HERE.parent, check=False).returncode
        print(f"=== {script.name}: exit {code} after {time.perf_counter() - start:.0f} s", flush=True)
        if code != 0:
            failed.append(script.name)
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
