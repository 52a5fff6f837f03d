"""How much the demonstrated speaker says about the goal: I(goal colour; message) in a coop-comm demonstration set.

    python benchmarks/speaker_information.py                       # the bundled sets of both experts
    python benchmarks/speaker_information.py --demos path/to/set.npz
    python benchmarks/speaker_information.py --model runs/mack-coop-comm.zip     # a trained MACK or MAGAIL speaker

The speaker of ``simple_speaker_listener`` observes only the goal landmark's colour (a one-hot of 3) and sends one
of 3 messages; the listener sees the message, not the goal. A speaker that communicates has I(goal; message) near
ln 3 = 1.099 nats (the analytic expert names the goal), one that does not has I near 0, and then no listener can
know which landmark to go to. For each set: the empirical message distribution given the goal over every
demonstrated step, the mutual information of that table (plug-in estimate, nats), and the speaker's conditional
entropy H(message | goal), which bounds from below the negative log-likelihood any BC of the speaker can reach.
For a model (``--model``), the table is its speaker's action probabilities for each of the 3 goals (the
speaker's observations of them as the game gives them, e.g. ``[0.65, 0.15, 0.15]``), with the goals equally
likely: the information its stochastic policy carries, exactly.
"""

from __future__ import annotations

import argparse

import numpy as np

from sb3_magail.data import load_demonstrations

SPEAKER = "speaker_0"


def goal_message_table(demos) -> np.ndarray:
    """Counts ``[goal, message]`` over every demonstrated step of the speaker."""
    if SPEAKER not in demos.agent_ids:
        raise SystemExit(f"these demonstrations have no {SPEAKER!r} (agents {list(demos.agent_ids)}): not coop-comm")
    table = np.zeros((3, 3))
    for episode in demos:
        goals = episode.observations[SPEAKER][:-1].argmax(axis=1)
        np.add.at(table, (goals, episode.actions[SPEAKER]), 1)
    return table


def policy_table(model, goals: np.ndarray | None = None) -> np.ndarray:
    """``[goal, message]`` weights of a trained model's speaker: its action probabilities given each goal, times 1/3.

    :param goals: the speaker's observation of each goal (:func:`goal_observations`, read off new games when not given)
    """
    import torch as th

    layout = model.agent_layout
    if SPEAKER not in layout.agent_ids:
        raise SystemExit(f"this model has no {SPEAKER!r} (agents {list(layout.agent_ids)}): not coop-comm")
    goals = goal_observations() if goals is None else goals
    with th.no_grad():
        probs = model.policy.group_networks(SPEAKER).distribution(th.as_tensor(goals)).distribution.probs
    return probs.cpu().numpy() / 3.0


def goal_observations(n_games: int = 64) -> np.ndarray:
    """The speaker's observation of each goal, row ``g`` for goal ``g``, read off the first observations of
    ``n_games`` batched games."""
    from sb3_magail.envs import make_vec_env

    venv = make_vec_env("coop-comm", n_envs=n_games, seed=0, backend="batched")
    speaker = venv.agent_layout.agent_ids.index(SPEAKER)
    seen = np.unique(venv.reset()[speaker :: venv.agent_layout.n_agents, :3], axis=0)
    venv.close()
    if len(seen) != 3 or sorted(seen.argmax(axis=1)) != [0, 1, 2]:
        raise RuntimeError(f"expected the 3 goal colours among the speaker's first observations, got {seen.tolist()}")
    return seen[np.argsort(seen.argmax(axis=1))].astype(np.float32)


def information(table: np.ndarray) -> tuple[float, float]:
    """``(I(goal; message), H(message | goal))`` in nats of a count table."""
    p = table / table.sum()
    goal, message = p.sum(axis=1, keepdims=True), p.sum(axis=0, keepdims=True)
    nonzero = p > 0
    mutual = float(np.sum(p[nonzero] * np.log(p[nonzero] / (goal @ message)[nonzero])))
    conditional = float(-np.sum(p[nonzero] * np.log((p / goal)[nonzero])))
    return max(0.0, mutual), max(0.0, conditional)  # (rounding makes a deterministic speaker's H about -1e-16)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--demos", nargs="*", default=None, help=".npz demonstration files (default: the bundled sets)")
    parser.add_argument("--model", nargs="*", default=None, help="MACK or MAGAIL .zip files: their speakers' policies")
    args = parser.parse_args(argv)
    if args.model:
        from sb3_magail.models import load_model

        print(f"ln 3 = {np.log(3):.4f} nats")
        goals = goal_observations()
        for path in args.model:
            table = policy_table(load_model(path), goals)
            mutual, conditional = information(table)
            print(f"\n{path}: I(goal; message) = {mutual:.4f} nats, H(message | goal) = {conditional:.4f} nats")
            _print_table(table)
        return
    if args.demos:
        sets = [(path, load_demonstrations(path)) for path in args.demos]
    else:
        sets = [
            ("bundled coop-comm, analytic expert", load_demonstrations("coop-comm")),
            ("bundled coop-comm, MACK expert", load_demonstrations("coop-comm", expert="mack")),
        ]
    print(f"ln 3 = {np.log(3):.4f} nats")
    for name, demos in sets:
        table = goal_message_table(demos)
        mutual, conditional = information(table)
        print(f"\n{name}: {len(demos)} episodes, {int(table.sum())} speaker steps")
        print(f"I(goal; message) = {mutual:.4f} nats, H(message | goal) = {conditional:.4f} nats")
        _print_table(table)


def _print_table(table: np.ndarray) -> None:
    """The message distribution given each goal."""
    print("| goal | message 0 | message 1 | message 2 |")
    print("| ---: | ---: | ---: | ---: |")
    for g, row in enumerate(table / table.sum(axis=1, keepdims=True)):
        print(f"| {g} | " + " | ".join(f"{x:.3f}" for x in row) + " |")


if __name__ == "__main__":
    main()
