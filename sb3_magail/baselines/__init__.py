"""The paper's baselines on top of the ``imitation`` library: behaviour cloning and per-agent GAIL.

``imitation`` is optional: ``pip install 'sb3-magail[baselines]'`` and then
``pip install --no-deps imitation==1.0.1`` (its own pins conflict with gymnasium 1.x). It is imported only
when a baseline trains.

>>> from sb3_magail.baselines import BC
>>> from sb3_magail.evaluation import evaluate
>>> bc = BC("coop-comm", seed=0).learn()  # the bundled 200 demonstrations
>>> evaluate(bc, "coop-comm", n_episodes=100).team_mean  # doctest: +SKIP
"""

from sb3_magail.baselines.bc import BC, DEFAULT_BC_BATCHES
from sb3_magail.baselines.common import DEFAULT_DEMO_EPISODES, MultiAgentBaseline
from sb3_magail.baselines.gail import DEFAULT_GAIL_TIMESTEPS, GAIL
from sb3_magail.baselines.single_agent import SingleAgentView

__all__ = [
    "BC",
    "DEFAULT_BC_BATCHES",
    "DEFAULT_DEMO_EPISODES",
    "DEFAULT_GAIL_TIMESTEPS",
    "GAIL",
    "MultiAgentBaseline",
    "SingleAgentView",
]
