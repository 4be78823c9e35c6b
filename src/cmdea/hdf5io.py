"""HDF5 files of the project: written atomically, every dataset with a ``units`` attribute.

Layouts (see README): a *measured* file (``cmdea simulate`` / ``cmdea noise``) holds
``/signal``, ``/track`` and ``/irregularity``; an *estimate* file holds ``/estimate``.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import h5py
import numpy as np

from cmdea import __version__


class InputFileError(ValueError):
    """An input HDF5 file that is missing, unreadable or lacks an expected dataset."""


@contextmanager
def atomic_h5(path: str | Path) -> Iterator[h5py.File]:
    """Open a temporary HDF5 file beside ``path``; rename it to ``path`` only on success."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    directory.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    os.close(fd)
    try:
        with h5py.File(tmp, "w") as fh:
            fh.attrs["cmdea_version"] = __version__
            yield fh
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def open_input(path: str | Path) -> h5py.File:
    """Open an input file for reading; InputFileError if it is missing or not HDF5."""
    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"{path}: no such file")
    try:
        return h5py.File(path, "r")
    except OSError:
        raise InputFileError(f"{path}: not an HDF5 file") from None


def write_dataset(group: h5py.Group, name: str, data, units: str, **attrs) -> h5py.Dataset:
    ds = group.create_dataset(name, data=np.asarray(data))
    ds.attrs["units"] = units
    for key, value in attrs.items():
        ds.attrs[key] = value
    return ds


MEASURED_DATASETS = (
    "signal/wheel_acceleration",
    "signal/position_m",
    "irregularity/x_m",
    "irregularity/z_m",
)


def read_measured(path: str | Path) -> dict:
    """Read a measured file; InputFileError names a missing dataset or attribute."""
    path = Path(path)
    with open_input(path) as fh:
        out: dict = {}
        for name in MEASURED_DATASETS:
            if name not in fh:
                raise InputFileError(f"{path}: dataset /{name} is missing")
            out[name] = fh[name][()]
        acc = fh["signal/wheel_acceleration"]
        if "sampling_rate_hz" not in acc.attrs:
            raise InputFileError(f"{path}: /signal/wheel_acceleration has no sampling_rate_hz")
        out["sampling_rate_hz"] = float(acc.attrs["sampling_rate_hz"])
        # Optional: a field measurement has no contact forces and no truth.
        for name in ("track/damage", "track/estimated_damage", "signal/wheel_acceleration_clean",
                     "signal/time_s", "signal/contact_force_n"):
            out[name] = fh[name][()] if name in fh else None
        out["attrs"] = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in fh.attrs.items()}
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
    wheel_acceleration_clean=None,
) -> None:
    with atomic_h5(path) as fh:
        fh.attrs["config"] = config_text
        for key, value in attrs.items():
            fh.attrs[key] = value
        sig = fh.create_group("signal")
        write_dataset(
            sig,
            "wheel_acceleration",
            wheel_acceleration,
            "m/s^2",
            sampling_rate_hz=sampling_rate_hz,
            description="front wheelset vertical acceleration, positive downward",
        )
        if wheel_acceleration_clean is not None:
            write_dataset(
                sig,
                "wheel_acceleration_clean",
                wheel_acceleration_clean,
                "m/s^2",
                sampling_rate_hz=sampling_rate_hz,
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
        irr = fh.create_group("irregularity")
        write_dataset(irr, "x_m", irregularity_x, "m")
        write_dataset(
            irr, "z_m", irregularity_z, "m", description="vertical rail profile, positive downward"
        )


def read_irregularity(path: str | Path) -> tuple[np.ndarray, np.ndarray, dict]:
    path = Path(path)
    with open_input(path) as fh:
        for name in ("irregularity/x_m", "irregularity/z_m"):
            if name not in fh:
                raise InputFileError(f"{path}: dataset /{name} is missing")
        attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in fh.attrs.items()}
        return fh["irregularity/x_m"][()], fh["irregularity/z_m"][()], attrs
