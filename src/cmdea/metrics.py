"""Accuracy measures of estimated CA mortar disengagement degrees against the true ones.

``true`` and ``estimate`` are arrays of the same shape holding one disengagement degree
d_i in [0, 1] per 0.65 m CA mortar unit (0: fully attached, 1: fully disengaged); N is the
number of units (the array size).

* :func:`error_E` is the paper's Eq. 13 exactly as printed, E = sqrt(sum (d_i - d~_i)^2) / N.
  It divides by N, not sqrt(N), so it equals the RMS error per unit divided by sqrt(N):
  E = 8.1e-4 with N = 100 is an RMS error of 0.0081. Use it to compare with the paper.
* :func:`rms_error` is the RMS error per unit, sqrt(mean (d_i - d~_i)^2) = E sqrt(N).
* :func:`detection_scores` treats "damaged" (d > threshold, strictly) as a binary label.
  Precision = TP / (TP + FP) over the units the estimate flags; recall = TP / (TP + FN) over
  the truly damaged units. The empty cases are defined vacuously: precision = 1.0 when
  nothing is flagged (no false alarm was raised) and recall = 1.0 when nothing is damaged
  (no damage was missed). Hence an all-healthy track estimated all-healthy scores (1, 1), and
  an estimate that flags nothing on a damaged track scores (1, 0).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "DETECTION_THRESHOLD",
    "detection_scores",
    "error_E",
    "max_abs_error",
    "rms_error",
    "summarize",
]

# A unit counts as damaged when d exceeds this: the default of ``cmdea estimate --threshold``
# and the value of ``detection_threshold`` in config/config.yaml (a test keeps them equal).
DETECTION_THRESHOLD = 0.05


def _pair(true: ArrayLike, estimate: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(true, dtype=float)
    e = np.asarray(estimate, dtype=float)
    if e.shape != t.shape:
        raise ValueError(f"estimate has shape {e.shape}, but true has shape {t.shape}")
    if t.size == 0:
        raise ValueError("true and estimate are empty: at least one unit is needed")
    return t, e


def error_E(true: ArrayLike, estimate: ArrayLike) -> float:
    """Paper Eq. 13: ``sqrt(sum((true - estimate)**2)) / N`` with N the number of units."""
    t, e = _pair(true, estimate)
    return float(np.sqrt(np.sum((t - e) ** 2)) / t.size)


def rms_error(true: ArrayLike, estimate: ArrayLike) -> float:
    """RMS error per unit, ``sqrt(mean((true - estimate)**2))`` (= E sqrt(N))."""
    t, e = _pair(true, estimate)
    return float(np.sqrt(np.mean((t - e) ** 2)))


def max_abs_error(true: ArrayLike, estimate: ArrayLike) -> float:
    """Largest absolute error of any unit."""
    t, e = _pair(true, estimate)
    return float(np.max(np.abs(t - e)))


def detection_scores(
    true: ArrayLike, estimate: ArrayLike, threshold: float = DETECTION_THRESHOLD
) -> tuple[float, float]:
    """(precision, recall) of flagging damaged units, damaged meaning ``d > threshold``.

    Precision is 1.0 when no unit is flagged, recall is 1.0 when no unit is damaged.
    """
    t, e = _pair(true, estimate)
    if not np.isfinite(threshold):
        raise ValueError(f"threshold must be finite, got {threshold!r}")
    damaged = t > threshold
    flagged = e > threshold
    hits = int(np.count_nonzero(damaged & flagged))
    n_flagged = int(np.count_nonzero(flagged))
    n_damaged = int(np.count_nonzero(damaged))
    precision = hits / n_flagged if n_flagged else 1.0
    recall = hits / n_damaged if n_damaged else 1.0
    return precision, recall


def summarize(
    true: ArrayLike, estimate: ArrayLike, threshold: float = DETECTION_THRESHOLD
) -> dict[str, float]:
    """All measures in one dict: E, rms_error, max_abs_error, precision, recall."""
    precision, recall = detection_scores(true, estimate, threshold)
    return {
        "E": error_E(true, estimate),
        "rms_error": rms_error(true, estimate),
        "max_abs_error": max_abs_error(true, estimate),
        "precision": precision,
        "recall": recall,
    }
