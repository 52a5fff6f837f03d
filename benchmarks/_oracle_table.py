"""The tables of ``benchmarks/generator_oracle.py``'s records: scores with paired per-seed intervals, then the
runs' diagnostics. Reads JSON records only (no torch), so that ``table`` runs anywhere the records are."""

from __future__ import annotations

import json
from typing import NamedTuple

import numpy as np

from sb3_magail.common.stats import mean_interval, paired_difference, verdict

#: MAGAIL keywords that decide the BC start (the BC cache's key in generator_oracle.py; two rows that differ only in
#: these are two BC recipes of one generator)
BC_KEYS = ("bc_pretrain_steps", "bc_batch_size", "bc_learning_rate", "bc_lr_decay", "augment", "policy_kwargs")
#: the study switch that thins the demonstrations (every K-th transition): it too decides the BC start, though it is
#: no MAGAIL keyword (generator_oracle.py adds it to the BC cache's key only when it is not 1)
SUBSAMPLE_KEY = "demo_subsample"


def _series(record: dict, key: str, after_warmup: bool | None = None) -> list[float]:
    """``key`` over ``record``'s logged updates: all of them, only those after the critic-only warm-up (``True``), or
    only those within it (``False``)."""
    warmup = record.get("warmup_steps", 0)
    return [
        d[key]
        for d in record["diagnostics"]
        if key in d and (after_warmup is None or (d.get("steps", 0) > warmup) == after_warmup)
    ]


def start_of(record: dict) -> int:
    """The seed whose BC start ``record``'s run began from."""
    return record.get("bc_seed", record["seed"])


class RowKey(NamedTuple):
    """What the runs of one table row share, besides their BC start."""

    demos: int
    reward: str
    variant: str
    keywords: str  # the record's keywords as sorted JSON
    budget: int
    expert: str  # whose demonstrations: "analytic" or "mack"


def group_records(records: list[dict]) -> list[tuple[str, RowKey, list[dict]]]:
    """The table's rows: ``(BC start of, RowKey, records)``.

    Runs that began from their own seed's BC start form one row ("own"); runs that began from seed ``b``'s cached
    start form another ("seed b"), with seed ``b``'s own run in it, so that a study of RL seeds from one start and a
    study of seeds with their own starts never pool into one interval.
    """
    own: dict[tuple, list[dict]] = {}
    shared: dict[tuple, list[dict]] = {}
    for r in records:
        key = RowKey(
            r["demos"],
            r["reward"],
            r["variant"],
            json.dumps(r["keywords"], sort_keys=True),
            r["budget"],
            r.get("expert_protocol", "analytic"),
        )
        if start_of(r) == r["seed"]:
            own.setdefault(key, []).append(r)
        else:
            shared.setdefault((key, start_of(r)), []).append(r)
    rows: list[tuple[str, RowKey, list[dict]]] = []
    in_shared: set[int] = set()
    for (key, b), rs in shared.items():
        base = [r for r in own.get(key, []) if r["seed"] == b]
        in_shared.update(id(r) for r in base)
        rows.append((f"seed {b}", key, base + rs))
    for key, rs in own.items():
        if len(rs) > 1:
            rows.append(("own", key, rs))
        elif id(rs[0]) not in in_shared:
            rows.append((f"seed {rs[0]['seed']}", key, rs))
    rows = [(label, key, sorted(rs, key=lambda r: r["seed"])) for label, key, rs in rows]
    return sorted(
        rows, key=lambda row: (row[1].reward, row[1].variant, row[1].demos, row[1].budget, row[0] != "own", row[0])
    )


