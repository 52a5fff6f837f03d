"""What every study writes: one JSON record per run under ``studies/records/``, stamped with the command, the
date, the commit and the machine (:func:`sb3_magail.experiments.provenance.stamp`, the project's one provenance).
"""

from __future__ import annotations

import datetime
import json
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RECORDS = ROOT / "studies" / "records"
sys.path.insert(0, str(ROOT))  # python studies/X.py as well as python -m studies.X

from sb3_magail.experiments.provenance import stamp  # noqa: E402


def write_record(study: str, args: dict[str, Any], results: Any, path: str | Path | None = None) -> Path:
    """Write ``{"study", "args", "results", "stamp"}`` to ``path`` (default: a new file under :data:`RECORDS`,
    named by the study and the UTC time); an existing file is never replaced."""
    now = datetime.datetime.now(datetime.timezone.utc)
    path = Path(path) if path is not None else RECORDS / f"{study}-{now.strftime('%Y%m%dT%H%M%SZ')}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    record = {
        "study": study,
        "args": args,
        "results": results,
        "stamp": stamp(f"python -m studies.{study} " + " ".join(sys.argv[1:])),
    }
    with open(path, "x") as f:
        json.dump(record, f, indent=1, default=float)
    print(f"record: {path}")
    return path


__all__ = ["RECORDS", "write_record"]
