"""Tests of cmdea.irregularity against independent estimates (Welch PSD, numerical quadrature)
and against the published spectrum formulas."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.signal import welch

from cmdea.irregularity import SPECTRA, sample_profile, spectrum_band, target_psd

RANDOM_SPECTRA = ("china", "german-low", "german-high")
CHINA_BREAKS = (0.0187, 0.0474, 0.1533)

# Bands over which the Welch estimate is compared with the target (1/m).
CHECK_BANDS = {
    "china": [(0.005, 0.0187), (0.0187, 0.0474), (0.0474, 0.1533), (0.1533, 0.5)],
    "german-low": [(1 / 80, 0.1), (0.1, 1.0), (1.0, 2.0)],
    "german-high": [(1 / 80, 0.1), (0.1, 1.0), (1.0, 2.0)],
}
PSD_TOLERANCE = 0.15  # geometric-mean ratio estimated / target per band, within +-15 %
N_SAMPLES = 20
SAMPLE_LENGTH_M = 2000.0
SAMPLE_SPACING_M = 0.1
SEGMENT_M = 1000.0


def band_integral(spectrum: str) -> float:
    """Integral of target_psd over the spectrum's band by adaptive quadrature (m^2)."""
    f_min, f_max = spectrum_band(spectrum)
    points = CHINA_BREAKS if spectrum == "china" else None
    value, _ = quad(
        lambda f: float(target_psd(spectrum, np.array([f]))[0]),
        f_min,
        f_max,
        points=points,
        limit=200,
        epsrel=1e-10,
    )
    return value


@pytest.fixture(scope="module")
def welch_estimates() -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
    """Welch PSD and sample variance, averaged over seeded 2000 m samples, per spectrum."""
    out = {}
    for spectrum in RANDOM_SPECTRA:
        psd_sum = None
        var_sum = 0.0
        for seed in range(N_SAMPLES):
            _, z = sample_profile(
                spectrum, SAMPLE_LENGTH_M, SAMPLE_SPACING_M, np.random.default_rng(seed)
            )
            f, p = welch(z, fs=1.0 / SAMPLE_SPACING_M, nperseg=round(SEGMENT_M / SAMPLE_SPACING_M))
            psd_sum = p if psd_sum is None else psd_sum + p
            var_sum += float(np.var(z))
        out[spectrum] = (f, psd_sum / N_SAMPLES, var_sum / N_SAMPLES)
    return out


@pytest.mark.parametrize("spectrum", RANDOM_SPECTRA)
def test_welch_psd_matches_target_band_by_band(spectrum, welch_estimates):
    f, p, _ = welch_estimates[spectrum]
    g = target_psd(spectrum, f)
    f_min, f_max = spectrum_band(spectrum)
    df = f[1] - f[0]
    # Hann-window leakage spoils the bins within a few lines of the outer band edges.
    usable = (f >= f_min + 3 * df) & (f <= f_max - 3 * df)
    for lo, hi in CHECK_BANDS[spectrum]:
        in_band = usable & (f >= lo) & (f <= hi)
        assert in_band.sum() >= 5, (lo, hi)
        ratio = math.exp(float(np.mean(np.log(p[in_band] / g[in_band]))))
        assert abs(math.log(ratio)) < math.log(1.0 + PSD_TOLERANCE), (spectrum, lo, hi, ratio)


@pytest.mark.parametrize("spectrum", RANDOM_SPECTRA)
def test_mean_sample_variance_matches_band_integral(spectrum, welch_estimates):
    _, _, mean_var = welch_estimates[spectrum]
    assert mean_var / band_integral(spectrum) == pytest.approx(1.0, abs=0.03)


@pytest.mark.parametrize("spectrum", RANDOM_SPECTRA)
def test_one_long_sample_variance_matches_band_integral(spectrum):
    _, z = sample_profile(spectrum, 2000.0, 0.05, np.random.default_rng(7))
    assert np.var(z) / band_integral(spectrum) == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize(("spectrum", "tolerance"), [("china", 0.15), ("german-low", 0.10)])
def test_short_sample_keeps_long_wavelengths(spectrum, tolerance):
    # A 104 m profile is shorter than the longest wavelength (200 m China, 80 m German): its
    # mean square, averaged over seeds, must still be the whole band integral.
    mean_square = [
        float(np.mean(sample_profile(spectrum, 104.0, 0.1, np.random.default_rng(seed))[1] ** 2))
        for seed in range(200)
    ]
    assert np.mean(mean_square) / band_integral(spectrum) == pytest.approx(1.0, abs=tolerance)


@pytest.mark.parametrize(("spectrum", "longer_m"), [("china", 1500.0), ("german-low", 500.0)])
def test_short_profile_is_start_of_longer_record(spectrum, longer_m):
    # Below 10 / f_min (2000 m China, 800 m German) the same record is generated and cut.
    x_short, z_short = sample_profile(spectrum, 104.0, 0.05, np.random.default_rng(4))
    _, z_long = sample_profile(spectrum, longer_m, 0.05, np.random.default_rng(4))
    assert z_short.tobytes() == z_long[: x_short.size].tobytes()


