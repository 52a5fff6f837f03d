"""Candidate MACK experts for the cooperative tasks: is a trained checkpoint an expert at the paper's level?

    sb3-magail train-expert coop-nav --hyperparams benchmarks/mack_generator.yml --timesteps 5e6 --seed 0 \
        --out runs/mack-generator-coop-nav-0.zip
    python benchmarks/expert_candidates.py --episodes 200 \
        --model coop-nav=runs/mack-generator-coop-nav-0.zip@benchmarks/mack_generator.yml

For each ``TASK=MODEL`` (``@HYPERPARAMS``: the YAML file it was trained with, whose training command the page then
gives): the model (stochastic actions, as it would give demonstrations), the bundled MACK expert
(stochastic), the analytic expert (deterministic) and the uniform-random policy play the same batched games
(environment seed 0). Normalized score = (R - R_random) / (R_analytic - R_random): 0 random, 1 the analytic expert.
Gap = (R - R_random) / |R_random|, the paper's measure of its experts (0.895 and 0.900 on its environment fork).
On coop-comm also I(goal; message) of each speaker, in nats (``benchmarks/speaker_information.py``: the speaker's
action probabilities for each of the 3 goals, goals equally likely; ln 3 = 1.099 is a full code). The learning curve
next to a model (``MODEL`` with ``.csv``, as ``train-expert`` writes it) is copied to
``docs/curves/candidate-<model file's stem>.csv``. Writes the "mack-expert-candidates" section of ``docs/experts.md``.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import run_stamp  # noqa: E402
from benchmarks.speaker_information import goal_observations, information, policy_table  # noqa: E402
from sb3_magail.cli.play import resolve_policy  # noqa: E402
from sb3_magail.common.pages import replace_section  # noqa: E402
from sb3_magail.evaluation import evaluate, normalized_score  # noqa: E402
from sb3_magail.experts import make_expert  # noqa: E402

TASKS = ("coop-nav", "coop-comm")
SECTION = "mack-expert-candidates"


def candidate(spec: str) -> tuple[str, Path, Path | None]:
    """``TASK=MODEL`` or ``TASK=MODEL@HYPERPARAMS`` (the YAML file the model was trained with, for the page)."""
    task, sep, rest = spec.partition("=")
    if not sep or task not in TASKS:
        raise argparse.ArgumentTypeError(f"expected TASK=MODEL[@HYPERPARAMS] with TASK one of {TASKS}, got {spec!r}")
    path, at, hyperparams = rest.partition("@")
    if not Path(path).is_file():
        raise argparse.ArgumentTypeError(f"no model file {path!r}")
    if at and not Path(hyperparams).is_file():
        raise argparse.ArgumentTypeError(f"no hyperparameter file {hyperparams!r}")
    return task, Path(path), Path(hyperparams) if at else None


def measure(task: str, path: Path, episodes: int, hyperparams: Path | None = None) -> dict:
    kw = {"n_episodes": episodes, "seed": 0, "backend": "batched"}
    model = resolve_policy(str(path), task, "batched")  # `sb3-magail evaluate`'s loader: refuses another task's model
    bundled = make_expert(task, expert="mack")
    scores = {
        "candidate": evaluate(model, task, deterministic=False, **kw).team_mean,
        "bundled": evaluate(bundled, task, deterministic=False, **kw).team_mean,
        "analytic": evaluate(make_expert(task), task, deterministic=True, **kw).team_mean,
        "random": evaluate("random", task, **kw).team_mean,
    }
    row = {"task": task, "model": str(path), "timesteps": int(model.num_timesteps), "scores": scores}
    if hyperparams is not None:
        row["command"] = (
            f"sb3-magail train-expert {task} --hyperparams {hyperparams.as_posix()} --timesteps "
            f"{float(model.num_timesteps):g} --seed {model.seed} --out {path.as_posix()}".replace("e+0", "e")
        )
    if task == "coop-comm":
        goals = goal_observations()
        row["information"] = {
            name: information(policy_table(m, goals))[0] for name, m in (("candidate", model), ("bundled", bundled))
        }
    curve = path.with_suffix(".csv")
    if curve.is_file():
        target = ROOT / "docs" / "curves" / f"candidate-{path.stem}.csv"
        shutil.copyfile(curve, target)
        row["curve"] = str(target.relative_to(ROOT / "docs"))
    return row


def section(rows: list[dict], stamp: dict, episodes: int) -> str:
    lines = [
        "## Candidate MACK experts",
        "",
        "MACK trained on the true reward with other settings than the bundled experts', measured beside them on the",
        f"same {episodes} batched games (seed 0; MACK stochastic, the analytic expert deterministic). Normalized: 0",
        "the random policy, 1 the analytic expert; gap = (expert - random) / |random| as above. On coop-comm,",
        "I(goal; message) is the speaker's information about the goal (nats; ln 3 = 1.099 is a full code).",
        "",
        "| task | model | joint steps | team score | normalized | gap | bundled MACK: team score | normalized | "
        "analytic | random | I(goal; message): model | bundled | curve |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for r in rows:
        s = r["scores"]
        norm = {k: normalized_score(s[k], s["random"], s["analytic"]) for k in ("candidate", "bundled")}
        info = r.get("information")
        bits = (f"{info['candidate']:.3f}", f"{info['bundled']:.4f}") if info else ("-", "-")
        curve = f"[csv]({r['curve']})" if r.get("curve") else "-"
        lines.append(
            f"| {r['task']} | `{Path(r['model']).name}` | {r['timesteps']:.1e} | {s['candidate']:.2f} | "
            f"{norm['candidate']:.3f} | {(s['candidate'] - s['random']) / abs(s['random']):.3f} | "
            f"{s['bundled']:.2f} | {norm['bundled']:.3f} | {s['analytic']:.2f} | {s['random']:.2f} | "
            f"{bits[0]} | {bits[1]} | {curve} |"
        )
    trained = [f"- `{r['command']}`" for r in rows if r.get("command")]
    lines += [
        "",
        *(
            ["Trained with (each YAML file says what differs from `zoo_configs/mack.yml`):", "", *trained, ""]
            if trained
            else []
        ),
        "The bundled MACK columns are the experts bundled at the commit below (the page's date); a candidate becomes",
        "the bundled expert through its `zoo_configs/mack.yml` entry and `benchmarks/mack_experts.py`. Generated by "
        f"`{stamp['command']}` on {stamp['date']} (commit {stamp['commit']}, {stamp['machine']}).",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", nargs="+", type=candidate, required=True, metavar="TASK=MODEL[@HYPERPARAMS]")
    parser.add_argument("--episodes", type=int, default=200, help="evaluation episodes (default: 200)")
    parser.add_argument("--doc", type=Path, default=ROOT / "docs" / "experts.md")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    rows = [measure(task, path, args.episodes, hyperparams) for task, path, hyperparams in args.model]
    for r in rows:
        s = r["scores"]
        print(r["task"], r["model"], {k: round(v, 2) for k, v in s.items()}, r.get("information", ""))
    replace_section(args.doc, SECTION, section(rows, run_stamp("expert_candidates.py", argv), args.episodes))
    print(f"wrote {args.doc}")


if __name__ == "__main__":
    main()
