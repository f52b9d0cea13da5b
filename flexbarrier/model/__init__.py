"""The model pipeline of a study (issue 25): Plan -> Evaluate -> Judge -> named outputs.

- :mod:`~flexbarrier.model.plan`: the rung (:class:`Level`), mechanisms, fixed inputs and
  barrier variants (the scene's, then each candidate with its own height, curve, rating and
  force capacity), resolved once per study and candidate list;
- :mod:`~flexbarrier.model.evaluate`: one batch through the physics, once, into an
  :class:`Evaluation` (the stages that call the physics are in :mod:`~flexbarrier.model.stages`);
- :mod:`~flexbarrier.model.judge`: each candidate's failure, margin and modes (numpy only);
- :mod:`~flexbarrier.model.outputs`: the registry of output names, units and families;
- :mod:`~flexbarrier.model.pipeline`: :func:`run`, the one call per batch.
"""

from ..physics._common import limit_names
from ..physics.mechanisms import FORCE_MECHANISMS, MECHANISMS, PILEUP_FORMS
from .evaluate import DirectDynamic, Evaluation, SurrogateDynamic, evaluate, full_inputs, peak_row, raw_names
from .judge import Verdict, judge
from .outputs import OUTPUTS, Output, candidate_key, name, spec
from .pipeline import evaluate_level, named_outputs, run
from .plan import TIES, DynamicRun, Level, Plan, Variant, plan, untie
from .stages import LEDGER, LOAD_CASES

#: The mechanism facts (id, title, equations, pile-up form, marchable, gives a force) and the
#: limit codes' names, for the layers above: they read the registry through the model.
__all__ = ["MECHANISMS", "FORCE_MECHANISMS", "PILEUP_FORMS", "limit_names",
           "Level", "Variant", "DynamicRun", "Plan", "plan", "TIES", "untie", "full_inputs",
           "Evaluation", "evaluate", "DirectDynamic", "SurrogateDynamic", "raw_names", "peak_row",
           "Verdict", "judge", "OUTPUTS", "Output", "candidate_key", "name", "spec",
           "named_outputs", "run", "evaluate_level", "LEDGER", "LOAD_CASES"]
