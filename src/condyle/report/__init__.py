"""The paper reproduced in one call: every experiment, its figures and a report.

::

    from condyle.report import reproduce
    report = reproduce("../shared/data", "condyle-report")
    report.success, report.message, report.paths["html"]

:func:`~condyle.report.runner.reproduce` runs the experiments of
:data:`~condyle.report.runner.EXPERIMENTS` in the paper's order, each in its
own ``try``, and writes ``report.md``, ``report.html`` (self-contained),
``results.json`` and the figures; ``condyle reproduce`` is its command line.
"""

from .paper import PUBLISHED
from .results import Context, Experiment, Outcome, ReproduceReport, Result, Row
from .runner import EXPERIMENTS, reproduce

__all__ = ["EXPERIMENTS", "PUBLISHED", "Context", "Experiment", "Outcome", "ReproduceReport",
           "Result", "Row", "reproduce"]
