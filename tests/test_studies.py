"""The one-off studies (``studies/``): each writes a JSON record stamped with where it came from."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats

from studies._record import write_record


def oracle_record(**over) -> dict:
    """A ``benchmarks/generator_oracle.py`` record for the table tests: a coop-nav run at 10 demonstrations from its
    own BC start, with ``over`` laid over it."""
    record = {
        "task": "coop-nav",
        "demos": 10,
        "reward": "discriminator",
        "variant": "v",
        "keywords": {},
        "seed": 0,
        "bc_seed": 0,
        "budget": 1000,
        "bc_start": 0.4,
        "final": 0.5,
        "lowest_after_warmup": 0.4,
        "steps_per_second": 100.0,
        "diagnostics": [{"reward_env_corr": 0.1}],
    }
    return {**record, **over}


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


def test_generator_oracle_table_keeps_demonstration_counts_apart_and_pairs_seeds(tmp_path):
    """One row per (reward, variant, demonstrations, budget): the same variant at 10 and 200 demonstrations is two rows,
    each with its paired interval and the discriminator's reward-env correlation over its last 5 updates."""
    import argparse

    from benchmarks import generator_oracle

    def record(demos, seed, start, final, corr):
        return oracle_record(
            demos=demos,
            seed=seed,
            bc_start=start,
            final=final,
            lowest_after_warmup=min(start, final),
            diagnostics=[{"reward_env_corr": 0.0}] * 3 + [{"reward_env_corr": corr, "policy_kl": 0.001}] * 5,
        )

    for i, (demos, seed, start, final, corr) in enumerate(
        [(10, 0, 0.4, 0.5, 0.6), (10, 1, 0.4, 0.52, 0.6), (10, 2, 0.4, 0.51, 0.6), (200, 0, 0.9, 0.8, -0.1)]
    ):
        (tmp_path / f"coop-nav-{demos}-{i}.json").write_text(json.dumps(record(demos, seed, start, final, corr)))
    text = generator_oracle.table(argparse.Namespace(task="coop-nav", out=tmp_path))
    scores = text.split("\n\nDiagnostics")[0]
    rows = [line for line in scores.splitlines() if line.startswith("| v |")]
    assert len(rows) == 2
    ten, two_hundred = (row.split(" | ") for row in rows)
    assert ten[1] == "10" and ten[5] == "3" and ten[8].startswith("+0.110 [") and ten[8].endswith(": above")
    assert ten[11] == "+0.60"
    assert two_hundred[1] == "200" and two_hundred[8] == "-0.100 (1 seed)" and two_hundred[11] == "-0.10"
    # the final score with its own 95% t-interval over seeds (the from-scratch target is a level, not a difference)
    half = stats.t.ppf(0.975, 2) * np.std([0.5, 0.52, 0.51], ddof=1) / np.sqrt(3)
    assert ten[7] == f"0.510 [{0.51 - half:.3f}, {0.51 + half:.3f}]" and two_hundred[7] == "0.800"


