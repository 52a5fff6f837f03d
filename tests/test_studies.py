"""The one-off studies (``studies/``): each writes a JSON record stamped with where it came from."""

from __future__ import annotations

import json

import pytest

from studies._record import write_record


def test_a_study_record_holds_args_results_and_the_stamp_and_is_never_replaced(tmp_path):
    path = write_record("fork_scoring", {"seeds": [0, 1]}, {"normalized": {"100": [0.5, 0.6]}}, tmp_path / "r.json")
    record = json.loads(path.read_text())
    assert record["study"] == "fork_scoring" and record["args"] == {"seeds": [0, 1]}
    assert record["results"]["normalized"]["100"] == [0.5, 0.6]
    assert set(record["stamp"]) == {"command", "date", "commit", "machine", "versions"}
    assert record["stamp"]["command"].startswith("python -m studies.fork_scoring")
    with pytest.raises(FileExistsError):
        write_record("fork_scoring", {}, {}, path)
