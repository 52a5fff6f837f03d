"""The report of a results directory: its records and statistics (``results``), the tables (``tables``), the figure
(``figure``), the commands behind the records (``sessions``) and the page (``pages``: ``report.md``, and the
section ``reproduce --doc`` writes into another page).
"""

from sb3_magail.experiments.report.pages import render, update_doc, write_report
from sb3_magail.experiments.report.results import FIGURE, REPORT, Results, paired
from sb3_magail.experiments.report.sessions import cell_count, cells_by_command, day_span, unique_runs
from sb3_magail.experiments.report.tables import timing_table

__all__ = [
    "FIGURE",
    "REPORT",
    "Results",
    "cell_count",
    "cells_by_command",
    "day_span",
    "paired",
    "render",
    "timing_table",
    "unique_runs",
    "update_doc",
    "write_report",
]