def test_generator_oracle_table_keeps_own_and_shared_bc_starts_apart(tmp_path):
    """RL seeds from seed 0's BC start and seeds from their own BC starts are two rows, seed 0's run in both; the
    diagnostics table reports each row's peak reward-env Pearson and how many runs end below their highest score."""
    import argparse

    from benchmarks import generator_oracle

    def record(seed, bc_seed, start, final, peak):
        return oracle_record(
            seed=seed,
            bc_seed=bc_seed,
            warmup_steps=10,
            bc_start=start,
            final=final,
            lowest_after_warmup=min(start, final),
            # seed 0's run ends below its highest evaluation; the others end at theirs
            curve=[{"normalized": x} for x in ([start, final + 0.01, final] if seed == 0 else [start, final])],
            diagnostics=[{"steps": 5, "explained_variance": 0.5, "reward_env_corr": 0.0}]
            + [{"steps": 20, "reward_env_corr": peak, "actor_kl": 0.1, "entropy_loss": -0.2}]
            + [{"steps": 30, "reward_env_corr": 0.1, "explained_variance": 0.9, "entropy_loss": -0.3}] * 5,
        )

    runs = [(0, 0, 0.40, 0.50, 0.6), (1, 0, 0.40, 0.46, 0.6), (2, 0, 0.40, 0.48, 0.6)]
    runs += [(1, 1, 0.30, 0.40, 0.3), (2, 2, 0.50, 0.52, 0.3)]
    for seed, bc_seed, start, final, peak in runs:
        (tmp_path / f"coop-nav-10-s{seed}-bc{bc_seed}.json").write_text(
            json.dumps(record(seed, bc_seed, start, final, peak))
        )
    text = generator_oracle.table(argparse.Namespace(task="coop-nav", out=tmp_path))
    rows = [line.split(" | ") for line in text.splitlines() if line.startswith("| v | 10 | discriminator | 1e+03")]
    assert [(row[4], row[5], row[6]) for row in rows] == [("own", "3", "0.400"), ("seed 0", "3", "0.400")]
    own, shared = rows
    assert own[8].startswith("+0.073 [") and shared[8].startswith("+0.080 [")
    diag = [line.split(" | ") for line in text.splitlines() if line.startswith("| v | 10 | discriminator | ")]
    diag = [row for row in diag if len(row) == 12]
    assert [(row[3], row[5]) for row in diag] == [("own", "+0.40"), ("seed 0", "+0.60")]
    assert diag[1][7:] == ["0.1000", "0.30", "0.50", "0.90", "1/3 |"]
    assert diag[0][-1] == "1/3 |"  # seed 0's run is in both rows


def test_generator_oracle_table_pairs_variants_on_their_common_seeds(tmp_path):
    """The comparisons table pairs two variants' runs by RL seed within one BC start and budget: B - A over the
    common seeds, with the speed ratio; a variant with one common seed, another start, another budget, or BC starts
    of its own (another BC recipe on the same seeds: other scores after BC) is left out."""
    import argparse

    from benchmarks import generator_oracle

    def record(variant, seed, final, speed, bc_seed=0, budget=1000, bc_start=0.4):
        return oracle_record(
            variant=variant,
            seed=seed,
            bc_seed=bc_seed,
            budget=budget,
            bc_start=bc_start,
            final=final,
            steps_per_second=speed,
        )

    runs = [record("a", s, 0.50 + 0.01 * s, 100.0) for s in range(3)]
    runs += [record("e", s, 0.99, 100.0, bc_start=0.95) for s in range(3)]  # augmented BC: starts of its own
    runs += [record("b", s, 0.52 + 0.01 * s + 0.002 * s, 150.0) for s in (0, 1, 2, 3)]  # seed 3: A has none
    runs += [
        record("c", 0, 0.9, 100.0),
        record("d", 1, 0.9, 100.0, budget=2000),
        record("d", 2, 0.9, 100.0, budget=2000),
    ]
    for i, r in enumerate(runs):
        (tmp_path / f"coop-nav-10-{i}.json").write_text(json.dumps(r))
    text = generator_oracle.table(argparse.Namespace(task="coop-nav", out=tmp_path))
    paired = text.split("Paired comparisons")[1]
    rows = [line.split(" | ") for line in paired.splitlines() if line.startswith("| 10 |")]
    assert len(rows) == 1
    (row,) = rows
    assert row[3:6] == ["a (discriminator)", "b (discriminator)", "0, 1, 2"]
    assert row[6].startswith("+0.022 [") and row[6].endswith(": above") and row[8] == "1.50 |"
    ratios = [(0.52 + 0.012 * s) / (0.50 + 0.01 * s) for s in range(3)]  # B's final over A's, per seed
    assert row[7].startswith(f"{np.mean(ratios):.3f} [")


@pytest.mark.parametrize("task", ["coop-nav", "coop-comm"])
def test_zoo_entry_is_the_measured_generator_oracle_variant(task):
    """A cooperative task's zoo entry is the variant docs/generator.md measured, laid over the entry the studies
    started from, at the measured budget: the page's figures are the entry's. The studies ran over the class
    defaults before 2026-12-25 and the entry runs over today's, so the entry sets every key in which they differ."""
    from benchmarks import _oracle_variants as ov
    from sb3_magail.common.config import load_hyperparams
    from sb3_magail.magail.magail import DEFAULTS_BEFORE_2026_12_25

    variant, budget = ov.ENTRIES[task]
    entry = load_hyperparams("magail", task)
    assert entry == {**ov.STUDY_BASE[task], **ov.VARIANTS[variant], "n_timesteps": budget}
    assert set(DEFAULTS_BEFORE_2026_12_25) <= set(entry)


