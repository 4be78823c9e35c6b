"""HDF5 files of the project: written atomically, every dataset with a ``units`` attribute.

Every layout of the project is read and written here and nowhere else (docs/file-formats.md):

* an *irregularity* file (``cmdea irregularity``): ``/irregularity``;
* a *simulated* file (``cmdea simulate`` / ``cmdea noise``): ``/signal``, ``/track``,
  ``/irregularity``;
* a *measured* file (``cmdea measure``): what a campaign has, ``/signal`` and
  ``/irregularity`` at the paths a simulated file has them, and the truth in ``/truth``
  (the simulated file it was made from), which no estimator reads; a measured file
  imported from a campaign's files (``cmdea import``) adds ``/line`` and every axle's record;
* an *estimate* file (``cmdea estimate``): ``/estimate``;
* an *effect index* file (``cmdea effect-index``): ``/effect``.

Any output file, HDF5 or not, is written under a temporary name beside the target and renamed
once complete (:func:`atomic_path`), so a failed run leaves nothing behind; it gets the mode
the umask gives a new file, as any file the user creates.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from cmdea import __version__
from cmdea.errors import InputError


class InputFileError(InputError):
    """An input HDF5 file that is missing, unreadable or lacks an expected dataset."""


# ------------------------------------------------------------------------ writing and reading
def _create_beside(path: Path) -> str:
    """Create an empty, new file of a unique name beside ``path``; its name.

    Not ``tempfile.mkstemp``: that creates the file with mode 0600 whatever the umask, and
    the rename would give the output that mode. Created with 0666, the kernel applies the
    umask as to any file the user creates (0644 under the usual 022), and a default ACL of
    the directory applies as well.
    """
    directory = path.parent if str(path.parent) else Path(".")
    directory.mkdir(parents=True, exist_ok=True)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(100):
        tmp = directory / f".{path.name}.{secrets.token_hex(4)}.tmp"
        try:
            os.close(os.open(tmp, flags, 0o666))
        except FileExistsError:
            continue
        return str(tmp)
    raise FileExistsError(f"{path}: no free temporary name beside it")


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary file beside ``path`` to write; renamed to ``path`` only on success. The
    output gets the mode the umask gives a new file (0666 & ~umask)."""
    path = Path(path)
    tmp = _create_beside(path)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


@contextmanager
def atomic_h5(path: str | Path) -> Iterator[h5py.File]:
    """Open a temporary HDF5 file beside ``path``; rename it to ``path`` only on success."""
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as fh:
        fh.attrs["cmdea_version"] = __version__
        yield fh


def open_input(path: str | Path) -> h5py.File:
    """Open an input file for reading; InputFileError if it is missing or not HDF5."""
    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"{path}: no such file")
    try:
        return h5py.File(path, "r")
    except OSError:
        raise InputFileError(f"{path}: not an HDF5 file") from None


