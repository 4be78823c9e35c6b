"""Vertical track irregularity (rail profile) spectra and random samples.

Spectra
-------
``"china"``
    China high-speed ballastless-track spectrum, vertical profile (TB/T 3352-2014):
    S(f) = A f^-n in mm^2/(1/m), f in 1/m, four fitted bands, valid 0.005-0.5 1/m
    (wavelengths 2-200 m). Converted here to m^2/(1/m).
``"german-low"``, ``"german-high"``
    German high-speed spectrum, vertical profile, low / high disturbance:
    S_v(Omega) = A_v Omega_c^2 / ((Omega^2 + Omega_r^2)(Omega^2 + Omega_c^2)) in m^2/(rad/m),
    Omega in rad/m, Omega_c = 0.8246 rad/m, Omega_r = 0.0206 rad/m,
    A_v = 4.032e-7 m rad (low) or 1.080e-6 m rad (high). S_v is read as one-sided in Omega
    (the usual reading in the Chinese vehicle-track literature, e.g. Zhai, *Vehicle-Track
    Coupled Dynamics*) and converted to cycles per metre by G(f) = 2 pi S_v(2 pi f), so that
    the integral of G over f equals the integral of S_v over Omega. Band: wavelengths
    0.5-80 m, i.e. 0.0125-2 1/m.
``"none"``
    A smooth rail: G = 0 and every sample is zero.

All PSDs here are one-sided, G(f) in m^2/(1/m), and zero outside the spectrum's band.
Profiles are in metres, positive downward (a positive value is a dip in the rail).
"""

from __future__ import annotations

import math

import numpy as np

SPECTRA: tuple[str, ...] = ("china", "german-low", "german-high", "none")

# TB/T 3352-2014, vertical profile of ballastless track: band edges (1/m), A (mm^2/(1/m)), n.
_CHINA_EDGES = np.array([0.005, 0.0187, 0.0474, 0.1533, 0.5])
_CHINA_A = np.array([1.0544e-5, 3.5588e-3, 1.9784e-2, 3.9488e-4])
_CHINA_N = np.array([3.3891, 1.9271, 1.3643, 3.4516])
_MM2_TO_M2 = 1.0e-6

# German high-speed spectrum, vertical profile.
_GERMAN_OMEGA_C = 0.8246  # rad/m
_GERMAN_OMEGA_R = 0.0206  # rad/m
_GERMAN_A_V = {"german-low": 4.032e-7, "german-high": 1.080e-6}  # m rad
_GERMAN_BAND = (1.0 / 80.0, 1.0 / 0.5)  # 1/m: wavelengths 80 m down to 0.5 m

# The generated record is long enough for its frequency resolution to be f_min / 10, so the
# lowest octave of a band is carried by several spectral lines rather than one or two.
_LINES_PER_F_MIN = 10


def _check_spectrum(spectrum: str) -> None:
    if not isinstance(spectrum, str) or spectrum not in SPECTRA:
        raise ValueError(f"spectrum must be one of {SPECTRA}; got {spectrum!r}")


def spectrum_band(spectrum: str) -> tuple[float, float]:
    """Frequency band (f_min, f_max) in 1/m over which ``spectrum`` is defined and sampled.

    China: (0.005, 0.5) (TB/T 3352-2014); German: (1/80, 2) (wavelengths 80-0.5 m);
    ``"none"``: (0.0, 0.0), an empty band.
    """
    _check_spectrum(spectrum)
    if spectrum == "china":
        return float(_CHINA_EDGES[0]), float(_CHINA_EDGES[-1])
    if spectrum in _GERMAN_A_V:
        return _GERMAN_BAND
    return 0.0, 0.0


def target_psd(spectrum: str, f: np.ndarray) -> np.ndarray:
    """One-sided PSD G(f) of the vertical profile in m^2/(1/m); f in 1/m (cycles per metre).

    G is zero outside ``spectrum_band(spectrum)`` (band edges included in the band). At the
    China band breaks (0.0187, 0.0474, 0.1533 1/m) the upper band's coefficients apply.
    """
    _check_spectrum(spectrum)
    f = np.asarray(f, dtype=float)
    out = np.zeros(f.shape)
    f_min, f_max = spectrum_band(spectrum)
    inside = (f >= f_min) & (f <= f_max) & (f > 0.0)
    if spectrum == "none" or not inside.any():
        return out
    fi = f[inside]
    if spectrum == "china":
        band = np.clip(np.searchsorted(_CHINA_EDGES, fi, side="right") - 1, 0, 3)
        out[inside] = _MM2_TO_M2 * _CHINA_A[band] * fi ** (-_CHINA_N[band])
    else:
        omega = 2.0 * math.pi * fi
        a_v = _GERMAN_A_V[spectrum]
        oc2 = _GERMAN_OMEGA_C**2
        s_v = a_v * oc2 / ((omega**2 + _GERMAN_OMEGA_R**2) * (omega**2 + oc2))
        out[inside] = 2.0 * math.pi * s_v
    return out