def test_china_fit_continuous_at_band_breaks():
    for f_break in CHINA_BREAKS:
        below = target_psd("china", np.array([f_break * (1 - 1e-9)]))[0]
        above = target_psd("china", np.array([f_break * (1 + 1e-9)]))[0]
        assert below / above == pytest.approx(1.0, abs=0.10), f_break


def test_china_magnitude_in_m2():
    # TB/T 3352-2014 at f = 0.1 1/m (10 m wavelength): 1.9784e-2 * 0.1^-1.3643 mm^2/(1/m).
    expected_mm2 = 1.9784e-2 * 0.1**-1.3643
    assert target_psd("china", np.array([0.1]))[0] == pytest.approx(expected_mm2 * 1e-6, rel=1e-9)


@pytest.mark.parametrize(("spectrum", "a_v"), [("german-low", 4.032e-7), ("german-high", 1.080e-6)])
def test_german_is_one_sided_in_omega_converted_to_cycles(spectrum, a_v):
    omega_c, omega_r = 0.8246, 0.0206
    f = np.geomspace(1 / 80, 2.0, 50)
    omega = 2 * np.pi * f
    s_v = a_v * omega_c**2 / ((omega**2 + omega_r**2) * (omega**2 + omega_c**2))
    np.testing.assert_allclose(target_psd(spectrum, f), 2 * np.pi * s_v, rtol=1e-12)


@pytest.mark.parametrize("spectrum", SPECTRA)
def test_target_psd_zero_outside_band(spectrum):
    f_min, f_max = spectrum_band(spectrum)
    outside = np.array([-1.0, 0.0, 0.5 * f_min, 1.01 * f_max + 1e-3, 50.0])
    assert np.all(target_psd(spectrum, outside) == 0.0)
    inside = np.geomspace(f_min, f_max, 20) if f_max > 0 else np.array([0.1])
    g = target_psd(spectrum, inside)
    assert g.shape == inside.shape
    assert np.all(g > 0) if spectrum != "none" else np.all(g == 0)


def test_bands():
    assert spectrum_band("china") == (0.005, 0.5)
    assert spectrum_band("german-low") == pytest.approx((0.0125, 2.0))
    assert spectrum_band("german-high") == pytest.approx((0.0125, 2.0))
    assert spectrum_band("none") == (0.0, 0.0)


@pytest.mark.parametrize("spectrum", SPECTRA)
def test_grid(spectrum):
    x, z = sample_profile(spectrum, 104.0, 0.05, np.random.default_rng(0))
    assert x.shape == z.shape == (2081,)
    assert x[0] == 0.0 and x[-1] == 104.0
    np.testing.assert_allclose(np.diff(x), 0.05, rtol=1e-9)
    assert np.all(np.isfinite(z))


@pytest.mark.parametrize("spectrum", RANDOM_SPECTRA)
def test_same_seed_same_bits_different_seed_different_sample(spectrum):
    _, a = sample_profile(spectrum, 104.0, 0.05, np.random.default_rng(11))
    _, b = sample_profile(spectrum, 104.0, 0.05, np.random.default_rng(11))
    _, c = sample_profile(spectrum, 104.0, 0.05, np.random.default_rng(12))
    assert a.tobytes() == b.tobytes()
    assert not np.allclose(a, c)
    assert abs(np.corrcoef(a, c)[0, 1]) < 0.9


def test_none_is_zero_and_draws_nothing():
    rng = np.random.default_rng(3)
    x, z = sample_profile("none", 104.0, 0.05, rng)
    assert np.all(z == 0.0) and z.shape == x.shape
    assert rng.random() == np.random.default_rng(3).random()


def test_spacing_at_nyquist_limit_allowed():
    _, z = sample_profile("german-low", 2000.0, 0.25, np.random.default_rng(5))
    assert np.var(z) / band_integral("german-low") == pytest.approx(1.0, abs=0.02)


def test_fast():
    rng = np.random.default_rng(0)
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        sample_profile("china", 500.0, 0.05, rng)
        best = min(best, time.perf_counter() - t0)
    assert best < 0.05


@pytest.mark.parametrize(
    ("args", "name"),
    [
        (("chinese", 104.0, 0.05), "spectrum"),
        (("", 104.0, 0.05), "spectrum"),
        (("china", 0.0, 0.05), "length_m"),
        (("china", -5.0, 0.05), "length_m"),
        (("china", math.nan, 0.05), "length_m"),
        (("china", math.inf, 0.05), "length_m"),
        (("china", 104.0, 0.0), "spacing_m"),
        (("china", 104.0, -0.05), "spacing_m"),
        (("china", 104.0, math.nan), "spacing_m"),
        (("china", 104.0, 1.01), "spacing_m"),  # Nyquist 0.495 1/m < f_max 0.5 1/m
        (("german-low", 104.0, 0.26), "spacing_m"),  # Nyquist < f_max 2 1/m
        (("none", 1.0, 2.0), "spacing_m"),  # coarser than the profile itself
    ],
)
def test_bad_input_raises_naming_argument(args, name):
    with pytest.raises(ValueError, match=name):
        sample_profile(*args, np.random.default_rng(0))


def test_unknown_spectrum_rejected_everywhere():
    with pytest.raises(ValueError, match="spectrum"):
        target_psd("german", np.array([0.1]))
    with pytest.raises(ValueError, match="spectrum"):
        spectrum_band("German-Low")
