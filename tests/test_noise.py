"""Tests of cmdea.noise: measured SNR against -20 log10(level), Gaussian zero-mean noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from cmdea.noise import add_noise, nominal_snr_db, snr_db

N = 100_000


@pytest.fixture(scope="module")
def clean() -> np.ndarray:
    """A response-like signal: an offset, two tones and broadband content."""
    t = np.arange(N) / 10_000.0
    broadband = np.random.default_rng(2024).standard_normal(N)
    return 0.5 + np.sin(2 * np.pi * 37.0 * t) + 0.3 * np.sin(2 * np.pi * 410.0 * t) + broadband


@pytest.mark.parametrize(
    ("level", "expected_db"), [(0.01, 40.0), (0.03, 30.46), (0.05, 26.02), (0.10, 20.0)]
)
def test_measured_snr_matches_nominal(clean, level, expected_db):
    assert nominal_snr_db(level) == pytest.approx(expected_db, abs=0.005)
    noisy = add_noise(clean, level, np.random.default_rng(round(level * 1000)))
    assert abs(snr_db(clean, noisy) - nominal_snr_db(level)) < 0.2


def test_noise_std_is_level_times_rms_and_gaussian(clean):
    level = 0.05
    noise = add_noise(clean, level, np.random.default_rng(2)) - clean
    rms = math.sqrt(np.mean(clean**2))
    assert np.std(noise) / (level * rms) == pytest.approx(1.0, abs=0.01)
    # zero mean: within 4 standard errors
    assert abs(np.mean(noise)) < 4 * level * rms / math.sqrt(N)
    # Gaussian: Kolmogorov-Smirnov against N(0, (level rms)^2)
    assert stats.kstest(noise / (level * rms), "norm").pvalue > 1e-3


def test_deterministic_and_seed_dependent(clean):
    a = add_noise(clean, 0.03, np.random.default_rng(9))
    b = add_noise(clean, 0.03, np.random.default_rng(9))
    c = add_noise(clean, 0.03, np.random.default_rng(10))
    assert a.tobytes() == b.tobytes()
    assert not np.allclose(a, c)


def test_input_not_modified_and_shape_kept(clean):
    before = clean.copy()
    out = add_noise(clean, 0.1, np.random.default_rng(0))
    assert out.shape == clean.shape
    assert np.array_equal(clean, before)
    two_d = add_noise(clean.reshape(100, -1), 0.1, np.random.default_rng(0))
    assert two_d.shape == (100, N // 100)


def test_zero_level_leaves_signal():
    x = np.linspace(-1.0, 1.0, 11)
    y = add_noise(x, 0.0, np.random.default_rng(0))
    assert np.array_equal(x, y)
    assert snr_db(x, y) == math.inf
    assert nominal_snr_db(0.0) == math.inf


@pytest.mark.parametrize("level", [-0.01, math.nan, math.inf, -math.inf, "5%"])
def test_bad_level_raises(level):
    with pytest.raises(ValueError, match="level"):
        add_noise(np.ones(10), level, np.random.default_rng(0))
    with pytest.raises(ValueError, match="level"):
        nominal_snr_db(level)


def test_bad_signals_raise():
    with pytest.raises(ValueError, match="signal"):
        add_noise(np.array([]), 0.05, np.random.default_rng(0))
    with pytest.raises(ValueError, match="signal"):
        add_noise(np.array([1.0, math.nan]), 0.05, np.random.default_rng(0))
    with pytest.raises(ValueError, match="shape"):
        snr_db(np.ones(3), np.ones(4))


def test_snr_formula():
    clean = np.array([3.0, 4.0])
    noisy = clean + np.array([0.3, -0.4])
    assert snr_db(clean, noisy) == pytest.approx(20.0)
