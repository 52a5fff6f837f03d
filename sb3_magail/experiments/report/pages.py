"""The report of a results directory: Figure 2, the cooperative table, Table 2's cross-play, the multiwalker table,
paired statistics and reward recovery, generated from the cell records alone (``report.md`` and ``figure2.png`` in
the directory).

Statistics: a cell's normalized score uses the expert and random references measured on its own evaluation seed.
Mean +- std are over seeds (sample std, ``ddof=1``). "MAGAIL - BC" is the per-seed paired difference of normalized
scores (same seed, same demonstrations, same evaluation states) with its 95% t-interval
(:mod:`sb3_magail.common.stats`); the words "above" and "met" appear only when that interval excludes zero (above)
or the shortfall (met: the interval of our normalized score lies entirely above the paper's value).

Multiwalker: failure rate and team return, mean +- std over seeds; "method - BC" is the per-seed paired difference
of failure rates, so a negative difference is fewer failures than BC (better). "below" / "above" (fewer / more
failures than BC) appear only when its 95% interval excludes zero, and the paper's claim (centralized MAGAIL fails
less often than BC) is "met" only when the interval lies below zero ("not met" when it lies above).
"""

from __future__ import annotations

import datetime
import os
from pathlib import Path

from sb3_magail.common.pages import REPRODUCE, replace_section
from sb3_magail.experiments.bundle import FIRST_BUNDLE_LABEL
from sb3_magail.experiments.report.figure import figure
from sb3_magail.experiments.report.results import FIGURE, REPORT, Results
from sb3_magail.experiments.report.sessions import command_lines, unique_runs
from sb3_magail.experiments.report.tables import (
    cooperative_table,
    crossplay_orderings,
    crossplay_table,
    multiwalker_table,
    paired_table,
    recovery_table,
    references_table,
    timing_table,
)
from sb3_magail.experiments.store import ResultsDir


def render(store: ResultsDir, figure_link: str | None = None, title: str | None = None) -> str:
    """The markdown report of a results directory (the figure is written next to the records)."""
    results = Results(store)
    drawn = figure(results, store.root / FIGURE)
    sessions = unique_runs(store.sessions())
    done = sum(1 for r in results.records if r.get("status") == "done")
    # The grid a directory is meant to hold is not recorded (a run may cover part of it, dry runs are not
    # logged), so the page gives the largest run logged here rather than calling it the plan.
    largest = max((s.get("cells", 0) for s in sessions), default=len(results.records))
    commits = sorted({r.get("commit", "?") for r in results.records})
    lines = [
        f"# {title or 'Reproduction of the paper: ' + store.root.name}",
        "",
        "Generated from the cell records of this directory by `sb3-magail reproduce --report-only --out "
        f"{store.root}`; do not edit by hand.",
        "",
        f"- cells finished: {done}; {len(results.failed)} failed"
        + (" (listed at the end)" if results.failed else "")
        + f"; the largest run logged here covered {largest} cells",
        *command_lines(sessions, results.records),
        f"- code: commit(s) {', '.join(commits) or '-'}; machine {(sessions or [{}])[-1].get('machine', '?')}",
        "- normalized score: `(R - R_random) / (R_expert - R_random)`, with the expert and the random policy measured "
        "on each cell's own evaluation seed in the same grid; team score: mean over agents of per-agent episode "
        "return on the true reward; mean +- std over seeds (sample std); 95% intervals are t-intervals over seeds",
        *_thinning_lines(results),
        *_expert_file_lines(results),
        "",
    ]
    if drawn:
        link = figure_link or FIGURE
        lines += ["## Figure 2", "", f"![Figure 2]({link})", ""]
    sections = [
        ("Cooperative tasks", cooperative_table(results), _coop_note()),
        ("MAGAIL - BC, paired over seeds (normalized score)", paired_table(results), _paired_note()),
        ("References (expert and random, measured in this grid)", references_table(results), []),
        ("Table 2: competitive cross-play (agent side's episode return)", crossplay_table(results), _play_note()),
        ("The paper's Table 2 orderings", crossplay_orderings(results), _orderings_note()),
        ("Multiwalker: imitation on bumpy ground (failure rate)", multiwalker_table(results), _multiwalker_note()),
        ("Reward recovery (learned vs true reward, held-out rollouts)", recovery_table(results), _recovery_note()),
        ("Time", timing_table(results), []),
    ]
    for heading, table, note in sections:
        if table:
            lines += [f"## {heading}", "", *table, "", *note]
    if results.failed:
        lines += ["## Failed cells", "", "| cell | error |", "| --- | --- |"]
        for record in results.failed:
            error = str(record.get("error", "?")).splitlines()[0][:300].replace("|", "\\|")
            lines.append(f"| {record['key']} | {error} |")
        lines.append("")
    return "\n".join(lines)


def _thinning_lines(results: Results) -> list[str]:
    """Say which training cells kept only every K-th demonstrated transition (``--demo-subsample``): the tables'
    "demos" column counts episodes, not transitions."""
    counts: dict[int, int] = {}
    train = 0
    for record in results.records:
        c = record.get("config", {})
        if record.get("status") == "done" and c.get("kind") == "train":
            train += 1
            k = int(c.get("demo_subsample", 1))
            if k != 1:
                counts[k] = counts.get(k, 0) + 1
    if not counts:
        return []
    kept = "; ".join(
        f"every {_ordinal(k)} transition in {n} of the {train} training cells" for k, n in sorted(counts.items())
    )
    return [f'- demonstrations thinned in time (`--demo-subsample`): {kept} ("demos" counts episodes)']


