"""BC against centralized MAGAIL under the paper's expert protocol: demonstrations sampled from MACK experts.

For ``coop-nav`` and ``coop-comm``, 100 and 200 demonstrations of ``load_demonstrations(task, expert="mack")``
and each seed: ``sb3_magail.baselines.BC`` (imitation's BC, ``--bc-batches`` minibatches per policy group) and
centralized ``MAGAIL`` with the class defaults on 20 batched games, its own BC start the same number of
minibatches (``bc_pretrain_steps=--bc-batches``), then ``--budget`` joint steps (``--magail-kwargs`` on top).
The task's ``zoo_configs/magail.yml`` keywords are not used: coop-nav's were tuned against the analytic expert
(symmetry augmentation assumes an expert that is equivariant, and its 100000 BC steps would give MAGAIL a ten
times longer BC than the baseline's). Every model is evaluated on 100 episodes (stochastic actions, batched
simulator, evaluation seed ``10000 + seed``), MAGAIL also right after its BC start, with the MACK expert
(stochastic, as it produced the demonstrations) and the random policy on the same episodes; the normalized
score is ``(R - R_random) / (R_expert - R_random)``. The table gives, per task and number of demonstrations,
the scores and the paired per-seed differences MAGAIL - BC and MAGAIL - its BC start with their 95%
t-intervals. Writes ``docs/mack-protocol.json`` (after every run, so ``--resume`` continues) and the "paper's
protocol" section of ``docs/magail.md``.

    python benchmarks/mack_protocol.py --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import json_object, replace_section, run_stamp  # noqa: E402
from sb3_magail import MAGAIL  # noqa: E402
from sb3_magail.baselines import BC  # noqa: E402
from sb3_magail.common.stats import paired_difference, verdict  # noqa: E402
from sb3_magail.data import load_demonstrations  # noqa: E402
from sb3_magail.envs import make_vec_env  # noqa: E402
from sb3_magail.evaluation import evaluate, normalized_score  # noqa: E402
from sb3_magail.experts import make_expert  # noqa: E402

TASKS = ("coop-nav", "coop-comm")
#: the paper's normalized scores at 100 / 200 demonstrations (BC, centralized MAGAIL)
PAPER = {"coop-nav": {100: (0.62, 0.71), 200: (0.74, 0.92)}, "coop-comm": {100: (0.73, 0.83), 200: (0.88, 0.98)}}
BEGIN, END = "<!-- mack-protocol: begin -->", "<!-- mack-protocol: end -->"


def run(task: str, n_demos: int, seed: int, method: str, args) -> dict[str, float]:
    """Team score of one trained model, keyed ``""`` (MAGAIL: also of its BC start, keyed ``"start_"``)."""
    demos = load_demonstrations(task, n_episodes=n_demos, expert="mack")
    kw = {"n_episodes": 100, "seed": 10_000 + seed, "backend": "batched", "n_envs": 20}
    if method == "BC":
        model = BC(task, demos, seed=seed, n_batches=args.bc_batches).learn()
        return {"": evaluate(model, task, **kw).team_mean}
    env = make_vec_env(task, n_envs=20, seed=seed, backend="batched")
    magail_kw = {"bc_pretrain_steps": args.bc_batches} | args.kw
    model = MAGAIL("MlpPolicy", env, demonstrations=demos, discriminator="centralized", seed=seed, **magail_kw)
    model.pretrain_bc()
    start = evaluate(model, task, **kw).team_mean
    model.learn(int(args.budget))
    return {"": evaluate(model, task, **kw).team_mean, "start_": start}


def references(task: str, seed: int) -> tuple[float, float]:
    kw = {"n_episodes": 100, "seed": 10_000 + seed, "backend": "batched", "n_envs": 20}
    expert = evaluate(make_expert(task, expert="mack"), task, deterministic=False, **kw).team_mean
    return expert, evaluate("random", task, **kw).team_mean


def _sci(x: float) -> str:
    return f"{x:.0e}".replace("e+0", "e")


def _cell(values: np.ndarray) -> str:
    return f"{values.mean():.3f} +- {values.std():.3f}" if len(values) > 1 else f"{values.mean():.3f}"


def _verdict(a: np.ndarray, b: np.ndarray) -> str:
    diff = paired_difference(a, b)
    return verdict(diff) if diff.n > 1 else "one seed: no interval"


def _diff(a: np.ndarray, b: np.ndarray) -> str:
    diff = paired_difference(a, b)
    interval = f" [{diff.low:+.3f}, {diff.high:+.3f}]" if diff.n > 1 else ""
    return f"{diff.mean:+.3f}{interval} | {_verdict(a, b)}"


def _summary(verdicts: dict[str, list[str]]) -> list[str]:
    """One sentence per comparison: in how many settings the interval shows it above, below or neither."""
    lines = []
    for name, found in verdicts.items():
        if found:
            counts = ", ".join(f"{w} in {found.count(w)}" for w in ("above", "below", "not shown") if w in found)
            lines.append(f"- {name}: {counts} of the {len(found)} settings measured.")
    return lines


def section(data: dict, args, stamp: dict) -> str:
    warmup = 100 * 10 * 20  # MAGAIL's class defaults: 100 critic-only updates of 10 steps in 20 games
    lines = [
        BEGIN,
        "## BC against MAGAIL under the paper's expert protocol (MACK experts)",
        "",
        "Demonstrations sampled from the MACK experts trained on the true reward (`load_demonstrations(task,",
        'expert="mack")`, `docs/experts.md`), as the paper collected them. BC is `sb3_magail.baselines.BC`',
        f"(imitation's BC, {args.bc_batches} minibatches of 256 per policy group). MAGAIL is centralized with the",
        f"class defaults on 20 batched games: its own BC start of the same {args.bc_batches} minibatches, then",
        f"{_sci(args.budget)} joint steps (the first {_sci(warmup)} train only the critics), extra keywords {args.kw}.",
        "The task's `zoo_configs/magail.yml` keywords are not used: coop-nav's were tuned against the analytic",
        "expert (symmetry augmentation assumes an equivariant expert, and its 100000 BC steps would give MAGAIL a",
        "ten times longer BC than the baseline's). Normalized score against the MACK expert (stochastic) and random",
        "play on the same 100 evaluation episodes per seed (evaluation seed 10000 + seed, stochastic actions).",
        'Differences are paired by seed: mean [95% t-interval], and "above"/"below" only when the interval',
        'excludes 0. "MAGAIL\'s BC start" is the MAGAIL model evaluated after `pretrain_bc()`, before `learn()`, so',
        "MAGAIL - start is what the adversarial phase added.",
        "",
        "| task | demos | seeds | BC | MAGAIL's BC start | centralized MAGAIL | MAGAIL - BC | above BC? | "
        "MAGAIL - start | above its start? | paper BC | paper MAGAIL |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    seconds: dict[str, list[float]] = {"BC": [], "MAGAIL": []}
    verdicts: dict[str, list[str]] = {"MAGAIL - BC (the paper's claim: above)": [], "MAGAIL - its BC start": []}
    for task in TASKS:
        for n in (100, 200):
            paper = f"{PAPER[task][n][0]:.2f} | {PAPER[task][n][1]:.2f}"
            runs = {m: [data["runs"].get(f"{task}|{n}|{s}|{m}") for s in args.seeds] for m in ("BC", "MAGAIL")}
            done = [i for i, _ in enumerate(args.seeds) if runs["BC"][i] and runs["MAGAIL"][i]]
            if not done:
                lines.append(f"| {task} | {n} | 0 | not measured | | | | | | | {paper} |")
                continue
            for m in seconds:
                seconds[m] += [runs[m][i]["seconds"] for i in done]
            bc = np.array([runs["BC"][i]["normalized"] for i in done])
            magail = np.array([runs["MAGAIL"][i]["normalized"] for i in done])
            start = np.array([runs["MAGAIL"][i]["start_normalized"] for i in done])
            if len(done) > 1:
                verdicts["MAGAIL - BC (the paper's claim: above)"].append(_verdict(magail, bc))
                verdicts["MAGAIL - its BC start"].append(_verdict(magail, start))
            lines.append(
                f"| {task} | {n} | {len(done)} | {_cell(bc)} | {_cell(start)} | {_cell(magail)} | "
                f"{_diff(magail, bc)} | {_diff(magail, start)} | {paper} |"
            )
    timing = ", ".join(f"{m} {np.mean(v):.0f} s per run (training and evaluation)" for m, v in seconds.items() if v)
    lines += [
        "",
        "Where the 95% intervals put the differences (settings with 2 or more seeds):",
        "",
        *(_summary(verdicts) or ["- no setting has 2 seeds yet."]),
        "",
        f"Budget: {_sci(args.budget)} MAGAIL steps per run, cut for this shared 2-core machine (the paper ran 5.5e7",
        "per MAGAIL run) so that all the runs fit one working session, and well past the critic warm-up. Wall",
        f"time on this machine (one thread, sharing it with other jobs): {timing or 'none yet'}.",
        f"Generated by `{stamp['command']}` on {stamp['date']} (commit {stamp['commit']}, {stamp['machine']}).",
        END,
    ]
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    parser.add_argument("--demos", nargs="+", type=int, default=[100, 200], choices=[100, 200])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--budget", type=float, default=1e5, help="MAGAIL joint environment steps")
    parser.add_argument("--bc-batches", type=int, default=10000, help="BC minibatches per policy group")
    parser.add_argument("--magail-kwargs", dest="kw", type=json_object, default={})
    parser.add_argument(
        "--resume", action="store_true", help="keep the runs recorded in docs/mack-protocol.json (same configuration)"
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    json_path = ROOT / "docs" / "mack-protocol.json"
    config = {"budget": args.budget, "magail_kwargs": args.kw, "bc_batches": args.bc_batches}
    data = {"config": config, "runs": {}, "references": {}}
    if args.resume and json_path.exists():
        previous = json.loads(json_path.read_text())
        if previous["config"] != config:
            raise SystemExit(
                f"--resume: {json_path} was measured with {previous['config']}, not {config}; pass the same "
                "--budget, --bc-batches and --magail-kwargs, or move that file aside to start over"
            )
        data = previous
    stamp = run_stamp("mack_protocol.py", argv)
    for seed in args.seeds:
        for task in args.tasks:
            ref_key = f"{task}|{seed}"
            if ref_key not in data["references"]:
                data["references"][ref_key] = references(task, seed)
            expert, rand = data["references"][ref_key]
            for n in args.demos:
                for method in ("BC", "MAGAIL"):
                    key = f"{task}|{n}|{seed}|{method}"
                    if key in data["runs"]:
                        continue
                    t0 = time.time()
                    scores = run(task, n, seed, method, args)
                    data["runs"][key] = {"seconds": round(time.time() - t0, 1)}
                    for prefix, score in scores.items():  # "" (the trained model), "start_" (MAGAIL's BC start)
                        data["runs"][key][prefix + "team"] = score
                        data["runs"][key][prefix + "normalized"] = normalized_score(score, rand, expert)
                    print(key, data["runs"][key], flush=True)
                    data["stamp"] = stamp
                    json_path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
                    replace_section(ROOT / "docs" / "magail.md", BEGIN, END, section(data, args, stamp))
    # the section again (--resume with nothing left to run rewrites it from the JSON, under the stamp of its runs)
    replace_section(ROOT / "docs" / "magail.md", BEGIN, END, section(data, args, data.get("stamp", stamp)))


if __name__ == "__main__":
    main()