def test_class_defaults_before_2026_12_25_are_what_they_replace():
    """``DEFAULTS_BEFORE_2026_12_25`` holds the earlier values of the six generator keywords whose class defaults
    changed on 2026-12-25, each other than today's default."""
    import inspect

    from sb3_magail import MAGAIL
    from sb3_magail.magail.magail import DEFAULTS_BEFORE_2026_12_25

    today = {k: p.default for k, p in inspect.signature(MAGAIL.__init__).parameters.items()}
    assert DEFAULTS_BEFORE_2026_12_25 == {
        "n_steps": 10,
        "gae_lambda": 1.0,
        "critic_kl_clip": "joint",
        "vf_warmup_updates": 100,
        "critic_updates": 1,
        "gradient_penalty": 0.0,
    }
    assert all(today[k] != v for k, v in DEFAULTS_BEFORE_2026_12_25.items())


def test_the_class_defaults_variants_are_the_class_defaults():
    """The study's ``defaults-64`` and ``defaults-before-64`` rows are MAGAIL on 64 games with nothing but today's
    and the earlier class defaults: every generator keyword of each resolves to them."""
    import inspect

    from benchmarks import _oracle_variants as ov
    from sb3_magail import MAGAIL
    from sb3_magail.magail.magail import DEFAULT_KL_CLIP, DEFAULTS_BEFORE_2026_12_25

    today = {k: p.default for k, p in inspect.signature(MAGAIL.__init__).parameters.items()}
    for variant, expected in (("defaults-64", today), ("defaults-before-64", {**today, **DEFAULTS_BEFORE_2026_12_25})):
        keywords = {**ov.STUDY_BASE["coop-comm"], **ov.VARIANTS[variant]}
        assert keywords.pop("n_envs") == 64 and keywords.pop("backend") == "batched"
        keywords.pop("n_timesteps"), keywords.pop("policy")
        resolved = {**today, **keywords}
        assert resolved == {**expected, "kfac_kwargs": resolved["kfac_kwargs"]}, variant
        assert resolved["kfac_kwargs"] in (None, {"kl_clip": DEFAULT_KL_CLIP})


def test_generator_oracle_table_pairs_two_bc_recipes_of_one_generator_by_seed(tmp_path):
    """Two rows whose keywords differ only in BC keywords (a cheaper BC under the same generator), each seed from its
    own start, are compared seed by seed at the BC start and at the end, with the BC time ratio (a cached start's time
    from the run that trained it); a row that differs in a generator keyword, or whose runs share one start, is
    not."""
    import argparse

    from benchmarks import generator_oracle

    def record(seed, keywords, bc_start, final, bc_seconds, bc_seed=None):
        return oracle_record(
            variant="v",
            keywords=keywords,
            seed=seed,
            bc_seed=seed if bc_seed is None else bc_seed,
            bc_start=bc_start,
            final=final,
            bc_seconds=bc_seconds,
        )

    cheap = {"x": 1, "bc_pretrain_steps": 20000}
    runs = [record(s, {"x": 1}, 0.60 + 0.01 * s, 0.65 + 0.01 * s, 100.0 if s else 0.0) for s in range(3)]
    runs.append({**record(0, {}, 0.60, 0.6, 100.0), "variant": "w"})  # seed 0's start, trained by another variant
    runs += [record(s, cheap, 0.58 + 0.011 * s, 0.66 + 0.012 * s, 20.0) for s in range(3)]
    runs += [record(s, {"x": 2}, 0.5, 0.5, 10.0) for s in range(3)]  # another generator keyword
    runs += [record(s, {"x": 1, "augment": None}, 0.5, 0.5, 10.0, bc_seed=0) for s in range(3)]  # one shared start
    for i, r in enumerate(runs):
        (tmp_path / f"coop-nav-10-{i}.json").write_text(json.dumps(r))
    text = generator_oracle.table(argparse.Namespace(task="coop-nav", out=tmp_path), {"v": {"x": 1}})
    recipes = text.split("BC recipes of one generator")[1]
    rows = [line.split(" | ") for line in recipes.splitlines() if line.startswith("| 10 |")]
    assert len(rows) == 1
    (row,) = rows
    assert row[3:6] == ["v", 'v + {"bc_pretrain_steps": 20000}', "0, 1, 2"]
    assert row[6].startswith("-0.019 [") and row[6].endswith(": below")
    assert row[7].startswith("+0.012 [") and row[8] == "0.20 (3 seeds) |"


