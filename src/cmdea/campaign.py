"""A field campaign's files made into a measured record: the axle-box accelerations at the
logger's rate, the positions by time (odometer or GNSS), the recording car's longitudinal
level by chainage and the line's slab layout.

The steps work on plain arrays and never read a file:

* :func:`to_metres_per_second2`: an acceleration in g or m/s² in m/s² (g = 9.80665 m/s²);
* :func:`resample`: the logger's samples at the model's ``integration.sampling_rate``,
  through a zero-phase anti-alias FIR (equal rates: the samples unchanged bit for bit);
* :func:`slab_layout`: the slab start chainages, regular from a first slab or as listed;
* :func:`register_profile`: the profile's longitudinal offset against the record, from the
  cross-correlation of the measured acceleration with one the coupled model simulates from
  the profile over a window of healthy track;
* :func:`import_campaign`: all of them, from the campaign's arrays to a record's arrays.

The files are read (with their checks, each refusal one line naming the file, the row and
the column) by :func:`read_campaign` and written by :func:`write_campaign_files`, at the end
of this module; the HDF5 record by :func:`cmdea.hdf5io.write_line_record`.

Conventions, those of the model: acceleration positive downward; the profile's level
positive downward (a dip is positive), in mm in the files and m in the record; chainage
increasing in the direction of travel; model x = chainage - chainage of the first slab's
start.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np
from scipy import signal as sps

from cmdea.errors import InputError

__all__ = [
    "GRAVITY",
    "CampaignFileError",
    "Registration",
    "anti_alias_filter",
    "check_pitch",
    "correlation_offset",
    "from_metres_per_second2",
    "import_campaign",
    "least_squares_speed",
    "read_acceleration",
    "read_campaign",
    "read_layout",
    "read_positions",
    "read_profile",
    "register_profile",
    "resample",
    "resample_ratio",
    "slab_layout",
    "to_metres_per_second2",
    "write_campaign_files",
]

GRAVITY = 9.80665  # m/s², standard gravity: the g of an accelerometer's data sheet
UNITS = {"g": "g", "m/s2": "m/s2", "m/s^2": "m/s2", "m/s²": "m/s2", "m s-2": "m/s2"}
PITCH_TOLERANCE_M = 0.01  # a listed slab pitch off slab.length by more is another track
GAP_FACTOR = 1.5  # a step longer than this times the median step is a gap in the record
CLIP_RUN = 3  # this many equal samples in a row at a column's largest |value|: clipped
MAX_RATIO_DENOMINATOR = 1000  # logger rate / model rate must be p/q with q <= this
RATIO_TOLERANCE = 1e-6  # relative: a logger clock further off is not resampled exactly


class CampaignFileError(InputError):
    """A campaign file that is missing, unreadable or fails a check (names file, row and
    column)."""


# --------------------------------------------------------------------------------- units
def to_metres_per_second2(values: np.ndarray, unit: str) -> np.ndarray:
    """``values`` in ``unit`` (``g`` or ``m/s2``) as m/s²; m/s² is returned unchanged."""
    unit = UNITS.get(unit, unit)
    if unit == "m/s2":
        return np.asarray(values, dtype=float)
    if unit == "g":
        return np.asarray(values, dtype=float) * GRAVITY
    raise ValueError(f"acceleration_unit: {unit!r} must be g or m/s2")


def from_metres_per_second2(values: np.ndarray, unit: str) -> np.ndarray:
    """``values`` (m/s²) in ``unit`` (``g`` or ``m/s2``)."""
    unit = UNITS.get(unit, unit)
    if unit == "m/s2":
        return np.asarray(values, dtype=float)
    if unit == "g":
        return np.asarray(values, dtype=float) / GRAVITY
    raise ValueError(f"acceleration_unit: {unit!r} must be g or m/s2")


# ---------------------------------------------------------------------------- resampling
def resample_ratio(logger_rate_hz: float, model_rate_hz: float) -> tuple[int, int]:
    """(up, down): model rate = logger rate x up / down, to 1 ppm, down <= 1000.

    Raises ValueError (naming ``logger_rate``) when no such ratio exists: a logger whose
    clock is not a simple ratio of the model's rate is not resampled exactly.
    """
    ratio = Fraction(model_rate_hz / logger_rate_hz).limit_denominator(MAX_RATIO_DENOMINATOR)
    exact = model_rate_hz / logger_rate_hz
    if ratio == 0 or abs(float(ratio) - exact) > RATIO_TOLERANCE * exact:
        raise ValueError(f"logger_rate: {logger_rate_hz:.9g} Hz is not a ratio p/q (q <= "
                         f"{MAX_RATIO_DENOMINATOR}) of the model's {model_rate_hz:g} Hz to "
                         "1 ppm")
    return ratio.numerator, ratio.denominator


def anti_alias_filter(up: int, down: int, model_rate_hz: float,
                      attenuation_db: float = 80.0) -> np.ndarray:
    """The FIR of a resampling by up/down to ``model_rate_hz``: a Kaiser-window low-pass at
    the rate logger x up, flat (0.01 % ripple at 80 dB) to 0.4 x the model rate and
    ``attenuation_db`` down from the model's Nyquist frequency 0.5 x its rate on, so that
    nothing above the new Nyquist folds back. Unit gain at 0 Hz: resample_poly scales it by
    ``up`` for the zero-stuffing."""
    fast = model_rate_hz * down  # = logger rate x up, the rate the filter runs at
    edge_pass, edge_stop = 0.4 * model_rate_hz, 0.5 * model_rate_hz
    numtaps, beta = sps.kaiserord(attenuation_db, (edge_stop - edge_pass) / (0.5 * fast))
    numtaps += 1 - numtaps % 2  # odd: a symmetric filter of integer delay, zero phase
    taps = sps.firwin(numtaps, 0.5 * (edge_pass + edge_stop), window=("kaiser", beta),
                      fs=fast)
    return taps


def resample(values: np.ndarray, logger_rate_hz: float, model_rate_hz: float) -> np.ndarray:
    """Samples (n x columns or n) at ``logger_rate_hz`` resampled to ``model_rate_hz`` along
    the first axis, zero-phase (:func:`anti_alias_filter` through
    ``scipy.signal.resample_poly``): output sample k is at the input's time of sample 0 plus
    k / model rate. Equal rates (to 1e-9): ``values`` itself, bit for bit. No upsampling."""
    values = np.asarray(values, dtype=float)
    if abs(logger_rate_hz - model_rate_hz) <= 1e-9 * model_rate_hz:
        return values
    if logger_rate_hz < model_rate_hz:
        raise ValueError(f"logger_rate: {logger_rate_hz:g} Hz is below the model's "
                         f"{model_rate_hz:g} Hz (no upsampling)")
    up, down = resample_ratio(logger_rate_hz, model_rate_hz)
    taps = anti_alias_filter(up, down, model_rate_hz)
    # The ends are padded with the end samples (not zeros): a record starts and ends with
    # the train running, and a zero pad would ring into its first and last samples.
    return sps.resample_poly(values, up, down, axis=0, window=taps, padtype="line")


# -------------------------------------------------------------------------------- layout
def slab_layout(slab_length_m: float, first_chainage_m: float | None = None,
                end_chainage_m: float | None = None, starts_m: np.ndarray | None = None
                ) -> np.ndarray:
    """Slab start chainages (m): ``starts_m`` as listed (checked by :func:`check_pitch`), or
    the regular slabs of ``slab_length_m`` from ``first_chainage_m`` that start before
    ``end_chainage_m`` (the profile's end: the last one may reach past it)."""
    if starts_m is not None:
        return np.asarray(starts_m, dtype=float)
    n = math.ceil((end_chainage_m - first_chainage_m) / slab_length_m - 1e-9)
    return first_chainage_m + slab_length_m * np.arange(max(n, 0))


def check_pitch(starts_m: np.ndarray, slab_length_m: float) -> int | None:
    """Index of the first slab whose start is not one ``slab_length_m`` (to
    :data:`PITCH_TOLERANCE_M`) after the one before, or None: the model has one slab
    length."""
    pitch = np.diff(np.asarray(starts_m, dtype=float))
    bad = np.flatnonzero(np.abs(pitch - slab_length_m) > PITCH_TOLERANCE_M)
    return int(bad[0]) + 1 if bad.size else None


# -------------------------------------------------------------------------- registration
@dataclass(frozen=True)
class Registration:
    """The profile's registration against the record.

    ``offset_m``: added to the profile's chainage to align it with the record (m);
    ``correlation``: the peak's normalised cross-correlation; ``confidence_m``: the 95 %
    half-width of the offset; ``chance_correlation``: 3 / sqrt(N), a peak of unrelated
    signals over N independent samples stays below it (at about 99.7 %); ``shift_m``: the
    shift applied, the offset when it is resolved (a peak above chance, off lag 0 and larger
    than its confidence), else 0; ``window_m``: the length of record compared; ``lags_m``,
    ``correlations``: the cross-correlation over the lags searched.
    """

    offset_m: float
    correlation: float
    confidence_m: float
    chance_correlation: float
    shift_m: float
    window_m: float
    lags_m: np.ndarray
    correlations: np.ndarray


def _bandpass(values: np.ndarray, spacing_m: float, wavelengths_m: tuple[float, float]):
    """Zero-phase Butterworth band-pass over wavelengths (shortest, longest) in m."""
    shortest, longest = wavelengths_m
    sos = sps.butter(4, [1.0 / longest, 1.0 / shortest], btype="band", fs=1.0 / spacing_m,
                     output="sos")
    return sps.sosfiltfilt(sos, values)


def correlation_offset(position_m: np.ndarray, measured: np.ndarray,
                       simulated_position_m: np.ndarray, simulated: np.ndarray,
                       max_lag_m: float = 2.0, wavelengths_m: tuple[float, float] = (1.0, 8.0),
                       settle_m: float = 3.0) -> Registration:
    """The lag that best aligns ``simulated`` (from the profile as given) with ``measured``.

    Both are put on one uniform grid of positions (the simulated pass's sample travel),
    band-passed to ``wavelengths_m`` (where the profile dominates the response: longer than
    the pad spacing and its harmonics), the simulated start's first ``settle_m`` dropped
    (it starts from static equilibrium), and correlated over lags of +-``max_lag_m``; the peak
    is refined by a parabola through its neighbours (a peak above chance at the end of the
    lags is refused: the offset lies beyond them). Simulated features that lie L further
    along than the measured ones mean the profile lies L too far along: the offset is -L.

    The confidence is 1.96 sigma with sigma^2 = (1 - r^2) / (r^2 N (2 pi f_rms)^2), the
    delay-estimation bound for a peak correlation r, N = 2 B W independent samples over a
    band of B cycles/m and a window W, and f_rms the simulated signal's RMS wavenumber (not
    below a tenth of the grid's spacing, the peak's interpolation). A
    peak below 3 / sqrt(N) is what unrelated signals give: the offset is reported, not
    applied.
    """
    spacing = float(np.median(np.diff(simulated_position_m)))
    start = max(simulated_position_m[0] + settle_m, position_m[0])
    end = min(simulated_position_m[-1], position_m[-1])
    grid = np.arange(start, end, spacing)
    lag = int(round(max_lag_m / spacing))
    if grid.size < 4 * lag + 8:
        raise ValueError(f"register_window: {end - start:.1f} m of record to compare, too "
                         f"short for lags of +-{max_lag_m:g} m")
    m = _bandpass(np.interp(grid, position_m, measured), spacing, wavelengths_m)
    s = _bandpass(np.interp(grid, simulated_position_m, simulated), spacing, wavelengths_m)
    core = m[lag: m.size - lag]
    core = core - core.mean()
    windows = np.lib.stride_tricks.sliding_window_view(s, core.size)  # (2 lag + 1, n)
    windows = windows - windows.mean(axis=1, keepdims=True)
    r = windows @ core / (np.linalg.norm(windows, axis=1) * np.linalg.norm(core))
    lags_m = (np.arange(r.size) - lag) * spacing
    k = int(np.argmax(r))
    shortest, longest = wavelengths_m
    n_independent = 2.0 * (1.0 / shortest - 1.0 / longest) * core.size * spacing
    chance = 3.0 / math.sqrt(n_independent)
    edge = k in (0, r.size - 1)
    if edge and r[k] > chance:
        raise ValueError(f"register_lag: the correlation ({r[k]:.2f}) peaks at the end of the "
                         f"+-{max_lag_m:g} m searched ({lags_m[k]:+.2f} m); the profile is "
                         "not registered within it")
    a, b, c = (r[k], r[k], r[k]) if edge else (r[k - 1], r[k], r[k + 1])
    vertex = 0.5 * (a - c) / (a - 2 * b + c) if (a - 2 * b + c) < 0 else 0.0
    lead = (k - lag + vertex) * spacing
    peak = float(b - 0.25 * (a - c) * vertex)
    sc = s[lag: s.size - lag]
    wavenumber2 = np.mean(np.gradient(sc, spacing) ** 2) / np.mean(sc ** 2)  # (2 pi f_rms)^2
    rho = min(abs(peak), 1.0 - 1e-12)
    sigma = math.sqrt((1 - rho ** 2) / (rho ** 2 * n_independent * wavenumber2))
    # Not below a tenth of a sample's travel: the parabola through three samples of the peak
    # and a response that is not quite a shifted copy leave that much (0.2 mm of 8.3 mm on a
    # healthy record with 1 % noise) where the bound alone would claim less.
    confidence = max(1.96 * sigma, 0.1 * spacing)
    resolved = peak > chance and k != lag and abs(lead) > confidence
    return Registration(offset_m=-lead, correlation=peak, confidence_m=confidence,
                        chance_correlation=chance, shift_m=-lead if resolved else 0.0,
                        window_m=core.size * spacing, lags_m=lags_m, correlations=r)


def _window_slabs(params, position_m: np.ndarray, first: int, slabs: int,
                  window_m: float) -> int:
    """Slabs of the window's model from line slab ``first``: until its pass (front wheel to
    estimated_end + end_margin) covers ``window_m`` or reaches the record's end."""
    length = params.geometry.slab_length
    reach = position_m[-1] - first * length - params.end_margin
    return min(math.ceil((params.front_start + window_m) / length) + 1,
               math.floor(reach / length + 1e-9) + 1, slabs - first)


def register_profile(config: dict, speed_kmh: float, position_m: np.ndarray,
                     acceleration: np.ndarray, profile_x: np.ndarray, profile_z: np.ndarray,
                     slabs: int, window_m: float = 60.0, max_lag_m: float = 2.0
                     ) -> Registration:
    """The registration of the profile ``(profile_x, profile_z)`` (m, model coordinates)
    against the record ``acceleration`` (m/s², at the model's sampling rate) at
    ``position_m`` (model coordinates) over about ``window_m`` of its start.

    One simulation: the coupled model of the config on healthy track (``slabs`` slabs of the
    line at most), from the profile as given; then :func:`correlation_offset`. A record of a
    train already running (it reaches back before the window's pass) is compared with a
    model train that runs up to ``estimation.robust_settle_m`` before the window on healthy
    lead-in slabs (:func:`cmdea.config.with_lead_in`; the profile mirrored where it does not
    reach back, :func:`cmdea.measured.settling_profile`), so that neither carries a start
    transient the other has not: the window starts that far into the record where the record
    is long enough. When the first comparison resolves an offset, a second simulation from
    the profile shifted by it measures what is left: the response to a shifted profile is
    not the shifted response (the rail is supported at pads that do not move with it),
    which biases the first offset by a few mm, and the estimators are sensitive to mm. The
    offset reported is the sum, its correlation and confidence the second's.
    """
    import dataclasses

    from cmdea.config import model_parameters, values, with_lead_in
    from cmdea.measured import MeasuredFileError, settling_profile
    from cmdea.model import CoupledModel

    params = model_parameters(config)
    settle = float(values(config)["estimation"]["robust_settle_m"])
    length = params.geometry.slab_length
    position_m = np.asarray(position_m, dtype=float)
    least = 2 * (2 * max_lag_m) + 6.0  # m of pass the comparison needs, its settling included

    def pass_length(first: int, n: int) -> float:
        return (n - 1) * length + params.end_margin - params.front_start if n >= 3 else 0.0

    # The window's first slab: where the record reaches `settle` back before its pass, if the
    # record is long enough from there; else the first slab whose pass the record covers.
    earliest = max(0, math.ceil((position_m[0] - params.front_start) / length - 1e-9))
    settled = max(0, math.ceil((position_m[0] + settle - params.front_start) / length - 1e-9))
    first = settled
    n = _window_slabs(params, position_m, first, slabs, window_m)
    if pass_length(first, n) < least:
        first = earliest
        n = _window_slabs(params, position_m, first, slabs, window_m)
    if pass_length(first, n) < least:
        raise ValueError(f"register_window: the record covers {pass_length(first, n):.1f} m "
                         "of a model's pass over the line's slabs, too little to register")
    origin = first * length
    # The healthy window's model; the last slab known, the others "estimated" but healthy
    # (the geometry needs estimated units; none is damaged here).
    geometry = dataclasses.replace(params.geometry, slabs=n, known_slabs_before=n - 2,
                                   known_slabs_after=1)
    window = dataclasses.replace(params, geometry=geometry)
    back = origin + params.front_start - position_m[0]  # how far the record reaches back
    lead_in = min(settle, back) if back > 0 else 0.0
    window, k, lead_in = with_lead_in(window, lead_in, speed_kmh)
    shift = k * length  # model x = window x + shift
    local_x, local_z = profile_x - origin, np.asarray(profile_z, dtype=float)

    def compare(shift_m: float) -> Registration:
        x, z = local_x + shift_m, local_z
        if k and x[0] > window.rear_wheel_start - shift + 1e-9:  # no profile that far back
            ahead = x >= -1e-9
            try:
                x, z = settling_profile(x[ahead], z[ahead], shift)
            except MeasuredFileError as exc:
                raise ValueError(f"register_window: {exc}") from None
        else:
            x = x + shift
        keep = (x >= -1.0) & (x <= (k + n) * length + 1.0)
        model = CoupledModel(window, speed_kmh, x[keep], z[keep])
        result = model.simulate(np.zeros((1, model.geometry.n_units)))
        return correlation_offset(position_m, acceleration, result.position_m - shift + origin,
                                  result.wheel_acceleration[0], max_lag_m,
                                  settle_m=max(3.0, lead_in))

    found = compare(0.0)
    if found.shift_m == 0.0:
        return found
    left = compare(found.shift_m)
    offset = found.shift_m + left.offset_m
    return dataclasses.replace(left, offset_m=offset, shift_m=offset,
                               lags_m=left.lags_m + found.shift_m)


# ---------------------------------------------------------------------------------- import
def least_squares_speed(time_s: np.ndarray, chainage_m: np.ndarray) -> float:
    """The speed (km/h) of the straight line fitted to chainage against time, rounded to
    1e-6 km/h (3 nm/s at 300 km/h, far below any odometer's resolution): the fit's rounding
    error otherwise reaches the model, whose pass length in samples can flip with the last
    bit of a round speed."""
    slope = np.polyfit(np.asarray(time_s, dtype=float) - time_s[0],
                       np.asarray(chainage_m, dtype=float) - chainage_m[0], 1)[0]
    return round(float(slope * 3.6), 6)


def import_campaign(campaign: dict, config: dict, axle: str | None = None,
                    register: bool = True, register_window_m: float = 60.0,
                    first_slab_chainage_m: float | None = None,
                    progress: Callable[[str], None] = lambda message: None) -> dict:
    """The record of a campaign (:func:`read_campaign`'s dict) for the ``config``'s model.

    Converts the accelerations to m/s², resamples them to ``integration.sampling_rate``,
    interpolates the positions to every output sample, lays out the slabs (the campaign's
    layout, else regular ones of ``slab.length`` from ``first_slab_chainage_m``, default the
    profile's first chainage), moves everything to model coordinates (x = 0 at the first
    slab's start) and, with ``register``, registers the profile over ``register_window_m``.

    Returns plain values: ``time_s``, ``position_m``, ``axle_acceleration`` (n x axles,
    m/s²), ``axles``, ``wheel_acceleration`` (the ``axle`` column, default the first),
    ``axle``, ``speed_kmh``, ``sampling_rate_hz``, ``logger_rate_hz``, ``profile_x``,
    ``profile_z`` (m), ``slab_start_chainage_m``, ``slab_id``, ``chainage_origin_m``,
    ``registration`` (a :class:`Registration` or None), ``acceleration_unit``. Raises
    :class:`CampaignFileError` naming the file, row and column of a check that fails.
    """
    from cmdea.config import model_parameters

    params = model_parameters(config)
    fs = params.integration.sampling_rate
    length = params.geometry.slab_length
    acc, pos, prof = campaign["acceleration"], campaign["positions"], campaign["profile"]
    axles = list(acc["axles"])
    axle = axles[0] if axle is None else axle
    if axle not in axles:
        raise CampaignFileError(f"--axle: {axle!r} is not a column of {acc['file']} "
                                f"({', '.join(axles)})")
    rate = acc["rate_hz"]
    if rate < fs * (1 - 1e-9):
        raise CampaignFileError(f"{acc['file']}: column time_s: the logger's rate {rate:g} Hz "
                                f"is below the model's integration.sampling_rate {fs:g} Hz "
                                "(no upsampling)")
    values = np.column_stack([to_metres_per_second2(acc["values"][:, i], acc["units"][i])
                              for i in range(len(axles))])
    try:
        resampled = resample(values, rate, fs)
    except ValueError as exc:
        raise CampaignFileError(f"{acc['file']}: column time_s: {exc}") from None
    equal = resampled is values
    time_s = acc["time_s"] if equal else acc["time_s"][0] + np.arange(resampled.shape[0]) / fs
    if not equal:  # resample_poly's last sample may lie up to a logger step past the record
        inside = time_s <= acc["time_s"][-1] + 1e-9 / fs
        time_s, resampled = time_s[inside], resampled[inside]
    if not equal:
        progress(f"import: {values.shape[0]} samples at {rate:g} Hz resampled to "
                 f"{resampled.shape[0]} at {fs:g} Hz")
    p_time, chain = pos["time_s"], pos["chainage_m"]
    if p_time[0] > time_s[0] + 1e-9 or p_time[-1] < time_s[-1] - 1e-9:
        row = 1 if p_time[0] > time_s[0] + 1e-9 else p_time.size
        raise CampaignFileError(
            f"{pos['file']}: row {row}, column time_s: the fixes span {p_time[0]:g}-"
            f"{p_time[-1]:g} s, the acceleration {time_s[0]:g}-{time_s[-1]:g} s "
            "(positions are interpolated, not extrapolated)")
    chainage = np.interp(time_s, p_time, chain)
    px, pz = prof["chainage_m"], prof["level_mm"] * 1e-3
    lay = campaign.get("layout")
    first_start = px[0] if first_slab_chainage_m is None else float(first_slab_chainage_m)
    if lay is not None:
        starts, ids, lay_file = lay["start_chainage_m"], list(lay["slab"]), lay["file"]
        bad = check_pitch(starts, length)
        if bad is not None:
            raise CampaignFileError(
                f"{lay_file}: row {bad + 1}, column start_chainage_m: the slab starts "
                f"{starts[bad] - starts[bad - 1]:.4f} m after the one before, the model's "
                f"slab.length is {length:g} m (to {PITCH_TOLERANCE_M * 100:g} cm)")
    else:
        starts = slab_layout(length, first_start, px[-1])
        ids = [str(i + 1) for i in range(starts.size)]
        lay_file = f"--first-slab-chainage-m {first_start:.17g} (the regular layout)"
        if starts.size == 0:
            raise CampaignFileError(f"{prof['file']}: row {px.size}, column chainage_m: the "
                                    f"profile ends at {px[-1]:.3f} m, before the first slab "
                                    f"from {first_start:.3f} m")
    record_end = chainage[-1]
    if px[0] > starts[0] + 1e-6:
        raise CampaignFileError(
            f"{prof['file']}: row 1, column chainage_m: the profile starts at {px[0]:.3f} m, "
            f"after the first slab's start {starts[0]:.3f} m")
    if px[-1] < record_end - 1e-6:
        raise CampaignFileError(
            f"{prof['file']}: row {px.size}, column chainage_m: the profile ends at "
            f"{px[-1]:.3f} m, before the record's end {record_end:.3f} m")
    if starts[-1] + length < record_end - 1e-6:
        raise CampaignFileError(
            f"{lay_file}: row {starts.size}, column start_chainage_m: the last slab ends at "
            f"{starts[-1] + length:.3f} m, before the record's end {record_end:.3f} m")
    # The line's slabs are those the profile reaches: a layout may list the whole line.
    kept = int(np.count_nonzero(starts < px[-1] - 1e-6))
    if kept < starts.size:
        progress(f"import: {starts.size - kept} slabs of the layout beyond the profile's end "
                 "left out")
        starts, ids = starts[:kept], ids[:kept]
    origin = float(starts[0])
    speed = least_squares_speed(p_time, chain)
    if not speed > 0:
        raise CampaignFileError(f"{pos['file']}: column chainage_m: the fixes give a speed of "
                                f"{speed:g} km/h")
    position = chainage - origin
    profile_x = px - origin
    column = axles.index(axle)
    registration = None
    if register:
        progress(f"import: registering the profile over {register_window_m:g} m of the record")
        try:
            registration = register_profile(config, speed, position, resampled[:, column],
                                            profile_x, pz, starts.size, register_window_m)
        except ValueError as exc:
            raise CampaignFileError(f"{acc['file']}: {exc} (or import with --no-register)"
                                    ) from None
        profile_x = profile_x + registration.shift_m
    return {
        "time_s": np.asarray(time_s, dtype=float),
        "position_m": position,
        "axle_acceleration": resampled,
        "axles": axles,
        "axle": axle,
        "wheel_acceleration": resampled[:, column],
        "acceleration_unit": UNITS.get(acc["units"][column], acc["units"][column]),
        "speed_kmh": speed,
        "sampling_rate_hz": fs,
        "logger_rate_hz": rate,
        "profile_x": profile_x,
        "profile_z": pz,
        "slab_start_chainage_m": np.asarray(starts, dtype=float),
        "slab_id": [str(i) for i in ids],
        "chainage_origin_m": origin,
        "registration": registration,
    }


# ------------------------------------------------------------------------------ the files
# Reading and writing the campaign's tables. Row numbers in messages count the data rows,
# row 1 the first after the header (line 2 of a CSV file).
_NAN_TEXT = {"", "nan", "NaN", "NAN", "na", "NA", "N/A", "null", "NULL", "None"}
_HEADER_UNIT = re.compile(r"^(?P<name>.*?)\s*\[(?P<unit>[^\]]*)\]\s*$")


def _read_table(path: str | Path):
    """(column names, {name: text values}) of a ``.csv``, ``.csv.gz`` or ``.parquet``
    file, every cell as it is written."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise CampaignFileError(f"{path}: no such file")
    name = path.name.lower()
    try:
        if name.endswith(".parquet"):
            try:
                frame = pd.read_parquet(path)
            except ImportError:
                raise CampaignFileError(f"{path}: reading Parquet needs pyarrow (pip install "
                                        "pyarrow) or a CSV file") from None
            frame = frame.astype(str)
        elif name.endswith((".csv", ".csv.gz")):
            frame = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
        else:
            raise CampaignFileError(f"{path}: not .csv, .csv.gz or .parquet")
    except CampaignFileError:
        raise
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        what = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
        raise CampaignFileError(f"{path}: not a readable table ({what})") from None
    columns = [str(c).strip() for c in frame.columns]
    if len(set(columns)) != len(columns):
        dup = next(c for c in columns if columns.count(c) > 1)
        raise CampaignFileError(f"{path}: column {dup} appears twice")
    if frame.shape[0] == 0:
        raise CampaignFileError(f"{path}: no rows")
    return columns, {c: frame.iloc[:, i].to_numpy() for i, c in enumerate(columns)}


def _numbers(path, column: str, text: np.ndarray) -> np.ndarray:
    """The column as finite floats; the first cell that is not names its row."""
    import pandas as pd

    values = pd.to_numeric(pd.Series(text), errors="coerce").to_numpy(dtype=float)
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        i = int(bad[0])
        cell = str(text[i]).strip()
        what = ("is empty" if cell == "" else "is NaN" if cell in _NAN_TEXT or cell.lower() ==
                "nan" else f"{cell!r} is not a finite number")
        raise CampaignFileError(f"{path}: row {i + 1}, column {column}: {what}")
    return values


def _expect(path, columns: list[str], expected: list[str]) -> None:
    for name in expected:
        if name not in columns:
            raise CampaignFileError(f"{path}: column {name} is missing (expected "
                                    f"{', '.join(expected)}; found {', '.join(columns)})")
    for name in columns:
        if name not in expected:
            raise CampaignFileError(f"{path}: column {name} is not one of "
                                    f"{', '.join(expected)}")


def _increasing(path, column: str, values: np.ndarray, gaps: bool = True) -> None:
    """Strictly increasing, and (``gaps``) no step over GAP_FACTOR x the median step."""
    step = np.diff(values)
    bad = np.flatnonzero(step <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise CampaignFileError(f"{path}: row {i + 1}, column {column}: {values[i]:.17g} does "
                                f"not increase on row {i}'s {values[i - 1]:.17g}")
    if gaps and step.size >= 2:
        median = float(np.median(step))
        gap = np.flatnonzero(step > GAP_FACTOR * median)
        if gap.size:
            i = int(gap[0]) + 1
            raise CampaignFileError(f"{path}: row {i + 1}, column {column}: a gap of "
                                    f"{step[i - 1]:.6g} after row {i}, the median step is "
                                    f"{median:.6g}")


def _clipped(path, column: str, values: np.ndarray) -> None:
    """Refuse a run of CLIP_RUN or more equal samples at the column's largest |value|: the
    sensor or logger saturated there."""
    top = np.max(np.abs(values))
    if top == 0:
        return
    at = np.abs(values) == top
    same = at[1:] & at[:-1] & (values[1:] == values[:-1])
    run = np.convolve(same.astype(int), np.ones(CLIP_RUN - 1, dtype=int), "valid")
    hit = np.flatnonzero(run == CLIP_RUN - 1)
    if hit.size:
        i = int(hit[0])
        raise CampaignFileError(f"{path}: row {i + 1}, column {column}: {CLIP_RUN} or more "
                                f"equal samples at the column's largest |value| "
                                f"{values[i]:.6g} (clipped)")


def _axle_columns(path, columns: list[str], option_unit: str | None):
    """(names, units) of the axle columns after ``time_s``: each one's unit from its header
    (``axle_1 [g]``) or ``option_unit``."""
    if not columns or columns[0] != "time_s":
        raise CampaignFileError(f"{path}: column time_s is missing (the first column must be "
                                f"time_s; found {', '.join(columns)})")
    if len(columns) < 2:
        raise CampaignFileError(f"{path}: no axle column after time_s")
    option = None if option_unit is None else UNITS.get(option_unit)
    names, units = [], []
    for column in columns[1:]:
        match = _HEADER_UNIT.match(column)
        name, unit = (match["name"], match["unit"].strip()) if match else (column, None)
        if unit is not None:
            if unit not in UNITS:
                raise CampaignFileError(f"{path}: column {column}: unit {unit!r} is not one of "
                                        "g, m/s2")
            unit = UNITS[unit]
            if option is not None and option != unit:
                raise CampaignFileError(f"{path}: column {column}: the header says {unit}, "
                                        f"--acceleration-unit {option_unit}")
        elif option is None:
            raise CampaignFileError(f"{path}: column {column}: no unit (write {column} [g] "
                                    "or [m/s2], or give --acceleration-unit)")
        names.append(name)
        units.append(unit or option)
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise CampaignFileError(f"{path}: axle {dup} appears twice")
    return names, units


def read_acceleration(path: str | Path, unit: str | None = None) -> dict:
    """The acceleration file: ``time_s``, ``values`` (n x axles, in the file's units),
    ``axles``, ``units``, ``rate_hz`` (samples per second over the record), checked."""
    columns, table = _read_table(path)
    names, units = _axle_columns(path, columns, unit)
    time_s = _numbers(path, "time_s", table["time_s"])
    if time_s.size < 2:
        raise CampaignFileError(f"{path}: column time_s: one sample is no record")
    _increasing(path, "time_s", time_s)
    values = np.column_stack([_numbers(path, c, table[c]) for c in columns[1:]])
    for i, column in enumerate(columns[1:]):
        _clipped(path, column, values[:, i])
    # The rate over the whole record, not the median step: a logger's time stamps written
    # to a few digits make single steps unequal but their mean exact.
    rate = (time_s.size - 1) / (time_s[-1] - time_s[0])
    return {"file": str(path), "time_s": time_s, "values": values, "axles": names,
            "units": units, "rate_hz": float(rate)}


def read_positions(path: str | Path) -> dict:
    """The positions file: ``time_s``, ``chainage_m``, both strictly increasing, no gaps."""
    columns, table = _read_table(path)
    _expect(path, columns, ["time_s", "chainage_m"])
    time_s = _numbers(path, "time_s", table["time_s"])
    chainage = _numbers(path, "chainage_m", table["chainage_m"])
    if time_s.size < 2:
        raise CampaignFileError(f"{path}: column time_s: one fix gives no speed")
    _increasing(path, "time_s", time_s)
    _increasing(path, "chainage_m", chainage, gaps=False)  # speed may vary between fixes
    return {"file": str(path), "time_s": time_s, "chainage_m": chainage}


def read_profile(path: str | Path) -> dict:
    """The profile file: ``chainage_m`` (strictly increasing, no gaps), ``level_mm``."""
    columns, table = _read_table(path)
    _expect(path, columns, ["chainage_m", "level_mm"])
    chainage = _numbers(path, "chainage_m", table["chainage_m"])
    level = _numbers(path, "level_mm", table["level_mm"])
    if chainage.size < 4:
        raise CampaignFileError(f"{path}: column chainage_m: fewer than 4 points")
    _increasing(path, "chainage_m", chainage)
    return {"file": str(path), "chainage_m": chainage, "level_mm": level}


def read_layout(path: str | Path) -> dict:
    """The layout file: ``slab`` (ids as text), ``start_chainage_m`` strictly increasing."""
    columns, table = _read_table(path)
    _expect(path, columns, ["slab", "start_chainage_m"])
    ids = [str(v).strip() for v in table["slab"]]
    empty = [i for i, v in enumerate(ids) if v == ""]
    if empty:
        raise CampaignFileError(f"{path}: row {empty[0] + 1}, column slab: is empty")
    starts = _numbers(path, "start_chainage_m", table["start_chainage_m"])
    _increasing(path, "start_chainage_m", starts, gaps=False)  # the pitch is checked later
    return {"file": str(path), "slab": ids, "start_chainage_m": starts}


def read_campaign(acceleration: str | Path, positions: str | Path, profile: str | Path,
                  layout: str | Path | None = None, acceleration_unit: str | None = None
                  ) -> dict:
    """The campaign's files as plain arrays, each checked: ``{"acceleration": ...,
    "positions": ..., "profile": ..., "layout": ... or None, "sources": [files]}`` (see
    :func:`read_acceleration` and its siblings). Raises :class:`CampaignFileError` in one
    line naming the file, the row and the column."""
    out = {
        "acceleration": read_acceleration(acceleration, acceleration_unit),
        "positions": read_positions(positions),
        "profile": read_profile(profile),
        "layout": None if layout is None else read_layout(layout),
    }
    out["sources"] = [str(p) for p in (acceleration, positions, profile, layout) if p]
    return out


def _write_csv(path: Path, header: list[str], columns: list[np.ndarray]) -> None:
    """A CSV of ``columns`` at full precision (%.17g: a float read back is the same float),
    gzip-compressed for a ``.gz`` name, through a temporary file renamed on success."""
    import gzip

    from cmdea.hdf5io import atomic_path

    rows = np.column_stack([np.asarray(c, dtype=float) for c in columns])
    with atomic_path(path) as tmp:
        opener = gzip.open if path.name.endswith(".gz") else open
        with opener(tmp, "wt", newline="") as fh:
            fh.write(",".join(header) + "\n")
            np.savetxt(fh, rows, fmt="%.17g", delimiter=",")


def write_campaign_files(directory: str | Path, *, time_s, acceleration, axles: list[str],
                         unit: str, fix_time_s, fix_chainage_m, profile_chainage_m,
                         profile_level_mm, slab_id: list[str], slab_start_chainage_m,
                         gzip: bool = False) -> list[Path]:
    """The campaign files of a record in ``directory``: ``acceleration.csv`` (``.csv.gz``
    with ``gzip``; m/s² or g: ``unit`` in each header), ``positions.csv``, ``profile.csv``,
    ``layout.csv``. Returns their paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    acc = np.asarray(acceleration, dtype=float).reshape(len(time_s), -1)
    paths = [directory / ("acceleration.csv.gz" if gzip else "acceleration.csv"),
             directory / "positions.csv", directory / "profile.csv", directory / "layout.csv"]
    _write_csv(paths[0], ["time_s", *[f"{a} [{unit}]" for a in axles]],
               [time_s, *acc.T])
    _write_csv(paths[1], ["time_s", "chainage_m"], [fix_time_s, fix_chainage_m])
    _write_csv(paths[2], ["chainage_m", "level_mm"], [profile_chainage_m, profile_level_mm])
    import csv

    from cmdea.hdf5io import atomic_path

    with atomic_path(paths[3]) as tmp, open(tmp, "w", newline="") as fh:
        rows = csv.writer(fh, lineterminator="\n")  # quotes an id holding a comma
        rows.writerow(["slab", "start_chainage_m"])
        rows.writerows([i, f"{s:.17g}"] for i, s in zip(slab_id, slab_start_chainage_m,
                                                         strict=True))
    return paths