def comparisons(rows: list[tuple[str, RowKey, list[dict]]]) -> list[str]:
    """Paired comparisons of the rows that share demonstrations, BC start and budget and at least 2 RL seeds: B's
    final score minus A's on each common seed (the same BC start and the same RL seed, so the same first rollout),
    and the median over those seeds of B's joint steps/s over A's (the runs ran at the machine's load of the time).
    A seed pairs only where both runs began from the same BC start, which their identical evaluations of it show
    (a variant with other BC keywords, such as augmentation, trains other starts and is never paired)."""
    lines = []
    for i, first in enumerate(rows):
        for second in rows[i + 1 :]:
            (label, key_a, _), (label_b, key_b, _) = first, second
            if (label_b, key_b.demos, key_b.budget, key_b.expert) != (label, key_a.demos, key_a.budget, key_a.expert):
                continue
            # the oracle is A where one of the two is: B / A is then MAGAIL's share of what the game's reward gives
            oracle_second = key_b.reward == "env" and key_a.reward != "env"
            (_, key_a, rs_a), (_, key_b, rs_b) = (second, first) if oracle_second else (first, second)
            by_seed = {r["seed"]: r for r in rs_b}
            pairs = [
                (a, by_seed[a["seed"]])
                for a in rs_a
                if a["seed"] in by_seed and by_seed[a["seed"]]["bc_start"] == a["bc_start"]
            ]
            if len(pairs) < 2:
                continue
            diff = paired_difference([b["final"] for _, b in pairs], [a["final"] for a, _ in pairs])
            ratio = (
                mean_interval([b["final"] / a["final"] for a, b in pairs])
                if all(a["final"] > 0 for a, _ in pairs)
                else None
            )
            speed = np.median([b["steps_per_second"] / a["steps_per_second"] for a, b in pairs])
            lines.append(
                f"| {key_a.demos} | {label} | {key_a.budget:.2g} | {rs_a[0]['label']} ({key_a.reward}) | "
                f"{rs_b[0]['label']} ({key_b.reward}) | "
                f"{', '.join(str(a['seed']) for a, _ in pairs)} | {diff}: {verdict(diff)} | "
                f"{'-' if ratio is None else _ratio(ratio)} | {speed:.2f} |"
            )
    if not lines:
        return []
    return [
        "Paired comparisons of rows with the same demonstrations, BC start and budget, on their common RL seeds: B's "
        "final score minus A's, B's final score over A's (the mean of the per-seed ratios; where every A is above 0), "
        "A being the env-reward oracle where one of the two is, "
        "and B's joint steps/s over A's (median over the seeds)",
        "",
        "| demos | BC start of | budget | A (reward) | B (reward) | seeds | B - A, final (95%) "
        "| B / A, final (95%) | B / A, joint steps/s |",
        "| ---: | --- | ---: | --- | --- | --- | --- | --- | ---: |",
        *lines,
    ]


def _ratio(interval) -> str:
    if not np.isfinite(interval.half_width):
        return f"{interval.mean:.3f} (no interval)"
    return f"{interval.mean:.3f} [{interval.low:.3f}, {interval.high:.3f}]"


def _bc_key(record: dict) -> tuple:
    """What decides a record's BC start: its demonstrations, their expert, the start's seed and its BC keywords."""
    bc = {k: v for k, v in record["keywords"].items() if k in (*BC_KEYS, SUBSAMPLE_KEY)}
    return record["demos"], record.get("expert_protocol", "analytic"), start_of(record), json.dumps(bc, sort_keys=True)


def bc_recipes(rows: list[tuple[str, RowKey, list[dict]]], records: list[dict] | None = None) -> list[str]:
    """Paired comparisons of two BC recipes of one generator: rows with the same demonstrations, budget, reward and
    expert, each seed from its own BC start, whose keywords differ only in BC keywords (:data:`BC_KEYS`). On each
    common seed (the same demonstrations, the same RL seed, other BC starts): B's BC start minus A's, B's final score
    minus A's, and the median of B's BC seconds over A's. A run from a cached start records no BC time; its start's
    time is taken from the run of ``records`` (any variant) that trained that start."""
    trained = {_bc_key(r): r["bc_seconds"] for r in records or [] if r.get("bc_seconds")}

    def bc_seconds(record: dict) -> float | None:
        return record.get("bc_seconds") or trained.get(_bc_key(record))

    lines = []
    own = [(key, rs) for label, key, rs in rows if label == "own"]
    for i, (key_a, rs_a) in enumerate(own):
        for key_b, rs_b in own[i + 1 :]:
            if key_a._replace(keywords="") != key_b._replace(keywords=""):
                continue
            kw_a, kw_b = rs_a[0]["keywords"], rs_b[0]["keywords"]
            differ = {k for k in kw_a.keys() | kw_b.keys() if kw_a.get(k) != kw_b.get(k)}
            if not differ or not differ <= set(BC_KEYS):
                continue
            by_seed = {r["seed"]: r for r in rs_b}
            pairs = [(a, by_seed[a["seed"]]) for a in rs_a if a["seed"] in by_seed]
            if len(pairs) < 2:
                continue
            start = paired_difference([b["bc_start"] for _, b in pairs], [a["bc_start"] for a, _ in pairs])
            final = paired_difference([b["final"] for _, b in pairs], [a["final"] for a, _ in pairs])
            timed = [bc_seconds(b) / bc_seconds(a) for a, b in pairs if bc_seconds(a) and bc_seconds(b)]
            lines.append(
                f"| {key_a.demos} | {key_a.budget:.2g} | {key_a.reward} | {rs_a[0]['label']} | {rs_b[0]['label']} | "
                f"{', '.join(str(a['seed']) for a, _ in pairs)} | {start}: {verdict(start)} | "
                f"{final}: {verdict(final)} | {f'{np.median(timed):.2f} ({len(timed)} seeds)' if timed else 'n/a'} |"
            )
    if not lines:
        return []
    return [
        "BC recipes of one generator, paired by seed (each seed's own BC start under each recipe): B minus A at the "
        "BC start and at the end, and B's BC seconds over A's",
        "",
        "| demos | budget | reward | A | B | seeds | B - A, BC start (95%) | B - A, final (95%) | B / A, BC seconds |",
        "| ---: | ---: | --- | --- | --- | --- | --- | --- | ---: |",
        *lines,
    ]


