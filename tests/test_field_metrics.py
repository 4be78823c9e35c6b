"""Tests of the detection metrics of cmdea.metrics on hand-made cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import expit

from cmdea.metrics import (
    d90_empirical,
    d90_fit,
    damaged_bias_rms,
    false_alarms,
    interval_coverage,
    localisation_errors,
    pod_by_degree,
)


def test_false_alarms_counts_healthy_units_only():
    true = np.array([0, 0, 0, 0, 0.5, 0.0, 0.3, 0, 0, 0])
    est = np.array([0.06, 0.0, 0.05, 0.2, 0.0, 0.0, 0.3, 0, 0.5, 0])
    fa = false_alarms(true, est, threshold=0.05, unit_length_m=0.65)
    # Healthy: 8 units (5.2 m); flagged among them: 0.06, 0.2, 0.5 (0.05 is not > 0.05).
    assert fa["count"] == 3
    assert fa["km"] == pytest.approx(8 * 0.65 / 1000)
    assert fa["per_km"] == pytest.approx(3 / (8 * 0.65 / 1000))
    assert math.isnan(false_alarms([0.2], [0.0])["per_km"])


def test_pod_by_degree_bins():
    true = np.array([0.0, 0.1, 0.15, 0.3, 0.35, 0.6, 1.0, 1.0])
    est = np.array([0.9, 0.0, 0.2, 0.3, 0.0, 0.5, 1.0, 0.9])
    pod = pod_by_degree(true, est, bins=[0.0, 0.2, 0.5, 1.0])
    np.testing.assert_array_equal(pod["count"], [2, 2, 3])
    np.testing.assert_array_equal(pod["detected"], [1, 1, 3])
    np.testing.assert_allclose(pod["pod"], [0.5, 0.5, 1.0])
    empty = pod_by_degree([0.9], [1.0], bins=[0.0, 0.5, 1.0])
    assert math.isnan(empty["pod"][0]) and empty["pod"][1] == 1.0


def test_d90_empirical_hand_made():
    # Degrees 0.1 .. 1.0; everything >= 0.3 found, 0.2 missed, 0.1 found.
    true = np.round(np.arange(1, 11) / 10, 2)
    est = np.where(true == 0.2, 0.0, true)
    # Share found among >= 0.3: 8/8; >= 0.2: 8/9 = 0.89 < 0.9, so d90 = 0.3.
    assert d90_empirical(true, est) == pytest.approx(0.3)
    assert d90_empirical(true, true) == pytest.approx(0.1)
    assert d90_empirical(true, np.zeros(10)) == math.inf
    assert math.isnan(d90_empirical(np.zeros(3), np.zeros(3)))


def test_d90_fit_recovers_a_known_log_logistic_pod():
    rng = np.random.default_rng(0)
    mu, sigma = math.log(0.2), 0.25
    degrees = rng.uniform(0.05, 1.0, 4000)
    hit = rng.random(degrees.size) < expit((np.log(degrees) - mu) / sigma)
    fit = d90_fit(degrees, np.where(hit, 1.0, 0.0))
    expected = math.exp(mu + sigma * math.log(9))
    assert fit["mu"] == pytest.approx(mu, abs=0.05)
    assert fit["sigma"] == pytest.approx(sigma, rel=0.15)
    assert fit["d90"] == pytest.approx(expected, rel=0.08)


def test_d90_fit_is_nan_when_hits_and_misses_separate():
    true = np.array([0.1, 0.2, 0.5, 1.0])
    assert math.isnan(d90_fit(true, np.array([0, 0, 1, 1.0]))["d90"])
    assert math.isnan(d90_fit(true, true)["d90"])


def test_bias_and_rms_over_damaged_units():
    true = np.array([0.0, 0.2, 0.4, 0.0])
    est = np.array([0.9, 0.3, 0.3, 0.0])
    out = damaged_bias_rms(true, est)
    assert out["bias"] == pytest.approx(0.0)
    assert out["rms"] == pytest.approx(0.1)
    assert out["count"] == 2


def test_localisation_errors():
    true = np.zeros(30)
    true[5] = 1.0  # defect centred at 5
    true[12:15] = 0.5  # defect centred at 13
    true[25] = 0.3  # missed defect
    est = np.zeros(30)
    est[4] = 0.8  # one unit early
    est[13:16] = 0.5  # centre 14: one unit late
    errors = localisation_errors(true, est)
    np.testing.assert_allclose(errors[:2], [-1.0, 1.0])
    assert math.isnan(errors[2])
    assert np.all(np.isnan(localisation_errors(true, np.zeros(30))))


def test_interval_coverage():
    true = np.array([0.0, 0.2, 0.5, 1.0])
    lo = np.array([0.0, 0.25, 0.4, 0.9])
    hi = np.array([0.1, 0.3, 0.5, 1.0])
    assert interval_coverage(true, lo, hi) == pytest.approx(0.75)
    with pytest.raises(ValueError, match="interval"):
        interval_coverage(true, hi, lo)
