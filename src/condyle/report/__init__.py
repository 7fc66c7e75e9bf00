"""The paper reproduced in one call: every experiment, its figures and a report.

>>> from condyle.report import reproduce          # doctest: +SKIP
>>> report = reproduce("../shared/data", "condyle-report")   # doctest: +SKIP
>>> report.success, report.paths["html"]           # doctest: +SKIP
(True, PosixPath('condyle-report/report.html'))

See :func:`~condyle.report.runner.reproduce`; ``condyle reproduce`` is the
command line for it.
"""

from .paper import EXPERIMENTS, PUBLISHED
from .runner import Context, Experiment, Outcome, ReproduceReport, Result, Row, reproduce

__all__ = [
    "EXPERIMENTS",
    "PUBLISHED",
    "Context",
    "Experiment",
    "Outcome",
    "ReproduceReport",
    "Result",
    "Row",
    "reproduce",
]
