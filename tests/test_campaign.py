"""Tests of cmdea.campaign and the import and export commands: each bad campaign file refused
in one line naming the file, the row and the column (exit 2, no output); the units; the
resampling against closed forms; the profile's registration; and the round trip
measure -> export -> import -> estimate, which must give the record's own degrees."""

from __future__ import annotations

import math
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest

from cmdea import hdf5io
from cmdea.campaign import (
    GRAVITY,
    anti_alias_filter,
    resample,
    resample_ratio,
    to_metres_per_second2,
)
from cmdea.cli import main

CI_CONFIG = str(Path(__file__).resolve().parents[1] / "config" / "ci-model.yaml")
ORIGIN = 1234.5  # chainage of the record's x = 0


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("campaign")


@pytest.fixture(scope="module")
def simulated(workdir):
    out = workdir / "simulated.h5"
    assert main(["simulate", "--config", CI_CONFIG, "--damage", "3:0.4,12:0.8", "--seed", "2",
                 "-o", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def record(workdir, simulated):
    """A campaign's record of the pass: 1 % white noise."""
    out = workdir / "measured.h5"
    assert main(["measure", str(simulated), "--noise-level", "0.01", "--seed", "4",
                 "-o", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def campaign(workdir, record):
    """The record as a campaign's files, the profile at its own points."""
    out = workdir / "files"
    assert main(["export", str(record), "--config", CI_CONFIG, "--chainage-origin-m",
                 str(ORIGIN), "--profile-spacing-m", "0", "--quiet", "-o", str(out)]) == 0
    return out


def _files(directory: Path, **replace) -> dict:
    files = {name: directory / f"{name}.csv" for name in
             ("acceleration", "positions", "profile", "layout")}
    files.update(replace)
    return files


def _import(files: dict, out: Path, *extra: str) -> int:
    args = ["import", "--config", CI_CONFIG, "--quiet", "-o", str(out)]
    for name in ("acceleration", "positions", "profile", "layout"):
        if files.get(name) is not None:
            args += [f"--{name}", str(files[name])]
    return main([*args, *extra])


def _table(path: Path) -> pd.DataFrame:
    return pd.read_csv(path, dtype=str, keep_default_na=False)


def _write(frame: pd.DataFrame, path: Path) -> Path:
    frame.to_csv(path, index=False)
    return path


# ------------------------------------------------------------------------ bad campaign files
def _edit(name, change):
    """(file name, a function of the original table giving the bad one)."""
    return name, change


def _set(row: int, column: str, value: str):
    def change(t):
        t.iloc[row - 1, list(t.columns).index(column)] = value
        return t
    return change


def _clip(t):
    column = t.columns[1]
    values = t[column].astype(float)
    top = values.abs().max()
    t.loc[100:102, column] = repr(float(np.sign(values[values.abs().idxmax()]) * top))
    return t


BAD = {
    # name: (file, edit, the message's row, its column, a phrase of it)
    "missing column": ("positions", lambda t: t.drop(columns="chainage_m"), None,
                       "chainage_m", "missing"),
    "extra column": ("profile", lambda t: t.assign(quality="1"), None, "quality",
                     "not one of"),
    "no time column": ("acceleration", lambda t: t.rename(columns={"time_s": "t"}), None,
                       "time_s", "missing"),
    "non-numeric": ("acceleration", _set(7, "axle_1 [m/s2]", "abc"), 7, "axle_1 [m/s2]",
                    "not a finite number"),
    "NaN": ("acceleration", _set(9, "axle_1 [m/s2]", "NaN"), 9, "axle_1 [m/s2]", "NaN"),
    "empty cell": ("profile", _set(5, "level_mm", ""), 5, "level_mm", "empty"),
    "time not increasing": ("acceleration", _set(12, "time_s", "0.001"), 12, "time_s",
                            "does not increase"),
    "gap": ("acceleration", lambda t: t.drop(index=range(200, 204)), 201, "time_s", "gap"),
    "clipped": ("acceleration", _clip, 101, "axle_1 [m/s2]", "clipped"),
    "rate below the model's": ("acceleration", lambda t: t.iloc[::2], None, "time_s",
                               "below the model"),
    "positions time not increasing": ("positions", _set(4, "time_s", "0"), 4, "time_s",
                                      "does not increase"),
    "chainage not increasing": ("positions", _set(5, "chainage_m", "1000"), 5, "chainage_m",
                                "does not increase"),
    "profile chainage not increasing": ("profile", _set(3, "chainage_m", "0"), 3,
                                        "chainage_m", "does not increase"),
    "profile starts after the first slab": ("profile", lambda t: t.iloc[10:], 1, "chainage_m",
                                            "after the first slab"),
    "profile ends before the record": ("profile", lambda t: t.iloc[:600], 600, "chainage_m",
                                       "before the record's end"),
    "layout ends before the record": ("layout", lambda t: t.iloc[:6], 6, "start_chainage_m",
                                      "before the record's end"),
    "slab pitch": ("layout", _set(4, "start_chainage_m", f"{ORIGIN + 3 * 6.5 + 0.02:.17g}"),
                   4, "start_chainage_m", "slab.length"),
    "positions do not span the record": ("positions", lambda t: t.iloc[1:], 1, "time_s",
                                         "interpolated, not extrapolated"),
    "unknown unit": ("acceleration", lambda t: t.rename(columns={"axle_1 [m/s2]":
                                                                 "axle_1 [mg]"}),
                     None, "axle_1 [mg]", "unit"),
    "no unit": ("acceleration", lambda t: t.rename(columns={"axle_1 [m/s2]": "axle_1"}),
                None, "axle_1", "no unit"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_campaign_files_are_refused_in_one_line(campaign, tmp_path, capsys, case):
    name, change, row, column, phrase = BAD[case]
    bad = _write(change(_table(campaign / f"{name}.csv")), tmp_path / f"{name}.csv")
    out = tmp_path / "record.h5"
    assert _import(_files(campaign, **{name: bad}), out, "--no-register") == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("cmdea import: error: ")
    assert str(bad) in err and f"column {column}" in err and phrase in err
    if row is not None:
        assert f"row {row}," in err
    assert not out.exists() and list(tmp_path.glob(".*.tmp")) == []


def test_header_unit_and_option_must_agree(campaign, tmp_path, capsys):
    out = tmp_path / "record.h5"
    assert _import(_files(campaign), out, "--acceleration-unit", "g", "--no-register") == 2
    err = capsys.readouterr().err
    assert "column axle_1 [m/s2]" in err and "--acceleration-unit g" in err
    assert not out.exists()


def test_unknown_axle_and_missing_file(campaign, tmp_path, capsys):
    out = tmp_path / "record.h5"
    assert _import(_files(campaign), out, "--axle", "axle_9", "--no-register") == 2
    assert "--axle: 'axle_9'" in capsys.readouterr().err
    assert _import(_files(campaign, profile=tmp_path / "none.csv"), out) == 2
    assert "none.csv: no such file" in capsys.readouterr().err
    assert not out.exists()


def test_parquet_files_are_read_like_csv(campaign, tmp_path):
    pytest.importorskip("pyarrow")
    files = {}
    for name, path in _files(campaign).items():
        files[name] = tmp_path / f"{name}.parquet"
        pd.read_csv(path).to_parquet(files[name])
    assert _import(files, tmp_path / "parquet.h5", "--no-register") == 0
    assert _import(_files(campaign), tmp_path / "csv.h5", "--no-register") == 0
    a, b = hdf5io.read_measured(tmp_path / "parquet.h5"), hdf5io.read_measured(
        tmp_path / "csv.h5")
    assert np.array_equal(a["signal/wheel_acceleration"], b["signal/wheel_acceleration"])


# ------------------------------------------------------------------------------------ units
def test_g_and_metres_per_second2():
    assert GRAVITY == 9.80665
    assert to_metres_per_second2(np.array([1.0, -0.5]), "g") == pytest.approx(
        [9.80665, -4.903325], rel=1e-15)
    raw = np.array([0.1, 2.0])
    assert to_metres_per_second2(raw, "m/s2") is not None
    assert np.array_equal(to_metres_per_second2(raw, "m/s2"), raw)


def test_an_acceleration_file_in_g_imports_to_the_same_record(workdir, record, campaign,
                                                              tmp_path):
    in_g = tmp_path / "g"
    assert main(["export", str(record), "--config", CI_CONFIG, "--chainage-origin-m",
                 str(ORIGIN), "--profile-spacing-m", "0", "--acceleration-unit", "g",
                 "--gzip", "--quiet", "-o", str(in_g)]) == 0
    header = pd.read_csv(in_g / "acceleration.csv.gz", nrows=1).columns
    assert list(header) == ["time_s", "axle_1 [g]"]
    # The header's unit stripped and given by the option instead: the same record.
    plain = _table(in_g / "acceleration.csv.gz").rename(columns={"axle_1 [g]": "axle_1"})
    _write(plain, tmp_path / "no_unit.csv")
    assert _import(_files(campaign, acceleration=tmp_path / "no_unit.csv"),
                   tmp_path / "g.h5", "--acceleration-unit", "g", "--no-register") == 0
    ours = hdf5io.read_measured(tmp_path / "g.h5")
    theirs = hdf5io.read_measured(record)
    assert ours["attrs"]["import_acceleration_unit"] == "g"
    np.testing.assert_allclose(ours["signal/wheel_acceleration"],
                               theirs["signal/wheel_acceleration"], rtol=1e-14, atol=1e-15)


# ------------------------------------------------------------------------------- resampling
def _amplitude(y: np.ndarray, f_hz: float, fs: float, keep: slice) -> float:
    """Amplitude of the f_hz component of y by least squares over the samples ``keep``."""
    t = np.arange(y.size)[keep] / fs
    basis = np.column_stack([np.sin(2 * np.pi * f_hz * t), np.cos(2 * np.pi * f_hz * t)])
    (a, b), *_ = np.linalg.lstsq(basis, y[keep], rcond=None)
    return math.hypot(a, b)


@pytest.mark.parametrize("logger_hz", [20_000.0, 25_600.0, 12_800.0])
def test_resampling_keeps_the_passband_and_suppresses_above_nyquist(logger_hz):
    fs = 10_000.0
    t = np.arange(int(0.5 * logger_hz)) / logger_hz
    keep = slice(500, -500)  # away from the record's ends
    # A sine in the passband keeps its amplitude within 0.1 % ...
    passband = resample(np.sin(2 * np.pi * 1234.0 * t), logger_hz, fs)
    assert passband.size == math.ceil(t.size * fs / logger_hz)
    assert _amplitude(passband, 1234.0, fs, keep) == pytest.approx(1.0, rel=1e-3)
    # ... and stays in phase (zero-phase: output sample k is at k / fs).
    tk = np.arange(passband.size) / fs
    assert np.max(np.abs(passband - np.sin(2 * np.pi * 1234.0 * tk))[keep]) < 2e-3
    # A sine above the new Nyquist frequency (5 kHz) is suppressed by more than 40 dB.
    above = min(5_600.0, 0.45 * logger_hz)
    aliased = resample(np.sin(2 * np.pi * above * t), logger_hz, fs)
    gain = np.sqrt(2 * np.mean(aliased[keep] ** 2))
    assert 20 * math.log10(gain) < -40.0


def test_equal_rates_keep_the_samples_bit_for_bit():
    x = np.random.default_rng(0).standard_normal((1000, 2))
    assert resample(x, 10_000.0, 10_000.0) is x


def test_resample_ratio_and_filter():
    assert resample_ratio(25_600.0, 10_000.0) == (25, 64)
    assert resample_ratio(20_000.0, 10_000.0) == (1, 2)
    with pytest.raises(ValueError, match="logger_rate"):
        resample_ratio(10_000.0 * math.sqrt(2.0), 10_000.0)
    taps = anti_alias_filter(1, 2, 10_000.0)
    assert taps.size % 2 == 1 and np.allclose(taps, taps[::-1])
    with pytest.raises(ValueError, match="below"):
        resample(np.zeros(10), 5_000.0, 10_000.0)


def test_a_faster_logger_is_resampled_to_the_model_rate(record, campaign, tmp_path):
    """A 20 kHz acceleration file (the record interpolated band-limited to twice its rate)
    imports to the record's 10 kHz samples within the interpolation's error."""
    from scipy.signal import resample_poly

    measured = hdf5io.read_measured(record)
    acc = measured["signal/wheel_acceleration"]
    fast = resample_poly(acc, 2, 1, padtype="line")
    frame = pd.DataFrame({"time_s": np.arange(fast.size) / 20_000.0, "axle_1 [m/s2]": fast})
    frame.to_csv(tmp_path / "fast.csv", index=False, float_format="%.17g")
    out = tmp_path / "fast.h5"
    assert _import(_files(campaign, acceleration=tmp_path / "fast.csv"), out,
                   "--no-register") == 0
    ours = hdf5io.read_measured(out)
    assert ours["sampling_rate_hz"] == 10_000.0
    assert ours["attrs"]["import_logger_rate_hz"] == pytest.approx(20_000.0)
    got = ours["signal/wheel_acceleration"]
    assert got.size == acc.size
    np.testing.assert_allclose(ours["signal/time_s"], np.arange(acc.size) / 1e4, atol=1e-12)
    inner = slice(200, -200)
    # The record has content up to its Nyquist frequency; the anti-alias filter keeps
    # below 0.4 x the rate: compare the band both keep.
    from scipy.signal import butter, sosfiltfilt
    sos = butter(8, 3_000.0, fs=10_000.0, output="sos")
    diff = sosfiltfilt(sos, got - acc)[inner]
    assert np.sqrt(np.mean(diff ** 2)) < 1e-3 * np.sqrt(np.mean(acc ** 2))


# ----------------------------------------------------------------------------- registration
@pytest.fixture(scope="module")
def running(workdir):
    """A healthy pass whose record begins 10 m before the model's: the train running."""
    out = workdir / "running.h5"
    assert main(["simulate", "--config", CI_CONFIG, "--seed", "2", "--lead-in-m", "10",
                 "-o", str(out)]) == 0
    return out


@pytest.mark.parametrize("pass_, car_offset, within", [("simulated", "-0.5", 0.005),
                                                       ("running", "-0.3", 0.002)])
def test_registration_recovers_a_known_profile_offset(request, tmp_path, pass_, car_offset,
                                                      within):
    """The recording car reports the profile 0.5 m (0.3 m) behind (every feature at x as
    x - 0.5): the registration finds +0.5 m within its stated confidence and shifts the
    profile; also for a record of a train already running, which the registration's model
    train meets running too."""
    simulated = request.getfixturevalue(pass_)
    offset = tmp_path / "offset.h5"
    assert main(["measure", str(simulated), "--noise-level", "0.01", "--profile-offset-m",
                 car_offset, "-o", str(offset)]) == 0
    files = tmp_path / "files"
    assert main(["export", str(offset), "--config", CI_CONFIG, "--chainage-origin-m", "0",
                 "--profile-spacing-m", "0", "--quiet", "-o", str(files)]) == 0
    out = tmp_path / "registered.h5"
    assert _import(_files(files), out) == 0
    attrs = hdf5io.read_measured(out)["attrs"]
    confidence = attrs["registration_confidence_m"]
    # mm: what the estimators need (the running record's model train started static, the
    # start transient alone costs 8 mm)
    assert 0 < confidence < within
    assert abs(attrs["registration_offset_m"] + float(car_offset)) <= confidence
    assert attrs["registration_correlation"] > 0.9
    assert attrs["registration_shift_m"] == attrs["registration_offset_m"]
    with h5py.File(out) as fh:
        x = fh["irregularity/x_m"][()]
    original = pd.read_csv(files / "profile.csv")["chainage_m"].to_numpy()
    np.testing.assert_allclose(x, original + attrs["registration_offset_m"], atol=1e-12)


def _band_limited(n: int, seed: int) -> np.ndarray:
    from scipy.signal import butter, sosfiltfilt

    sos = butter(4, [1 / 8, 1.0], btype="band", fs=1 / 0.01, output="sos")
    return sosfiltfilt(sos, np.random.default_rng(seed).standard_normal(n))


def test_correlation_offset_of_a_shifted_signal_and_of_an_unrelated_one():
    """A record that runs 0.3 m ahead of the signal simulated from the profile: offset
    -0.3 m, applied; an unrelated record: its peak below chance, no shift."""
    from cmdea.campaign import correlation_offset

    x = np.arange(0, 80, 0.01)
    s = _band_limited(x.size + 100, 1)
    simulated = s[:x.size]
    measured = s[30: 30 + x.size]  # measured(x) = simulated(x + 0.3)
    reg = correlation_offset(x, measured, x, simulated)
    assert reg.offset_m == pytest.approx(-0.3, abs=1e-3) and reg.shift_m == reg.offset_m
    assert reg.correlation > 0.999 and reg.confidence_m < 0.01
    unrelated = correlation_offset(x, _band_limited(x.size, 2), x, simulated)
    assert unrelated.correlation < unrelated.chance_correlation
    assert unrelated.shift_m == 0.0


def test_no_register_writes_nan_and_keeps_the_profile(campaign, tmp_path):
    out = tmp_path / "plain.h5"
    assert _import(_files(campaign), out, "--no-register") == 0
    attrs = hdf5io.read_measured(out)["attrs"]
    for key in ("registration_offset_m", "registration_correlation",
                "registration_confidence_m"):
        assert math.isnan(attrs[key])
    assert attrs["registration_shift_m"] == 0.0


# ------------------------------------------------------------------------------- the record
def test_the_imported_record_has_the_documented_layout(record, campaign, workdir, tmp_path,
                                                       capsys):
    out = tmp_path / "imported.h5"
    assert main(["import", "--config", CI_CONFIG, "-o", str(out),
                 *sum(([f"--{k}", str(v)] for k, v in _files(campaign).items()), [])]) == 0
    err = capsys.readouterr().err
    assert "registration offset" in err and "import:" in err  # progress on stderr
    ours, theirs = hdf5io.read_measured(out), hdf5io.read_measured(record)
    attrs = ours["attrs"]
    assert attrs["chainage_origin_m"] == ORIGIN and attrs["line_slabs"] == 8
    assert attrs["import_axle"] == "axle_1" and attrs["import_acceleration_unit"] == "m/s2"
    assert attrs["import_logger_rate_hz"] == pytest.approx(10_000.0)
    assert len(__import__("json").loads(attrs["import_sources"])) == 4
    assert attrs["speed_kmh"] == theirs["attrs"]["speed_kmh"]
    # Equal rates: the samples bit for bit; positions and profile back in model coordinates.
    assert np.array_equal(ours["signal/wheel_acceleration"],
                          theirs["signal/wheel_acceleration"])
    np.testing.assert_allclose(ours["signal/position_m"], theirs["signal/position_m"],
                               atol=1e-9)
    np.testing.assert_allclose(ours["irregularity/x_m"], theirs["irregularity/x_m"],
                               atol=1e-9)
    line = hdf5io.read_line(out)
    np.testing.assert_allclose(line["slab_start_chainage_m"], ORIGIN + 6.5 * np.arange(8))
    assert line["slab_id"] == [str(i) for i in range(1, 9)]
    assert line["axles"] == ["axle_1"] and line["axle_acceleration"].shape == (2866, 1)
    with h5py.File(out) as fh:
        missing = []
        fh.visititems(lambda name, obj: missing.append(name) if isinstance(
            obj, h5py.Dataset) and "units" not in obj.attrs else None)
    assert missing == []


def test_several_axles_and_the_axle_estimated(campaign, tmp_path):
    t = _table(campaign / "acceleration.csv")
    t["axle_2 [m/s2]"] = (t["axle_1 [m/s2]"].astype(float) * 0.5).map(repr)
    _write(t, tmp_path / "two.csv")
    out = tmp_path / "two.h5"
    assert _import(_files(campaign, acceleration=tmp_path / "two.csv"), out, "--axle",
                   "axle_2", "--no-register") == 0
    ours = hdf5io.read_measured(out)
    line = hdf5io.read_line(out)
    assert line["axles"] == ["axle_1", "axle_2"] and ours["attrs"]["import_axle"] == "axle_2"
    np.testing.assert_array_equal(ours["signal/wheel_acceleration"],
                                  line["axle_acceleration"][:, 1])


def test_default_layout_is_the_models_regular_slabs(campaign, tmp_path):
    out = tmp_path / "regular.h5"
    assert _import(_files(campaign, layout=None), out, "--no-register",
                   "--first-slab-chainage-m", str(ORIGIN)) == 0
    line = hdf5io.read_line(out)
    np.testing.assert_allclose(line["slab_start_chainage_m"], ORIGIN + 6.5 * np.arange(8))


def test_export_writes_one_fix_per_sample_at_rate_zero(record, tmp_path):
    out = tmp_path / "every"
    assert main(["export", str(record), "--config", CI_CONFIG, "--chainage-origin-m", "0",
                 "--position-rate-hz", "0", "--quiet", "-o", str(out)]) == 0
    fixes = pd.read_csv(out / "positions.csv")
    assert len(fixes) == len(pd.read_csv(out / "acceleration.csv"))
    profile = pd.read_csv(out / "profile.csv")["chainage_m"].to_numpy()
    np.testing.assert_allclose(np.diff(profile), 0.25)  # the default recording-car grid


def test_export_needs_the_records_track(record, tmp_path, capsys):
    assert main(["export", str(record), "--chainage-origin-m", "0", "-o",
                 str(tmp_path / "x")]) == 2  # config/model.yaml's 16 slabs: too many
    assert "--config" in capsys.readouterr().err
    assert main(["export", str(record), "--config", CI_CONFIG, "-o", str(tmp_path / "y")]) == 2
    assert "--chainage-origin-m" in capsys.readouterr().err


# ------------------------------------------------------------------------------ round trip
@pytest.mark.parametrize("chain, register", [
    (["--noise-level", "0.01", "--seed", "0"], []),
    ([], []),
    # The odometer's 0.5 % scale error puts the record's features up to 0.12 m from the
    # profile's: the registration sees it (+0.05 m over its window) and shifts the profile,
    # which the record itself does not; the round trip is the import without it.
    (["--speed-error", "0.005", "--noise-level", "0.02"], ["--no-register"]),
], ids=["1% noise", "clean", "odometer error"])
def test_measure_export_import_estimates_the_records_degrees(simulated, tmp_path, chain,
                                                             register):
    """cmdea measure -> export -> import -> estimate (refined from its default start, no GA)
    gives the degrees of the record itself within 1e-6 (the clean record: a round speed,
    whose model pass is a whole number of samples)."""
    record = tmp_path / "measured.h5"
    assert main(["measure", str(simulated), *chain, "-o", str(record)]) == 0
    files = tmp_path / "files"
    assert main(["export", str(record), "--config", CI_CONFIG, "--chainage-origin-m",
                 str(ORIGIN), "--profile-spacing-m", "0", "--quiet", "-o", str(files)]) == 0
    imported = tmp_path / "imported.h5"
    assert _import(_files(files), imported, *register) == 0
    degrees = []
    for source in (record, imported):
        out = tmp_path / f"{Path(source).stem}-estimate.h5"
        assert main(["estimate", str(source), "--config", CI_CONFIG, "--method", "refined",
                     "--quiet", "-o", str(out)]) == 0
        degrees.append(hdf5io.read_estimate(out)["damage"])
    assert degrees[0].max() > 0.3  # the record's damage is found at all
    print(f"round trip: max |d_imported - d_record| = "
          f"{np.max(np.abs(degrees[1] - degrees[0])):.3g}")
    np.testing.assert_allclose(degrees[1], degrees[0], rtol=0, atol=1e-6)


def test_parquet_without_an_engine_is_one_line(campaign, tmp_path, monkeypatch, capsys):
    def no_engine(*args, **kwargs):
        raise ImportError("Unable to find a usable engine")

    monkeypatch.setattr(pd, "read_parquet", no_engine)
    (tmp_path / "acceleration.parquet").write_bytes(b"PAR1")
    out = tmp_path / "record.h5"
    assert _import(_files(campaign, acceleration=tmp_path / "acceleration.parquet"), out) == 2
    err = capsys.readouterr().err.strip()
    assert "acceleration.parquet" in err and "pyarrow" in err and "\n" not in err
    assert not out.exists()
