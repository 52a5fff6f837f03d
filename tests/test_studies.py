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


def test_generator_snr_directions_leave_the_model_as_it_was():
    """The SNR study's per-rollout directions: one per estimator plus MAGAIL's K-FAC step, which it takes and undoes,
    so every rollout is measured at the same parameters."""
    import argparse

    import torch as th

    from studies import generator_snr

    args = argparse.Namespace(task="coop-comm", demos=10, variant="scratch", seed=0, bc_seed=0, cache=None, rollouts=2)
    model = generator_snr.build(args)
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    first = generator_snr.directions(model)
    second = generator_snr.directions(model)
    after = model.policy.state_dict()
    assert all(th.equal(before[k], after[k]) for k in before)
    names = [name for name, _, _ in generator_snr.ESTIMATORS]
    assert set(first) == {*names, "K-FAC step (lambda 1)"}
    size = sum(p.numel() for p in generator_snr.actor_parameters(model))
    assert all(v.shape == (size,) for v in first.values())
    # independent rollouts give different estimates of the same gradient; the K-FAC step moves the actor
    assert not th.allclose(first["own, lambda 1"], second["own, lambda 1"])
    assert first["K-FAC step (lambda 1)"].abs().sum() > 0
    assert generator_snr.cosine(first["own, lambda 1"], first["own, lambda 1"]) == pytest.approx(1.0, abs=1e-5)