def test_generator_oracle_run_records_held_out_reward_recovery_and_the_table_shows_it(tmp_path):
    """A discriminator run ends with the final discriminator scored on fresh rollouts (reward_recovery's result in the
    record); the table's held-out section reports its step and return-to-go Pearsons, and leaves out records
    without one."""
    import argparse

    from benchmarks import generator_oracle

    out = tmp_path / "records"
    kwargs = {"n_envs": 4, "n_steps": 5, "vf_warmup_updates": 0, "critic_updates": 1, "critic_refit_batch_size": None}
    argv = ["run", "--task", "coop-nav", "--demos", "2", "--reward", "discriminator", "--variants", "scratch"]
    argv += ["--budget", "40", "--eval-every", "20", "--episodes", "2", "--recovery-episodes", "3"]
    argv += ["--kwargs", json.dumps(kwargs), "--out", str(out), "--cache", str(tmp_path / "cache")]
    assert generator_oracle.main(argv) == 0
    (path,) = out.glob("coop-nav-2-discriminator-scratch-*.json")
    record = json.loads(path.read_text())
    recovery = record["recovery"]
    assert recovery["episodes"] == 3 and recovery["seed"] == 20_000
    for source in ("policy", "expert"):
        for level in ("step", "episode", "return_to_go"):
            pearson = recovery[source][level]["pearson"]
            assert pearson is None or -1.0 <= pearson <= 1.0
    # a second record of another variant without recovery: no row of its own in the held-out table
    other = {**record, "variant": "w"}
    del other["recovery"]
    (out / "coop-nav-2-other.json").write_text(json.dumps(other))
    text = generator_oracle.table(argparse.Namespace(task="coop-nav", out=out))
    held_out = text.split("Held-out reward recovery")[1].split("\n\n")[1]
    rows = [line.split(" | ") for line in held_out.splitlines() if line.startswith("| ")][2:]
    assert [row[0] for row in rows] == ["| scratch"]
    step = recovery["policy"]["step"]["pearson"]
    expected = f"{step:+.2f} [{step:+.2f}, {step:+.2f}]" if step is not None else "n/a"
    assert rows[0][3] == "40" and rows[0][6] == "3" and rows[0][7] == expected


def test_generator_oracle_table_labels_a_variants_rows_by_the_keywords_laid_over_it(tmp_path):
    """Two runs of one variant, one with ``--kwargs`` over it, are two rows that read apart: the second is labelled
    with the keywords in which its record differs from the variant."""
    import argparse

    from benchmarks import _oracle_table

    (tmp_path / "coop-nav-a.json").write_text(json.dumps(oracle_record(keywords={"gradient_penalty": 1.0})))
    both = {"gradient_penalty": 1.0, "learning_rate": 1.0}
    (tmp_path / "coop-nav-b.json").write_text(json.dumps(oracle_record(keywords=both)))
    args = argparse.Namespace(task="coop-nav", out=tmp_path)
    text = _oracle_table.table(args, {"v": {"gradient_penalty": 1.0}})
    scores = text.split("\n\nDiagnostics")[0]
    rows = [line for line in scores.splitlines() if line.startswith("| v ")]
    labels = sorted(line.split(" | ")[0] for line in rows)
    assert labels == ["| v", '| v + {"learning_rate": 1.0}']
    # without the variants' own keywords every row is labelled by its variant alone
    plain = _oracle_table.table(args).split("\n\nDiagnostics")[0]
    assert sorted(line.split(" | ")[0] for line in plain.splitlines() if line.startswith("| v ")) == ["| v", "| v"]


