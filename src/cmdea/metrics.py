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
    "d90_empirical",
    "d90_fit",
    "damaged_bias_rms",
    "detection_scores",
    "error_E",
    "false_alarms",
    "interval_coverage",
    "localisation_errors",
    "max_abs_error",
    "pod_by_degree",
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


# --- Detection metrics of a field study (what an asset manager reads) ----------------------
#
# All take per-unit arrays: ``true`` degrees and ``estimate`` degrees (d in [0, 1]), one per
# 0.65 m CA mortar unit, possibly the concatenation of several passes or realisations. A unit
# is healthy when its true degree is exactly 0, damaged when it is > 0, and flagged when its
# estimate exceeds ``threshold`` (strictly), as in :func:`detection_scores`.


def false_alarms(
    true: ArrayLike, estimate: ArrayLike, threshold: float = 0.05, unit_length_m: float = 0.65
) -> dict[str, float]:
    """False alarms on healthy track: ``{"count", "km", "per_km"}``.

    count: healthy units (true == 0) flagged (estimate > threshold); km: the healthy length
    they were counted over, n_healthy x unit_length_m / 1000; per_km = count / km (nan when
    no unit is healthy).
    """
    t, e = _pair(true, estimate)
    healthy = t == 0.0
    count = int(np.count_nonzero(healthy & (e > threshold)))
    km = float(np.count_nonzero(healthy)) * float(unit_length_m) / 1000.0
    return {"count": count, "km": km, "per_km": count / km if km > 0 else float("nan")}


def pod_by_degree(
    true: ArrayLike, estimate: ArrayLike, bins: ArrayLike, threshold: float = 0.05
) -> dict[str, np.ndarray]:
    """Probability of detection of damaged units by true degree, in bins.

    ``bins``: increasing bin edges of the true degree; a unit falls in [edge_i, edge_i+1)
    (the last bin closed). Returns ``{"edges", "count", "detected", "pod"}`` with pod =
    detected / count per bin (nan for an empty bin). Healthy units are not counted.
    """
    t, e = _pair(true, estimate)
    edges = np.asarray(bins, dtype=float)
    if edges.ndim != 1 or edges.size < 2 or np.any(np.diff(edges) <= 0):
        raise ValueError("bins: must be at least two increasing bin edges")
    damaged = t > 0.0
    idx = np.clip(np.searchsorted(edges, t[damaged], side="right") - 1, 0, edges.size - 2)
    inside = (t[damaged] >= edges[0]) & (t[damaged] <= edges[-1])
    hit = e[damaged] > threshold
    count = np.bincount(idx[inside], minlength=edges.size - 1)
    detected = np.bincount(idx[inside], weights=hit[inside], minlength=edges.size - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        pod = np.where(count > 0, detected / np.maximum(count, 1), np.nan)
    return {"edges": edges, "count": count, "detected": detected.astype(int), "pod": pod}


def d90_empirical(true: ArrayLike, estimate: ArrayLike, threshold: float = 0.05) -> float:
    """Smallest true degree d such that, for every damaged degree d' >= d, at least 90 % of
    the damaged units with true degree >= d' are flagged ("90 % of the damage at or above
    this degree is found, and stays found above it"). nan when no damaged unit, inf when even
    the largest degrees are detected less than 90 % of the time.

    A distribution-free companion of :func:`d90_fit`, usable when hits and misses are
    separated (then the hit/miss fit has no finite maximum-likelihood estimate).
    """
    t, e = _pair(true, estimate)
    damaged = t > 0.0
    if not damaged.any():
        return float("nan")
    order = np.argsort(-t[damaged], kind="stable")
    degrees = t[damaged][order]
    hits = (e[damaged] > threshold)[order]
    share = np.cumsum(hits) / np.arange(1, degrees.size + 1)  # share among degrees >= d_k
    # Units of equal degree enter together: judge each degree with all its ties included.
    last_of_tie = np.r_[degrees[1:] != degrees[:-1], True]
    ok = share[last_of_tie] >= 0.9
    tie_degrees = degrees[last_of_tie]
    if not ok[0]:
        return float("inf")
    failing = np.flatnonzero(~ok)
    first_fail = failing[0] if failing.size else ok.size
    return float(tie_degrees[first_fail - 1])


def d90_fit(true: ArrayLike, estimate: ArrayLike, threshold: float = 0.05) -> dict[str, float]:
    """Hit/miss POD curve and d90 as MIL-HDBK-1823A (2009, Sec. 3.3, hit/miss analysis):
    POD(d) = 1 / (1 + exp(-(ln d - mu) / sigma)), the log-logistic (logit link on ln d),
    fitted by maximum likelihood to the damaged units (hit: estimate > threshold).

    Returns ``{"mu", "sigma", "d90"}`` with d90 = exp(mu + sigma ln 9), the degree detected
    with probability 0.9. All nan when the data hold no overlap of hits and misses (all hit,
    all missed, or every miss below every hit): the likelihood then has no finite maximum,
    and :func:`d90_empirical` is the measure to report.
    """
    from scipy.optimize import minimize

    t, e = _pair(true, estimate)
    damaged = t > 0.0
    x = np.log(t[damaged])
    y = (e[damaged] > threshold).astype(float)
    nan = {"mu": float("nan"), "sigma": float("nan"), "d90": float("nan")}
    if y.size == 0 or y.all() or not y.any() or x[y == 0].max() < x[y == 1].min():
        return nan

    def nll(b: np.ndarray) -> float:
        z = b[0] + b[1] * x
        return float(np.sum(np.logaddexp(0.0, z) - y * z))

    res = minimize(nll, np.array([0.0, 1.0]), method="Nelder-Mead",
                   options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 4000})
    b0, b1 = res.x
    if not res.success or b1 <= 0.0:
        return nan
    mu, sigma = -b0 / b1, 1.0 / b1
    return {"mu": float(mu), "sigma": float(sigma), "d90": float(np.exp(mu + sigma * np.log(9.0)))}


