"""A line in segments: the plan, the segment records, the stitching, the figures, bad input,
and a record estimated whole and in segments (the robust method) agreeing within the 95 %
intervals on every unit."""

from __future__ import annotations

import time

import h5py
import numpy as np
import pytest
import yaml

from cmdea.cli import main
from cmdea.errors import InputError, UsageError
from cmdea.hdf5io import read_estimate, read_line_map, read_measured, write_line_map
from cmdea.line import (
    LineLayout,
    Segment,
    SegmentEstimate,
    constant_speed,
    cut_segment,
    plan_segments,
    stitch,
)

# The test line: 12 slabs (78 m), 5 known before and 1 after as the paper's model, so 60
# estimated units; cut into segments of 4 estimated slabs sharing 2 (two segments: line
# slabs 6-9 and 8-11). The loose units: 14 (line slab 7) inside the second segment's known
# margin, where its front wheel calibrates the nuisances; 27 (slab 8) in the overlap; 45
# (slab 10) in the first segment's known margin after its estimated slabs.
LINE = {"geometry": {"slabs": 12}}
DAMAGE = "14:0.5,27:0.3,45:0.8"


# --------------------------------------------------------------------------------- the plan
def test_plan_covers_the_line_with_overlaps_and_aligns_the_last():
    plan = plan_segments(154, 5, 1, 10, 2)
    assert plan[0] == Segment(1, 1, 6, 15, 16)
    assert plan[-1].last_estimated_slab == 153 and plan[-1].last_slab == 154
    for a, b in zip(plan, plan[1:], strict=False):
        assert a.last_estimated_slab - b.first_estimated_slab + 1 >= 2  # the overlap
        assert b.first_estimated_slab > a.first_estimated_slab
        assert b.slabs == 16 and b.estimated_slabs == 10
    # every estimated slab of the line in at least one segment
    covered = {s for seg in plan for s in range(seg.first_estimated_slab,
                                                seg.last_estimated_slab + 1)}
    assert covered == set(range(6, 154))


def test_plan_exact_fit_and_a_short_line():
    # 5 + 18 + 1 slabs: 10 and 10 sharing 2 fill the estimated 18 exactly
    assert [(s.first_estimated_slab, s.last_estimated_slab)
            for s in plan_segments(24, 5, 1, 10, 2)] == [(6, 15), (14, 23)]
    # a line with fewer estimated slabs than a segment: one segment, the line's own model
    assert plan_segments(12, 5, 1, 10, 2) == [Segment(1, 1, 6, 11, 12)]
    # the last segment aligned to the line's end shares more than the overlap asked for
    plan = plan_segments(25, 5, 1, 10, 2)
    assert [(s.first_estimated_slab, s.last_estimated_slab) for s in plan] == [
        (6, 15), (14, 23), (15, 24)]
    # no overlap asked for: segments end to end
    assert [(s.first_estimated_slab, s.last_estimated_slab)
            for s in plan_segments(26, 5, 1, 10, 0)] == [(6, 15), (16, 25)]


@pytest.mark.parametrize(("sizes", "option"), [
    ((0, 0), "--segment-slabs"), ((10, -1), "--overlap-slabs"), ((4, 4), "--overlap-slabs"),
    ((2.5, 1), "--segment-slabs"), ((True, 0), "--segment-slabs")])
def test_plan_refuses_bad_sizes_naming_the_option(sizes, option):
    with pytest.raises(UsageError, match=f"^{option}:"):
        plan_segments(30, 5, 1, *sizes)


def test_plan_refuses_a_line_with_nothing_to_estimate():
    with pytest.raises(InputError, match="line_slabs: a line of 6 slabs leaves none"):
        plan_segments(6, 5, 1, 10, 2)


