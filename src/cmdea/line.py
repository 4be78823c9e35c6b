"""A line of any length estimated in overlapping segments, and the segments' estimates
stitched into one condition table of the line's units.

The coupled model's cost grows about cubically with its track (the rail's modes span the
whole model), so a line of hundreds of slabs is cut into segments of the size the estimators
handle. Each segment is a model of its own: the config's ``known_slabs_before`` healthy known
slabs, ``segment_slabs`` estimated slabs and ``known_slabs_after`` known slabs, laid over the
line's slabs; consecutive segments share ``overlap_slabs`` estimated slabs, so that every
unit near a segment's edge (where the margins assumed healthy may not be) is estimated a
second time away from an edge.

Line slabs are numbered 1..n along the line; a record's model coordinate x is 0 at the start
of line slab 1 (``chainage = chainage_origin_m + x``). Nothing here reads a file or parses an
option: the arrays come in and go out as plain values (:mod:`cmdea.pipelines.line` does the
files).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cmdea.errors import InputError, UsageError

# Two estimates' interval widths within this share of each other count as a tie: a
# difference that small says little of which estimate is right, while a unit near its
# segment's edge sits beside margins taken as healthy (then the one farther from its edge).
INTERVAL_TIE_RTOL = 0.1


@dataclass(frozen=True)
class LineLayout:
    """The slabs of a line: their count, ids and start chainages (m)."""

    slabs: int
    chainage_origin_m: float  # the chainage of model x = 0 (the start of line slab 1)
    slab_id: tuple[str, ...]
    slab_start_chainage_m: np.ndarray  # (slabs,)

    @classmethod
    def regular(cls, slabs: int, slab_length: float, chainage_origin_m: float = 0.0,
                slab_id: list[str] | None = None) -> LineLayout:
        """Slabs of ``slab_length`` from ``chainage_origin_m``, ids 1..n unless given."""
        ids = tuple(str(i) for i in range(1, slabs + 1)) if slab_id is None else tuple(slab_id)
        return cls(slabs, float(chainage_origin_m), ids,
                   chainage_origin_m + slab_length * np.arange(slabs, dtype=float))


@dataclass(frozen=True)
class Segment:
    """One segment: its number (1-based) and its line slabs (1-based, inclusive): the model's
    first and last slab and the estimated ones between its known margins."""

    number: int
    first_slab: int
    first_estimated_slab: int
    last_estimated_slab: int
    last_slab: int

    @property
    def slabs(self) -> int:
        return self.last_slab - self.first_slab + 1

    @property
    def estimated_slabs(self) -> int:
        return self.last_estimated_slab - self.first_estimated_slab + 1


def plan_segments(line_slabs: int, known_slabs_before: int, known_slabs_after: int,
                  segment_slabs: int, overlap_slabs: int) -> list[Segment]:
    """The segments over a line of ``line_slabs`` slabs.

    The first segment's estimated slabs begin after the line's first ``known_slabs_before``
    slabs (the known track the whole line's model would have); each next one begins
    ``segment_slabs - overlap_slabs`` slabs later; the last ends ``known_slabs_after`` slabs
    before the line's end, aligned to it, so it may share more than ``overlap_slabs`` slabs
    with the one before. A line with no more estimated slabs than ``segment_slabs`` is one
    segment, the line's own model. UsageError naming the option for a size out of range."""
    for name, value, low in (("--segment-slabs", segment_slabs, 1),
                             ("--overlap-slabs", overlap_slabs, 0)):
        if isinstance(value, bool) or int(value) != value or value < low:
            raise UsageError(f"{name}: {value!r} must be a whole number >= {low}")
    if overlap_slabs >= segment_slabs:
        raise UsageError(f"--overlap-slabs: {overlap_slabs} must be below --segment-slabs "
                         f"({segment_slabs}): consecutive segments must advance")
    first, last = known_slabs_before + 1, line_slabs - known_slabs_after
    if last < first:
        raise InputError(f"line_slabs: a line of {line_slabs} slabs leaves none to estimate "
                         f"between {known_slabs_before} known slabs before and "
                         f"{known_slabs_after} after")
    estimated = last - first + 1
    if estimated <= segment_slabs:
        starts = [first]
        size = estimated
    else:
        step = segment_slabs - overlap_slabs
        count = math.ceil((estimated - segment_slabs) / step) + 1
        starts = [first + i * step for i in range(count - 1)] + [last - segment_slabs + 1]
        size = segment_slabs
    return [Segment(i + 1, s - known_slabs_before, s, s + size - 1,
                    s + size - 1 + known_slabs_after) for i, s in enumerate(starts)]


def segment_config(config: dict, segment: Segment) -> dict:
    """The model config of ``segment``: ``config`` with ``geometry.slabs`` the segment's."""
    from cmdea.config import merge

    return merge(config, {"geometry": {"slabs": segment.slabs}})


# ------------------------------------------------------------------------------ the record
def constant_speed(position_m: np.ndarray, travel_m: float) -> bool:
    """Whether the positions advance by one sample's travel ``travel_m`` each (to 1 % of it):
    a record of constant speed, whose samples a segment takes unchanged."""
    position_m = np.asarray(position_m, dtype=float)
    grid = position_m[0] + travel_m * np.arange(position_m.size)
    return bool(np.max(np.abs(position_m - grid)) <= 0.01 * travel_m)


def cut_segment(record: dict, segment: Segment, slab_length: float, front_start_m: float,
                pass_end_m: float, rear_lag_m: float, settle_m: float,
                extra_profile_m: float = 1.0) -> dict:
    """The record of ``segment`` in the measured layout (keys as
    :func:`cmdea.hdf5io.read_measured` returns them), in the segment model's coordinates
    (x = 0 at the start of its first slab).

    ``record``: the line's measured record (its ``signal/...``, ``irregularity/...``,
    ``sampling_rate_hz`` and ``attrs["speed_kmh"]``), in line coordinates. The segment's
    model passes with its front wheel from ``front_start_m`` to ``pass_end_m`` (segment
    coordinates); the samples kept reach back ``settle_m`` before that start where the
    record has them (the robust method's moving start settles on them) and the profile from
    where the rear wheel (``rear_lag_m`` behind the front) stands at the first kept sample,
    to ``extra_profile_m`` past the segment's track. A record of constant speed keeps its
    samples unchanged; one of varying speed is resampled onto a grid of the segment's own
    constant speed (its positions' least-squares speed over the kept samples) that meets
    the model's start. Returns the dict with ``speed_kmh``, ``resampled`` and
    ``settle_available_m`` (how far before the pass the kept samples begin) in ``attrs``."""
    rate = float(record["sampling_rate_hz"])
    position = np.asarray(record["signal/position_m"], dtype=float)
    acc = np.asarray(record["signal/wheel_acceleration"], dtype=float)
    speed_kmh = float(record["attrs"]["speed_kmh"])
    travel = speed_kmh / 3.6 / rate
    shift = (segment.first_slab - 1) * slab_length
    x = position - shift
    start = front_start_m - settle_m - 2 * travel  # two samples to spare for the rounding
    end = pass_end_m + 2 * travel
    if x[0] > front_start_m + 0.5 * travel:
        raise InputError(f"/signal/position_m: the record starts at {position[0]:.3f} m, after "
                         f"segment {segment.number}'s pass starts at "
                         f"{front_start_m + shift:.3f} m")
    if x[-1] < pass_end_m - 0.5 * travel:
        raise InputError(f"/signal/position_m: the record ends at {position[-1]:.3f} m, before "
                         f"segment {segment.number}'s pass ends at {pass_end_m + shift:.3f} m")
    keep = np.flatnonzero((x >= start) & (x <= end))
    resampled = not constant_speed(position, travel)
    if not resampled:
        positions, samples = x[keep], acc[keep]
        seg_speed = speed_kmh
    else:
        positions, samples, seg_speed = _constant_speed_grid(x, acc, keep, rate,
                                                             front_start_m, start, end)
    first_x = positions[0]
    px, pz = _segment_profile(np.asarray(record["irregularity/x_m"], dtype=float) - shift,
                              np.asarray(record["irregularity/z_m"], dtype=float),
                              min(first_x - rear_lag_m, 0.0) - extra_profile_m,
                              segment.slabs * slab_length + extra_profile_m, pass_end_m,
                              segment)
    out = {
        "signal/wheel_acceleration": samples,
        "signal/position_m": positions,
        "signal/time_s": np.arange(positions.size) / rate,
        "irregularity/x_m": px,
        "irregularity/z_m": pz,
        "sampling_rate_hz": rate,
        "attrs": {"speed_kmh": seg_speed, "resampled": resampled,
                  "settle_available_m": max(0.0, front_start_m - first_x)},
    }
    return out


def _constant_speed_grid(x: np.ndarray, acc: np.ndarray, keep: np.ndarray, rate: float,
                         front_start_m: float, start: float, end: float):
    """(positions, acceleration, speed km/h) on the constant-speed grid of the kept span."""
    from scipy.interpolate import CubicSpline

    if np.any(np.diff(x) <= 0):
        raise InputError("/signal/position_m: positions must increase (the train moving on)")
    lo, hi = max(keep[0] - 1, 0), min(keep[-1] + 2, x.size)
    t = np.arange(lo, hi) / rate
    speed = float(np.polyfit(t, x[lo:hi], 1)[0])  # m/s, least squares over the span
    travel = speed / rate
    # the grid meets the model's start exactly: the model's pass samples it from there
    back = math.floor((front_start_m - max(start, x[0])) / travel + 1e-9)
    ahead = math.floor((min(end, x[-1]) - front_start_m) / travel + 1e-9)
    positions = front_start_m + travel * np.arange(-back, ahead + 1)
    # the acceleration as recorded at the instants the wheel passed those positions
    samples = CubicSpline(x[lo:hi], acc[lo:hi])(positions)
    return positions, samples, speed * 3.6


def _segment_profile(x: np.ndarray, z: np.ndarray, low: float, high: float,
                     need_end: float, segment: Segment) -> tuple[np.ndarray, np.ndarray]:
    """The profile over [low, high] (segment coordinates, clipped to what the record has),
    with a sample at x = 0 exactly: the model's track begins there. A grid that misses 0 is
    resampled (cubic spline, the model's own interpolation) onto its spacing shifted to it.
    The profile must reach from 0 to ``need_end``, where the model's pass ends."""
    if x[0] > 1e-9 or x[-1] < need_end - 1e-9:
        raise InputError(f"/irregularity/x_m: the profile ({x[0]:.3f} to {x[-1]:.3f} m in "
                         f"segment {segment.number}'s coordinates) does not cover the "
                         "segment's track")
    inside = (x >= low - 1e-9) & (x <= high + 1e-9)
    near = np.min(np.abs(x))
    if near <= 1e-9:
        return x[inside], z[inside]
    from scipy.interpolate import CubicSpline

    spacing = float(np.median(np.diff(x)))
    low, high = max(low, x[0]), min(high, x[-1])
    grid = spacing * np.arange(math.ceil(low / spacing - 1e-9),
                               math.floor(high / spacing + 1e-9) + 1)
    grid[np.argmin(np.abs(grid))] = 0.0
    return grid, CubicSpline(x, z)(grid)


def segment_truth(truth: dict | None, segment: Segment, units_per_slab: int,
                  line_slabs: int) -> dict | None:
    """The part of a line record's truth (:func:`cmdea.hdf5io.read_truth`) under ``segment``
    (for scoring a segment's estimate; no estimator reads it), or None."""
    if truth is None or truth.get("damage") is None:
        return None
    damage = np.asarray(truth["damage"], dtype=float)
    if damage.size != line_slabs * units_per_slab:
        return None
    model = damage[(segment.first_slab - 1) * units_per_slab: segment.last_slab * units_per_slab]
    estimated = damage[(segment.first_estimated_slab - 1) * units_per_slab:
                       segment.last_estimated_slab * units_per_slab]
    return {"damage": model, "estimated_damage": estimated, "attrs": dict(truth["attrs"])}


# ---------------------------------------------------------------------------- the stitching
@dataclass(frozen=True)
class SegmentEstimate:
    """A segment's estimate: the degree of each estimated unit (in order), the 95 % intervals
    (units x 2) and flags of the robust method, or None for a method without them."""

    segment: Segment
    degree: np.ndarray
    interval_95: np.ndarray | None = None
    flagged: np.ndarray | None = None


def _edge_distance(n: int) -> np.ndarray:
    """Each of n units' distance (in units) from the nearer end of its segment's estimated
    stretch: 0 for the first and last unit."""
    i = np.arange(n)
    return np.minimum(i, n - 1 - i)


def stitch(estimates: list[SegmentEstimate], layout: LineLayout, units_per_slab: int,
           unit_length: float, threshold: float,
           tie_rtol: float = INTERVAL_TIE_RTOL) -> dict[str, np.ndarray]:
    """One table of every estimated unit of the line, from the segments' estimates.

    In an overlap the estimate with the narrower 95 % interval is taken; widths within
    ``tie_rtol`` of each other, or estimates without intervals, take the unit farther from
    its segment's edge (the later segment's when equally far). ``overlap_agrees`` is 1 where
    both estimates lie in each other's intervals (for estimates without intervals: within
    ``threshold`` of each other), 0 where not, -1 outside overlaps. Estimates without
    intervals have NaN interval columns and flagged = degree > ``threshold``.

    Columns: ``chainage_from_m``, ``chainage_to_m``, ``slab`` (the layout's id), ``unit``
    (1..units_per_slab in the slab), ``line_unit`` (1-based along the line), ``degree``,
    ``interval_low``, ``interval_high``, ``flagged``, ``segment``, ``overlap_agrees``."""
    if not estimates:
        raise InputError("stitch: no segment estimates")
    per_unit: dict[int, list[tuple]] = {}
    for est in estimates:
        seg = est.segment
        n = seg.estimated_slabs * units_per_slab
        degree = np.asarray(est.degree, dtype=float)
        if degree.shape != (n,):
            raise InputError(f"segment {seg.number}: {degree.size} degrees, its "
                             f"{seg.estimated_slabs} estimated slabs have {n} units")
        interval = (np.full((n, 2), np.nan) if est.interval_95 is None
                    else np.asarray(est.interval_95, dtype=float).reshape(n, 2))
        flagged = (degree > threshold if est.flagged is None
                   else np.asarray(est.flagged, dtype=bool).reshape(n))
        edge = _edge_distance(n)
        first = (seg.first_estimated_slab - 1) * units_per_slab  # 0-based line unit
        for i in range(n):
            per_unit.setdefault(first + i, []).append(
                (seg.number, degree[i], interval[i], bool(flagged[i]), int(edge[i])))
    units = np.array(sorted(per_unit))
    if units.size != units[-1] - units[0] + 1:
        raise InputError("stitch: the segments leave a gap between line units "
                         f"{_first_gap(units) + 1} and {_first_gap(units) + 2}")
    rows = [_resolve(per_unit[u], threshold, tie_rtol) for u in units]
    slab = units // units_per_slab
    start = layout.slab_start_chainage_m[slab] + (units % units_per_slab) * unit_length
    return {
        "chainage_from_m": start,
        "chainage_to_m": start + unit_length,
        "slab": np.array([layout.slab_id[s] for s in slab], dtype=object),
        "unit": units % units_per_slab + 1,
        "line_unit": units + 1,
        "degree": np.array([r[0] for r in rows]),
        "interval_low": np.array([r[1][0] for r in rows]),
        "interval_high": np.array([r[1][1] for r in rows]),
        "flagged": np.array([r[2] for r in rows], dtype=bool),
        "segment": np.array([r[3] for r in rows], dtype=int),
        "overlap_agrees": np.array([r[4] for r in rows], dtype=np.int8),
    }


def _first_gap(units: np.ndarray) -> int:
    return int(units[np.flatnonzero(np.diff(units) > 1)[0]])


def _inside(value: float, interval: np.ndarray) -> bool:
    return bool(interval[0] - 1e-12 <= value <= interval[1] + 1e-12)


def _resolve(candidates: list[tuple], threshold: float, tie_rtol: float) -> tuple:
    """(degree, interval, flagged, segment, overlap_agrees) of one unit from its estimates
    (segment, degree, interval, flagged, edge distance), in segment order."""
    if len(candidates) == 1:
        seg, degree, interval, flagged, _ = candidates[0]
        return degree, interval, flagged, seg, -1
    widths = np.array([c[2][1] - c[2][0] for c in candidates])
    pairs = [(a, b) for i, a in enumerate(candidates) for b in candidates[i + 1:]]
    if np.all(np.isfinite(widths)):
        agrees = all(_inside(a[1], b[2]) and _inside(b[1], a[2]) for a, b in pairs)
        # the narrowest, and any as narrow to within the tie: the farthest from its edge
        near = [c for c, w in zip(candidates, widths, strict=True)
                if w - widths.min() <= tie_rtol * w]
    else:
        agrees = all(abs(a[1] - b[1]) <= threshold for a, b in pairs)
        near = candidates
    edge = max(c[4] for c in near)
    chosen = [c for c in near if c[4] == edge][-1]  # equally far: the later segment's
    return chosen[1], chosen[2], chosen[3], chosen[0], int(agrees)
