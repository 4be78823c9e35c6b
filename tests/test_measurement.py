"""Tests of cmdea.measurement: the sensor's low-pass against the closed-form digital
Butterworth response, the noise density against a Welch PSD, the recording car's profile
(spectral cut, error RMS, registration shift) and the odometer."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import sosfreqz, welch

from cmdea.irregularity import sample_profile, sample_roughness
from cmdea.measurement import (
    add_noise,
    add_sensor_noise,
    lowpass,
    lowpass_design,
    odometer_positions,
    odometer_speed,
    recorded_profile,
    sensor_signal,
    wavelength_cut,
)
from cmdea.noise import add_noise as noise_add_noise

FS = 10_000.0


def _measured_gain_phase(f_hz: float, cutoff: float, order: int) -> tuple[float, float]:
    """Gain and phase (rad) of the filtered record of a unit sine, by least squares."""
    t = np.arange(int(2.0 * FS)) / FS
    y = lowpass(np.sin(2 * np.pi * f_hz * t), cutoff, FS, order)
    keep = t >= 0.5  # past the start transient
    w = 2 * np.pi * f_hz * t[keep]
    basis = np.column_stack([np.sin(w), np.cos(w)])
    (a, b), *_ = np.linalg.lstsq(basis, y[keep], rcond=None)
    return math.hypot(a, b), math.atan2(b, a)


@pytest.mark.parametrize("f_hz", [200.0, 2000.0, 3500.0])
def test_lowpass_gain_and_phase_match_design(f_hz):
    cutoff, order = 2000.0, 4
    gain, phase = _measured_gain_phase(f_hz, cutoff, order)
    # Closed form of the bilinear-transformed Butterworth: |H| = 1/sqrt(1 + (tan(pi f/fs) /
    # tan(pi F/fs))^(2n)), an outside reference for the gain.
    ratio = math.tan(math.pi * f_hz / FS) / math.tan(math.pi * cutoff / FS)
    assert gain == pytest.approx(1.0 / math.sqrt(1.0 + ratio ** (2 * order)), rel=1e-3)
    _, h = sosfreqz(lowpass_design(cutoff, FS, order), worN=[f_hz], fs=FS)
    assert abs(h[0]) == pytest.approx(gain, rel=1e-3)
    phase_error = math.remainder(phase - float(np.angle(h[0])), 2 * math.pi)
    assert phase_error == pytest.approx(0.0, abs=1e-3)
    assert phase < 0.0 or f_hz > cutoff  # a causal low-pass lags


def test_lowpass_minus_3db_at_cutoff_and_not_zero_phase():
    gain, phase = _measured_gain_phase(1000.0, 1000.0, 2)
    assert 20 * math.log10(gain) == pytest.approx(-3.01, abs=0.02)
    # A second-order Butterworth lags by 90 degrees at its cut-off (bilinear: exactly).
    assert phase == pytest.approx(-math.pi / 2, abs=1e-3)


@pytest.mark.parametrize("cutoff", [5000.0, 6000.0, 0.0, -1.0, float("nan")])
def test_lowpass_refused_outside_zero_to_nyquist(cutoff):
    with pytest.raises(ValueError, match="lowpass_hz"):
        lowpass(np.zeros(10), cutoff, FS)


def test_noise_density_psd_within_10_percent():
    density = 120e-6 * 9.81  # 120 ug/sqrt(Hz), the MEMS example of the domain notes
    noise = add_sensor_noise(np.zeros(200_000), density, FS, np.random.default_rng(1))
    f, p = welch(noise, fs=FS, nperseg=4096)
    band = (f > 10) & (f < 0.45 * FS)
    assert np.mean(p[band]) == pytest.approx(density**2, rel=0.10)
    assert np.var(noise) == pytest.approx(density**2 * FS / 2, rel=0.02)


def test_lowpassed_noise_is_coloured_like_the_filter():
    density = 1e-3
    noise = add_sensor_noise(np.zeros(400_000), density, FS, np.random.default_rng(2))
    y = lowpass(noise, 2000.0, FS, 4)
    f, p = welch(y, fs=FS, nperseg=4096)
    _, h = sosfreqz(lowpass_design(2000.0, FS, 4), worN=f, fs=FS)
    band = (f > 100) & (f < 2500)
    assert np.mean(p[band] / (density**2 * np.abs(h[band]) ** 2)) == pytest.approx(1.0, rel=0.10)


def test_noise_density_refuses_negative():
    with pytest.raises(ValueError, match="noise_density"):
        add_sensor_noise(np.zeros(4), -1e-3, FS, np.random.default_rng(0))


def test_paper_noise_is_the_noise_module_function():
    assert add_noise is noise_add_noise


def _china(length=1000.0, dx=0.05, seed=3):
    return sample_profile("china", length, dx, np.random.default_rng(seed))


def test_recorded_profile_has_no_power_below_its_shortest_wavelength():
    # A truth with power at all wavelengths: China profile plus rail roughness, 1 cm grid.
    x, z = _china(300.0, 0.01)
    z = z + sample_roughness("cnossos-average", 300.0, 0.01, np.random.default_rng(5))[1]
    wl = 1.5
    xr, zr = recorded_profile(x, z, 0.3e-3, wl, 0.0, np.random.default_rng(4))
    assert xr.tobytes() == x.tobytes()
    # Welch PSD (linear detrend) above 1/L against the true profile's there.
    fw, p_rec = welch(zr, fs=100.0, nperseg=8192, detrend="linear")
    _, p_true = welch(z, fs=100.0, nperseg=8192, detrend="linear")
    high = fw > 1.5 / wl
    assert np.sum(p_rec[high]) < 1e-4 * np.sum(p_true[high])


@pytest.mark.parametrize(("s_mm", "wl"), [(0.1, 1.5), (0.3, 1.5), (0.3, 3.0)])
def test_recorded_profile_error_rms_within_10_percent(s_mm, wl):
    x, z = _china()
    truth_cut = wavelength_cut(z, 0.05, wl)
    errors = []
    for seed in range(5):
        _, zr = recorded_profile(x, z, s_mm * 1e-3, wl, 0.0, np.random.default_rng(seed))
        errors.append(zr - truth_cut)
    rms = math.sqrt(float(np.mean(np.concatenate(errors) ** 2)))
    assert rms == pytest.approx(s_mm * 1e-3, rel=0.10)


def test_recorded_profile_registration_offset_shifts_x():
    x = np.arange(0.0, 200.0 + 1e-9, 0.05)
    z = 1e-3 * np.sin(2 * np.pi * x / 20.0)
    offset = 0.33
    xr, zr = recorded_profile(x, z, 0.0, 1.5, offset, np.random.default_rng(0))
    assert xr[0] >= offset - 1e-9 and xr[-1] == pytest.approx(x[-1])
    # The car reports the feature at x as lying at x + D. Within 0.1 % of the amplitude away
    # from the record's ends, where the FFT cut of a non-periodic record rings a little.
    inner = (xr > 10.0) & (xr < 190.0)
    expected = 1e-3 * np.sin(2 * np.pi * (xr[inner] - offset) / 20.0)
    np.testing.assert_allclose(zr[inner], expected, rtol=0.0, atol=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"error_rms_m": -1e-4}, "profile_error"),
        ({"min_wavelength_m": 0.05}, "profile_min_wavelength"),
        ({"offset_m": float("inf")}, "profile_offset"),
    ],
)
def test_recorded_profile_bad_input_names_the_field(kwargs, field):
    x, z = _china(200.0)
    args = {"error_rms_m": 1e-4, "min_wavelength_m": 1.5, "offset_m": 0.0} | kwargs
    with pytest.raises(ValueError, match=field):
        recorded_profile(x, z, rng=np.random.default_rng(0), **args)


def test_odometer_speed_and_positions():
    assert odometer_speed(300.0, 0.005) == pytest.approx(301.5)
    assert odometer_speed(300.0, -0.005) == pytest.approx(298.5)
    x = 2.275 + np.arange(100) * (300 / 3.6) / FS
    xo = odometer_positions(x, 0.005)
    assert xo[0] == x[0]
    np.testing.assert_allclose(np.diff(xo), np.diff(x) * 1.005, rtol=1e-12)
    with pytest.raises(ValueError, match="speed_error"):
        odometer_speed(300.0, -1.0)


def test_sensor_signal_with_noise_level_alone_is_the_papers_noise():
    clean = np.sin(np.arange(1000) / 10.0)
    paper = noise_add_noise(clean, 0.05, np.random.default_rng(9))
    chain = sensor_signal(clean, FS, np.random.default_rng(9), noise_level=0.05)
    assert chain.tobytes() == paper.tobytes()
    filtered = sensor_signal(
        clean, FS, np.random.default_rng(9), noise_level=0.05, noise_density=1e-3, lowpass_hz=2e3
    )
    assert filtered.shape == clean.shape and not np.array_equal(filtered, paper)