def test_generator_oracle_runs_on_the_mack_experts_demonstrations_apart_from_the_analytic_ones(tmp_path):
    """``--expert mack`` trains on the MACK expert's bundled episodes: its record, its cached BC start and its table
    row are its own (labelled "(MACK demos)"), never pooled with the analytic expert's run of the same variant."""
    import argparse

    import torch as th

    from benchmarks import generator_oracle

    out, cache = tmp_path / "records", tmp_path / "cache"
    kwargs = {"n_envs": 4, "n_steps": 5, "vf_warmup_updates": 0, "bc_pretrain_steps": 5}
    argv = ["run", "--task", "coop-comm", "--demos", "2", "--reward", "discriminator", "--variants", "zoo"]
    argv += ["--budget", "40", "--eval-every", "40", "--episodes", "2", "--recovery-episodes", "2"]
    argv += ["--kwargs", json.dumps(kwargs), "--out", str(out), "--cache", str(cache)]
    assert generator_oracle.main(argv) == 0
    assert generator_oracle.main([*argv, "--expert", "mack"]) == 0
    records = {p.name: json.loads(p.read_text()) for p in out.glob("*.json")}
    assert sorted(r["expert_protocol"] for r in records.values()) == ["analytic", "mack"]
    (mack_name,) = [name for name, r in records.items() if r["expert_protocol"] == "mack"]
    assert mack_name.startswith("coop-comm-2-mack-discriminator-zoo-")
    starts = sorted(p.name.split("-s0-")[0] for p in cache.glob("bc-*.pt"))
    assert starts == ["bc-coop-comm-2", "bc-coop-comm-2-mack"]
    # the two BC starts learned from different episodes, so they differ
    analytic_bc, mack_bc = (th.load(p, weights_only=True) for p in sorted(cache.glob("bc-*.pt")))
    assert any(not th.equal(analytic_bc[k], mack_bc[k]) for k in analytic_bc)
    text = generator_oracle.table(argparse.Namespace(task="coop-comm", out=out))
    scores = text.split("\n\nDiagnostics")[0]
    labels = sorted(line.split(" | ")[0] for line in scores.splitlines() if line.startswith("| zoo"))
    assert labels == ["| zoo", "| zoo (MACK demos)"]
    # a record measured on a MACK set since rebundled (another digest): no new MACK run joins that folder's rows
    stale = {**records[mack_name], "demonstrations_sha256": "0" * 16}
    (out / mack_name).write_text(json.dumps(stale))
    with pytest.raises(SystemExit, match=r"measured on other demonstrations \(data/bundled/coop-comm-mack.npz: 0{16}"):
        generator_oracle.main([*argv, "--expert", "mack", "--seeds", "1"])
    assert generator_oracle.main([*argv, "--seeds", "1", "--bc-only"]) == 0  # the analytic set's records are current


def test_generator_oracle_subsampled_demonstrations_train_their_own_bc_start_and_row(tmp_path):
    """``--kwargs '{"demo_subsample": K}'`` trains on every K-th demonstrated transition: BC and the discriminator see
    fewer samples, the BC start is cached apart from the full episodes', and the table labels the row by the
    switch."""
    import argparse

    import torch as th

    from benchmarks import generator_oracle

    out, cache = tmp_path / "records", tmp_path / "cache"
    kwargs = {"n_envs": 4, "n_steps": 5, "vf_warmup_updates": 0, "bc_pretrain_steps": 5}
    argv = ["run", "--task", "coop-comm", "--demos", "2", "--reward", "discriminator", "--variants", "zoo"]
    argv += ["--budget", "20", "--eval-every", "20", "--episodes", "2", "--recovery-episodes", "0"]
    argv += ["--out", str(out), "--cache", str(cache)]
    assert generator_oracle.main([*argv, "--kwargs", json.dumps(kwargs)]) == 0
    sub = generator_oracle.main([*argv, "--kwargs", json.dumps({**kwargs, "demo_subsample": 5})])
    assert sub == 0
    starts = sorted(cache.glob("bc-*.pt"))
    assert len(starts) == 2
    a, b = (th.load(p, weights_only=True) for p in starts)
    assert any(not th.equal(a[k], b[k]) for k in a)
    records = [json.loads(p.read_text()) for p in sorted(out.glob("*.json"))]
    assert sorted(r["keywords"].get("demo_subsample", 1) for r in records) == [1, 5]
    with pytest.raises(TypeError, match="positive integer"):  # not truncated to every 2nd
        generator_oracle.main([*argv, "--kwargs", json.dumps({**kwargs, "demo_subsample": 2.5})])
    text = generator_oracle.table(argparse.Namespace(task="coop-comm", out=out), {"zoo": {}})
    scores = text.split("\n\nDiagnostics")[0]
    labels = sorted(line.split(" | ")[0] for line in scores.splitlines() if line.startswith("| zoo"))
    assert len(labels) == 2 and any('"demo_subsample": 5' in label for label in labels)


