"""How much of one generator update is signal? The policy gradient's agreement across independent rollouts.

From a task's cached BC start (``benchmarks/generator_oracle.py``'s cache; ``--bc-seed``) with a variant's keywords
laid over the task's base in ``benchmarks/_oracle_variants.py`` (``STUDY_BASE``, the zoo entry the records were run
on), the critic is warmed up on the environment's reward
(``reward="env"``, the variant's critic-only updates), then ``--rollouts`` independent rollouts are collected at the
same parameters. For each rollout and each advantage estimator (GAE lambda, each agent's own reward or the game's
mean reward), the plain policy-gradient direction of the actor is computed from the same samples, and the K-FAC step
MAGAIL would take (its ``train()``, then undone). Two estimates of one gradient agree, in expectation, in proportion
to their signal: for ``g + noise`` the cosine of two independent estimates is about ``|g|^2 / (|g|^2 + |noise|^2)``.
So the study reports, per estimator:

- the mean pairwise cosine of the rollouts' directions (the signal's share of one estimate's squared norm);
- the cosine of each rollout's direction with the mean of the others (leave-one-out);
- the cosine of the estimator's mean direction with the mean direction of lambda 1 (the unbiased estimate, up to the
  critic's time-limit bootstrap), a reading of the bias a lambda below 1 brings from the critic.

::

    python -m studies.generator_snr --task coop-nav --variant huge-kl01-own --rollouts 8
    python -m studies.generator_snr --table --doc docs/generator.md

One thread. Each run writes a record under ``studies/records/`` (``generator_snr-*.json``); ``--table`` prints the
records' table and, with ``--doc``, splices it into the page's ``generator-snr`` section.
"""

from __future__ import annotations

import argparse
import copy
import itertools
import json
import os
import sys
import time
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402
import torch as th  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from stable_baselines3.common.callbacks import CallbackList  # noqa: E402
from stable_baselines3.common.logger import configure  # noqa: E402

from benchmarks import generator_oracle as oracle  # noqa: E402  (its variants and its BC cache)
from sb3_magail import MAGAIL  # noqa: E402
from sb3_magail.common.config import split_env_keys  # noqa: E402
from sb3_magail.common.pages import replace_section  # noqa: E402
from sb3_magail.data import load_demonstrations  # noqa: E402
from sb3_magail.envs import make_vec_env  # noqa: E402
from studies._record import RECORDS, write_record  # noqa: E402

#: (name, GAE lambda, team reward)
ESTIMATORS = (
    ("own, lambda 1", 1.0, False),
    ("own, lambda 0.95", 0.95, False),
    ("own, lambda 0.9", 0.9, False),
    ("own, lambda 0.8", 0.8, False),
    ("team, lambda 1", 1.0, True),
    ("team, lambda 0.9", 0.9, True),
)
SECTION = "generator-snr"


def build(args) -> MAGAIL:
    # the base the oracle's variants are laid over (the entry the records were run on), not the live zoo entry
    hp = copy.deepcopy(oracle.STUDY_BASE[args.task])
    hp.update(oracle.VARIANTS[args.variant])
    env, hp = split_env_keys(hp)
    hp.pop("demonstrations", None)
    demos = load_demonstrations(args.task, n_episodes=args.demos)
    venv = make_vec_env(args.task, n_envs=env.n_envs, seed=args.seed, backend=env.backend)
    model = MAGAIL("MlpPolicy", venv, demonstrations=demos, reward="env", seed=args.seed, **hp)
    model.set_logger(configure(None, [""]))
    if model.bc_pretrain_steps > 0:
        bc = {k: hp.get(k, getattr(model, k, None)) for k in oracle.BC_KEYS}
        key = oracle.cache_key(args.task, args.demos, args.bc_seed, bc)
        path = args.cache / f"bc-{args.task}-{args.demos}-s{args.bc_seed}-{key}.pt"
        if not path.exists():
            raise SystemExit(
                f"no cached BC start at {path}: run python benchmarks/generator_oracle.py run --task {args.task} "
                f"--variants {args.variant} --seeds {args.bc_seed} --bc-only first"
            )
        model.policy.load_state_dict(th.load(path, weights_only=True))
        model.bc_done = True
    model.set_random_seed(args.seed)
    model._setup_learn(total_timesteps=1)  # SB3's reset of the games; a variant without warm-up measures right here
    return model


def actor_parameters(model: MAGAIL) -> list[th.nn.Parameter]:
    return [p for nets in model.policy.group_nets for p in nets.actor_parameters()]


def plain_direction(model: MAGAIL, advantages: th.Tensor) -> th.Tensor:
    """The ascent direction ``E[A grad log pi]`` of every group's actor, flattened (the loss MACK's ``train()``
    differentiates, without its value and regularizer terms)."""
    obs = model.rollout_samples()[0]
    policy_actions = model.rollout_policy_actions()
    n_rows = advantages.shape[0]
    loss = 0.0
    for g, (members, nets) in enumerate(zip(model.policy.groups, model.policy.group_nets)):
        dist = nets.distribution(model.policy.group_observations(obs, g))
        log_prob = dist.log_prob(model.policy._group_actions(policy_actions, n_rows, g))
        loss = loss - (advantages[:, list(members)].reshape(-1) * log_prob).mean()
    params = actor_parameters(model)
    return th.cat([-grad.flatten() for grad in th.autograd.grad(loss, params)])


