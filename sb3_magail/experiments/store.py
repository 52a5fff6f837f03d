"""The results directory: one JSON per cell, written atomically, and the models cross-play needs.

Layout of ``DIR``::

    cells/<kind>/<task>/<expert>/[<n>-demos/<method>/]seed-<s>.json    one record per cell
    models/<cell key>.zip                                              trained models of competitive tasks
                                                                       (for cross-play; git-ignored)
    models/<cell key>.bc-actors.npz                                    a MAGAIL cell's actors right after BC,
                                                                       for the cells that share its BC
                                                                       (``Cell.bc_from``; git-ignored)
    sessions.jsonl                                                     a line when a run of the command starts
                                                                       and one when it ends, with its ``run`` id
                                                                       (which the records it wrote keep)
    report.md, figure2.png                                             regenerated after every run

A record is written once, complete (a temporary file renamed over the target), so a killed cell leaves no
record and is rerun. A model is written before its record, so a finished record implies its model.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

from sb3_magail.errors import UsageError
from sb3_magail.experiments.grid import Cell

#: the BC-actors artifact of a MAGAIL cell (``Cell.bc_from``)
BC_ACTORS = "bc-actors.npz"
#: the files a cell may store next to its record
ARTIFACTS = ("model.zip", BC_ACTORS)


def bc_input_key(key: str) -> str:
    """The key under which a cell's inputs hold the BC actors of cell ``key``."""
    return f"{key}#{BC_ACTORS}"


class ConfigMismatchError(UsageError):
    """A finished cell of the results directory was recorded with another configuration."""


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


class ResultsDir:
    """A results directory (module docstring).

    :param root: the directory (created when missing)
    """

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        if self.root.exists() and not self.root.is_dir():
            raise UsageError(f"--out {self.root} exists and is not a directory; expected a results folder")

    # -- paths --------------------------------------------------------------------------------------
    def record_path(self, key: str) -> Path:
        return self.root / "cells" / f"{key}.json"

    def model_path(self, key: str) -> Path:
        return self.root / "models" / f"{key}.zip"

    def artifact_path(self, key: str, name: str) -> Path:
        if name not in ARTIFACTS:
            raise ValueError(f"unknown artifact {name!r}; expected one of {ARTIFACTS}")
        return self.model_path(key) if name == "model.zip" else self.root / "models" / f"{key}.{name}"

    # -- reading --------------------------------------------------------------------------------------
    def record(self, key: str) -> dict[str, Any] | None:
        path = self.record_path(key)
        if not path.exists():
            return None
        try:
            return json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path} is not valid JSON ({exc}); delete it to rerun that cell") from None

    def status(self, key: str) -> str | None:
        """``"done"``, ``"failed"`` or ``None`` (not run, or killed before it finished)."""
        record = self.record(key)
        return None if record is None else record.get("status")

    def finished(self, cell: Cell) -> bool:
        """Whether ``cell`` finished here with its current configuration (a record of another one does not count)."""
        record = self.record(cell.key)
        return record is not None and record.get("status") == "done" and record.get("config_hash") == cell.config_hash()

    def records(self) -> Iterator[dict[str, Any]]:
        """Every cell record, in path order."""
        cells = self.root / "cells"
        if not cells.exists():
            return
        for path in sorted(cells.rglob("*.json")):
            record = json.loads(path.read_text())
            record.setdefault("key", str(path.relative_to(cells).with_suffix("")))
            yield record

    def inputs(self, cell: Cell) -> dict[str, bytes]:
        """The saved models of a cell's dependencies, by key (missing ones are left out), and the BC actors of its
        ``bc_from`` when that cell finished with the configuration ``bc_from_hash`` names."""
        out = {}
        for key in cell.deps:
            path = self.model_path(key)
            if path.exists():
                out[key] = path.read_bytes()
        if cell.bc_from is not None:
            path = self.artifact_path(cell.bc_from, BC_ACTORS)
            donor = self.record(cell.bc_from) if path.exists() else None
            if (
                donor is not None
                and donor.get("status") == "done"
                and cell.bc_from_hash in (None, donor.get("config_hash"))
            ):
                out[bc_input_key(cell.bc_from)] = path.read_bytes()
        return out

    def check(self, cells: Iterable[Cell]) -> None:
        """Refuse a grid whose finished cells were recorded with another configuration.

        :raises ConfigMismatchError: listing the cells and the keys that differ
        """
        problems = []
        for cell in cells:
            record = self.record(cell.key)
            if record is None or record.get("status") != "done":
                continue  # failed and missing cells are rerun with the current configuration
            if record.get("config_hash") != cell.config_hash():
                recorded, now = record.get("config", {}), cell.full_config()
                keys = sorted(k for k in set(recorded) | set(now) if recorded.get(k) != now.get(k))
                detail = ", ".join(f"{k}: {recorded.get(k)!r} -> {now.get(k)!r}" for k in keys)
                problems.append(f"{cell.key} ({detail})")
        if problems:
            shown = "; ".join(problems[:5]) + (f"; and {len(problems) - 5} more" if len(problems) > 5 else "")
            raise ConfigMismatchError(
                f"{self.root} holds {len(problems)} finished cell(s) recorded with another configuration: {shown}. "
                "Use another --out directory (results of different configurations are not mixed), or delete those "
                "cells to recompute them."
            )

    # -- writing --------------------------------------------------------------------------------------
    def write(self, record: Mapping[str, Any], artifacts: Mapping[str, bytes] | None = None) -> None:
        """Store a cell's record (and its model first, if any)."""
        key = record["key"]
        for name, data in (artifacts or {}).items():
            atomic_write(self.artifact_path(key, name), data)
            ignore = self.root / "models" / ".gitignore"
            if not ignore.exists():  # models (~1 MB each) stay out of version control; the records go in
                ignore.write_text("*\n")
        atomic_write(self.record_path(key), (json.dumps(record, indent=1, sort_keys=False) + "\n").encode())

    def log_session(self, entry: Mapping[str, Any]) -> None:
        """Append one line to ``sessions.jsonl``."""
        self.root.mkdir(parents=True, exist_ok=True)
        with open(self.root / "sessions.jsonl", "a") as f:
            f.write(json.dumps(entry, sort_keys=False) + "\n")

    def sessions(self) -> list[dict[str, Any]]:
        path = self.root / "sessions.jsonl"
        if not path.exists():
            return []
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
