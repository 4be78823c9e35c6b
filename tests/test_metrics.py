"""Tests of the accuracy measures in cmdea.metrics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from cmdea.metrics import (
    DETECTION_THRESHOLD,
    detection_scores,
    error_E,
    max_abs_error,
    rms_error,
    summarize,
)


def paper_damage() -> np.ndarray:
    """The paper's damage case: d_11 = 0.2, ..., d_91 = 1.0 of 100 units (1-based)."""
    d = np.zeros(100)
    d[[10, 30, 50, 70, 90]] = [0.2, 0.4, 0.6, 0.8, 1.0]
    return d


def test_error_E_one_error_in_100_units() -> None:
    true = paper_damage()
    estimate = true.copy()
    estimate[50] += 0.081
    # Eq. 13: sqrt(0.081^2) / 100 = 8.1e-4, the paper's headline figure.
    assert error_E(true, estimate) == pytest.approx(8.1e-4, rel=1e-12)
    assert rms_error(true, estimate) == pytest.approx(8.1e-3, rel=1e-12)
    assert max_abs_error(true, estimate) == pytest.approx(0.081, rel=1e-12)


def test_error_E_hand_computed() -> None:
    true = np.array([0.0, 0.5, 1.0, 0.0])
    estimate = np.array([0.3, 0.5, 0.6, 0.0])
    # sqrt(0.09 + 0.16) / 4 = 0.5 / 4
    assert error_E(true, estimate) == pytest.approx(0.125, rel=1e-12)
    # sqrt(0.25 / 4) = 0.25 = E * sqrt(N)
    assert rms_error(true, estimate) == pytest.approx(0.25, rel=1e-12)
    assert rms_error(true, estimate) == pytest.approx(error_E(true, estimate) * 2.0)
    assert max_abs_error(true, estimate) == pytest.approx(0.4, rel=1e-12)


def test_perfect_estimate() -> None:
    true = paper_damage()
    assert error_E(true, true) == 0.0
    assert summarize(true, true) == {
        "E": 0.0,
        "rms_error": 0.0,
        "max_abs_error": 0.0,
        "precision": 1.0,
        "recall": 1.0,
    }


def test_detection_scores_constructed_case() -> None:
    true = np.array([0.0, 0.2, 0.4, 0.0, 0.0, 0.6, 0.05])
    estimate = np.array([0.1, 0.18, 0.0, 0.0, 0.03, 0.7, 0.06])
    # damaged (> 0.05): units 1, 2, 5 (unit 6 at 0.05 exactly is not damaged)
    # flagged (> 0.05): units 0, 1, 5, 6 -> TP = 2 (1, 5), FP = 2 (0, 6), FN = 1 (2)
    precision, recall = detection_scores(true, estimate)
    assert precision == pytest.approx(0.5)
    assert recall == pytest.approx(2.0 / 3.0)
    # a higher threshold: damaged 1, 2, 5; flagged 1, 5 -> precision 1, recall 2/3
    assert detection_scores(true, estimate, threshold=0.15) == pytest.approx((1.0, 2.0 / 3.0))


def test_detection_scores_empty_cases() -> None:
    healthy = np.zeros(10)
    assert detection_scores(healthy, healthy) == (1.0, 1.0)
    damaged = paper_damage()
    assert detection_scores(damaged, np.zeros(100)) == (1.0, 0.0)
    assert detection_scores(healthy, np.full(10, 0.5)) == (0.0, 1.0)


def test_summarize_keys_and_values() -> None:
    true = np.array([0.0, 0.5, 1.0, 0.0])
    estimate = np.array([0.3, 0.5, 0.6, 0.0])
    summary = summarize(true, estimate)
    assert set(summary) == {"E", "rms_error", "max_abs_error", "precision", "recall"}
    assert summary["E"] == pytest.approx(0.125)
    assert summary["rms_error"] == pytest.approx(0.25)
    assert summary["max_abs_error"] == pytest.approx(0.4)
    assert summary["precision"] == pytest.approx(2.0 / 3.0)
    assert summary["recall"] == pytest.approx(1.0)
    assert all(isinstance(v, float) for v in summary.values())


@pytest.mark.parametrize(
    "function", [error_E, rms_error, max_abs_error, detection_scores, summarize]
)
def test_shape_mismatch_raises(function) -> None:
    with pytest.raises(ValueError, match="estimate"):
        function(np.zeros(100), np.zeros(99))
    with pytest.raises(ValueError, match="true"):
        function(np.zeros((2, 5)), np.zeros(10))


def test_empty_input_raises() -> None:
    with pytest.raises(ValueError, match="empty"):
        error_E(np.zeros(0), np.zeros(0))


def test_detection_threshold_is_the_workflow_default() -> None:
    """cmdea estimate's default threshold is the workflow's detection_threshold."""
    config = yaml.safe_load((Path(__file__).parents[1] / "config" / "config.yaml").read_text())
    assert config["detection_threshold"] == DETECTION_THRESHOLD