def _expert_file_lines(results: Results) -> list[str]:
    """Say which cells ran on expert files other than the first bundle (a cell records ``expert_files``, the
    digests of its demonstration set and expert checkpoint, only then: :mod:`sb3_magail.experiments.bundle`)."""
    bundles: dict[tuple[str, str], set[str]] = {}
    for record in results.records:
        c = record.get("config", {})
        if record.get("status") != "done":
            continue
        files = c.get("expert_files")
        label = (
            FIRST_BUNDLE_LABEL
            if files is None
            else ", ".join(f"`{Path(n).name}` {d}" for n, d in sorted(files.items()))
        )
        bundles.setdefault((str(c.get("task")), str(c.get("expert"))), set()).add(label)
    if all(labels == {FIRST_BUNDLE_LABEL} for labels in bundles.values()):
        return []
    parts = [f"{task} / {expert}: {'; '.join(sorted(labels))}" for (task, expert), labels in sorted(bundles.items())]
    return ["- expert files (demonstrations, checkpoint; SHA-256 prefixes): " + " | ".join(parts)]


def _ordinal(k: int) -> str:
    suffix = "th" if 10 <= k % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(k % 10, "th")
    return f"{k}{suffix}"


def _coop_note() -> list[str]:
    return [
        'Paper: the normalized score from its tables. "vs paper": met when the 95% interval of our mean lies above the',
        "paper's value, not met when it lies below it, otherwise not shown (the interval holds the paper's value, or",
        "one seed gives no interval). The interval is printed after the verdict.",
        "",
    ]


def _paired_note() -> list[str]:
    return [
        "BC is imitation's behaviour cloning at its class defaults (the paper's baseline). MAGAIL's BC start is the",
        "MAGAIL cells' own actors right after their behaviour cloning (the zoo entry's `bc_pretrain_steps`, before the",
        "adversarial stage; the same actors bit for bit), so MAGAIL - MAGAIL's BC start is what the adversarial stage",
        'adds, and MAGAIL - BC also holds the difference between the two BC recipes. "above"/"below" only when the',
        '95% interval excludes zero, otherwise "not shown".',
        "",
    ]


def _play_note() -> list[str]:
    return [
        "Each row: the agent side's mean episode return (keep-away's agent, predator-prey's prey), mean +- std over",
        "seeds. The last column is the paired difference, over seeds, between this method's agent and the BC agent,",
        "both against the BC adversary. The paper's environment fork differs from mpe2, so compare directions and",
        "orderings, not raw values.",
        "",
    ]


def _orderings_note() -> list[str]:
    return [
        "Each pair of methods (BC included) that the paper ranks, as agents against BC's adversary and as adversaries",
        "against BC's agent, checked with the paired per-seed difference oriented so that a positive value is the",
        'paper\'s ordering, mean [95% t-interval]; "holds" only when the interval excludes 0.',
        "",
    ]


def _multiwalker_note() -> list[str]:
    return [
        "The paper's section 5.2: the expert walks on flat ground with the heavy package (multiwalker-easy), the",
        "methods imitate its first demonstrations on harder ground with a lighter package (multiwalker-hard:",
        "PettingZoo's obstacle course; multiwalker-bumpy: steeper random slopes, calibrated so that BC falls about",
        "as often as the paper's, docs/multiwalker-calibration.md). Failure:",
        "an episode ends because a walker or the package fell. Every policy is evaluated with deterministic (mean)",
        "actions on the cell's evaluation seed; the expert and random rows are measured in this grid on the same",
        "seeds. BC is MAGAIL's own pretraining (the MAGAIL cells' actors before their adversarial stage). Mean +- std",
        "over seeds (sample std). Differences are method - BC per seed: negative is fewer failures than BC (better);",
        '"below"/"above" and "met"/"not met" only when the 95% t-interval excludes zero, otherwise "not shown". The',
        "paper's rewards come from the authors' multiwalker fork and are not on our scale.",
        "",
    ]


def _recovery_note() -> list[str]:
    return [
        "Correlation between the discriminator's reward to the generator and the true reward, per agent then averaged",
        "over agents: over episode returns (Pearson, Spearman), over steps (Pearson) and over every step's discounted",
        "return-to-go within its episode (Pearson; the quantity MA-AIRL's released code correlates), on held-out",
        "episodes of the expert and of the trained policy. MA-AIRL (Yu et al. 2019) reports this metric for MAGAIL",
        "and MA-AIRL.",
        "",
    ]


def write_report(root: str | os.PathLike) -> Path:
    """Regenerate ``report.md`` (and ``figure2.png``) in a results directory; returns the report's path."""
    store = ResultsDir(root)
    path = store.root / REPORT
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render(store) + "\n")
    return path


def utc_now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def update_doc(doc: str | os.PathLike, root: str | os.PathLike) -> Path:
    """Put a results directory's report into a markdown page, as its section ``"reproduce DIR"``
    (:func:`sb3_magail.common.pages.replace_section`: appended when the page has none; the rest of the page is
    kept, so a page can hold prose around several generated blocks). The figure link is made relative to the page."""
    doc, root = Path(doc), Path(root)
    store = ResultsDir(root)
    write_report(root)
    link = os.path.relpath(root / FIGURE, doc.parent)
    body = render(store, figure_link=link).split("\n")
    body = ["#" + line if line.startswith("#") else line for line in body]  # one level below the page's title
    return replace_section(doc, REPRODUCE + os.path.relpath(root, doc.parent), "\n".join(body))
