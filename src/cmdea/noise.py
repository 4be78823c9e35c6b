"""Measurement noise on a response signal, and signal-to-noise ratios.

Noise at level p (p = 0.05 for 5 %) is zero-mean white Gaussian noise with standard deviation
p times the RMS of the clean signal, so its nominal SNR is -20 log10(p) dB
(1 %, 3 %, 5 %, 10 % give 40, 30.46, 26.02, 20 dB), as in the noise cases of
Shi et al., Shock and Vibration 2019, 4281514.
"""

from __future__ import annotations

import math

import numpy as np


def _check_level(level: float) -> float:
    try:
        value = float(level)
    except (TypeError, ValueError):
        raise ValueError(f"level must be a finite number >= 0; got {level!r}") from None
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"level must be a finite number >= 0 (0.05 = 5 %); got {level!r}")
    return value


def add_noise(signal: np.ndarray, level: float, rng: np.random.Generator) -> np.ndarray:
    """Return ``signal`` plus Gaussian noise of std ``level * RMS(signal)`` (same units).

    RMS is taken over all elements, sqrt(mean(signal^2)), mean included. ``level`` is a
    fraction (0.05 = 5 %), finite and >= 0. One standard normal value per element is always
    drawn from ``rng``, also for level 0, so the generator's state afterwards does not depend
    on the level. The input is not modified.

    Raises ValueError for a bad level or an empty or non-finite signal; TypeError if ``rng``
    is not a numpy Generator.
    """
    value = _check_level(level)
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
    x = np.asarray(signal, dtype=float)
    if x.size == 0:
        raise ValueError("signal must have at least one sample")
    if not np.all(np.isfinite(x)):
        raise ValueError("signal must be finite")
    rms = math.sqrt(float(np.mean(x * x)))
    return x + (value * rms) * rng.standard_normal(x.shape)


def snr_db(clean: np.ndarray, noisy: np.ndarray) -> float:
    """SNR in dB: 10 log10(sum clean^2 / sum (noisy - clean)^2); inf if noisy == clean."""
    c = np.asarray(clean, dtype=float)
    n = np.asarray(noisy, dtype=float)
    if c.shape != n.shape:
        raise ValueError(f"clean and noisy must have the same shape; got {c.shape} and {n.shape}")
    signal_energy = float(np.sum(c * c))
    noise_energy = float(np.sum((n - c) ** 2))
    if noise_energy == 0.0:
        return math.inf
    if signal_energy == 0.0:
        return -math.inf
    return 10.0 * math.log10(signal_energy / noise_energy)


def nominal_snr_db(level: float) -> float:
    """Nominal SNR in dB of noise at ``level`` times the signal RMS: -20 log10(level).

    ``level`` must be finite and >= 0; level 0 gives inf.
    """
    value = _check_level(level)
    if value == 0.0:
        return math.inf
    return -20.0 * math.log10(value)
