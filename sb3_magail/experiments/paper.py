"""The paper's numbers (Song et al., "Multi-Agent Generative Adversarial Imitation Learning", NeurIPS 2018).

Cooperative tasks: normalized scores ``(R - R_random) / (R_expert - R_random)`` computed from the paper's tables of
raw rewards (its Figure 2 plots them), by method and number of demonstrations. Competitive tasks (its Table 2):
the agent side's reward in cross-play, "BC agent against the method's adversary" and "the method's agent against
the BC adversary", at 200 demonstrations. The paper's environments are a fork of the particle environments with
other reward details, so raw competitive values are compared by direction and ordering, not by value.
"""

from __future__ import annotations

#: normalized score by task, method, number of demonstrations
NORMALIZED = {
    "coop-nav": {
        "bc": {100: 0.62, 200: 0.74, 300: 0.81, 400: 0.89},
        "gail": {100: 0.64, 200: 0.78, 300: 0.86, 400: 0.95},
        "centralized": {100: 0.71, 200: 0.92, 300: 0.93, 400: 0.98},
        "decentralized": {100: 0.68, 200: 0.89, 300: 0.91, 400: 0.98},
    },
    "coop-comm": {
        "bc": {100: 0.73, 200: 0.88, 300: 0.91, 400: 0.93},
        "gail": {100: 0.75, 200: 0.91, 300: 0.92, 400: 0.94},
        "centralized": {100: 0.83, 200: 0.98, 300: 0.98, 400: 0.99},
        "decentralized": {100: 0.78, 200: 0.97, 300: 0.97, 400: 0.98},
    },
}

#: Table 2, agent reward: (BC agent vs method's adversary, method's agent vs BC adversary); BC vs BC for "bc"
CROSS_PLAY = {
    "predator-prey": {
        "bc": (-93.20, -93.20),
        "gail": (-93.71, -90.55),
        "centralized": (-93.75, -91.36),
        "decentralized": (-95.22, -85.00),
        "zero-sum": (-95.48, -89.4),
    },
    "keep-away": {
        "bc": (24.22, 24.22),
        "gail": (24.04, 26.22),
        "centralized": (23.28, 26.61),
        "decentralized": (23.56, 28.73),
        "zero-sum": (23.19, 27.80),
    },
}

#: joint environment steps of one MAGAIL run in the authors' code
BUDGET = 5.5e7

#: the multiwalker experiment (section 5.2; 10 demonstrations, imitation on bumpy ground from flat-ground
#: demonstrations): (failure rate, reward) by method; the paper reports BC and centralized MAGAIL only. Its reward
#: comes from the authors' multiwalker fork and is not on our scale; failure rates are comparable in kind
MULTIWALKER = {"bc": (0.398, 1.26), "centralized": (0.262, 26.57)}
