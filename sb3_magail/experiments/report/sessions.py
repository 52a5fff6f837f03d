"""The commands behind a results directory's records: which sessions wrote which cells, and when."""

from __future__ import annotations

import bisect
import datetime
from collections.abc import Sequence
from typing import Any


def stamp_minute(stamp: Any) -> str | None:
    """``YYYY-MM-DD HH:MM`` of a logged UTC time stamp (runs log minutes, cells seconds), or ``None``."""
    try:
        return datetime.datetime.strptime(str(stamp)[:16], "%Y-%m-%d %H:%M").strftime("%Y-%m-%d %H:%M")
    except ValueError:
        return None


def unique_runs(lines: Sequence[dict]) -> list[dict]:
    """One entry per run of ``sessions.jsonl`` (a run logs a line when it starts and one when it ends; the last wins,
    in the order the runs started). Runs are told apart by their id, or by start minute and command when they have
    none, so two runs started in the same minute stay two."""
    runs: dict[Any, dict] = {}
    for line in lines:
        runs[line.get("run") or (line.get("started"), line.get("command"))] = line
    return list(runs.values())


def cells_by_command(sessions: Sequence[dict], records: Sequence[dict]) -> tuple[list[dict[str, Any]], int]:
    """Which logged command finished each finished cell: the run whose id the cell's record keeps (``"run"``), or for
    records without one (written before runs had ids) the latest run that started at or before the cell did.
    Returns one entry per distinct command (``command``, ``cells``, ``first`` and ``last`` day of its cells), in
    the order of their first cell, and the number of finished cells no logged run precedes."""
    runs = sorted((m, s.get("command", "?")) for s in sessions if (m := stamp_minute(s.get("started"))))
    starts = [m for m, _ in runs]
    by_id = {s["run"]: s.get("command", "?") for s in sessions if s.get("run")}
    groups: dict[str, dict[str, Any]] = {}
    orphans = 0
    for record in records:
        if record.get("status") != "done":
            continue
        minute = stamp_minute(record.get("started"))
        at = bisect.bisect_right(starts, minute) - 1 if minute else -1
        command = by_id.get(record.get("run")) or (runs[at][1] if at >= 0 else None)
        if command is None or minute is None:
            orphans += 1
            continue
        group = groups.setdefault(command, {"command": command, "cells": 0, "first": minute, "last": minute})
        group["cells"] += 1
        group["first"], group["last"] = min(group["first"], minute), max(group["last"], minute)
    return sorted(groups.values(), key=lambda g: g["first"]), orphans


def cell_count(n: int) -> str:
    """``1 cell``, ``2 cells``."""
    return f"{n} cell" if n == 1 else f"{n} cells"


def day_span(stamps: Sequence[str]) -> str:
    """``2026-12-15`` or ``2026-12-15 to 2026-12-21``: the first and last day of logged UTC time stamps."""
    days = sorted(str(stamp)[:10] for stamp in stamps)
    return days[0] if days[0] == days[-1] else f"{days[0]} to {days[-1]}"


def command_lines(sessions: Sequence[dict], records: Sequence[dict]) -> list[str]:
    """The page's lines on the commands behind its records: every command that finished cells here, with how many
    and on which days, and the last run logged."""
    groups, orphans = cells_by_command(sessions, records)

    lines = []
    if groups:
        lines.append(
            "- cells finished by each command (a cell counts for the run whose id its record keeps; a record "
            "without one, for the latest run logged before it started), earliest first:"
        )
        lines += [
            f"  - `{g['command']}`: {cell_count(g['cells'])}, {day_span([g['first'], g['last']])}" for g in groups
        ]
        if orphans:
            lines.append(f"  - no logged run before them: {cell_count(orphans)}")
    if sessions:
        last = sessions[-1]
        lines.append(
            f"- last run logged: `{last.get('command', '?')}` ({last.get('started', '?')}, "
            f"{last.get('cells', '?')} cells, {last.get('status', '?')})"
        )
    return lines