def test_generator_speed_splices_its_table_into_the_named_section_and_stamps_the_measurement_only(tmp_path):
    """``--doc PAGE --section NAME`` replaces that marked section of the page with the table (another section stays
    as it was), and the stamp's command is the measurement's, without where its table went."""
    from benchmarks import generator_speed

    page = tmp_path / "page.md"
    page.write_text(
        "<!-- generator-speed: begin -->\nold\n<!-- generator-speed: end -->\n"
        "<!-- speed-comm: begin -->\nold\n<!-- speed-comm: end -->\n"
    )
    kwargs = {"n_envs": 2, "n_steps": 5, "vf_warmup_updates": 0, "bc_pretrain_steps": 0}
    argv = ["--tasks", "coop-comm", "--repeats", "1", "--steps", "1", "--skip", "0"]
    argv += ["--magail-kwargs", json.dumps(kwargs), "--doc", str(page), "--section", "speed-comm"]
    assert generator_speed.main(argv) == 0
    text = page.read_text()
    kept, spliced = text.split("<!-- speed-comm: begin -->")
    assert "old" in kept and "old" not in spliced
    (row,) = [line for line in spliced.splitlines() if line.startswith("| coop-comm |")]
    assert row.split(" | ")[3] == "10"  # MAGAIL's batch in joint steps: 2 games x 5 steps
    assert "--section" not in spliced and "--doc" not in spliced and "--skip 0" in spliced