# ------------------------------------------------------------------------ the segment record
def _record(speed_kmh=300.0, n=7200, wobble=0.0, seed=0):
    rng = np.random.default_rng(seed)
    rate = 10000.0
    t = np.arange(n) / rate
    travel = speed_kmh / 3.6
    # a speed varying by `wobble` of itself over the record
    position = 2.0 + travel * t + wobble * travel * 0.05 * np.sin(2 * np.pi * t / t[-1])
    x = np.arange(-30.0, 90.0 + 1e-9, 0.05)
    return {"signal/wheel_acceleration": rng.standard_normal(n),
            "signal/position_m": position, "irregularity/x_m": x,
            "irregularity/z_m": 1e-3 * np.sin(x), "sampling_rate_hz": rate,
            "attrs": {"speed_kmh": speed_kmh}}


def test_a_constant_speed_segment_keeps_its_samples_unchanged():
    record = _record()
    seg = Segment(2, 2, 7, 8, 9)
    cut = cut_segment(record, seg, 6.5, 22.275, 46.15, 20.0, 15.0)
    assert not cut["attrs"]["resampled"]
    x = record["signal/position_m"] - 6.5
    i = int(np.flatnonzero(np.isclose(x, cut["signal/position_m"][0]))[0])
    n = cut["signal/position_m"].size
    np.testing.assert_array_equal(cut["signal/wheel_acceleration"],
                                  record["signal/wheel_acceleration"][i:i + n])
    assert cut["signal/position_m"][0] <= 22.275 - 15.0 + 1e-9  # reaches back to settle
    assert cut["signal/position_m"][-1] >= 46.15
    px = cut["irregularity/x_m"]
    assert np.min(np.abs(px)) <= 1e-9 and px[0] <= cut["signal/position_m"][0] - 20.0
    assert px[-1] == pytest.approx(8 * 6.5 + 1.0)  # the model's 8 slabs and a metre


def test_a_varying_speed_segment_is_resampled_onto_a_constant_speed_grid():
    record = _record(wobble=1.0)
    assert not constant_speed(record["signal/position_m"], 300 / 3.6 / 1e4)
    cut = cut_segment(record, Segment(2, 2, 7, 8, 9), 6.5, 22.275, 46.15, 20.0, 15.0)
    assert cut["attrs"]["resampled"]
    p = cut["signal/position_m"]
    step = np.diff(p)
    np.testing.assert_allclose(step, step[0], rtol=0, atol=1e-9)
    assert np.min(np.abs(p - 22.275)) < 1e-9  # a sample where the model's pass starts
    speed = cut["attrs"]["speed_kmh"]
    assert speed == pytest.approx(step[0] * 1e4 * 3.6) and speed != 300.0


def test_a_profile_grid_missing_the_segment_start_is_resampled_to_meet_it():
    record = _record()
    record["irregularity/x_m"] = record["irregularity/x_m"] + 0.02
    cut = cut_segment(record, Segment(2, 2, 7, 8, 9), 6.5, 22.275, 46.15, 20.0, 15.0)
    px, pz = cut["irregularity/x_m"], cut["irregularity/z_m"]
    assert np.any(px == 0.0)
    np.testing.assert_allclose(pz, 1e-3 * np.sin(px + 6.5 - 0.02), atol=1e-8)


def test_a_record_too_short_for_a_segment_is_refused():
    record = _record(n=2000)
    with pytest.raises(InputError, match="the record ends at"):
        cut_segment(record, Segment(2, 2, 7, 8, 9), 6.5, 22.275, 46.15, 20.0, 15.0)


# ---------------------------------------------------------------------------- the stitching
def _layout(slabs=8):
    return LineLayout.regular(slabs, 6.5, 1000.0, [f"S{i}" for i in range(1, slabs + 1)])


def _estimate(seg, degree, half_width=None, flagged=None):
    n = seg.estimated_slabs * 10
    degree = np.full(n, degree) if np.isscalar(degree) else np.asarray(degree, dtype=float)
    if half_width is None:
        return SegmentEstimate(seg, degree)
    hw = np.full(n, half_width) if np.isscalar(half_width) else np.asarray(half_width)
    return SegmentEstimate(seg, degree, np.column_stack([degree - hw, degree + hw]),
                           np.zeros(n, bool) if flagged is None else flagged)