def _cumulative_power(spectrum: str, f: np.ndarray) -> np.ndarray:
    """Integral of G from f_min to f (m^2), in closed form; constant outside the band."""
    f_min, f_max = spectrum_band(spectrum)
    fc = np.clip(np.asarray(f, dtype=float), f_min, f_max)
    if spectrum == "china":
        p = 1.0 - _CHINA_N
        lo, hi = _CHINA_EDGES[:-1], _CHINA_EDGES[1:]
        per_band = _MM2_TO_M2 * _CHINA_A / p * (hi**p - lo**p)
        at_edges = np.concatenate(([0.0], np.cumsum(per_band)))
        band = np.clip(np.searchsorted(_CHINA_EDGES, fc, side="right") - 1, 0, 3)
        part = _MM2_TO_M2 * _CHINA_A[band] / p[band] * (fc ** p[band] - lo[band] ** p[band])
        return at_edges[band] + part
    if spectrum in _GERMAN_A_V:
        # S_v = c [1/(W^2 + Wr^2) - 1/(W^2 + Wc^2)], c = A_v Wc^2 / (Wc^2 - Wr^2), and
        # int G(f) df = int S_v(W) dW with W = 2 pi f.
        wc, wr = _GERMAN_OMEGA_C, _GERMAN_OMEGA_R
        c = _GERMAN_A_V[spectrum] * wc**2 / (wc**2 - wr**2)

        def primitive(w: np.ndarray) -> np.ndarray:
            return c * (np.arctan(w / wr) / wr - np.arctan(w / wc) / wc)

        return primitive(2.0 * math.pi * fc) - primitive(2.0 * math.pi * f_min)
    return np.zeros(fc.shape)


def _fft_length(spectrum: str, n_points: int, spacing_m: float) -> int:
    """Number of FFT points: at least the output grid, and fine enough in frequency."""
    f_min, _ = spectrum_band(spectrum)
    n_resolution = math.ceil(_LINES_PER_F_MIN / (f_min * spacing_m) - 1e-9)
    return max(n_points, n_resolution)


def sample_profile(
    spectrum: str, length_m: float, spacing_m: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Random vertical rail profile with one-sided PSD ``target_psd(spectrum, f)``.

    Returns ``(x_m, z_m)``: the grid x = 0, spacing_m, ... up to length_m inclusive (if
    length_m is not a multiple of spacing_m the grid stops at the last point below it), and
    the profile z in metres, positive downward (a dip).

    Method: inverse FFT of N points at spacing dl with uniform random phases, i.e. the
    harmonic superposition z(x) = sum_k a_k cos(2 pi k df x + phi_k), df = 1/(N dl), with
    a_k^2 / 2 the integral of G over the line's frequency cell [(k - 1/2) df, (k + 1/2) df]
    clipped to the band. Lines whose cell misses the band have zero amplitude. One phase is
    drawn per FFT line, phi_k ~ U(0, 2 pi), from ``rng``. The mean square of z at every x is
    then exactly the integral of G over the band in expectation.

    Record length: N dl is at least length_m and at least 10 / f_min (frequency resolution
    f_min / 10). When length_m is shorter (e.g. 104 m against 2000 m for ``"china"``), a
    record of 10 / f_min is generated and its first length_m is returned (so two profiles
    shorter than 10 / f_min drawn with equally seeded generators at the same spacing agree
    where they overlap: the shorter is the start of the longer). When length_m is
    longer, N is the number of output points, so the output is one full period of the
    superposition and its variance equals the band integral of G up to round-off (and up to
    the random cos^2 weight of a line at the Nyquist frequency, which only carries power
    when the Nyquist frequency 1 / (2 spacing_m) lies within half a line of f_max).

    ``"none"`` returns zeros and draws nothing from ``rng``.

    Raises ValueError for an unknown spectrum, length_m <= 0 or not finite, spacing_m outside
    (0, min(length_m, 1 / (2 f_max))]; TypeError if ``rng`` is not a numpy Generator.
    """
    _check_spectrum(spectrum)
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
    length_m = float(length_m)
    spacing_m = float(spacing_m)
    if not (math.isfinite(length_m) and length_m > 0.0):
        raise ValueError(f"length_m must be finite and > 0 (m); got {length_m}")
    f_min, f_max = spectrum_band(spectrum)
    max_spacing = length_m if f_max <= 0.0 else min(length_m, 0.5 / f_max)
    if not (math.isfinite(spacing_m) and 0.0 < spacing_m <= max_spacing):
        nyquist = f", Nyquist 1/(2 spacing_m) >= f_max {f_max:g} 1/m" if f_max > 0.0 else ""
        raise ValueError(
            f"spacing_m must be in (0, {max_spacing:g}] m (<= length_m {length_m:g}{nyquist}) "
            f"for spectrum {spectrum!r}; got {spacing_m}"
        )

    n_points = int(math.floor(length_m / spacing_m + 1e-9)) + 1
    x = np.arange(n_points) * spacing_m
    if abs(x[-1] - length_m) <= 1e-9 * length_m:
        x[-1] = length_m
    if spectrum == "none":
        return x, np.zeros(n_points)

    n_fft = _fft_length(spectrum, n_points, spacing_m)
    n_lines = n_fft // 2  # lines k = 1 .. n_fft // 2 (the last is Nyquist when n_fft is even)
    df = 1.0 / (n_fft * spacing_m)
    k = np.arange(1, n_lines + 1)
    upper = (k + 0.5) * df
    if n_fft % 2 == 0:
        upper[-1] = n_lines * df  # the Nyquist line's cell ends at the Nyquist frequency
    edges = np.concatenate(([0.5 * df], upper))
    power = np.diff(_cumulative_power(spectrum, edges))  # a_k^2 / 2, m^2
    amplitude = np.sqrt(2.0 * np.clip(power, 0.0, None))

    phase = rng.uniform(0.0, 2.0 * math.pi, size=n_lines)
    spectrum_x = np.zeros(n_fft // 2 + 1, dtype=complex)
    spectrum_x[1:] = 0.5 * n_fft * amplitude * np.exp(1j * phase)
    if n_fft % 2 == 0:
        # numpy's irfft keeps only the real part of the Nyquist term, without the factor 2
        # that the other lines get from their conjugate partners.
        spectrum_x[-1] = n_fft * amplitude[-1] * math.cos(phase[-1])
    z = np.fft.irfft(spectrum_x, n=n_fft)[:n_points]
    return x, np.ascontiguousarray(z)
