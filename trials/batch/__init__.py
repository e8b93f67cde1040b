"""Many trials: sweeps over seeds and settings on local processes or Ray, their tables and
robustness curves (``loomlab batch``, :func:`run_batch`)."""

from trials.batch.keys import SweepKeyError, parse_set, product
from trials.batch.runner import BatchError, BatchResult, run_batch

__all__ = ["BatchError", "BatchResult", "SweepKeyError", "parse_set", "product", "run_batch"]
