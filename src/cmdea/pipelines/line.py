"""The line commands' pipelines: a line record split into segment records and their model
configs, the segments' estimates stitched into the line's condition map, and its figures.
The command line checks the options; nothing here parses one."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml

from cmdea.errors import InputError, UsageError
from cmdea.metrics import DETECTION_THRESHOLD

SEGMENTS_COLUMNS = ("segment", "first_slab", "first_estimated_slab", "last_estimated_slab",
                    "last_slab", "record", "config", "chainage_from_m", "chainage_to_m")


def line_layout(measured: dict, layout: dict | None, default_slabs: int, slab_length: float,
                where: str):
    """The line of a record: its ``line_slabs`` and ``/line`` layout (a campaign record),
    else the config's ``default_slabs`` regular slabs from chainage 0 (a simulated one)."""
    from cmdea.line import LineLayout

    attrs = measured["attrs"]
    slabs = int(attrs.get("line_slabs", default_slabs))
    origin = float(attrs.get("chainage_origin_m", 0.0))
    if layout is None:
        return LineLayout.regular(slabs, slab_length, origin)
    starts, ids = layout["slab_start_chainage_m"], layout["slab_id"]
    if starts.size != slabs or len(ids) != slabs:
        raise InputError(f"{where}: /line has {starts.size} slabs, line_slabs says {slabs}")
    return LineLayout(slabs, origin, tuple(ids), starts)


def _record_config_text(measured: dict, segment_text: str) -> str:
    """The segment file's ``config`` attribute: a simulated record's is its model (so the
    segment's model takes its place, and a reference pass of the same segment matches it);
    a campaign record's, its instruments, is kept."""
    from cmdea.config import read_yaml

    text = str(measured["attrs"].get("config", ""))
    try:
        recorded = read_yaml(text)
    except yaml.YAMLError:
        return text
    return segment_text if isinstance(recorded, dict) and "geometry" in recorded else text