def labelled(records: list[dict], variants: dict[str, dict] | None) -> list[dict]:
    """``records`` with each one's row label: its variant, the ``--kwargs`` laid over it (the record's keywords
    that differ from the variant's), so that two rows of one variant with other keywords read apart, and "(MACK
    demos)" for a run on the MACK expert's demonstrations."""
    out = []
    for r in records:
        base = (variants or {}).get(r["variant"])
        extra = {} if base is None else {k: v for k, v in r["keywords"].items() if k not in base or base[k] != v}
        label = r["variant"] + (f" + {json.dumps(extra, sort_keys=True)}" if extra else "")
        out.append({**r, "label": label + (" (MACK demos)" if r.get("expert_protocol") == "mack" else "")})
    return out


def _with_interval(values: list[float]) -> str:
    """The mean score and, from 2 seeds on, its 95% t-interval (``0.875 [0.867, 0.883]``)."""
    interval = mean_interval(values)
    if not np.isfinite(interval.low):
        return f"{interval.mean:.3f}"
    return f"{interval.mean:.3f} [{interval.low:.3f}, {interval.high:.3f}]"


def table(args, variants: dict[str, dict] | None = None) -> str:
    """The markdown tables of every record of ``args.task`` under ``args.out``: scores, then diagnostics (rows
    labelled by variant, and by the keywords over it when ``variants`` gives each variant's own)."""
    records = labelled([json.loads(p.read_text()) for p in sorted(args.out.glob(f"{args.task}-*.json"))], variants)
    rows = group_records(records)
    lines = [
        f"{args.task}, {'/'.join(sorted({str(r['demos']) for r in records}, key=int))} demonstrations: normalized "
        "scores (0 random, 1 the analytic expert; stochastic actions), per-seed differences with 95% t-intervals",
        "",
        "| variant | demos | reward | budget | BC start of | seeds | BC start | final (95%) | final - BC start "
        "| lowest after warm-up - BC start | realized KL per update (median) | reward-env Pearson, last 5 updates "
        "| joint steps/s |",
        "| --- | ---: | --- | ---: | --- | ---: | ---: | ---: | --- | --- | ---: | ---: | ---: |",
    ]
    diag = [
        "Diagnostics of the same runs, from each record's logged updates (means over seeds unless said): the "
        "discriminator's per-step reward-env Pearson at its peak and over the last 5 updates, K-FAC's predicted "
        "actor KL per update (the step before the clip; median over the updates after the warm-up), the policy's "
        "entropy at the end (nats per agent), the critics' explained variance at the end of the warm-up and at its "
        "lowest after it, and how many runs end below their own highest evaluation",
        "",
        "| variant | demos | reward | BC start of | seeds | reward-env Pearson, peak | reward-env Pearson, last 5 "
        "| predicted actor KL per update | entropy at the end | explained variance after warm-up | "
        "lowest explained variance after warm-up | runs ending below their highest evaluation |",
        "| --- | ---: | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]

    def fmt(values: list[float], spec: str) -> str:
        return format(float(np.mean(values)), spec) if values else "n/a"

    for start_label, key, rs in rows:
        demos, reward, budget = key.demos, key.reward, key.budget
        variant = rs[0]["label"]
        start = [r["bc_start"] for r in rs]
        final = [r["final"] for r in rs]
        low = [r["lowest_after_warmup"] for r in rs]
        d_final, d_low = paired_difference(final, start), paired_difference(low, start)
        kls = [d["policy_kl"] for r in rs for d in r["diagnostics"] if "policy_kl" in d]
        kl = f"{np.median(kls):.4f}" if kls else "n/a"
        # the discriminator's reward against the game's, per step, over each run's last 5 recorded updates
        last5 = [
            float(np.mean(c))
            for r in rs
            if (c := [d["reward_env_corr"] for d in r["diagnostics"][-5:] if "reward_env_corr" in d])
        ]
        peak = [max(c) for r in rs if (c := _series(r, "reward_env_corr"))]

        def shown(d, **kw) -> str:
            return f"{d.mean:+.3f} (1 seed)" if d.n < 2 else f"{d}: {verdict(d, **kw)}"

        lines.append(
            f"| {variant} | {demos} | {reward} | {budget:.2g} | {start_label} | {len(rs)} | {np.mean(start):.3f} | "
            f"{_with_interval(final)} | "
            f"{shown(d_final)} | {shown(d_low, margin=0.02, passed='met (>= -0.02)')} | {kl} | "
            f"{fmt(last5, '+.2f')} | {np.median([r['steps_per_second'] for r in rs]):,.0f} |"
        )
        actor_kl = [k for r in rs for k in _series(r, "actor_kl", after_warmup=True)]
        # a run of one update logs no diagnostics (they are read before each rollout)
        entropy = [-d[-1]["entropy_loss"] for r in rs if (d := r["diagnostics"]) and "entropy_loss" in d[-1]]
        ev_warm = [ev[-1] for r in rs if (ev := _series(r, "explained_variance", after_warmup=False))]
        ev_low = [min(ev) for r in rs if (ev := _series(r, "explained_variance", after_warmup=True))]
        below_peak = sum(r["final"] < max(x["normalized"] for x in r["curve"]) for r in rs if r.get("curve"))
        diag.append(
            f"| {variant} | {demos} | {reward} | {start_label} | {len(rs)} | {fmt(peak, '+.2f')} | "
            f"{fmt(last5, '+.2f')} | {f'{np.median(actor_kl):.4f}' if actor_kl else 'n/a'} | {fmt(entropy, '.2f')} | "
            f"{fmt(ev_warm, '.2f')} | {fmt(ev_low, '.2f')} | {below_peak}/{len(rs)} |"
        )
    paired = comparisons(rows)
    held_out = recovery_table(rows)
    recipes = bc_recipes(rows, records)
    return "\n".join(
        [*lines, "", *diag, *(["", *held_out] if held_out else []), *(["", *paired] if paired else [])]
        + (["", *recipes] if recipes else [])
    )


def recovery_table(rows: list[tuple[str, RowKey, list[dict]]]) -> list[str]:
    """Held-out reward recovery of the rows whose records measured it: the final discriminator's reward against the
    game's on fresh rollouts of the final policy and of the expert, per step and per discounted return-to-go
    (Pearson, mean over agents, then over seeds; the range over seeds in brackets)."""

    def cell(rs: list[dict], source: str, level: str) -> str:
        values = [v for r in rs if (v := r["recovery"][source][level]["pearson"]) is not None]
        if not values:
            return "n/a"
        return f"{np.mean(values):+.2f} [{min(values):+.2f}, {max(values):+.2f}]"

    lines = []
    for start_label, key, rs in rows:
        demos, reward, budget = key.demos, key.reward, key.budget
        rs = [r for r in rs if "recovery" in r]
        if not rs:
            continue
        variant = rs[0]["label"]
        lines.append(
            f"| {variant} | {demos} | {reward} | {budget:.2g} | {start_label} | {len(rs)} | "
            f"{rs[0]['recovery']['episodes']} | "
            f"{cell(rs, 'policy', 'step')} | {cell(rs, 'policy', 'return_to_go')} | {cell(rs, 'expert', 'step')} | "
            f"{cell(rs, 'expert', 'return_to_go')} |"
        )
    if not lines:
        return []
    return [
        "Held-out reward recovery at the end of the runs that measured it: the final discriminator's reward against "
        "the game's on fresh rollouts (seed 20000 + seed) of the final policy and of the demonstrator (the analytic "
        "expert; the MACK expert in rows marked MACK demos), Pearson per step and per discounted return-to-go, mean "
        "over seeds [lowest, highest]",
        "",
        "| variant | demos | reward | budget | BC start of | seeds | episodes per source | policy, step "
        "| policy, return-to-go | expert, step | expert, return-to-go |",
        "| --- | ---: | --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: |",
        *lines,
    ]