def damaged_bias_rms(true: ArrayLike, estimate: ArrayLike) -> dict[str, float]:
    """Bias mean(estimate - true) and RMS error over the damaged units (true > 0);
    ``{"bias", "rms", "count"}``, nan when no unit is damaged."""
    t, e = _pair(true, estimate)
    damaged = t > 0.0
    if not damaged.any():
        return {"bias": float("nan"), "rms": float("nan"), "count": 0}
    err = e[damaged] - t[damaged]
    return {
        "bias": float(np.mean(err)),
        "rms": float(np.sqrt(np.mean(err**2))),
        "count": int(damaged.sum()),
    }


def _groups(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) unit index of each run of consecutive True values."""
    m = np.concatenate(([False], mask, [False])).astype(np.int8)
    starts = np.flatnonzero(np.diff(m) == 1)
    ends = np.flatnonzero(np.diff(m) == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def localisation_errors(
    true: ArrayLike, estimate: ArrayLike, threshold: float = 0.05, max_distance_units: float = 3
) -> np.ndarray:
    """Signed localisation error in units of each true defect: centre of the nearest detected
    group minus the centre of the defect.

    A defect is a run of consecutive damaged units (true > 0) of one 1-D array, a detected
    group a run of consecutive flagged units (estimate > threshold); centres are the mean of
    a run's first and last index. A defect with no detected group within
    ``max_distance_units`` (default 3 units: a loose unit's effect reaches two units ahead,
    paper Sec. 3.2) gets nan (a miss, counted by the POD, not here).
    """
    t, e = _pair(true, estimate)
    if t.ndim != 1:
        raise ValueError("true: localisation needs one pass (a 1-D array of units)")
    found = [0.5 * (a + b) for a, b in _groups(e > threshold)]
    out = []
    for a, b in _groups(t > 0.0):
        centre = 0.5 * (a + b)
        if not found:
            out.append(np.nan)
            continue
        nearest = min(found, key=lambda c: abs(c - centre))
        out.append(nearest - centre if abs(nearest - centre) <= max_distance_units else np.nan)
    return np.array(out, dtype=float)


def interval_coverage(true: ArrayLike, lower: ArrayLike, upper: ArrayLike) -> float:
    """Share of units whose interval [lower, upper] contains the true degree (ends included)."""
    t, lo = _pair(true, lower)
    _, hi = _pair(true, upper)
    if np.any(hi < lo):
        raise ValueError("interval: upper must be >= lower for every unit")
    return float(np.mean((lo <= t) & (t <= hi)))
