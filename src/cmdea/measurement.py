"""The measurement chain of a field campaign: what a sensor, a recording car and an odometer
make of the true wheel acceleration, rail profile and speed. Pure functions on arrays; every
random draw comes from a numpy Generator passed in.

* Sensor noise as accelerometers are specified: a noise density A (m/s^2/sqrt(Hz)), white over
  0..fs/2, so its variance is A^2 fs / 2 (one-sided density). The paper's noise (white, a share
  P of the clean RMS) is :func:`cmdea.noise.add_noise`, used as it is.
* The sensor and its anti-aliasing filter: a Butterworth low-pass of cut-off F (-3 dB) and
  given order, applied causally (scipy.signal.sosfilt), so the record carries the filter's
  phase lag as a real one does. Noise is added before the filter (the sensor's own noise goes
  through the anti-aliasing stage), which colours it.
* The recording car's longitudinal level: the true profile plus a random error of RMS S,
  band-limited to wavelengths >= L, i.e. everything shorter than L removed by a zero-phase
  cut in the FFT domain (the car's processing is offline, so it has no phase), then shifted
  by a registration error D along the track.
* The odometer: speed v (1 + E) and positions growing at that speed from the first sample.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal as sps

from cmdea.noise import add_noise

__all__ = [
    "add_noise",
    "add_sensor_noise",
    "lowpass",
    "lowpass_design",
    "odometer_positions",
    "odometer_speed",
    "recorded_profile",
    "sensor_signal",
    "wavelength_cut",
]


def _finite(value: float, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: {value!r} must be a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{name}: {value!r} must be finite")
    return v


def _check_rng(rng: np.random.Generator) -> None:
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")


def add_sensor_noise(
    signal: np.ndarray, density: float, sampling_rate_hz: float, rng: np.random.Generator
) -> np.ndarray:
    """``signal`` (m/s^2) plus white Gaussian noise of one-sided density ``density``
    (m/s^2/sqrt(Hz)) at sampling rate ``sampling_rate_hz`` (Hz): std = density sqrt(fs / 2).

    One standard normal value per sample is drawn, also for density 0. Raises ValueError
    naming the field for density < 0 or a sampling rate <= 0.
    """
    a = _finite(density, "noise_density")
    fs = _finite(sampling_rate_hz, "sampling_rate")
    if a < 0.0:
        raise ValueError(f"noise_density: {density!r} must be >= 0 (m/s^2/sqrt(Hz))")
    if fs <= 0.0:
        raise ValueError(f"sampling_rate: {sampling_rate_hz!r} must be > 0 (Hz)")
    _check_rng(rng)
    x = np.asarray(signal, dtype=float)
    return x + a * math.sqrt(0.5 * fs) * rng.standard_normal(x.shape)


def lowpass_design(cutoff_hz: float, sampling_rate_hz: float, order: int = 4) -> np.ndarray:
    """Second-order sections of a digital Butterworth low-pass, -3 dB at ``cutoff_hz`` (Hz).

    Raises ValueError naming the field unless 0 < cutoff < fs / 2 (Nyquist) and order >= 1.
    """
    f = _finite(cutoff_hz, "lowpass_hz")
    fs = _finite(sampling_rate_hz, "sampling_rate")
    if fs <= 0.0:
        raise ValueError(f"sampling_rate: {sampling_rate_hz!r} must be > 0 (Hz)")
    if not 0.0 < f < 0.5 * fs:
        raise ValueError(
            f"lowpass_hz: {cutoff_hz!r} must be > 0 and below the Nyquist frequency "
            f"{0.5 * fs:g} Hz"
        )
    if isinstance(order, bool) or int(order) != order or order < 1:
        raise ValueError(f"lowpass_order: {order!r} must be a whole number >= 1")
    return sps.butter(int(order), f, btype="low", fs=fs, output="sos")


def lowpass(
    signal: np.ndarray, cutoff_hz: float, sampling_rate_hz: float, order: int = 4
) -> np.ndarray:
    """The signal through the sensor's Butterworth low-pass, causally (with its phase lag).

    The filter starts in the steady state of a constant input equal to the first sample
    (the sensor was running before the record began), so a record that starts at rest shows
    no switch-on transient.
    """
    sos = lowpass_design(cutoff_hz, sampling_rate_hz, order)
    x = np.asarray(signal, dtype=float)
    zi = sps.sosfilt_zi(sos) * (x[0] if x.size else 0.0)
    y, _ = sps.sosfilt(sos, x, zi=zi)
    return y


def sensor_signal(
    clean: np.ndarray,
    sampling_rate_hz: float,
    rng: np.random.Generator,
    noise_level: float | None = None,
    noise_density: float | None = None,
    lowpass_hz: float | None = None,
    lowpass_order: int = 4,
) -> np.ndarray:
    """What the sensor records of the clean wheel acceleration ``clean`` (m/s^2).

    In this order, each step only when its option is given: the paper's white noise at
    ``noise_level`` x the clean RMS (:func:`cmdea.noise.add_noise`), the sensor's noise of
    density ``noise_density`` (m/s^2/sqrt(Hz)), then the low-pass of cut-off ``lowpass_hz``
    (Hz), which the noise goes through as well. With ``noise_level`` alone the result is
    bit for bit ``add_noise(clean, noise_level, rng)``, the paper's case.
    """
    y = np.asarray(clean, dtype=float)
    if noise_level is not None:
        y = add_noise(y, noise_level, rng)
    if noise_density is not None:
        y = add_sensor_noise(y, noise_density, sampling_rate_hz, rng)
    if lowpass_hz is not None:
        y = lowpass(y, lowpass_hz, sampling_rate_hz, lowpass_order)
    return y


def wavelength_cut(z: np.ndarray, spacing_m: float, min_wavelength_m: float) -> np.ndarray:
    """Zero-phase removal of every wavelength shorter than ``min_wavelength_m`` (m).

    The straight line through the two end points is taken out before the FFT and put back
    after, so that the jump between the ends of a non-periodic record does not ring; the
    remainder loses all its FFT lines above 1 / min_wavelength_m.
    """
    z = np.asarray(z, dtype=float)
    n = z.size
    ramp = z[0] + (z[-1] - z[0]) * np.arange(n) / max(n - 1, 1)
    spectrum = np.fft.rfft(z - ramp)
    f = np.fft.rfftfreq(n, d=spacing_m)
    spectrum[f > 1.0 / min_wavelength_m] = 0.0
    return np.fft.irfft(spectrum, n=n) + ramp


def recorded_profile(
    x_m: np.ndarray,
    z_m: np.ndarray,
    error_rms_m: float,
    min_wavelength_m: float,
    offset_m: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """What a track recording car reports of the true profile ``(x_m, z_m)`` (m, uniform grid).

    1. Error: white Gaussian noise on the grid, then cut like the profile, scaled so that the
       error left after the cut has RMS ``error_rms_m`` in expectation (a flat error spectrum
       G = S^2 L over the wavelengths >= L, m^2/(1/m)).
    2. Cut: :func:`wavelength_cut` of (true + error) at ``min_wavelength_m`` (L, m).
    3. Registration: the car reports the feature at x as lying at x + ``offset_m`` (D, m);
       the result is resampled (cubic spline) on the points of the input grid where it is
       known, so the returned grid is the input's cropped by |D| at one end.

    Returns ``(x_reported, z_reported)``. Raises ValueError naming the field for an error
    RMS < 0, a shortest wavelength <= 2 grid spacings or not finite, an offset not finite or
    of the record's length, or a grid that is not uniform.
    """
    from scipy.interpolate import CubicSpline

    s = _finite(error_rms_m, "profile_error")
    wl = _finite(min_wavelength_m, "profile_min_wavelength")
    d = _finite(offset_m, "profile_offset")
    _check_rng(rng)
    x = np.asarray(x_m, dtype=float)
    z = np.asarray(z_m, dtype=float)
    if x.ndim != 1 or x.shape != z.shape or x.size < 4:
        raise ValueError("profile: x_m and z_m must be 1-D arrays of the same length (>= 4)")
    dx = (x[-1] - x[0]) / (x.size - 1)
    if not np.allclose(np.diff(x), dx, rtol=1e-6, atol=0.0) or dx <= 0:
        raise ValueError("profile: x_m must be a uniform increasing grid")
    if s < 0.0:
        raise ValueError(f"profile_error: {error_rms_m!r} must be >= 0 (m)")
    if wl <= 2.0 * dx:
        raise ValueError(
            f"profile_min_wavelength: {min_wavelength_m!r} must exceed 2 grid spacings "
            f"({2 * dx:g} m)"
        )
    if abs(d) >= 0.5 * (x[-1] - x[0]):
        raise ValueError(f"profile_offset: {offset_m!r} must be shorter than half the profile")
    # Share of the white error's power that survives the cut (lines below 1 / wl).
    kept = min(1.0, (1.0 / wl) / (0.5 / dx))
    error = (s / math.sqrt(kept)) * rng.standard_normal(x.size)
    recorded = wavelength_cut(z + error, dx, wl)
    spline = CubicSpline(x, recorded)
    inside = (x - d >= x[0] - 1e-9 * dx) & (x - d <= x[-1] + 1e-9 * dx)
    xr = x[inside]
    return xr, spline(np.clip(xr - d, x[0], x[-1]))


def odometer_speed(speed: float, speed_error: float) -> float:
    """The speed the odometer reports, v (1 + E), in the unit of ``speed``.

    Raises ValueError naming the field unless E is finite and > -1 and v > 0.
    """
    v = _finite(speed, "speed")
    e = _finite(speed_error, "speed_error")
    if v <= 0.0:
        raise ValueError(f"speed: {speed!r} must be > 0")
    if e <= -1.0:
        raise ValueError(f"speed_error: {speed_error!r} must be > -1")
    return v * (1.0 + e)


def odometer_positions(position_m: np.ndarray, speed_error: float) -> np.ndarray:
    """Positions (m) an odometer with speed error E reports for true positions ``position_m``.

    The first sample is taken as known (e.g. from a balise); after it the odometer's
    distance grows as (1 + E) times the true distance travelled.
    """
    e = _finite(speed_error, "speed_error")
    if e <= -1.0:
        raise ValueError(f"speed_error: {speed_error!r} must be > -1")
    x = np.asarray(position_m, dtype=float)
    return x[0] + (x - x[0]) * (1.0 + e)