SEG_A, SEG_B = Segment(1, 1, 2, 4, 5), Segment(2, 2, 3, 5, 6)  # sharing slabs 3-4


def test_stitch_takes_the_narrower_interval_in_an_overlap():
    a, b = _estimate(SEG_A, 0.1, 0.05), _estimate(SEG_B, 0.12, 0.02)
    table = stitch([a, b], _layout(), 10, 0.65, 0.05)
    assert table["line_unit"].tolist() == list(range(11, 51))
    overlap = (table["line_unit"] >= 21) & (table["line_unit"] <= 40)
    assert np.all(table["segment"][overlap] == 2)
    np.testing.assert_allclose(table["degree"][overlap], 0.12)
    assert np.all(table["overlap_agrees"][overlap] == 1)
    assert np.all(table["overlap_agrees"][~overlap] == -1)
    assert np.all(table["segment"][table["line_unit"] < 21] == 1)
    # chainage from the layout: line unit 11 is slab 2's first unit
    assert table["chainage_from_m"][0] == pytest.approx(1006.5)
    assert table["chainage_to_m"][0] == pytest.approx(1007.15)
    assert table["slab"][0] == "S2" and table["unit"][0] == 1


def test_stitch_breaks_a_tie_by_the_distance_from_the_segments_edge():
    a, b = _estimate(SEG_A, 0.1, 0.05), _estimate(SEG_B, 0.11, 0.051)  # within the tie
    table = stitch([a, b], _layout(), 10, 0.65, 0.05)
    seg = dict(zip(table["line_unit"].tolist(), table["segment"].tolist(), strict=True))
    # A's estimated units are line units 11-40 (its edge at 40), B's 21-50 (its edge at 21)
    assert seg[21] == 1 and seg[25] == 1 and seg[36] == 2 and seg[40] == 2
    # unit 30 is 10 units from A's far edge (40) and 9 from B's near edge (21)
    assert seg[30] == 1 and seg[31] == 2


def test_stitch_without_intervals_uses_the_edge_and_the_threshold():
    a = _estimate(SEG_A, np.r_[np.zeros(20), np.full(10, 0.3), np.zeros(0)])
    b = _estimate(SEG_B, np.r_[np.full(10, 0.2), np.zeros(20)])
    table = stitch([a, b], _layout(), 10, 0.65, 0.05)
    assert np.all(np.isnan(table["interval_low"])) and np.all(np.isnan(table["interval_high"]))
    np.testing.assert_array_equal(table["flagged"], table["degree"] > 0.05)
    agrees = dict(zip(table["line_unit"].tolist(), table["overlap_agrees"].tolist(),
                      strict=True))
    assert agrees[21] == 0 and agrees[31] == 0  # 0 vs 0.2, 0.3 vs 0: beyond the threshold


def test_stitch_reports_estimates_that_disagree_in_an_overlap():
    a, b = _estimate(SEG_A, 0.1, 0.01), _estimate(SEG_B, 0.5, 0.01)
    table = stitch([a, b], _layout(), 10, 0.65, 0.05)
    overlap = table["overlap_agrees"] >= 0
    assert overlap.sum() == 20 and np.all(table["overlap_agrees"][overlap] == 0)


def test_stitch_takes_the_flags_of_the_estimate_it_takes():
    flags_b = np.zeros(30, bool)
    flags_b[5] = True  # line unit 26, in the overlap
    a, b = _estimate(SEG_A, 0.1, 0.05), _estimate(SEG_B, 0.1, 0.01, flags_b)
    table = stitch([a, b], _layout(), 10, 0.65, 0.05)
    assert table["line_unit"][table["flagged"]].tolist() == [26]


def test_stitch_refuses_a_gap_and_a_wrong_count():
    with pytest.raises(InputError, match="gap between line units 20 and 21"):
        stitch([_estimate(Segment(1, 1, 2, 2, 3), 0.0),
                _estimate(Segment(2, 2, 4, 4, 5), 0.0)], _layout(), 10, 0.65, 0.05)
    with pytest.raises(InputError, match="segment 1: 5 degrees"):
        stitch([SegmentEstimate(SEG_A, np.zeros(5))], _layout(), 10, 0.65, 0.05)


