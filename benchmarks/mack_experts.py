"""The paper's expert protocol for the cooperative tasks: MACK experts trained on the true reward, and stochastic
demonstrations from them.

For each task: train MACK with its ``zoo_configs/mack.yml`` entry (batched backend) unless the checkpoint
``sb3_magail/experts/checkpoints/<task>-mack.zip`` exists, recording the learning curve in
``docs/curves/mack-expert-<task>.csv``; collect 400 episodes with *stochastic* actions (nested: the first 100
are the 100-episode set) into ``sb3_magail/data/bundled/<task>-mack.npz``, which
``load_demonstrations(task, expert="mack")`` reads; measure the expert next to the analytic one, random play
and the paper's experts, into the "MACK experts" section of ``docs/experts.md`` and ``docs/experts-mack.json``.

    python benchmarks/mack_experts.py --tasks coop-nav coop-comm
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import run_stamp  # noqa: E402
from benchmarks.speaker_information import goal_message_table, goal_observations, information, policy_table  # noqa: E402
from sb3_magail.common.pages import replace_section  # noqa: E402
from sb3_magail.data import bundled_path, collect_demonstrations, save_demonstrations  # noqa: E402
from sb3_magail.evaluation import evaluate, normalized_score  # noqa: E402
from sb3_magail.experts import expert_spec, make_expert  # noqa: E402
from sb3_magail.training import train_mack  # noqa: E402

TASKS = ("coop-nav", "coop-comm")
#: collection seed of each MACK-expert set
SEEDS = {"coop-nav": 5000, "coop-comm": 5001}
EPISODES = 400
#: the paper's experts and random policies on the authors' environment fork (team score, normalized gap)
PAPER = {"coop-nav": (-13.50, -128.13), "coop-comm": (-6.22, -62.49)}
#: the section of docs/experts.md this script writes (between its markers, :mod:`sb3_magail.common.pages`)
SECTION = "mack-experts"


def build(task: str, args) -> dict:
    spec = expert_spec(task, "mack")
    checkpoint = spec.checkpoint
    curve_path = ROOT / "docs" / "curves" / f"mack-expert-{task}.csv"
    info: dict = {"task": task, "checkpoint": str(checkpoint.relative_to(ROOT))}
    if checkpoint.exists() and not args.retrain:
        print(f"{task}: reusing {checkpoint}", flush=True)
    else:
        t0 = time.time()
        model, curve = train_mack(
            task,
            seed=args.seed,
            n_timesteps=None if args.timesteps is None else int(args.timesteps),
            curve_path=curve_path,
        )
        model.save(checkpoint, include_optimizer=False)
        curve.write_csv(curve_path)
        info["train_seconds"] = round(time.time() - t0, 1)
        info["timesteps"] = int(model.num_timesteps)
        print(f"{task}: trained {model.num_timesteps} steps in {time.time() - t0:.0f}s -> {checkpoint}", flush=True)
    expert = make_expert(task, expert="mack")
    out = bundled_path(task, "mack")
    if out.exists() and not args.overwrite:
        print(f"{task}: {out} exists (pass --overwrite to recollect)", flush=True)
    else:
        demos = collect_demonstrations(
            expert,
            task,
            EPISODES,
            seed=SEEDS[task],
            n_envs=10,
            backend="batched",
            deterministic=False,
            expert_name=spec.name,
        )
        save_demonstrations(out, demos, overwrite=args.overwrite)
        print(f"{task}: {len(demos)} stochastic episodes -> {out}", flush=True)
    kw = {"n_episodes": args.episodes, "seed": 0, "backend": "batched"}
    mack = evaluate(expert, task, deterministic=False, **kw)
    analytic = evaluate(make_expert(task), task, deterministic=True, **kw)
    rand = evaluate("random", task, **kw)
    from sb3_magail.data import load_demonstrations

    demonstrations = load_demonstrations(task, expert="mack")
    demo_team = demonstrations.team_returns()
    if task == "coop-comm":  # does the speaker name the goal? (nats; ln 3 = 1.099 is a full code)
        info["information"] = {
            "policy": information(policy_table(expert, goal_observations()))[0],
            "demonstrations": information(goal_message_table(demonstrations))[0],
        }
    info.update(
        mack=(mack.team_mean, mack.team_std),
        analytic=(analytic.team_mean, analytic.team_std),
        random=(rand.team_mean, rand.team_std),
        demonstrations=(float(demo_team.mean()), float(demo_team.std())),
        curve=str(curve_path.relative_to(ROOT)) if curve_path.exists() else None,
        episodes=args.episodes,
    )
    return info


def section(results: list[dict], stamp: dict) -> str:
    episodes = sorted({r["episodes"] for r in results})
    lines = [
        "## MACK experts for the cooperative tasks (the paper's protocol)",
        "",
        "The paper's experts were MACK policies trained on the true reward, and its demonstrations were sampled from",
        "them. Next to the analytic experts above, `coop-nav` and `coop-comm` have such experts",
        '(`make_expert(task, expert="mack")`, checkpoints `sb3_magail/experts/checkpoints/<task>-mack.zip`) and',
        "400 nested demonstration episodes from their *stochastic* policies, collected on the batched simulator",
        '(`load_demonstrations(task, expert="mack")`, `sb3_magail/data/bundled/<task>-mack.npz`). Team scores on',
        f"{'/'.join(map(str, episodes))} episodes, seed 0, batched backend (MACK expert stochastic, analytic",
        "expert deterministic, as each provides demonstrations). Normalized: 0 the random policy, 1 the analytic",
        "expert. Gap = (expert - random) / |random| as in the table above, the paper's measure of its experts. On",
        "coop-comm, I(goal; message) is what the speaker's messages say about the goal, in nats (ln 3 = 1.099 is a",
        "full code; `benchmarks/speaker_information.py`), of the expert's policy and of its 400 demonstrations.",
        "",
        "| task | MACK expert (stochastic) | normalized | gap | analytic expert | gap | random | MACK demonstrations "
        "(400) | I(goal; message): policy | demonstrations | paper's expert | paper's gap | training |",
        "| --- | --- | ---: | ---: | --- | ---: | --- | --- | ---: | ---: | ---: | ---: | --- |",
    ]
    for r in results:
        rnd = r["random"][0]
        paper_e, paper_r = PAPER[r["task"]]
        train = f"[curve]({r['curve'].removeprefix('docs/')})" if r["curve"] else "n/a"
        if "timesteps" in r:
            train = f"{r['timesteps']:.1e} steps, {r['train_seconds'] / 60:.0f} min, " + train
        info = r.get("information")
        bits = (f"{info['policy']:.3f}", f"{info['demonstrations']:.3f}") if info else ("-", "-")
        lines.append(
            f"| {r['task']} | {r['mack'][0]:.2f} +- {r['mack'][1]:.2f} | "
            f"{normalized_score(r['mack'][0], rnd, r['analytic'][0]):.3f} | {(r['mack'][0] - rnd) / abs(rnd):.3f} | "
            f"{r['analytic'][0]:.2f} +- {r['analytic'][1]:.2f} | {(r['analytic'][0] - rnd) / abs(rnd):.3f} | "
            f"{rnd:.2f} +- {r['random'][1]:.2f} | {r['demonstrations'][0]:.2f} +- {r['demonstrations'][1]:.2f} | "
            f"{bits[0]} | {bits[1]} | {paper_e:.2f} | {(paper_e - paper_r) / abs(paper_r):.3f} | {train} |"
        )
    lines += [
        "",
        "Training: `sb3-magail train-expert`'s `train_mack` with the task's `zoo_configs/mack.yml` entry (batched",
        "backend; the file says why each setting), seed 0, for the budget in the last column; the paper's experts",
        "trained 6-22 million steps. The analytic coop-nav expert's own gap in this environment fork is in the",
        "table, so a gap below the paper's is not by itself a weaker expert. Generated by "
        f"`{stamp['command']}` on {stamp['date']} (commit {stamp['commit']}, {stamp['machine']}).",
    ]
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    parser.add_argument("--timesteps", type=float, default=None, help="training budget (default: the zoo entry's)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=100, help="evaluation episodes")
    parser.add_argument("--retrain", action="store_true", help="train even when the checkpoint exists")
    parser.add_argument("--overwrite", action="store_true", help="recollect existing demonstration sets")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    results = [build(task, args) for task in args.tasks]
    stamp = run_stamp("mack_experts.py", argv)
    json_path = ROOT / "docs" / "experts-mack.json"
    previous = json.loads(json_path.read_text())["results"] if json_path.exists() else []
    merged = {r["task"]: r for r in previous} | {r["task"]: r for r in results}
    ordered = [merged[t] for t in TASKS if t in merged]
    json_path.write_text(json.dumps({"stamp": stamp, "results": ordered}, indent=1) + "\n")
    doc = ROOT / "docs" / "experts.md"
    replace_section(doc, SECTION, section(ordered, stamp))
    print(f"wrote {doc} and {json_path}")


if __name__ == "__main__":
    main()
