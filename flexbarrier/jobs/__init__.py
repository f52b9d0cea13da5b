"""The probabilistic jobs on a study: simulate, sensitivity, calibrate, select, report, batch.

Each returns a JSON-ready dict whose content depends only on the study and the seed, with
a separate ``provenance`` block; with ``out`` it also writes tables (CSV and Parquet) and
figures (PNG) -- through temporary files renamed into place, so a failed job leaves nothing
that looks complete.

One module a job (``simulate``, ``sensitivity``, ``calibrate``, ``select``, ``report``,
``batch``); what they share in ``engine`` (the engine's run of a study's model), ``rare_routes``
(the rare-event routes) and ``records`` (output records); their figures in ``plots`` (issue 11:
jobs.py had grown to 1,200 lines of six jobs, figures and an HTML template; issue 25 split its
``_common`` by what it held).
"""

from ..errors import CostNotice
from .batch import batch
from .calibrate import calibrate, calibrate_targets
from .options import RunOptions
from .records import QUANTILES, RATING_CAVEAT, undefined_note
from .report import report
from .risk import risk
from .select import select, select_targets
from .sensitivity import _sensitivity_sentence, confirm_tail, sensitivity
from .simulate import FORCE_LEVELS_KN, simulate

__all__ = ["CostNotice", "RunOptions", "simulate", "sensitivity", "calibrate", "calibrate_targets", "select",
           "select_targets", "batch", "report", "risk", "confirm_tail", "RATING_CAVEAT", "QUANTILES", "FORCE_LEVELS_KN",
           "undefined_note"]


_PRIVATE_USED_BY_TESTS = (_sensitivity_sentence,)
