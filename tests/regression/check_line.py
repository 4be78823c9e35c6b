"""Check a line's result (snakemake line): the stitched tables complete, the figures there,
and with --detections what an inspection of the example must show.

    python tests/regression/check_line.py results/ci/line [--detections]

Per inspection (the campaign's directories under ROOT/campaign/): the table ROOT/maps/NAME.csv
has every estimated unit of the line once, in the order and at the chainages of the answer
key (ROOT/campaign/NAME/truth.csv), the chainage continuous, line_unit each unit once; the map
ROOT/figures/NAME_map.png and the comparison of the first and the last inspection exist. With
--detections, fixed before the example was first run: every defect of d >= 0.5 flagged at each
inspection, at most 3 false alarms of its healthy units, and a unit that grew between the
first and the last inspection estimated higher at the last. Prints the summary table.

Exit status: 0 all pass, 1 a check failed, 2 unreadable input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

MAX_FALSE_ALARMS = 3
MUST_FLAG = 0.5


def _flags(column: pd.Series) -> np.ndarray:
    return column.astype(str).str.strip().str.lower().isin(["true", "1", "1.0"]).to_numpy()


def check(root: Path, detections: bool) -> list[str]:
    names = sorted(p.name for p in (root / "campaign").iterdir() if (p / "truth.csv").is_file())
    if len(names) < 2:
        return [f"{root}/campaign: {len(names)} inspection(s) with a truth.csv, 2 expected"]
    problems, tables, truths = [], {}, {}
    for name in names:
        table = pd.read_csv(root / "maps" / f"{name}.csv")
        truth = pd.read_csv(root / "campaign" / name / "truth.csv")
        tables[name], truths[name] = table, truth
        if len(table) != len(truth) or not np.allclose(
                table["chainage_from_m"], truth["chainage_from_m"], rtol=0, atol=1e-3):
            problems.append(f"{name}: {len(table)} units, not the {len(truth)} estimated units "
                            "of the answer key at their chainages")
            continue
        if not np.allclose(table["chainage_from_m"].to_numpy()[1:],
                           table["chainage_to_m"].to_numpy()[:-1], rtol=0, atol=1e-3):
            problems.append(f"{name}: the chainage is not continuous")
        first = int(table["line_unit"].min())
        if sorted(table["line_unit"]) != list(range(first, first + len(table))):
            problems.append(f"{name}: line_unit is not each unit once")
        figure = root / "figures" / f"{name}_map.png"
        if not figure.is_file() or figure.stat().st_size == 0:
            problems.append(f"{figure}: missing")
        flagged = _flags(table["flagged"])
        true = truth["degree"].to_numpy(float)
        alarms = int((flagged & (true == 0)).sum())
        print(f"{name}: {len(table)} units from {table['chainage_from_m'].iloc[0]:.1f} m, "
              f"{int(flagged.sum())} flagged, {alarms} false alarms of "
              f"{int((true == 0).sum())} healthy units")
        if detections:
            missed = truth.loc[(true >= MUST_FLAG) & ~flagged, "chainage_from_m"].tolist()
            if missed:
                problems.append(f"{name}: defects of d >= {MUST_FLAG} not flagged at chainage "
                                f"{missed}")
            if alarms > MAX_FALSE_ALARMS:
                problems.append(f"{name}: {alarms} false alarms, at most {MAX_FALSE_ALARMS}")
    compare = root / "figures" / f"compare_{names[0]}_{names[-1]}.png"
    if not compare.exists() or compare.stat().st_size == 0:
        problems.append(f"{compare}: missing")
    if detections and len(tables) == len(names):
        before, after = truths[names[0]]["degree"], truths[names[-1]]["degree"]
        grown = [int(k) for k in np.flatnonzero(after.to_numpy(float) > before.to_numpy(float))]
        first = tables[names[0]]["degree"].to_numpy(float)[grown]
        last = tables[names[-1]]["degree"].to_numpy(float)[grown]
        print(f"grown unit(s) {[k + 1 for k in grown]}: estimated {np.round(first, 3)} then "
              f"{np.round(last, 3)}")
        if not len(grown) or not (last > first).all():
            problems.append(f"the grown unit(s) {[k + 1 for k in grown]} not estimated higher at "
                            f"{names[-1]} ({first} then {last})")
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", type=Path, help="the line's results, e.g. results/ci/line")
    parser.add_argument("--detections", action="store_true",
                        help="also what the example must show (defects flagged, few false "
                             "alarms, the grown unit higher)")
    args = parser.parse_args(argv)
    try:
        print((args.root / "summary.md").read_text())
        problems = check(args.root, args.detections)
    except (OSError, KeyError, ValueError) as exc:
        print(f"check_line: {exc}", file=sys.stderr)
        return 2
    for problem in problems:
        print(f"FAIL: {problem}", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
