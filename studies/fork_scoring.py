"""coop-comm scored as the authors' environment fork scores it: does the scoring explain the paper's weak BC?

    python -m studies.fork_scoring                             # analytic experts, BC at 100/200/400, seeds 0-2
    python -m studies.fork_scoring --expert mack --demos 100 --seeds 0 1 2 3 4

Our coop-comm is mpe2's ``simple_speaker_listener``: 50 steps, and each step every agent is rewarded
``-d**2``, with ``d`` the distance from the listener to the goal landmark. The authors' fork of the particle
environments (the one the paper's numbers come from) rewards ``-d`` and ends the episode at the first step with
``d <= 0.035`` (or at 50 steps); its demonstrations and its evaluation rollouts stop there. The two differ most
for a policy that gets near the goal but does not reach it: under ``-d**2`` hovering 0.1 away costs 0.01 a step,
nothing next to a random team's ~1; under the fork it costs 0.1 a step, for every step the expert's episode has
already ended.

The dynamics are the same, and no policy observes the time, so the fork's return of an episode is a function of
the one mpe2 plays: ``-sum(d_t)`` up to the first ``t`` with ``d_t <= 0.035``. ``d_t`` is read off the listener's
observation after step ``t`` (its relative position to the landmark the speaker's goal colour names); the script
checks that ``-sum(d_t**2)`` over the 50 steps gives the game's own recorded reward for every episode, so the
reading is the game's.

The fork's demonstrations end there too, so a BC trained on them never sees the steps after the goal is
reached (with the analytic experts, most of each episode). For each demonstration count and seed the grid's
``bc`` baseline (``sb3_magail.baselines.BC`` with the grid's keywords) is trained twice: on the first ``n``
bundled demonstrations (``full``), and on the same episodes cut after the fork's success step (``cut``). Each
then plays ``--episodes`` games on the evaluation seed ``10000 + seed``, as do the expert and a uniform random
policy on the same games; each set of games is scored both ways and normalized with that scoring's expert and
random. The summary gives, for each training set and scoring, the mean normalized score with its 95% interval
over seeds, the paired per-seed difference that isolates each change (the fork's scoring against mpe2's for BC
on the full demonstrations; the cut demonstrations against the full ones under the same scoring), and the
paper's BC value. Each run writes its record to ``studies/records/`` (``--out`` names another file).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # python studies/fork_scoring.py too
from sb3_magail.common.stats import mean_interval, paired_difference
from sb3_magail.data import Demonstrations, MultiAgentEpisode, collect_demonstrations
from sb3_magail.evaluation import normalized_score
from sb3_magail.experiments.cells import EVAL_SEED_OFFSET, demonstrations, expert_policy, train_baseline
from sb3_magail.experiments.grid import METHODS, method_hyperparams
from sb3_magail.experiments.paper import NORMALIZED
from studies._record import write_record

TASK = "coop-comm"
SPEAKER, LISTENER = "speaker_0", "listener_0"
SUCCESS = 0.035  # the fork's `done`: the listener within this distance of the goal landmark
#: the paper's BC on cooperative communication (Figure 2), by demonstration count
PAPER_BC = NORMALIZED[TASK]["bc"]


def goal_distances(episode) -> np.ndarray:
    """``d_t`` after each step ``t`` of one episode: the listener's distance to the goal landmark, ``(T,)``.

    The listener observes ``[self_vel (2), landmark_rel_pos (3 x 2), message (3)]``; the speaker observes the
    goal landmark's colour, whose largest entry is the landmark's index.
    """
    goal = int(episode.observations[SPEAKER][0].argmax())
    rel = episode.observations[LISTENER][1:, 2 + 2 * goal : 4 + 2 * goal]
    return np.linalg.norm(rel, axis=1)


def success_step(distances: np.ndarray) -> int:
    """Steps the fork plays: up to and including the first with ``d <= SUCCESS``, else all of them."""
    reached = np.flatnonzero(distances <= SUCCESS)
    return int(reached[0]) + 1 if reached.size else len(distances)


def cut_at_success(demos: Demonstrations) -> Demonstrations:
    """Each episode ended as the fork ends it: after its success step (``terminal``), the rest dropped."""
    episodes = []
    for e in demos:
        end = success_step(goal_distances(e))
        episodes.append(
            MultiAgentEpisode(
                e.agent_ids,
                {a: o[: end + 1] for a, o in e.observations.items()},
                {a: x[:end] for a, x in e.actions.items()},
                {a: r[:end] for a, r in e.rewards.items()},
                terminal=end < len(e.actions[e.agent_ids[0]]) or bool(e.terminal),
                info=dict(e.info),
            )
        )
    return Demonstrations(episodes, demos.metadata)


def scores(demos) -> dict[str, np.ndarray]:
    """Per episode: ``mpe2`` (the game's recorded team score) and ``fork`` (``-sum(d_t)`` up to the success step)."""
    mpe2, fork = [], []
    for episode in demos:
        d = goal_distances(episode)
        recorded = float(np.mean([episode.rewards[a].sum() for a in episode.agent_ids]))
        if not np.isclose(-np.sum(d**2), recorded, rtol=1e-3, atol=1e-3):
            raise SystemExit(
                f"the distances read off the observations give {-np.sum(d**2):.4f}, the game recorded "
                f"{recorded:.4f}: the observation layout is not the one this script assumes"
            )
        mpe2.append(recorded)
        fork.append(-float(np.sum(d[: success_step(d)])))
    return {"mpe2": np.array(mpe2), "fork": np.array(fork)}


def play(policy, episodes: int, seed: int) -> dict[str, np.ndarray]:
    games = collect_demonstrations(policy, TASK, episodes, seed=seed, n_envs=50, backend="batched")
    return scores(games)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--expert", default="analytic", choices=("analytic", "mack"), help="whose demonstrations")
    p.add_argument("--demos", nargs="+", type=int, default=[100, 200, 400])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--episodes", type=int, default=200, help="evaluation games per policy (a multiple of 50)")
    p.add_argument("--out", default=None, help="the JSON record (default: a new file under studies/records/)")
    args = p.parse_args()
    if args.episodes < 50 or args.episodes % 50:
        raise SystemExit(
            f"--episodes must be a positive multiple of 50 (the games stepped together), got {args.episodes}"
        )
    hp = method_hyperparams(METHODS["bc"], TASK, quick=False)
    start = time.perf_counter()
    demo_set = demonstrations(TASK, args.expert, max(args.demos))
    demo_scores = scores(demo_set)
    steps = np.array([success_step(goal_distances(e)) for e in demo_set])
    full_steps = len(demo_set[0].actions[SPEAKER])
    print(
        f"{args.expert} demonstrations ({len(demo_set)} episodes of {full_steps} steps): the fork would have ended "
        f"{int(np.sum(steps < full_steps))} of them early, after {np.median(steps):.0f} steps (median; "
        f"{steps.sum() / (len(steps) * full_steps):.0%} of the rows kept); team score mpe2 "
        f"{demo_scores['mpe2'].mean():.2f}, fork {demo_scores['fork'].mean():.2f}"
    )
    settings = [(t, k) for t in ("full", "cut") for k in ("mpe2", "fork")]
    rows: dict[int, dict[tuple[str, str], list[float]]] = {n: {s: [] for s in settings} for n in args.demos}
    head = " ".join(f"{t + ' ' + k:>9}" for t, k in settings)
    print(f"{'demos':>5} {'seed':>4} | BC trained on, scored by: {head} | expert, random (mpe2 / fork)")
    for seed in args.seeds:
        eval_seed = EVAL_SEED_OFFSET + seed
        expert = play(expert_policy(TASK, args.expert), args.episodes, eval_seed)
        rand = play("random", args.episodes, eval_seed)
        for n in args.demos:
            demos = demonstrations(TASK, args.expert, n)
            for trained_on, data in (("full", demos), ("cut", cut_at_success(demos))):
                model, _ = train_baseline("bc", TASK, data, seed, hp)
                bc = play(model, args.episodes, eval_seed)
                for k in ("mpe2", "fork"):
                    rows[n][(trained_on, k)].append(normalized_score(bc[k].mean(), rand[k].mean(), expert[k].mean()))
            values = " ".join(f"{rows[n][s][-1]:9.3f}" for s in settings)
            print(
                f"{n:>5} {seed:>4} | {'':>25} {values} | {expert['mpe2'].mean():.2f}, {rand['mpe2'].mean():.2f} / "
                f"{expert['fork'].mean():.2f}, {rand['fork'].mean():.2f}",
                flush=True,
            )
    print(f"\nBC normalized, mean [95% interval] over {len(args.seeds)} seeds ({args.expert} experts)")
    print(
        f"{'demos':>5} {'trained on':>10} {'scored by':>9} | {'mean':>24} | {'paired difference':>26} "
        f"{'from':>10} | paper's BC"
    )
    for n in args.demos:
        for s in settings:
            x = np.array(rows[n][s])
            i = mean_interval(x)
            mean = f"{i.mean:.3f} [{i.low:.3f}, {i.high:.3f}]"
            # the fork's scoring against mpe2's (same policy), and the cut demonstrations against the full ones
            # (same scoring)
            base = None if s == ("full", "mpe2") else ("full", "mpe2") if s[0] == "full" else ("full", s[1])
            diff, of = "", ""
            if base is not None:
                d = paired_difference(x, np.array(rows[n][base]))
                diff, of = f"{d.mean:+.3f} [{d.low:+.3f}, {d.high:+.3f}]", " ".join(base)
            print(f"{n:>5} {s[0]:>10} {s[1]:>9} | {mean:>24} | {diff:>26} {of:>10} | {PAPER_BC.get(n, '?')}")
    seconds = time.perf_counter() - start
    print(f"({seconds:.0f} s)")
    results = {
        "demonstrations": {
            "episodes": len(demo_set),
            "ended_early_by_the_fork": int(np.sum(steps < full_steps)),
            "team_score": {k: float(v.mean()) for k, v in demo_scores.items()},
        },
        "normalized": {str(n): {" ".join(s): rows[n][s] for s in settings} for n in args.demos},
        "seconds": seconds,
    }
    write_record("fork_scoring", vars(args), results, args.out)


if __name__ == "__main__":
    main()
