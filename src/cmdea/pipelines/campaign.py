"""The import and export commands' pipelines: a campaign's files made into a measured record
(:mod:`cmdea.campaign`), and a measured record written as a campaign's files. The command
line checks the options first; nothing here parses one."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from cmdea.errors import UsageError


@dataclass(frozen=True)
class ImportRequest:
    """One ``cmdea import``: the campaign's files, the output and the import's choices."""

    acceleration: str
    positions: str
    profile: str
    output: str
    layout: str | None = None
    acceleration_unit: str | None = None  # None: every axle's header gives its unit
    axle: str | None = None  # the estimated axle; None: the first column
    first_slab_chainage_m: float | None = None  # regular layout; None: the profile's start
    register: bool = True
    register_window_m: float = 60.0


def import_record(config: dict, request: ImportRequest,
                  progress: Callable[[str], None] = lambda message: None) -> dict:
    """``request.output``: the measured record of the campaign's files for the ``config``'s
    model (:func:`cmdea.campaign.import_campaign`); returns what was imported."""
    from cmdea.campaign import import_campaign, read_campaign
    from cmdea.hdf5io import write_line_record

    wall = time.perf_counter()
    progress(f"import: reading {request.acceleration}")
    campaign = read_campaign(request.acceleration, request.positions, request.profile,
                             request.layout, request.acceleration_unit)
    acc = campaign["acceleration"]
    progress(f"import: {acc['values'].shape[0]} samples of {len(acc['axles'])} axles at "
             f"{acc['rate_hz']:.6g} Hz, {campaign['positions']['time_s'].size} position fixes, "
             f"{campaign['profile']['chainage_m'].size} profile points")
    record = import_campaign(campaign, config, request.axle, request.register,
                             request.register_window_m, request.first_slab_chainage_m,
                             progress)
    reg = record["registration"]
    if reg is not None:
        applied = (f"profile shifted by {reg.shift_m:+.4f} m" if reg.shift_m else
                   f"the peak not above chance ({reg.chance_correlation:.2f}): the profile "
                   "kept as given" if reg.correlation <= reg.chance_correlation else
                   "not resolved from zero: the profile kept as given")
        progress(f"import: registration offset {reg.offset_m:+.4f} m +- {reg.confidence_m:.4f} "
                 f"m (95 %), peak correlation {reg.correlation:.3f} over {reg.window_m:.1f} m; "
                 f"{applied}")
    nan = float("nan")
    attrs = {
        "speed_kmh": record["speed_kmh"],
        "chainage_origin_m": record["chainage_origin_m"],
        "line_slabs": int(record["slab_start_chainage_m"].size),
        "import_axle": record["axle"],
        "import_acceleration_unit": record["acceleration_unit"],
        "import_logger_rate_hz": record["logger_rate_hz"],
        "import_sources": json.dumps(campaign["sources"]),
        "registration_offset_m": nan if reg is None else reg.offset_m,
        "registration_correlation": nan if reg is None else reg.correlation,
        "registration_confidence_m": nan if reg is None else reg.confidence_m,
        "registration_chance_correlation": nan if reg is None else reg.chance_correlation,
        "registration_shift_m": 0.0 if reg is None else reg.shift_m,
        "registration_window_m": nan if reg is None else reg.window_m,
    }
    # What the campaign knows of its instruments (as cmdea measure records it): no model
    # geometry, so that an estimate checks the record by its positions, not by a layout.
    known = {"measurement": {"sampling_rate_hz": record["sampling_rate_hz"],
                             "logger_rate_hz": record["logger_rate_hz"],
                             "acceleration_unit": record["acceleration_unit"],
                             "axle": record["axle"]}}
    write_line_record(
        request.output, config_text=yaml.safe_dump(known, sort_keys=False), attrs=attrs,
        time_s=record["time_s"], position_m=record["position_m"],
        wheel_acceleration=record["wheel_acceleration"],
        axle_acceleration=record["axle_acceleration"], axles=record["axles"],
        sampling_rate_hz=record["sampling_rate_hz"], profile_x=record["profile_x"],
        profile_z=record["profile_z"],
        slab_start_chainage_m=record["slab_start_chainage_m"], slab_id=record["slab_id"],
    )
    progress(f"import: {request.output}: {record['time_s'].size} samples, "
             f"{attrs['line_slabs']} slabs from {record['chainage_origin_m']:.3f} m, "
             f"{record['speed_kmh']:.3f} km/h, {time.perf_counter() - wall:.1f} s")
    return record


@dataclass(frozen=True)
class ExportRequest:
    """One ``cmdea export``: the measured record, the directory and the files' choices."""

    input: str
    output: str  # the directory
    chainage_origin_m: float | None = None  # None: the record's own chainage_origin_m
    acceleration_unit: str = "m/s2"
    position_rate_hz: float = 100.0  # 0: one fix per acceleration sample
    profile_spacing_m: float = 0.25  # 0: the record's own profile points
    gzip: bool = False