def split(config: dict, record: str, out_dir: str, segment_slabs: int, overlap_slabs: int,
          progress: Callable[[str], None] = lambda message: None) -> list:
    """``out_dir``: the segments of the line record ``record`` (``segments.csv``,
    ``segment-NNN.h5`` and ``segment-NNN.yaml``); nothing is written unless every segment
    can be cut. Returns the plan."""
    import pandas as pd

    from cmdea.config import estimation_options, model_parameters, refuse_variability
    from cmdea.hdf5io import atomic_path, read_line_layout, read_measured, read_truth
    from cmdea.line import cut_segment, plan_segments, segment_config, segment_truth
    from cmdea.pipelines.common import config_text

    refuse_variability(config)
    params = model_parameters(config)
    settle_m = estimation_options(config).robust_settle_m
    measured = read_measured(record)
    rate = measured["sampling_rate_hz"]
    if abs(rate - params.integration.sampling_rate) > 1e-9 * rate:
        raise InputError(f"{record}: /signal/wheel_acceleration: sampling_rate_hz {rate:g} "
                         "disagrees with the config's integration.sampling_rate "
                         f"{params.integration.sampling_rate:g}")
    speed = float(measured["attrs"]["speed_kmh"])
    if not (np.isfinite(speed) and speed > 0):
        raise InputError(f"{record}: speed_kmh: {speed} km/h must be > 0")
    geo, track = params.geometry, params.track
    layout = line_layout(measured, read_line_layout(record), geo.slabs, geo.slab_length, record)
    plan = plan_segments(layout.slabs, geo.known_slabs_before, geo.known_slabs_after,
                         segment_slabs, overlap_slabs)
    truth = read_truth(record)
    out = Path(out_dir)
    written, rows = [], []
    for seg in plan:
        cfg = segment_config(config, seg)
        sp = model_parameters(cfg)
        try:
            cut = cut_segment(measured, seg, geo.slab_length, sp.front_start,
                              sp.geometry.estimated_end + sp.end_margin,
                              sp.vehicle.wheel_lags()[-1], settle_m)
        except InputError as exc:
            raise InputError(f"{record}: {exc}") from None
        name = f"segment-{seg.number:03d}"
        slabs = slice(seg.first_slab - 1, seg.last_slab)
        text = config_text(cfg)
        written.append((name, seg, cut, text, slabs))
        unit_starts = layout.slab_start_chainage_m
        rows.append({"segment": seg.number, "first_slab": seg.first_slab,
                     "first_estimated_slab": seg.first_estimated_slab,
                     "last_estimated_slab": seg.last_estimated_slab,
                     "last_slab": seg.last_slab, "record": f"{name}.h5",
                     "config": f"{name}.yaml",
                     "chainage_from_m": unit_starts[seg.first_estimated_slab - 1],
                     "chainage_to_m": unit_starts[seg.last_estimated_slab - 1]
                     + geo.slab_length})
    if out.exists() and not out.is_dir():
        raise UsageError(f"-o: {out} is not a directory")
    from cmdea.hdf5io import write_segment_record

    for name, seg, cut, text, slabs in written:
        origin = layout.slab_start_chainage_m[seg.first_slab - 1]
        attrs = {"speed_kmh": cut["attrs"]["speed_kmh"], "chainage_origin_m": origin,
                 "segment": seg.number, "line_record": str(record), "line_slabs": seg.slabs,
                 "line_first_slab": seg.first_slab,
                 "resampled": int(cut["attrs"]["resampled"])}
        with atomic_path(out / f"{name}.yaml") as tmp:
            tmp.write_text(text)
        write_segment_record(
            out / f"{name}.h5", config_text=_record_config_text(measured, text), attrs=attrs,
            acceleration=cut["signal/wheel_acceleration"], sampling_rate_hz=rate,
            position_m=cut["signal/position_m"], time_s=cut["signal/time_s"],
            profile_x=cut["irregularity/x_m"], profile_z=cut["irregularity/z_m"],
            slab_id=layout.slab_id[slabs],
            slab_start_chainage_m=layout.slab_start_chainage_m[slabs],
            truth=segment_truth(truth, seg, track.units_per_slab, layout.slabs))
        progress(f"line split: {name}: line slabs {seg.first_estimated_slab}-"
                 f"{seg.last_estimated_slab} estimated ({seg.first_slab}-{seg.last_slab} "
                 f"modelled), {cut['attrs']['settle_available_m']:.1f} m of record before "
                 f"its pass{', resampled to constant speed' if cut['attrs']['resampled'] else ''}")
    # segments.csv last: when it exists, every segment it names is complete
    with atomic_path(out / "segments.csv") as tmp:
        pd.DataFrame(rows, columns=list(SEGMENTS_COLUMNS)).to_csv(tmp, index=False,
                                                                   float_format="%.17g")
    progress(f"line split: {len(plan)} segments of {layout.slabs} slabs -> {out}")
    return plan


def read_segments(path: str):
    """The plan of a ``segments.csv``: (segments, their record paths, config paths);
    InputError naming the file, row and column."""

    from cmdea.line import Segment

    frame = _read_csv(path)
    missing = [c for c in SEGMENTS_COLUMNS if c not in frame.columns]
    if missing:
        raise InputError(f"{path}: column {missing[0]!r} is missing")
    if frame.empty:
        raise InputError(f"{path}: no segments")
    segments = []
    names = ("segment", "first_slab", "first_estimated_slab", "last_estimated_slab",
             "last_slab")
    for row, values in enumerate(frame.itertuples(index=False), start=2):
        numbers = []
        for name in names:
            value = getattr(values, name)
            try:
                number = int(value)
            except (TypeError, ValueError):
                raise InputError(f"{path}: row {row}, column {name}: {value!r} is not a whole "
                                 "number") from None
            if number != value or number < 1:
                raise InputError(f"{path}: row {row}, column {name}: {value!r} must be a "
                                 "whole number >= 1")
            numbers.append(number)
        seg = Segment(*numbers)
        if not (seg.first_slab <= seg.first_estimated_slab <= seg.last_estimated_slab
                <= seg.last_slab):
            raise InputError(f"{path}: row {row}: the slabs must run first_slab <= "
                             "first_estimated_slab <= last_estimated_slab <= last_slab")
        segments.append(seg)
    base = Path(path).parent
    return (segments, [str(base / r) for r in frame["record"]],
            [str(base / c) for c in frame["config"]])


