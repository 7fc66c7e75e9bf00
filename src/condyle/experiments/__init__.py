"""The paper's experiments, each as a function returning a result object.

The report (``condyle reproduce``) and the tests call these; each module
runs one experiment end to end from its inputs.
"""

from .dip import DIPExperiment, run_dip_experiment

__all__ = ["DIPExperiment", "run_dip_experiment"]
