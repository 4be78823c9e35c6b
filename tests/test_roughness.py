"""Tests of the short-wavelength rail roughness in cmdea.irregularity: one-third octave band
levels of realisations against the published table (CNOSSOS-EU Table G-1 / ISO 3095:2013
Figure 2), the variance against the band sum, the grid check and the ISO 3095 values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import welch

from cmdea.irregularity import (
    ROUGHNESS_F_MIN,
    ROUGHNESS_SPECTRA,
    roughness_band_levels,
    roughness_bands,
    roughness_psd,
    sample_roughness,
)

SPACING = 0.01
LENGTH = 200.0
N_SAMPLES = 8
MIN_WAVELENGTH = 0.04
BAND_TOLERANCE_DB = 0.5


def _band_mean_squares(z: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """One-third octave band mean squares (m^2) of a record from its periodogram: the power
    carried by the FFT lines inside each band (narrow band lines summed into bands)."""
    spectrum = np.fft.rfft(z - z.mean())
    f = np.fft.rfftfreq(z.size, d=SPACING)
    power = 2.0 * np.abs(spectrum) ** 2 / z.size**2  # mean square per line (one-sided)
    return np.array([power[(f >= a) & (f < b)].sum() for a, b in zip(lo, hi, strict=True)])


@pytest.mark.parametrize("spectrum", ROUGHNESS_SPECTRA)
def test_band_levels_of_realisations_match_the_table(spectrum):
    lo, _, hi = roughness_bands()
    full = (lo >= ROUGHNESS_F_MIN) & (hi <= 1.0 / MIN_WAVELENGTH)  # bands not cut by the band
    msq = np.zeros(lo.size)
    for seed in range(N_SAMPLES):
        _, z = sample_roughness(spectrum, LENGTH, SPACING, np.random.default_rng(seed))
        msq += _band_mean_squares(z, lo, hi) / N_SAMPLES
    measured = 10 * np.log10(msq[full] / 1e-12)
    expected = roughness_band_levels(spectrum)[full]
    assert full.sum() >= 14
    assert np.max(np.abs(measured - expected)) < BAND_TOLERANCE_DB, measured - expected


@pytest.mark.parametrize("spectrum", ROUGHNESS_SPECTRA)
def test_welch_psd_and_variance_match_target(spectrum):
    _, z = sample_roughness(spectrum, 2000.0, SPACING, np.random.default_rng(11))
    f, p = welch(z, fs=1 / SPACING, nperseg=2**14)
    g = roughness_psd(spectrum, f, MIN_WAVELENGTH)
    lo, _, hi = roughness_bands()
    for a, b in [(1.0, 2.0), (4.0, 8.0), (10.0, 20.0)]:
        band = (f >= a) & (f <= b)
        assert np.mean(p[band]) / np.mean(g[band]) == pytest.approx(1.0, rel=0.15), (a, b)
    # Variance: the sum of the band mean squares, clipped to 0.5 1/m .. 1/0.04 m.
    a = np.clip(lo, ROUGHNESS_F_MIN, 1 / MIN_WAVELENGTH)
    b = np.clip(hi, ROUGHNESS_F_MIN, 1 / MIN_WAVELENGTH)
    total = np.sum(1e-12 * 10 ** (roughness_band_levels(spectrum) / 10) * (b - a) / (hi - lo))
    assert np.var(z) / total == pytest.approx(1.0, abs=0.03)


def test_iso3095_limit_values_and_band_centres():
    levels = roughness_band_levels("iso3095")
    _, centre, _ = roughness_bands()
    wavelength = 1 / centre
    # ISO 3095:2013 Figure 2: 17.1 dB at 40 cm, 4.9 dB at 10 cm, -8.0 dB at 1 cm.
    for nominal, level in [(0.4, 17.1), (0.1, 4.9), (0.0315, -5.0), (0.01, -8.0)]:
        k = int(np.argmin(np.abs(np.log(wavelength / nominal))))
        assert math.isclose(levels[k], level)
    assert wavelength[0] == pytest.approx(2.0, rel=0.01)
    assert np.all(roughness_psd("iso3095", np.array([0.3, 0.49, 25.5, 40.0]), 0.04) == 0.0)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"spacing_m": 0.05}, "irregularity.sample_spacing"),
        ({"min_wavelength_m": 3.0}, "roughness_min_wavelength_m"),
        ({"min_wavelength_m": 0.001}, "roughness_min_wavelength_m"),
        ({"spectrum": "smooth"}, "roughness"),
    ],
)
def test_bad_roughness_input_names_the_field(kwargs, field):
    args = {"spectrum": "iso3095", "length_m": 10.0, "spacing_m": 0.01} | kwargs
    with pytest.raises(ValueError, match=field):
        sample_roughness(rng=np.random.default_rng(0), **args)