def _plain(value: Any) -> Any:
    """An attribute value as Python: bytes decoded, numpy scalars as int/float/bool."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value


def read_attrs(node: h5py.HLObject) -> dict[str, Any]:
    """The attributes of a file, group or dataset as plain Python values."""
    return {key: _plain(value) for key, value in node.attrs.items()}


def write_dataset(group: h5py.Group, name: str, data, units: str, **attrs) -> h5py.Dataset:
    ds = group.create_dataset(name, data=np.asarray(data))
    ds.attrs["units"] = units
    for key, value in attrs.items():
        ds.attrs[key] = value
    return ds


def _require(fh: h5py.File, path: Path, names: tuple[str, ...]) -> None:
    for name in names:
        if name not in fh:
            raise InputFileError(f"{path}: dataset /{name} is missing")


def _optional(fh: h5py.File, name: str) -> np.ndarray | None:
    return fh[name][()] if name in fh else None


def _copy_into(src: h5py.File, dst: h5py.Group) -> None:
    """Everything of ``src``, its root attributes and its groups, into ``dst``."""
    for key, value in src.attrs.items():
        dst.attrs[key] = value
    for name in src:
        src.copy(src[name], dst, name=name)


def _write_root(fh: h5py.File, config_text: str, attrs: dict) -> None:
    fh.attrs["config"] = config_text
    for key, value in attrs.items():
        fh.attrs[key] = value


# ------------------------------------------------------------------------------ irregularity
def _write_profile(fh: h5py.File, x, z) -> None:
    irr = fh.create_group("irregularity")
    write_dataset(irr, "x_m", x, "m")
    write_dataset(irr, "z_m", z, "m", description="vertical rail profile, positive downward")


def write_irregularity(path: str | Path, *, config_text: str, spectrum: str, seed: int,
                       x, z) -> None:
    """An irregularity file: ``/irregularity/x_m`` and ``z_m``, the spectrum and seed."""
    with atomic_h5(path) as fh:
        _write_root(fh, config_text, {"spectrum": spectrum, "seed": seed})
        _write_profile(fh, x, z)


def read_irregularity(path: str | Path) -> tuple[np.ndarray, np.ndarray, dict]:
    """(x_m, z_m, root attributes) of any file holding ``/irregularity``."""
    path = Path(path)
    with open_input(path) as fh:
        _require(fh, path, ("irregularity/x_m", "irregularity/z_m"))
        return fh["irregularity/x_m"][()], fh["irregularity/z_m"][()], read_attrs(fh)


# ---------------------------------------------------------------------------------- measured
MEASURED_DATASETS = (
    "signal/wheel_acceleration",
    "signal/position_m",
    "irregularity/x_m",
    "irregularity/z_m",
)
# A field measurement has no contact forces, no time axis and no truth.
MEASURED_OPTIONAL = ("track/damage", "track/estimated_damage", "signal/wheel_acceleration_clean",
                     "signal/time_s", "signal/contact_force_n")


def read_measured(path: str | Path) -> dict:
    """Read a measured file; InputFileError names a missing dataset or attribute.

    Keys: the dataset paths of MEASURED_DATASETS and MEASURED_OPTIONAL (None if absent),
    ``sampling_rate_hz``, ``units`` (dataset path -> its units) and ``attrs`` (the root
    attributes).
    """
    path = Path(path)
    with open_input(path) as fh:
        _require(fh, path, MEASURED_DATASETS)
        out: dict = {name: fh[name][()] for name in MEASURED_DATASETS}
        acc = fh["signal/wheel_acceleration"]
        if "sampling_rate_hz" not in acc.attrs:
            raise InputFileError(f"{path}: /signal/wheel_acceleration has no sampling_rate_hz")
        out["sampling_rate_hz"] = float(acc.attrs["sampling_rate_hz"])
        out.update({name: _optional(fh, name) for name in MEASURED_OPTIONAL})
        out["units"] = {name: str(_plain(fh[name].attrs.get("units", "")))
                        for name in MEASURED_DATASETS + MEASURED_OPTIONAL if name in fh}
        out["attrs"] = read_attrs(fh)
    for key in ("speed_kmh", "config"):
        if key not in out["attrs"]:
            raise InputFileError(f"{path}: root attribute {key!r} is missing")
    return out


def write_measured(
    path: str | Path,
    *,
    config_text: str,
    attrs: dict,
    time_s,
    position_m,
    wheel_acceleration,
    contact_force,
    sampling_rate_hz: float,
    damage,
    estimated_damage,
    irregularity_x,
    irregularity_z,
    track_factors: dict | None = None,
    pad_position_m=None,
    unit_position_m=None,
) -> None:
    """A simulated measured file (``cmdea simulate``); see :func:`write_noisy` for noise.

    ``track_factors``: {dataset name: (factors, attributes)} of the truth's track scatter,
    written to ``/track/<name>`` (units "1") beside ``/track/pad_position_m`` and
    ``/track/unit_position_m`` (m, the pads and CA mortar unit centres they belong to).
    """
    with atomic_h5(path) as fh:
        _write_root(fh, config_text, attrs)
        sig = fh.create_group("signal")
        write_dataset(
            sig,
            "wheel_acceleration",
            wheel_acceleration,
            "m/s^2",
            sampling_rate_hz=sampling_rate_hz,
            description="front wheelset vertical acceleration, positive downward",
        )
        write_dataset(
            sig, "position_m", position_m, "m", description="front wheel position along the track"
        )
        write_dataset(sig, "time_s", time_s, "s")
        write_dataset(
            sig,
            "contact_force_n",
            contact_force,
            "N",
            description="wheel-rail force of wheels 1-4 (front to rear), one rail",
        )
        trk = fh.create_group("track")
        write_dataset(
            trk,
            "damage",
            damage,
            "1",
            description="disengagement degree d of every CA mortar unit of the model",
        )
        write_dataset(
            trk,
            "estimated_damage",
            estimated_damage,
            "1",
            description="d of the estimated units (paper numbering 1..N)",
        )
        if track_factors:
            write_dataset(trk, "pad_position_m", pad_position_m, "m",
                          description="rail pad positions of the truth's track")
            write_dataset(trk, "unit_position_m", unit_position_m, "m",
                          description="CA mortar unit centres of the truth's track")
            for name, (factors, attrs) in track_factors.items():
                write_dataset(trk, name, factors, "1", **attrs)
        _write_profile(fh, irregularity_x, irregularity_z)


def write_noisy(source: str | Path, path: str | Path, *, noisy, noise_attrs: dict) -> None:
    """A copy of the measured file ``source`` whose wheel acceleration is ``noisy``.

    Everything of ``source`` is kept; its clean signal moves to
    ``/signal/wheel_acceleration_clean`` and ``noise_attrs`` (noise_level, noise_seed, snr_db)
    are added to the root attributes.
    """
    source = Path(source)
    with open_input(source) as src, atomic_h5(path) as dst:
        _require(src, source, ("signal/wheel_acceleration",))
        _copy_into(src, dst)
        clean = dst["signal/wheel_acceleration"][()]
        rate = dst["signal/wheel_acceleration"].attrs["sampling_rate_hz"]
        del dst["signal/wheel_acceleration"]
        sig = dst["signal"]
        write_dataset(sig, "wheel_acceleration", noisy, "m/s^2", sampling_rate_hz=rate,
                      description="front wheelset vertical acceleration with measurement noise")
        write_dataset(sig, "wheel_acceleration_clean", clean, "m/s^2", sampling_rate_hz=rate)
        for key, value in noise_attrs.items():
            dst.attrs[key] = value


def write_campaign(
    source: str | Path,
    path: str | Path,
    *,
    config_text: str,
    attrs: dict,
    acceleration,
    sampling_rate_hz: float,
    position_m,
    time_s,
    profile_x,
    profile_z,
    truth_attrs: dict,
) -> None:
    """A measured file (``cmdea measure``) made from the simulated file ``source``.

    At the paths the estimator reads: the sensor's ``/signal/wheel_acceleration`` (with
    sampling_rate_hz), the odometer's ``/signal/position_m``, ``/signal/time_s``, the
    recording car's ``/irregularity``, the odometer speed and ``config`` (what the campaign
    knows of its instruments) in the root attributes. The truth, everything of ``source``
    (its groups and root attributes) with ``truth_attrs`` (the measurement chain's settings),
    goes under ``/truth``.
    """
    source = Path(source)
    with open_input(source) as src, atomic_h5(path) as dst:
        _require(src, source, MEASURED_DATASETS)
        _write_root(dst, config_text, attrs)
        sig = dst.create_group("signal")
        write_dataset(sig, "wheel_acceleration", acceleration, "m/s^2",
                      sampling_rate_hz=sampling_rate_hz,
                      description="front axle-box vertical acceleration as the sensor records it")
        write_dataset(sig, "position_m", position_m, "m",
                      description="front wheel position from the odometer")
        write_dataset(sig, "time_s", time_s, "s")
        irr = dst.create_group("irregularity")
        write_dataset(irr, "x_m", profile_x, "m", description="as the recording car reports")
        write_dataset(irr, "z_m", profile_z, "m",
                      description="longitudinal level as the recording car reports it, "
                      "positive downward")
        truth = dst.create_group("truth")
        _copy_into(src, truth)
        for key, value in truth_attrs.items():
            truth.attrs[key] = value


def write_line_record(
    path: str | Path,
    *,
    config_text: str,
    attrs: dict,
    time_s,
    position_m,
    wheel_acceleration,
    axle_acceleration,
    axles: list[str],
    sampling_rate_hz: float,
    profile_x,
    profile_z,
    slab_start_chainage_m,
    slab_id: list[str],
) -> None:
    """A measured file imported from a campaign's files (``cmdea import``).

    The measured layout at the paths the estimator reads (``/signal/wheel_acceleration``:
    the axle the estimators model, ``/signal/position_m``, ``/signal/time_s``,
    ``/irregularity``, root ``speed_kmh`` and ``config``), in model coordinates (x = 0 at the
    first slab's start), plus every axle's record ``/signal/axle_acceleration`` (n x axles,
    attribute ``axles``), the line's slabs ``/line/slab_start_chainage_m`` and
    ``/line/slab_id``, and ``attrs`` (chainage_origin_m, line_slabs, the import's and the
    registration's figures) as root attributes.
    """
    text = h5py.string_dtype()
    with atomic_h5(path) as fh:
        _write_root(fh, config_text, attrs)
        sig = fh.create_group("signal")
        write_dataset(sig, "wheel_acceleration", wheel_acceleration, "m/s^2",
                      sampling_rate_hz=sampling_rate_hz,
                      description="front axle-box vertical acceleration, positive downward, "
                      "resampled to the model's rate")
        axle = write_dataset(sig, "axle_acceleration", axle_acceleration, "m/s^2",
                             sampling_rate_hz=sampling_rate_hz,
                             description="vertical acceleration of each axle box, positive "
                             "downward, one column per axle")
        axle.attrs["axles"] = np.array(axles, dtype=object).astype(text)
        write_dataset(sig, "position_m", position_m, "m",
                      description="front wheel position from the positions file, chainage "
                      "minus chainage_origin_m")
        write_dataset(sig, "time_s", time_s, "s", description="the logger's clock")
        irr = fh.create_group("irregularity")
        write_dataset(irr, "x_m", profile_x, "m", description="the recording car's chainage "
                      "minus chainage_origin_m, plus the registration's shift")
        write_dataset(irr, "z_m", profile_z, "m", description="longitudinal level as the "
                      "recording car reports it, positive downward")
        line = fh.create_group("line")
        write_dataset(line, "slab_start_chainage_m", slab_start_chainage_m, "m",
                      description="chainage of each slab's start, in order along the line")
        ids = line.create_dataset("slab_id", data=np.array(slab_id, dtype=object), dtype=text)
        ids.attrs["units"] = "1"
        ids.attrs["description"] = "each slab's id in the line's layout"


def read_line(path: str | Path) -> dict:
    """The line of a measured file: ``slab_start_chainage_m``, ``slab_id``,
    ``chainage_origin_m``, and the axles' record ``axle_acceleration`` with ``axles``; None
    where the file has none (a ``cmdea measure`` or ``cmdea simulate`` output)."""
    path = Path(path)
    with open_input(path) as fh:
        attrs = read_attrs(fh)
        axle = fh.get("signal/axle_acceleration")
        return {
            "slab_start_chainage_m": _optional(fh, "line/slab_start_chainage_m"),
            "slab_id": ([_plain(v) for v in fh["line/slab_id"][()]]
                        if "line/slab_id" in fh else None),
            "chainage_origin_m": attrs.get("chainage_origin_m"),
            "axle_acceleration": None if axle is None else axle[()],
            "axles": None if axle is None else [_plain(v) for v in axle.attrs["axles"]],
        }


def read_truth(path: str | Path) -> dict | None:
    """The truth of a simulated or measured file, for scoring only (never for estimating).

    ``{"estimated_damage", "damage", "attrs"}`` from ``/truth`` when present (a measured
    file), else from ``/track`` and the root attributes (a simulated file); None when the
    file holds no truth (a field record).
    """
    path = Path(path)
    with open_input(path) as fh:
        base = "truth/" if "truth" in fh else ""
        if f"{base}track/estimated_damage" not in fh:
            return None
        return {
            "estimated_damage": fh[f"{base}track/estimated_damage"][()],
            "damage": _optional(fh, f"{base}track/damage"),
            "attrs": read_attrs(fh["truth"] if base else fh),
        }


# ---------------------------------------------------------------------------------- estimate
def write_estimate(
    path: str | Path,
    *,
    config_text: str,
    attrs: dict,
    damage,
    true_damage=None,
    improved_damage=None,
    best_objective,
    phase_units,
    early_exit,
    robust: dict | None = None,
    misfit: float | None = None,
    truth_misfit: float | None = None,
) -> None:
    """An estimate file (``cmdea estimate``): ``/estimate`` and its ``history``.

    ``misfit`` and ``truth_misfit`` (the search check) add ``/estimate/misfit`` and
    ``/estimate/truth_misfit``: the misfit the method minimises at its estimate and at the
    record's stated truth.

    ``robust`` (the robust method) adds ``/estimate/calibration`` (name, value,
    standard_error, unit of every calibrated nuisance), ``std``, ``interval_95`` (units x 2),
    ``flagged`` and, after reference passes, ``reference_state``; its keys are those names
    (``names``, ``values``, ``standard_errors``, ``units`` for the calibration).
    """
    with atomic_h5(path) as fh:
        _write_root(fh, config_text, attrs)
        est = fh.create_group("estimate")
        write_dataset(est, "damage", damage, "1",
                      description="estimated disengagement degree of units 1..N")
        if true_damage is not None:
            write_dataset(est, "true_damage", true_damage, "1")
        if improved_damage is not None:
            write_dataset(est, "improved_damage", improved_damage, "1",
                          description="the phased GA estimate the refinement started from")
        hist = est.create_group("history")
        write_dataset(hist, "best_objective", best_objective, "m^2/s^4",
                      description="best objective per generation (GA phases) or iteration "
                      "(refinement), one row per phase, NaN-padded")
        write_dataset(hist, "phase_units", phase_units, "1",
                      description="first and last estimated unit of each phase (1-based)")
        write_dataset(hist, "early_exit", early_exit, "1")
        if robust is not None:
            _write_robust(est, robust)
        _write_misfits(est, misfit, truth_misfit)


def _write_misfits(est: h5py.Group, misfit: float | None, truth_misfit: float | None) -> None:
    what = ("mean square residual over the whole pass's compared samples, estimator's model "
            "(robust: at its fitted nuisances, prewhitened by its AR residual model)")
    if misfit is not None:
        write_dataset(est, "misfit", float(misfit), "m^2/s^4",
                      description=f"{what}, at the estimate")
    if truth_misfit is not None:
        write_dataset(est, "truth_misfit", float(truth_misfit), "m^2/s^4",
                      description=f"{what}, at the record's true degrees: an estimate's "
                      "misfit above it marks a failed search")


def _write_robust(est: h5py.Group, robust: dict) -> None:
    cal = est.create_group("calibration")
    text = h5py.string_dtype()
    cal.create_dataset("name", data=np.array(robust["names"], dtype=object), dtype=text)
    cal.create_dataset("unit", data=np.array(robust["units"], dtype=object), dtype=text)
    write_dataset(cal, "value", robust["values"], "see unit",
                  description="fitted nuisance: a factor on the named parameter ('-'), or m")
    write_dataset(cal, "standard_error", robust["standard_errors"], "see unit",
                  description="from the whitened Gauss-Newton curvature of the joint fit")
    write_dataset(est, "std", robust["std"], "1",
                  description="standard error of each unit's degree (AR residual model)")
    write_dataset(est, "interval_95", robust["interval_95"], "1",
                  description="two-sided 95 % interval of each unit's degree, clipped to [0, 1]")
    write_dataset(est, "flagged", robust["flagged"].astype(np.int8), "1",
                  flag_z=float(robust["flag_z"]),
                  description="1 where d - flag_z * std > 0 (the unit is flagged damaged)")
    if robust.get("reference_state") is not None:
        write_dataset(est, "reference_state", robust["reference_state"], "1",
                      description="per-unit state g the reference passes fixed; the degrees "
                      "are those developed since: 1 - d_total = (1 - g)(1 - d)")
    if robust.get("profile_correction") is not None:
        x, values, errors = robust["profile_correction"]
        prof = est.create_group("profile_correction")
        write_dataset(prof, "x_m", x, "m", description="position from the start of estimated "
                      "unit 1 (the same rail for every pass)")
        write_dataset(prof, "values_m", values, "m", description="fitted correction added to "
                      "the given profile (positive downward, as /irregularity/z_m)")
        write_dataset(prof, "standard_errors_m", errors, "m", description="standard error of "
                      "the correction (joint covariance with the degrees and nuisances)")


def read_estimate(path: str | Path) -> dict[str, Any]:
    """An estimate file: damage, true_damage, improved_damage, best_objective, phase_units
    (None where absent), objective_units and the root attributes ``attrs``."""
    path = Path(path)
    with open_input(path) as fh:
        _require(fh, path, ("estimate/damage",))
        objective = "estimate/history/best_objective"
        return {
            "damage": fh["estimate/damage"][()],
            "true_damage": _optional(fh, "estimate/true_damage"),
            "improved_damage": _optional(fh, "estimate/improved_damage"),
            "misfit": _optional_scalar(fh, "estimate/misfit"),
            "truth_misfit": _optional_scalar(fh, "estimate/truth_misfit"),
            "best_objective": _optional(fh, objective),
            "phase_units": _optional(fh, "estimate/history/phase_units"),
            "objective_units": str(read_attrs(fh[objective]).get("units", "m^2/s^4"))
            if objective in fh else "m^2/s^4",
            "attrs": read_attrs(fh),
            **_read_robust(fh),
        }


def _optional_scalar(fh: h5py.File, name: str) -> float | None:
    return float(fh[name][()]) if name in fh else None


def _read_robust(fh: h5py.File) -> dict[str, Any]:
    """The robust method's datasets (None where absent)."""
    out: dict[str, Any] = {name: _optional(fh, f"estimate/{name}")
                           for name in ("std", "interval_95", "flagged", "reference_state")}
    if out["flagged"] is not None:
        out["flagged"] = out["flagged"].astype(bool)
    out["profile_correction"] = ({name: fh[f"estimate/profile_correction/{name}"][()]
                                  for name in ("x_m", "values_m", "standard_errors_m")}
                                 if "estimate/profile_correction" in fh else None)
    if "estimate/calibration" in fh:
        cal = fh["estimate/calibration"]
        out["calibration"] = {
            "name": [_plain(v) for v in cal["name"][()]],
            "unit": [_plain(v) for v in cal["unit"][()]],
            "value": cal["value"][()],
            "standard_error": cal["standard_error"][()],
        }
    else:
        out["calibration"] = None
    return out


# ------------------------------------------------------------------------------ effect index
def write_effect_index(path: str | Path, *, config_text: str, attrs: dict, index,
                       position_m, healthy, damaged) -> None:
    """An effect index file (paper Fig. 5): ``index[0]`` is the disengaged unit's own,
    ``index[1:]`` those of its 1st.. preceding units; the two passes' accelerations."""
    index = np.asarray(index)
    with atomic_h5(path) as fh:
        _write_root(fh, config_text, attrs)
        grp = fh.create_group("effect")
        write_dataset(grp, "index", index[1:], "m^2/s^4",
                      description=f"eu_i of the 1st..{index.size - 1}th preceding unit "
                      "(paper Eq. 12)")
        write_dataset(grp, "index_own_unit", index[0], "m^2/s^4")
        write_dataset(grp, "preceding_unit", np.arange(1, index.size), "1")
        write_dataset(grp, "position_m", position_m, "m")
        write_dataset(grp, "acceleration_healthy", healthy, "m/s^2")
        write_dataset(grp, "acceleration_damaged", damaged, "m/s^2")


EFFECT_DATASETS = ("effect/index", "effect/index_own_unit", "effect/preceding_unit",
                   "effect/position_m", "effect/acceleration_healthy",
                   "effect/acceleration_damaged")


def read_effect_index(path: str | Path) -> dict[str, Any]:
    """An effect index file: its datasets by name (``index``, ``position_m``, ...),
    ``index_units`` and the root attributes ``attrs``."""
    path = Path(path)
    with open_input(path) as fh:
        _require(fh, path, EFFECT_DATASETS)
        out: dict[str, Any] = {name.split("/")[1]: fh[name][()] for name in EFFECT_DATASETS}
        out["index_units"] = str(read_attrs(fh["effect/index"]).get("units", "m^2/s^4"))
        out["attrs"] = read_attrs(fh)
    return out


# ---------------------------------------------------------------------- a line in segments
def read_line_layout(path: str | Path) -> dict[str, Any] | None:
    """The line layout of a record: ``slab_start_chainage_m`` and ``slab_id`` (strings) of
    ``/line``, or None when the record has none (a line of the model's regular slabs)."""
    path = Path(path)
    with open_input(path) as fh:
        if "line/slab_start_chainage_m" not in fh:
            return None
        _require(fh, path, ("line/slab_id",))
        return {"slab_start_chainage_m": fh["line/slab_start_chainage_m"][()].astype(float),
                "slab_id": [str(_plain(v)) for v in fh["line/slab_id"][()]]}


def write_segment_record(path: str | Path, *, config_text: str, attrs: dict, acceleration,
                         sampling_rate_hz: float, position_m, time_s, profile_x, profile_z,
                         slab_id, slab_start_chainage_m, truth: dict | None = None) -> None:
    """A segment of a line record (``cmdea line split``): the measured layout (read by
    :func:`read_measured`) in the segment model's coordinates, with ``/line/slab_id`` and
    ``/line/slab_start_chainage_m`` of the segment's slabs and, from a record with a truth,
    ``/truth/track/damage`` and ``estimated_damage`` of the segment (scoring only)."""
    with atomic_h5(path) as fh:
        _write_root(fh, config_text, attrs)
        sig = fh.create_group("signal")
        write_dataset(sig, "wheel_acceleration", acceleration, "m/s^2",
                      sampling_rate_hz=sampling_rate_hz,
                      description="front axle-box vertical acceleration over the segment")
        write_dataset(sig, "position_m", position_m, "m",
                      description="front wheel position in the segment model's coordinates")
        write_dataset(sig, "time_s", time_s, "s", description="from the segment's first sample")
        _write_profile(fh, profile_x, profile_z)
        line = fh.create_group("line")
        write_dataset(line, "slab_start_chainage_m", slab_start_chainage_m, "m")
        line.create_dataset("slab_id", data=np.array(list(slab_id), dtype=object),
                            dtype=h5py.string_dtype())
        if truth is not None:
            grp = fh.create_group("truth")
            trk = grp.create_group("track")
            write_dataset(trk, "damage", truth["damage"], "1",
                          description="true d of every unit of the segment's model")
            write_dataset(trk, "estimated_damage", truth["estimated_damage"], "1",
                          description="true d of the segment's estimated units")
            for key, value in truth["attrs"].items():
                grp.attrs[key] = value


LINE_MAP_COLUMNS = ("chainage_from_m", "chainage_to_m", "slab", "unit", "line_unit", "degree",
                    "interval_low", "interval_high", "flagged", "segment", "overlap_agrees")
_LINE_MAP_UNITS = {"chainage_from_m": "m", "chainage_to_m": "m"}
_LINE_MAP_DESCRIPTIONS = {
    "slab": "the slab's id in the line's layout",
    "unit": "CA mortar unit within its slab, 1..units_per_slab",
    "line_unit": "unit along the line, 1-based from the line's first slab",
    "degree": "estimated disengagement degree d",
    "interval_low": "lower end of the 95 % interval (NaN: the method gives none)",
    "interval_high": "upper end of the 95 % interval (NaN: the method gives none)",
    "flagged": "1 where the unit is flagged damaged",
    "segment": "the segment whose estimate was taken",
    "overlap_agrees": "1: the overlapping segments' estimates lie in each other's intervals, "
                      "0: they do not, -1: the unit lies in one segment only",
    "true_degree": "the record's true d (a simulated record only)",
}


def write_line_map(path: str | Path, *, config_text: str, attrs: dict,
                   table: dict[str, np.ndarray], slab_id, slab_start_chainage_m) -> None:
    """A line's condition map (``cmdea line stitch``): one dataset per column of ``table``
    under ``/line_map`` (:data:`LINE_MAP_COLUMNS`, and ``true_degree`` when given) and the
    line's slabs ``/line_map/slabs/id`` and ``start_chainage_m`` (the boundaries drawn)."""
    with atomic_h5(path) as fh:
        _write_root(fh, config_text, attrs)
        grp = fh.create_group("line_map")
        for name, values in table.items():
            if name == "slab":
                grp.create_dataset(name, data=np.array(values, dtype=object),
                                   dtype=h5py.string_dtype())
                grp[name].attrs["units"] = "-"
                continue
            data = np.asarray(values)
            if data.dtype == bool:
                data = data.astype(np.int8)
            write_dataset(grp, name, data, _LINE_MAP_UNITS.get(name, "1"),
                          description=_LINE_MAP_DESCRIPTIONS.get(name, name))
        slabs = grp.create_group("slabs")
        slabs.create_dataset("id", data=np.array(list(slab_id), dtype=object),
                             dtype=h5py.string_dtype())
        write_dataset(slabs, "start_chainage_m", slab_start_chainage_m, "m")


def read_line_map(path: str | Path) -> dict[str, Any]:
    """A line map file: ``table`` (column -> array; ``slab`` as strings, ``flagged`` as
    bool), ``slab_id`` and ``slab_start_chainage_m`` of the line's slabs, ``attrs``."""
    path = Path(path)
    with open_input(path) as fh:
        _require(fh, path, tuple(f"line_map/{c}" for c in LINE_MAP_COLUMNS)
                 + ("line_map/slabs/id", "line_map/slabs/start_chainage_m"))
        grp = fh["line_map"]
        table = {name: grp[name][()] for name in grp if isinstance(grp[name], h5py.Dataset)}
        table["slab"] = np.array([str(_plain(v)) for v in table["slab"]], dtype=object)
        table["flagged"] = table["flagged"].astype(bool)
        return {"table": table,
                "slab_id": [str(_plain(v)) for v in grp["slabs/id"][()]],
                "slab_start_chainage_m": grp["slabs/start_chainage_m"][()].astype(float),
                "attrs": read_attrs(fh)}