def directions(model: MAGAIL) -> dict[str, th.Tensor]:
    """One fresh rollout's directions: the plain gradient of every estimator and MAGAIL's K-FAC step."""
    callback = CallbackList([])
    callback.init_callback(model)
    model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
    model._relabel_rewards()  # the environment's rewards (reward="env") plus the time-limit bootstrap
    buf = model.rollout_buffer
    n_agents = model.agent_layout.n_agents
    n_rows = buf.buffer_size * model.n_games
    rewards = buf.rewards.copy()
    last_values, dones = model._rollout_last
    out = {}
    for name, lam, team in ESTIMATORS:
        r = rewards.copy()
        if team:  # every agent of a game on the game's mean reward (the bootstrap stays each agent's own)
            own = (rewards - model._rollout_bootstrap).reshape(buf.buffer_size, -1, n_agents)
            r = np.repeat(own.mean(-1, keepdims=True), n_agents, -1).reshape(r.shape) + model._rollout_bootstrap
        buf.rewards[:] = r
        buf.gae_lambda = lam
        buf.compute_returns_and_advantage(last_values=last_values, dones=dones)
        out[name] = plain_direction(model, th.as_tensor(buf.advantages.reshape(n_rows, n_agents)))
    buf.rewards[:] = rewards
    buf.gae_lambda = model.gae_lambda
    buf.compute_returns_and_advantage(last_values=last_values, dones=dones)
    params = actor_parameters(model)
    before = [p.detach().clone() for p in params]
    state = copy.deepcopy(model.policy.state_dict())
    optimizer = copy.deepcopy(model.policy.optimizer.state_dict())
    n_updates = model._n_updates
    model.train()
    out[f"K-FAC step (lambda {model.gae_lambda:g})"] = th.cat(
        [(p.detach() - b).flatten() for p, b in zip(params, before)]
    )
    model.policy.load_state_dict(state)
    model.policy.optimizer.load_state_dict(optimizer)
    model._n_updates = n_updates
    return out


def cosine(x: th.Tensor, y: th.Tensor) -> float:
    return float(th.nn.functional.cosine_similarity(x, y, dim=0))


def run(args) -> None:
    th.set_num_threads(1)
    start = time.perf_counter()
    model = build(args)
    warmup = model.vf_warmup_updates * model.n_steps * model.n_games
    if warmup:
        model.learn(warmup)  # critic-only updates: the actor is the BC start's
    per_rollout = [directions(model) for _ in range(args.rollouts)]
    reference = sum(d["own, lambda 1"] for d in per_rollout) / len(per_rollout)
    results = {}
    for name in per_rollout[0]:
        vs = [d[name] for d in per_rollout]
        mean = sum(vs) / len(vs)
        results[name] = {
            "pairwise": float(np.mean([cosine(x, y) for x, y in itertools.combinations(vs, 2)])),
            "leave_one_out": float(np.mean([cosine(vs[i], sum(vs[:i] + vs[i + 1 :])) for i in range(len(vs))])),
            "mean_vs_lambda1": cosine(mean, reference),
        }
        print(f"{name:28s} " + "  ".join(f"{k} {v:+.3f}" for k, v in results[name].items()), flush=True)
    write_record(
        "generator_snr",
        {
            "task": args.task,
            "demos": args.demos,
            "variant": args.variant,
            "keywords": oracle.VARIANTS[args.variant],
            "seed": args.seed,
            "bc_seed": args.bc_seed,
            "rollouts": args.rollouts,
            "samples_per_rollout": model.n_steps * model.n_games,
            "warmup_steps": warmup,
        },
        {"estimators": results, "seconds": round(time.perf_counter() - start, 1)},
    )


def table() -> str:
    records = [json.loads(p.read_text()) for p in sorted(RECORDS.glob("generator_snr-*.json"))]
    lines = [
        "| task | variant | joint samples per rollout | rollouts | estimator | pairwise cosine | cosine with the "
        "mean of the others | mean direction vs lambda 1's |",
        "| --- | --- | ---: | ---: | --- | ---: | ---: | ---: |",
    ]
    seen = set()
    for r in records:
        a = r["args"]
        for name, v in r["results"]["estimators"].items():
            # the plain gradients depend only on the rollouts: a record whose rollouts repeat an earlier one's (a
            # K-FAC keyword that acts after the warm-up's cold steps) shows its own K-FAC row only
            key = (a["task"], a["seed"], a["samples_per_rollout"], a["rollouts"], name, json.dumps(v, sort_keys=True))
            if key in seen:
                continue
            seen.add(key)
            lines.append(
                f"| {a['task']} | {a['variant']} | {a['samples_per_rollout']} | {a['rollouts']} | {name} "
                f"| {v['pairwise']:+.3f} | {v['leave_one_out']:+.3f} | {v['mean_vs_lambda1']:+.3f} |"
            )
    lines += ["", "Generated by `python -m studies.generator_snr --table --doc docs/generator.md` from the records."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="coop-nav")
    parser.add_argument("--demos", type=int, default=200)
    parser.add_argument("--variant", default="huge-kl01-own", choices=sorted(oracle.VARIANTS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--bc-seed", type=int, default=0)
    parser.add_argument("--rollouts", type=int, default=8)
    parser.add_argument("--cache", type=Path, default=ROOT / "runs" / "generator-cache")
    parser.add_argument("--table", action="store_true", help="print the records' table instead of running")
    parser.add_argument("--doc", type=Path, help="with --table: splice it into this page's generator-snr section")
    args = parser.parse_args(argv)
    if args.rollouts < 2:
        parser.error("--rollouts must be at least 2 (the study compares independent rollouts)")
    if args.table:
        text = table()
        print(text)
        if args.doc:
            replace_section(args.doc, SECTION, text)
        return
    run(args)


if __name__ == "__main__":
    main()
