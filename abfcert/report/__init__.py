"""HTML safety reports: figures (matplotlib, Agg) and one self-contained page (jinja2).

:func:`render_report` turns a certificate statement, optionally with its candidate, into one
HTML file that opens with the verdict and never claims more than the certificate;
:func:`report_from_envelope` does the same from signed certificate bytes. This side of the
wall imports no learner, torch or gymnasium.
"""

from __future__ import annotations

from abfcert.report.evaluation import EvaluationView, evaluation_view, read_evaluation
from abfcert.report.files import open_envelope, regenerate, report_from_envelope, report_from_files
from abfcert.report.monitor import MonitorView
from abfcert.report.render import MAX_REPORT_BYTES, ReportInfo, render_html, render_report
from abfcert.report.signature import SignatureInfo

__all__ = [
    "MAX_REPORT_BYTES",
    "EvaluationView",
    "MonitorView",
    "ReportInfo",
    "SignatureInfo",
    "evaluation_view",
    "open_envelope",
    "read_evaluation",
    "regenerate",
    "render_html",
    "render_report",
    "report_from_envelope",
    "report_from_files",
]