# ------------------------------------------------------------------------------ the figures
def _map_file(path, shift=0.0, units=150, seed=0):
    rng = np.random.default_rng(seed)
    degree = np.zeros(units)
    degree[rng.choice(units, 4, replace=False)] = [0.3, 0.5, 0.8, 1.0]
    degree = np.clip(degree + shift * (np.arange(units) == 7), 0, 1)
    hw = 0.02 + 0.02 * rng.random(units)
    start = 12000.0 + 0.65 * np.arange(units)
    table = {"chainage_from_m": start, "chainage_to_m": start + 0.65,
             "slab": np.array([str(1 + i // 10) for i in range(units)], dtype=object),
             "unit": np.arange(units) % 10 + 1, "line_unit": np.arange(units) + 51,
             "degree": degree, "interval_low": np.clip(degree - hw, 0, 1),
             "interval_high": np.clip(degree + hw, 0, 1), "flagged": degree - hw > 0,
             "segment": 1 + np.arange(units) // 80,
             "overlap_agrees": np.where((np.arange(units) // 10) % 8 == 7, 1, -1)}
    table["overlap_agrees"][75] = 0
    write_line_map(path, config_text="", attrs={"slab_length_m": 6.5}, table=table,
                   slab_id=[str(i) for i in range(1, units // 10 + 1)],
                   slab_start_chainage_m=start[::10])
    return table


def test_map_and_compare_figures_are_written(tmp_path):
    _map_file(tmp_path / "a.h5")
    _map_file(tmp_path / "b.h5", shift=0.4)
    truth = tmp_path / "truth.csv"
    truth.write_text("chainage_from_m,chainage_to_m,degree\n12000,12000.65,0\n")
    assert main(["line", "map", str(tmp_path / "a.h5"), "--truth", str(truth),
                 "-o", str(tmp_path / "map.png")]) == 0
    assert main(["line", "compare", str(tmp_path / "a.h5"), str(tmp_path / "b.h5"),
                 "-o", str(tmp_path / "compare.png")]) == 0
    for name in ("map.png", "compare.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_compare_refuses_another_layout_and_map_a_bad_truth(tmp_path, capsys):
    _map_file(tmp_path / "a.h5")
    _map_file(tmp_path / "c.h5", units=140)
    out = tmp_path / "x.png"
    assert main(["line", "compare", str(tmp_path / "a.h5"), str(tmp_path / "c.h5"),
                 "-o", str(out)]) == 2
    assert "another layout" in capsys.readouterr().err and not out.exists()
    truth = tmp_path / "truth.csv"
    truth.write_text("chainage_from_m,chainage_to_m,degree\n12000,12000.65,high\n")
    assert main(["line", "map", str(tmp_path / "a.h5"), "--truth", str(truth),
                 "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "truth.csv: row 2, column degree" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


# ------------------------------------------------------------------- the line's record
@pytest.fixture(scope="module")
def line(tmp_path_factory):
    """The test line simulated with a 20 m approach (the train running when the record
    begins), measured with 1 % white noise, and split into its two segments."""
    d = tmp_path_factory.mktemp("line")
    cfg = d / "line.yaml"
    cfg.write_text(yaml.safe_dump(LINE))
    t0 = time.perf_counter()
    assert main(["simulate", "--config", str(cfg), "--damage", DAMAGE, "--seed", "7",
                 "--lead-in-m", "20", "-o", str(d / "sim.h5")]) == 0
    assert main(["measure", str(d / "sim.h5"), "--noise-level", "0.01", "--seed", "1",
                 "-o", str(d / "record.h5")]) == 0
    assert main(["line", "split", str(d / "record.h5"), "--config", str(cfg),
                 "--segment-slabs", "4", "--overlap-slabs", "2", "-o", str(d / "seg")]) == 0
    return d, cfg, time.perf_counter() - t0


def test_split_writes_the_segments(line):
    d, _, _ = line
    csv = (d / "seg" / "segments.csv").read_text().splitlines()
    assert csv[0] == ("segment,first_slab,first_estimated_slab,last_estimated_slab,last_slab,"
                      "record,config,chainage_from_m,chainage_to_m")
    assert csv[1:] == ["1,1,6,9,10,segment-001.h5,segment-001.yaml,32.5,58.5",
                       "2,3,8,11,12,segment-002.h5,segment-002.yaml,45.5,71.5"]
    seg = read_measured(d / "seg" / "segment-002.h5")
    assert seg["attrs"]["segment"] == 2 and seg["attrs"]["chainage_origin_m"] == 13.0
    assert seg["attrs"]["line_slabs"] == 10
    whole = read_measured(d / "record.h5")
    # the samples unchanged (a constant speed), reaching back 15 m before the pass
    p = seg["signal/position_m"]
    assert p[0] == pytest.approx(22.275 - 15.0, abs=0.02)
    i = int(np.argmin(np.abs(whole["signal/position_m"] - 13.0 - p[0])))
    np.testing.assert_array_equal(seg["signal/wheel_acceleration"],
                                  whole["signal/wheel_acceleration"][i:i + p.size])
    config = yaml.safe_load((d / "seg" / "segment-002.yaml").read_text())
    assert config["geometry"]["slabs"]["value"] == 10
    with h5py.File(d / "seg" / "segment-002.h5") as fh:
        model, estimated = (fh[f"truth/track/{n}"][()] for n in ("damage", "estimated_damage"))
    # unit 14 (line unit 64) in the margin of the model's slabs 3-12; unit 45 its 25th
    assert model.size == 100 and model[63 - 20] == 0.5
    assert estimated.size == 40 and estimated[45 - 20 - 1] == 0.8


@pytest.mark.parametrize(("args", "field"), [
    (["--segment-slabs", "0"], "--segment-slabs"),
    (["--overlap-slabs", "4", "--segment-slabs", "4"], "--overlap-slabs"),
])
def test_split_refuses_bad_sizes_and_writes_nothing(line, tmp_path, capsys, args, field):
    d, cfg, _ = line
    out = tmp_path / "seg"
    assert main(["line", "split", str(d / "record.h5"), "--config", str(cfg), *args,
                 "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"cmdea line: error: {field}:") and "\n" not in err
    assert not out.exists()


def test_split_refuses_a_record_shorter_than_the_line(line, tmp_path, capsys):
    d, _, _ = line
    cfg = tmp_path / "longer.yaml"
    cfg.write_text(yaml.safe_dump({"geometry": {"slabs": 14}}))
    out = tmp_path / "seg"
    assert main(["line", "split", str(d / "record.h5"), "--config", str(cfg),
                 "--segment-slabs", "4", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "record.h5" in err and "the record ends at" in err and not out.exists()


def test_stitch_refuses_estimates_out_of_order_or_missing(line, tmp_path, capsys):
    d, _, _ = line
    estimates = []
    for n in (1, 2):  # stand-in estimates: the stitching reads the damage and the source
        path = tmp_path / f"e{n}.h5"
        with h5py.File(path, "w") as fh:
            fh["estimate/damage"] = np.zeros(40)
            fh.attrs["source_file"] = str(d / "seg" / f"segment-00{n}.h5")
            fh.attrs["method"] = "refined"
        estimates.append(str(path))
    csv, out = str(d / "seg" / "segments.csv"), tmp_path / "map.h5"
    assert main(["line", "stitch", csv, estimates[0], "-o", str(out)]) == 2
    assert "1 files given" in capsys.readouterr().err
    assert main(["line", "stitch", csv, estimates[1], estimates[0], "-o", str(out)]) == 2
    assert "segment 1's record is segment-001.h5" in capsys.readouterr().err
    assert not out.exists()
    assert main(["line", "stitch", csv, *estimates, "-o", str(out),
                 "--csv", str(tmp_path / "map.csv")]) == 0
    table = read_line_map(out)["table"]
    assert table["line_unit"].tolist() == list(range(51, 111))
    assert np.all(np.isnan(table["interval_low"])) and not table["flagged"].any()
    header = (tmp_path / "map.csv").read_text().splitlines()[0]
    assert header.startswith("chainage_from_m,chainage_to_m,slab,unit,line_unit,degree,"
                             "interval_low,interval_high,flagged,segment,overlap_agrees")


def test_a_record_estimated_whole_and_in_segments_agrees_within_the_intervals(line):
    """The criterion, fixed before it was measured: on every unit the stitched degree lies in
    the whole estimate's 95 % interval and the whole estimate's degree in the stitched one."""
    d, cfg, prepared_s = line
    t0 = time.perf_counter()
    assert main(["estimate", str(d / "record.h5"), "--config", str(cfg), "--method",
                 "robust", "--quiet", "-o", str(d / "whole.h5")]) == 0
    estimates = []
    for n in (1, 2):
        name = f"segment-00{n}"
        out = d / f"est-{n}.h5"
        assert main(["estimate", str(d / "seg" / f"{name}.h5"), "--config",
                     str(d / "seg" / f"{name}.yaml"), "--method", "robust", "--quiet",
                     "-o", str(out)]) == 0
        estimates.append(str(out))
    assert main(["line", "stitch", str(d / "seg" / "segments.csv"), *estimates,
                 "-o", str(d / "map.h5")]) == 0
    whole = read_estimate(d / "whole.h5")
    table = read_line_map(d / "map.h5")["table"]
    elapsed = time.perf_counter() - t0
    print(f"prepared in {prepared_s:.1f} s, estimated and stitched in {elapsed:.1f} s")
    assert table["degree"].size == whole["damage"].size == 60
    low, high = whole["interval_95"][:, 0], whole["interval_95"][:, 1]
    tol = 1e-12
    stitched_in_whole = (table["degree"] >= low - tol) & (table["degree"] <= high + tol)
    whole_in_stitched = ((whole["damage"] >= table["interval_low"] - tol)
                         & (whole["damage"] <= table["interval_high"] + tol))
    bad = np.flatnonzero(~(stitched_in_whole & whole_in_stitched)) + 1
    assert bad.size == 0, f"units {bad.tolist()} disagree"
    # and both find the three loose units, and only them
    assert sorted(np.flatnonzero(table["flagged"]) + 1) == [14, 27, 45]
    assert sorted(np.flatnonzero(read_estimate(d / "whole.h5")["flagged"]) + 1) == [14, 27, 45]


def test_segments_of_a_varying_speed_record_are_passes_of_their_models(line, tmp_path):
    """A record whose speed varies (positions warped by +-1 % of the speed) is resampled per
    segment onto a grid the segment's model accepts as its pass (the estimate's own checks)."""
    from cmdea.config import load_config
    from cmdea.pipelines import measured_model

    d, cfg, _ = line
    warped = tmp_path / "warped.h5"
    with h5py.File(d / "record.h5") as src, h5py.File(warped, "w") as dst:
        for name in src:
            src.copy(src[name], dst, name=name)
        for key, value in src.attrs.items():
            dst.attrs[key] = value
        p = dst["signal/position_m"][()]
        t = np.arange(p.size) / 1e4
        del dst["signal/position_m"]
        dst["signal/position_m"] = p + 0.01 * (300 / 3.6) * t[-1] / (2 * np.pi) * np.sin(
            2 * np.pi * t / t[-1])
    out = tmp_path / "seg"
    assert main(["line", "split", str(warped), "--config", str(cfg), "--segment-slabs", "4",
                 "--quiet", "-o", str(out)]) == 0
    for n in (1, 2):
        path = out / f"segment-00{n}.h5"
        seg = read_measured(path)
        assert seg["attrs"]["resampled"] == 1 and seg["attrs"]["speed_kmh"] != 300.0
        config = load_config(out / f"segment-00{n}.yaml")
        _, model, signal, settled = measured_model(config, str(path), 15.0)
        assert settled == pytest.approx(15.0, abs=0.01) and signal.size == model.n_samples
