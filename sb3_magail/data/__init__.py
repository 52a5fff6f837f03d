"""Expert demonstrations: the episode and dataset types, collection, ``.npz`` files, conversions.

>>> from sb3_magail.data import load_demonstrations
>>> demos = load_demonstrations("coop-comm", n_episodes=200)  # the bundled set's first 200 episodes
>>> len(demos), demos.agent_ids
(200, ('speaker_0', 'listener_0'))
"""

from sb3_magail.data.collect import collect_demonstrations
from sb3_magail.data.convert import (
    FlatDemonstrations,
    to_flat_arrays,
    to_imitation_trajectories,
    to_imitation_transitions,
)
from sb3_magail.data.demonstrations import (
    DemonstrationError,
    DemonstrationMetadata,
    Demonstrations,
    MultiAgentEpisode,
    space_from_json,
    space_to_json,
)
from sb3_magail.data.io import BUNDLED_DIR, bundled_path, check_compatible, load_demonstrations, save_demonstrations
from sb3_magail.data.transforms import subsample_demonstrations, without_actions

__all__ = [
    "BUNDLED_DIR",
    "DemonstrationError",
    "DemonstrationMetadata",
    "Demonstrations",
    "FlatDemonstrations",
    "MultiAgentEpisode",
    "bundled_path",
    "check_compatible",
    "collect_demonstrations",
    "load_demonstrations",
    "save_demonstrations",
    "space_from_json",
    "space_to_json",
    "subsample_demonstrations",
    "to_flat_arrays",
    "to_imitation_trajectories",
    "to_imitation_transitions",
    "without_actions",
]
