"""Certificate reports: ``verify report CERT.json --out DIR`` writes ``DIR/index.html`` with PNG figures.

Stage ``report`` of the pipeline (after ``check``)::

    certificate --data--> Subject --analysis--> regions, V~, Z_K, boundary, ray cast, simulations
                                  --figures---> fig_*.png (matplotlib, imported only here)
                                  --html------> index.html (inline CSS, no script, no external URL)

Modules: :mod:`~verify.report.data` (reading a certificate; its box trees are decoded by
:mod:`verify.certify.boxtree`),
:mod:`~verify.report.analysis` (the computations, each skippable with a reason),
:mod:`~verify.report.geometry` (clipping and slicing for drawing), :mod:`~verify.report.figures`,
:mod:`~verify.report.html`, :mod:`~verify.report.render` (writing the directory) and
:mod:`~verify.cli.report` (the ``report`` and ``audit`` subcommands).
"""

from verify.certify.boxtree import BoxTree, decode_box_tree
from verify.report.data import Subject, read_certificate, subject_from_certificate
from verify.report.render import ReportResult, report_certificate, write_report

__all__ = [
    "BoxTree",
    "ReportResult",
    "Subject",
    "decode_box_tree",
    "read_certificate",
    "report_certificate",
    "subject_from_certificate",
    "write_report",
]