def _fix_indices(n: int, sampling_rate_hz: float, position_rate_hz: float) -> np.ndarray:
    """The samples that get a position fix: every round(fs / rate)-th, and the last, so that
    the fixes span the record (positions are interpolated, not extrapolated)."""
    step = 1 if position_rate_hz == 0 else max(1, round(sampling_rate_hz / position_rate_hz))
    index = np.arange(0, n, step)
    return index if index[-1] == n - 1 else np.append(index, n - 1)


def export_record(config: dict, request: ExportRequest,
                  progress: Callable[[str], None] = lambda message: None) -> list[Path]:
    """The measured record ``request.input`` (``cmdea measure`` or ``cmdea import``) as the
    campaign's files in ``request.output``: accelerations by time, position fixes by time,
    the profile by chainage and the slab layout (the record's own, else the ``config``'s
    ``geometry.slabs`` regular slabs of ``slab.length``) from the chainage origin."""
    from scipy.interpolate import CubicSpline

    from cmdea.campaign import from_metres_per_second2, write_campaign_files
    from cmdea.config import model_parameters
    from cmdea.hdf5io import read_line, read_measured

    measured = read_measured(request.input)
    line = read_line(request.input)
    attrs = measured["attrs"]
    origin = request.chainage_origin_m
    if origin is None:
        origin = line["chainage_origin_m"]
        if origin is None:
            raise UsageError(f"--chainage-origin-m: {request.input} has no chainage_origin_m; "
                             "give the chainage of its x = 0")
    fs = measured["sampling_rate_hz"]
    acc = measured["signal/wheel_acceleration"]
    n = acc.size
    time_s = measured["signal/time_s"]
    time_s = np.arange(n) / fs if time_s is None else time_s
    axles, values = ["axle_1"], acc[:, None]
    if line["axle_acceleration"] is not None:
        axles, values = line["axles"], line["axle_acceleration"]
    position = measured["signal/position_m"]
    fixes = _fix_indices(n, fs, request.position_rate_hz)
    x, z = measured["irregularity/x_m"], measured["irregularity/z_m"]
    if request.profile_spacing_m > 0:  # the recording car's grid; the spline the model uses
        grid = x[0] + request.profile_spacing_m * np.arange(
            int(np.floor((x[-1] - x[0]) / request.profile_spacing_m + 1e-9)) + 1)
        x, z = grid, CubicSpline(x, z)(grid)
    params = model_parameters(config)
    length = params.geometry.slab_length
    if line["slab_start_chainage_m"] is not None:
        own = line["chainage_origin_m"] if line["chainage_origin_m"] is not None else 0.0
        starts = line["slab_start_chainage_m"] - own + origin
        ids = line["slab_id"]
    else:
        slabs = int(attrs.get("line_slabs", params.geometry.slabs))
        if x[-1] <= (slabs - 1) * length + 1e-6:  # a slab beyond the profile's end
            raise UsageError(f"--config: its slab {slabs} starts at {(slabs - 1) * length:g} "
                             f"m, the record's profile ends at {x[-1]:g} m; give the config "
                             "of the record's track")
        starts = origin + length * np.arange(slabs)
        ids = [str(i + 1) for i in range(slabs)]
    paths = write_campaign_files(
        request.output, time_s=time_s,
        acceleration=from_metres_per_second2(values, request.acceleration_unit),
        axles=axles, unit=request.acceleration_unit, fix_time_s=time_s[fixes],
        fix_chainage_m=position[fixes] + origin, profile_chainage_m=x + origin,
        profile_level_mm=z * 1e3, slab_id=ids, slab_start_chainage_m=starts,
        gzip=request.gzip)
    progress(f"export: {n} samples, {fixes.size} position fixes, {x.size} profile points, "
             f"{len(ids)} slabs from {origin:g} m in {request.output}")
    return paths
