"""The line's summary: one row per inspection from its stitched table (cmdea line stitch).

    python line_summary.py --map 2027-03=maps/2027-03.csv --truth 2027-03=truth.csv \
        --map 2027-09=maps/2027-09.csv --threshold 0.05 --method robust \
        --csv summary.csv --md summary.md

Per inspection: the chainage it covers, its estimated units, the flagged ones and the largest
degree; against the truth where there is one (truth.csv: chainage_from_m, chainage_to_m,
degree; matched to the table's units by chainage to the millimetre): E (the paper's Eq. 13,
sqrt(sum (d - d~)^2) / N over the estimated units), the RMS error, the false alarms (healthy
units flagged) with the km of healthy track they were counted over, the misses (units of
d >= 0.2 not flagged), the coverage of the 95 % intervals (share of units whose interval holds
the true degree; empty where the table has no intervals), and the truth's units the table
lacks. A bad input: one line naming the file and the column, exit status 2.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np
import pandas as pd
import wfio

from cmdea.metrics import error_E, false_alarms, interval_coverage, rms_error

MAP_COLUMNS = ("chainage_from_m", "chainage_to_m", "slab", "unit", "degree", "interval_low",
               "interval_high", "flagged")
TRUTH_COLUMNS = ("chainage_from_m", "chainage_to_m", "degree")
# a defect an inspection must not miss
MISS_DEGREE = 0.2


class InputError(ValueError):
    pass


def _read(path: str, columns: tuple[str, ...]) -> pd.DataFrame:
    try:
        frame = pd.read_csv(path)
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read ({exc.__class__.__name__}: {exc})") from None
    for column in columns:
        if column not in frame.columns:
            raise InputError(f"{path}: column {column} missing")
    return frame


def _pairs(entries: list[str], option: str) -> dict[str, str]:
    out = {}
    for entry in entries:
        name, sep, path = entry.partition("=")
        if not sep or not name or not path:
            raise InputError(f"{option} {entry}: NAME=FILE expected")
        out[name] = path
    return out


def _flags(column: pd.Series, path: str) -> np.ndarray:
    text = column.astype(str).str.strip().str.lower()
    known = {"true": True, "1": True, "1.0": True, "false": False, "0": False, "0.0": False}
    bad = ~text.isin(list(known))
    if bad.any():
        raise InputError(f"{path}: flagged, row {int(np.flatnonzero(bad)[0]) + 2}: "
                         f"{column.iloc[int(np.flatnonzero(bad)[0])]!r} is not true/false")
    return text.map(known).to_numpy(bool)


def inspection_row(name: str, map_path: str, truth_path: str | None, threshold: float,
                   method: str) -> dict:
    table = _read(map_path, MAP_COLUMNS)
    if table.empty:
        raise InputError(f"{map_path}: no unit")
    flagged = _flags(table["flagged"], map_path)
    unit_length = float(np.median(table["chainage_to_m"] - table["chainage_from_m"]))
    row = {"inspection": name, "method": method,
           "chainage_from_m": float(table["chainage_from_m"].min()),
           "chainage_to_m": float(table["chainage_to_m"].max()),
           "units": len(table), "flagged": int(flagged.sum()),
           "max_degree": float(table["degree"].max()), "threshold": threshold}
    empty = {"E": math.nan, "rms_error": math.nan, "false_alarms": math.nan,
             "healthy_km": math.nan, "damaged_units": math.nan, "misses_d02": math.nan,
             "coverage": math.nan, "truth_units_missing": math.nan}
    if truth_path is None:
        return {**row, **empty}
    truth = _read(truth_path, TRUTH_COLUMNS)
    key = (table["chainage_from_m"] * 1000).round().astype("int64")
    truth_key = (truth["chainage_from_m"] * 1000).round().astype("int64")
    degrees = dict(zip(truth_key, truth["degree"].astype(float), strict=True))
    known = key.isin(list(degrees)).to_numpy()
    true = key[known].map(degrees).to_numpy(float)
    estimate = table["degree"].to_numpy(float)[known]
    found = flagged[known]
    alarms = false_alarms(true, np.where(found, 1.0, 0.0), threshold=0.5,
                          unit_length_m=unit_length)
    low, high = table["interval_low"].to_numpy(float)[known], \
        table["interval_high"].to_numpy(float)[known]
    coverage = (interval_coverage(true, low, high)
                if np.isfinite(low).all() and np.isfinite(high).all() else math.nan)
    return {**row, "E": error_E(true, estimate), "rms_error": rms_error(true, estimate),
            "false_alarms": alarms["count"], "healthy_km": alarms["km"],
            "damaged_units": int((true > 0).sum()),
            "misses_d02": int(((true >= MISS_DEGREE) & ~found).sum()),
            "coverage": coverage,
            "truth_units_missing": int((~truth_key.isin(list(key))).sum())}


def markdown(frame: pd.DataFrame) -> str:
    def cell(value) -> str:
        if isinstance(value, float):
            if math.isnan(value):
                return ""
            return f"{value:.1f}" if abs(value) >= 1000 else f"{value:.3g}"
        return str(value)
    lines = ["| " + " | ".join(frame.columns) + " |",
             "|" + "|".join("---" for _ in frame.columns) + "|"]
    for _, r in frame.iterrows():
        lines.append("| " + " | ".join(cell(v) for v in r) + " |")
    return (f"Line summary: flagged = the estimator's flag (robust: d - 2.326 se > 0 and d > "
            f"the threshold); misses_d02 = units of true d >= {MISS_DEGREE:g} not flagged; "
            f"coverage = share of units whose 95 % interval holds the true degree.\n\n"
            + "\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", action="append", required=True, metavar="NAME=CSV")
    parser.add_argument("--truth", action="append", default=[], metavar="NAME=CSV")
    parser.add_argument("--threshold", type=float, required=True)
    parser.add_argument("--method", required=True)
    parser.add_argument("--csv", required=True)
    parser.add_argument("--md", required=True)
    args = parser.parse_args(argv)
    try:
        maps, truths = _pairs(args.map, "--map"), _pairs(args.truth, "--truth")
        for name in truths:
            if name not in maps:
                raise InputError(f"--truth {name}: no --map of that inspection")
        frame = pd.DataFrame([inspection_row(name, path, truths.get(name), args.threshold,
                                             args.method) for name, path in maps.items()])
    except InputError as exc:
        print(f"line_summary: error: {exc}", file=sys.stderr)
        return 2
    with wfio.atomic_path(args.csv) as tmp:
        frame.to_csv(tmp, index=False)
    wfio.write_text(args.md, markdown(frame))
    print(markdown(frame))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
