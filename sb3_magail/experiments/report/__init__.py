"""The report of a results directory: its records and statistics (``results``), the tables (``tables``), the figure
(``figure``), the commands behind the records (``sessions``) and the page (``pages``: ``report.md``, and the
section ``reproduce --doc`` writes into another page).
"""

from sb3_magail.experiments.report.pages import render, update_doc, utc_now, write_report
from sb3_magail.experiments.report.results import FIGURE, REPORT, Results, met_verdict, paired
from sb3_magail.experiments.report.sessions import cell_count, cells_by_command, command_lines, day_span, unique_runs
from sb3_magail.experiments.report.tables import (
    cooperative_table,
    crossplay_table,
    multiwalker_table,
    paired_table,
    recovery_table,
    references_table,
    timing_table,
)

__all__ = [
    "FIGURE",
    "REPORT",
    "Results",
    "cell_count",
    "cells_by_command",
    "command_lines",
    "cooperative_table",
    "crossplay_table",
    "day_span",
    "met_verdict",
    "multiwalker_table",
    "paired",
    "paired_table",
    "recovery_table",
    "references_table",
    "render",
    "timing_table",
    "unique_runs",
    "update_doc",
    "utc_now",
    "write_report",
]
