"""The paper's experiments as one resumable grid (``sb3-magail reproduce``).

- :mod:`~sb3_magail.experiments.grid`: the methods, the cells and the grid (and which cells share one BC);
- :mod:`~sb3_magail.experiments.configs`: what each method is trained with, from ``zoo_configs/``;
- :mod:`~sb3_magail.experiments.cells`: what one cell does (train, evaluate, reward recovery, cross-play);
- :mod:`~sb3_magail.experiments.run`: :func:`reproduce` and its time estimates; ``backends``: where cells run;
- :mod:`~sb3_magail.experiments.store`: the results directory; ``report``: its report, figure and pages;
- :mod:`~sb3_magail.experiments.provenance`: what every record and generated page says of where it came from.
"""

from sb3_magail.experiments.grid import build_grid
from sb3_magail.experiments.report import write_report
from sb3_magail.experiments.run import budgets, estimator, reproduce, time_by_method, time_finished

__all__ = ["budgets", "build_grid", "estimator", "reproduce", "time_by_method", "time_finished", "write_report"]