def test_expert_candidates_measures_a_checkpoint_beside_the_bundled_expert(tmp_path):
    """``benchmarks/expert_candidates.py`` scores a trained MACK next to the bundled MACK expert, the analytic one and
    random on the same games, normalizes against the analytic expert and, on coop-comm, measures both speakers'
    information about the goal; a TASK=MODEL it cannot use is refused with what was wrong."""
    import argparse

    from benchmarks import expert_candidates
    from sb3_magail import MACK
    from sb3_magail.envs import make_vec_env
    from sb3_magail.evaluation import normalized_score

    model = MACK("MlpPolicy", make_vec_env("coop-comm", n_envs=2, backend="batched"), n_steps=5, seed=0)
    model.learn(20)
    model.save(tmp_path / "comm.zip")
    doc = tmp_path / "experts.md"
    (tmp_path / "h.yml").write_text("coop-comm: {n_envs: 2}\n")
    spec = f"coop-comm={tmp_path / 'comm.zip'}@{tmp_path / 'h.yml'}"
    expert_candidates.main(["--model", spec, "--episodes", "4", "--doc", str(doc)])
    assert (
        f"- `sb3-magail train-expert coop-comm --hyperparams {(tmp_path / 'h.yml').as_posix()} --timesteps 20 "
        f"--seed 0 --out {(tmp_path / 'comm.zip').as_posix()}`" in doc.read_text()
    )
    row = next(line for line in doc.read_text().splitlines() if line.startswith("| coop-comm |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    team, norm, bundled, bundled_norm, analytic, rnd = (float(cells[i]) for i in (3, 4, 6, 7, 8, 9))
    assert abs(norm - normalized_score(team, rnd, analytic)) < 2e-3
    assert abs(bundled_norm - normalized_score(bundled, rnd, analytic)) < 2e-3 and analytic > rnd
    # the bundled speaker (since 2026-12-25) names the goal: the 0.9 nats, at most ln 3
    assert 0.0 <= float(cells[10]) <= np.log(3) + 1e-6 and 0.9 < float(cells[11]) <= np.log(3) + 1e-6
    from sb3_magail.errors import UsageError

    with pytest.raises(UsageError, match="trained on task 'coop-comm', not 'coop-nav'"):
        expert_candidates.measure("coop-nav", tmp_path / "comm.zip", 2)
    for bad, said in (
        ("coop-nav", "TASK=MODEL"),
        (f"keep-away={doc}", "TASK=MODEL"),
        ("coop-nav=nope.zip", "no model"),
        (f"coop-nav={doc}@none.yml", "no hyperparameter file"),
    ):
        with pytest.raises(argparse.ArgumentTypeError, match=said):
            expert_candidates.candidate(bad)


def test_bc_profile_finds_the_parts_of_a_bc_step():
    """``benchmarks/bc_profile.py`` attributes a BC step's time to its parts: each share is found (above zero) and
    none exceeds the whole."""
    from benchmarks import bc_profile

    per_step, shares = bc_profile.profile("coop-nav", 2, None, 5)
    assert per_step > 0 and set(shares) == {label for label, _ in bc_profile.PARTS}
    assert all(0.0 < share <= 1.0 for share in shares.values()), shares


def test_generator_oracle_comparisons_put_the_oracle_first_so_the_ratio_is_magails_share(tmp_path):
    """Where one of two paired rows is the env-reward oracle, it is A whatever the rows' order, so "B / A, final" is
    MAGAIL's share of the oracle's score (the adversarial issue's 0.8x), the mean of the per-seed ratios."""
    import argparse

    from benchmarks import generator_oracle

    finals = {"env": [0.80, 0.90, 0.85], "discriminator": [0.50, 0.60, 0.70]}
    for reward, values in finals.items():
        for seed, final in enumerate(values):
            record = oracle_record(variant="z" if reward == "env" else "a", reward=reward, seed=seed, final=final)
            (tmp_path / f"coop-nav-10-{reward}-{seed}.json").write_text(json.dumps(record))
    text = generator_oracle.table(argparse.Namespace(task="coop-nav", out=tmp_path))
    (row,) = [
        line.split(" | ") for line in text.split("Paired comparisons")[1].splitlines() if line.startswith("| 10 |")
    ]
    assert row[3:5] == ["z (env)", "a (discriminator)"]
    share = np.mean(np.divide(finals["discriminator"], finals["env"]))
    assert row[6].startswith("-0.250 [") and row[7].startswith(f"{share:.3f} [")


def test_generator_oracle_bc_cache_is_keyed_on_the_demonstrations_content(tmp_path, monkeypatch):
    """A cached BC start is reused only for the same demonstration file: a rebundled set (a new expert under the
    same name) gets a start of its own instead of the old set's."""
    from benchmarks import generator_oracle

    cache = tmp_path / "cache"
    kwargs = {"n_envs": 2, "n_steps": 5, "vf_warmup_updates": 0, "bc_pretrain_steps": 3}
    argv = ["run", "--task", "coop-comm", "--demos", "2", "--variants", "zoo", "--bc-only"]
    argv += ["--episodes", "2", "--out", str(tmp_path / "r"), "--cache", str(cache), "--kwargs", json.dumps(kwargs)]
    assert generator_oracle.main(argv) == 0 and generator_oracle.main(argv) == 0
    assert len(list(cache.glob("bc-*.pt"))) == 1  # the same set: the start is reused
    digest = generator_oracle.file_digest
    monkeypatch.setattr(generator_oracle, "file_digest", lambda path: "another" + digest(path))
    assert generator_oracle.main(argv) == 0
    assert len(list(cache.glob("bc-*.pt"))) == 2


def test_earlier_defaults_flag_lays_the_earlier_defaults_under_the_callers_keywords():
    """``--earlier-defaults`` of the benchmarks whose pages used the earlier class defaults: those values, with the
    caller's ``--magail-kwargs`` winning; without the flag the keywords pass unchanged."""
    import argparse

    from benchmarks._common import add_earlier_defaults, magail_keywords
    from sb3_magail.magail.magail import DEFAULTS_BEFORE_2026_12_25

    parser = argparse.ArgumentParser()
    add_earlier_defaults(parser)
    passed = {"n_steps": 25, "ent_coef": 0.01}
    assert magail_keywords(parser.parse_args([]), passed) == passed
    assert magail_keywords(parser.parse_args(["--earlier-defaults"]), passed) == {
        **DEFAULTS_BEFORE_2026_12_25,
        "n_steps": 25,
        "ent_coef": 0.01,
    }
