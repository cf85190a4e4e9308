"""The lead's view: progress, throughput, label quality and agreement (``labeltool progress``).

Pure cores: :mod:`~labeltool.review.progress` and :mod:`~labeltool.review.quality`; store
reads in :mod:`~labeltool.review.service`; CSV in :mod:`~labeltool.review.export`; charts in
:mod:`~labeltool.review.charts` (matplotlib is imported only when a chart is drawn).
"""

from labeltool.review.export import TABLES, report_table, rows_to_csv_text, save_report_csv
from labeltool.review.service import build_report, facts_to_report, load_facts

__all__ = ["TABLES", "build_report", "facts_to_report", "load_facts", "report_table", "rows_to_csv_text", "save_report_csv"]
