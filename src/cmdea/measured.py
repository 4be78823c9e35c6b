"""Checks of a measured file (:func:`cmdea.hdf5io.read_measured`) against the model it is to
be estimated with. Messages name the data (``/signal/position_m: ...``); the caller adds the
file name.

Like the paper, the speed and the rail profile are taken as known: in the field they come from
the train's odometry and a track recording car. The checks are split in two because the model
is built from the file's speed and profile: :func:`check_before_model` tells whether it can be
built, :func:`check_pass` whether the file's signal is the pass of that model.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from cmdea.model import CoupledModel, ModelParameters


class MeasuredFileError(ValueError):
    """A measured file that does not fit the model it is to be estimated with."""


def check_before_model(measured: dict, params: ModelParameters) -> float:
    """Signal, sampling rate, speed and track length; returns the speed in km/h."""
    acc = measured["signal/wheel_acceleration"]
    if acc.ndim != 1 or acc.size == 0:
        raise MeasuredFileError("/signal/wheel_acceleration must be a 1-D signal")
    if not np.all(np.isfinite(acc)):
        raise MeasuredFileError("/signal/wheel_acceleration holds NaN or infinite samples")
    rate = measured["sampling_rate_hz"]
    if abs(rate - params.integration.sampling_rate) > 1e-9 * rate:
        raise MeasuredFileError(
            f"/signal/wheel_acceleration: sampling_rate_hz {rate:g} disagrees with the "
            f"config's integration.sampling_rate {params.integration.sampling_rate:g}"
        )
    speed = float(measured["attrs"]["speed_kmh"])
    if not (np.isfinite(speed) and speed > 0):
        raise MeasuredFileError(f"speed_kmh: {speed} km/h must be > 0")
    profile_end = float(measured["irregularity/x_m"][-1])
    if profile_end < params.geometry.length - 1e-6:
        raise MeasuredFileError(
            f"/irregularity/x_m: the measured track is {profile_end:g} m long, the "
            f"config's model {params.geometry.length:g} m; estimate with the config the file "
            "was simulated with"
        )
    known = measured["track/damage"]
    if known is not None and known.size != params.geometry.n_units:
        raise MeasuredFileError(
            f"/track/damage has {known.size} units, the config's track "
            f"{params.geometry.n_units}"
        )
    return speed


def check_pass(measured: dict, model: CoupledModel) -> None:
    """The signal covers the estimated units and its positions are the model's pass."""
    acc = measured["signal/wheel_acceleration"]
    at = f" at {model.speed_kmh:g} km/h"
    if acc.size < model.n_samples:
        raise MeasuredFileError(
            f"/signal/wheel_acceleration has {acc.size} samples, too short to cover the "
            f"estimated units ({model.n_samples} needed{at})"
        )
    position = measured["signal/position_m"]
    if (
        position.size < model.n_samples
        or np.max(np.abs(position[: model.n_samples] - model.position_m)) > 1e-6
    ):
        raise MeasuredFileError(
            f"/signal/position_m disagrees with the model's pass{at} (front wheel from "
            f"{model.front_start:.3f} m); the speed, geometry or sampling rate of the file and "
            "the config differ"
        )
