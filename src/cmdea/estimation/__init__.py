"""CMDEA: the disengagement degrees from the measured front-wheel acceleration.

Three estimators share one objective, the sum of squared differences between simulated and
measured wheel acceleration (paper Eq. 11) over the samples a step compares, and one view of
the pass (:mod:`cmdea.estimation.windows`: the units' positions, the sample windows and the
simulations from a carried state):

``improved`` (:mod:`cmdea.estimation.phased`)
    The paper's CMDEA (Sec. 3.3): phases of a few units, two estimated at a time by a GA
    that starts from the healthy prior, each phase from the state the previous one handed over.
``regular`` (:mod:`cmdea.estimation.regular`)
    The paper's baseline (Table 4): one GA over all units at once and the whole pass.
``refined`` (:mod:`cmdea.estimation.refined`)
    Ours: the improved estimate, then a bounded Levenberg-Marquardt fit of all units at once
    over the whole pass with a coloured batched Jacobian, and the prior for healthy mortar by
    stepwise chi-square tests.

The physics is a :class:`cmdea.model.CoupledModel`; every population is simulated in one
batched call over just the samples its step needs.
"""

from cmdea.estimation.estimator import METHODS, STARTS_FROM_IMPROVED, Estimator
from cmdea.estimation.options import EstimationOptions, EstimationResult, PhaseRecord, Progress

__all__ = [
    "METHODS",
    "STARTS_FROM_IMPROVED",
    "EstimationOptions",
    "EstimationResult",
    "Estimator",
    "PhaseRecord",
    "Progress",
]