def stitch(segments_csv: str, estimates: list[str], output: str, csv: str | None = None,
           threshold: float = DETECTION_THRESHOLD,
           progress: Callable[[str], None] = lambda message: None) -> dict:
    """``output`` (and ``csv``): the condition map of the line from its segments' estimate
    files, given in the order of ``segments_csv``. Returns the table."""

    from cmdea.config import load_config, model_parameters
    from cmdea.hdf5io import (
        atomic_path,
        read_estimate,
        read_line_layout,
        read_measured,
        write_line_map,
    )
    from cmdea.line import LineLayout, SegmentEstimate
    from cmdea.line import stitch as stitch_table
    from cmdea.pipelines.common import config_text

    segments, records, configs = read_segments(segments_csv)
    if len(estimates) != len(segments):
        raise UsageError(f"estimates: {len(estimates)} files given, {segments_csv} has "
                         f"{len(segments)} segments (one estimate each, in its order)")
    config = load_config(configs[0])
    params = model_parameters(config)
    track = params.track
    line_slabs = max(s.last_slab for s in segments)
    ids: list[str | None] = [None] * line_slabs
    starts = np.full(line_slabs, np.nan)
    found, methods, truths = [], set(), []
    for seg, record, path in zip(segments, records, estimates, strict=True):
        layout = read_line_layout(record)
        if layout is None or len(layout["slab_id"]) != seg.slabs:
            raise InputError(f"{record}: /line does not hold segment {seg.number}'s "
                             f"{seg.slabs} slabs")
        ids[seg.first_slab - 1: seg.last_slab] = layout["slab_id"]
        starts[seg.first_slab - 1: seg.last_slab] = layout["slab_start_chainage_m"]
        est = read_estimate(path)
        source = Path(str(est["attrs"].get("source_file", "")))
        if source.name != Path(record).name:
            raise InputError(f"{path}: the estimate of {source.name or 'an unnamed record'}, "
                             f"segment {seg.number}'s record is {Path(record).name}")
        n = seg.estimated_slabs * track.units_per_slab
        if est["damage"].size != n:
            raise InputError(f"{path}: /estimate/damage has {est['damage'].size} units, "
                             f"segment {seg.number} estimates {n}")
        methods.add(str(est["attrs"].get("method", "")))
        truths.append(est["true_damage"])
        found.append(SegmentEstimate(seg, est["damage"], est["interval_95"], est["flagged"]))
        progress(f"line stitch: segment {seg.number}: {path}")
    if any(i is None for i in ids[segments[0].first_estimated_slab - 1:
                                   segments[-1].last_estimated_slab]):
        raise InputError(f"{segments_csv}: the segments leave line slabs unestimated")
    known = [i for i, v in enumerate(ids) if v is not None]
    for i in range(line_slabs):  # slabs no segment holds (none in a plan of split's)
        if ids[i] is None:
            ids[i] = ""
    layout = LineLayout(line_slabs, float(starts[known[0]]), tuple(ids), starts)
    table = stitch_table(found, layout, track.units_per_slab, track.unit_length, threshold)
    if all(t is not None for t in truths):
        per_unit = {}
        for est, true in zip(found, truths, strict=True):
            first = (est.segment.first_estimated_slab - 1) * track.units_per_slab
            for i, value in enumerate(true):
                per_unit[first + i] = float(value)
        table["true_degree"] = np.array([per_unit[u - 1] for u in table["line_unit"]])
    covered = slice(segments[0].first_estimated_slab - 1, segments[-1].last_estimated_slab)
    attrs = {"method": ",".join(sorted(methods)), "threshold": float(threshold),
             "segments_file": str(segments_csv), "segments": len(segments),
             "units_per_slab": track.units_per_slab, "unit_length_m": track.unit_length,
             "slab_length_m": track.slab_length,
             "line_record": str(read_measured(records[0])["attrs"].get("line_record", ""))}
    write_line_map(output, config_text=config_text(config), attrs=attrs, table=table,
                   slab_id=list(ids[covered]), slab_start_chainage_m=starts[covered])
    if csv is not None:
        with atomic_path(csv) as tmp:
            map_frame(table).to_csv(tmp, index=False, float_format="%.6f")
    flagged = int(table["flagged"].sum())
    disagree = int(np.sum(table["overlap_agrees"] == 0))
    progress(f"line stitch: {table['degree'].size} units, {flagged} flagged, {disagree} "
             f"overlap units whose estimates disagree -> {output}")
    return table


def map_frame(table: dict):
    """The map's table as a pandas DataFrame, as the CSV holds it: ``flagged`` true/false,
    ``overlap_agrees`` true/false and empty outside overlaps."""
    import pandas as pd

    frame = pd.DataFrame({k: table[k] for k in table})
    frame["flagged"] = frame["flagged"].astype(bool)
    agrees = pd.array([None if v < 0 else bool(v) for v in table["overlap_agrees"]],
                      dtype="boolean")
    frame["overlap_agrees"] = agrees
    return frame


def read_truth_csv(path: str) -> dict:
    """A ``truth.csv`` (chainage_from_m, chainage_to_m, degree); InputError naming file,
    row and column."""
    import pandas as pd

    frame = _read_csv(path)
    out = {}
    for name in ("chainage_from_m", "chainage_to_m", "degree"):
        if name not in frame.columns:
            raise InputError(f"{path}: column {name!r} is missing")
        values = pd.to_numeric(frame[name], errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise InputError(f"{path}: row {bad[0] + 2}, column {name}: "
                             f"{frame[name].iloc[bad[0]]!r} is not a finite number")
        out[name] = values
    return out


def line_map(map_path: str, output: str, truth: str | None = None,
             progress: Callable[[str], None] = lambda message: None) -> None:
    """``output``: the condition map figure of the line map file ``map_path``."""
    from cmdea.hdf5io import read_line_map
    from cmdea.line_figures import condition_map, save

    data = read_line_map(map_path)
    true = read_truth_csv(truth) if truth else None
    table = data["table"]
    # without intervals (refined) the flag is the threshold: draw it
    threshold = (None if np.any(np.isfinite(table["interval_low"]))
                 else float(data["attrs"].get("threshold", DETECTION_THRESHOLD)))
    fig = condition_map(table, data["slab_start_chainage_m"],
                        float(data["attrs"].get("slab_length_m", 6.5)), truth=true,
                        title=Path(map_path).name, threshold=threshold)
    save(fig, output)
    progress(f"line map: {data['table']['degree'].size} units -> {output}")


def compare(first: str, second: str, output: str,
            progress: Callable[[str], None] = lambda message: None) -> None:
    """``output``: two inspections' maps of the same line compared; UsageError if their
    units differ (another layout or another stretch)."""
    from cmdea.hdf5io import read_line_map
    from cmdea.line_figures import compare_maps, save

    a, b = read_line_map(first), read_line_map(second)
    ta, tb = a["table"], b["table"]
    if (ta["line_unit"].shape != tb["line_unit"].shape
            or np.any(ta["line_unit"] != tb["line_unit"])
            or np.any(ta["slab"] != tb["slab"])
            or not np.allclose(ta["chainage_from_m"], tb["chainage_from_m"], rtol=0,
                               atol=1e-3)):
        raise UsageError(f"{second}: another layout or stretch than {first} (its units, slab "
                         "ids or chainages differ)")
    fig = compare_maps(ta, tb, a["slab_start_chainage_m"],
                       float(a["attrs"].get("slab_length_m", 6.5)),
                       labels=(Path(first).stem, Path(second).stem))
    save(fig, output)
    progress(f"line compare: {ta['degree'].size} units -> {output}")


def _read_csv(path: str):
    """A CSV table as a DataFrame; InputError naming the file when it is missing or no table."""
    import pandas as pd

    try:
        return pd.read_csv(path)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError):
        raise InputError(f"{path}: not a CSV table") from None
