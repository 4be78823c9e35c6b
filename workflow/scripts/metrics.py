"""Error metrics of one scenario and method over its GA seeds, as JSON.

For every estimate file: E (paper Eq. 13, as printed), RMS and largest absolute error,
detection precision and recall of damaged units (d > threshold), wall time and number of
forward evaluations; then the median of each over the seeds, and which run has the median E
(the one the figures show). A refined run that started from an improved estimate is charged
with that estimate's wall time and forward evaluations too.

    python metrics.py --scenario baseline --method improved --paper-E 8.102e-4 \
        -o results/metrics/baseline/improved.json results/estimate/baseline/improved_seed*.h5
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import wfio

from cmdea.metrics import DETECTION_THRESHOLD, summarize

FIELDS = ("E", "rms_error", "max_abs_error", "precision", "recall", "wall_time_s",
          "n_forward_evaluations")


def run_metrics(path: str | Path, threshold: float,
                start: str | Path | None = None) -> dict[str, Any]:
    """The metrics of one estimate file (None where the truth is unknown). ``start`` is the
    estimate the run refined (``cmdea estimate --start``): its wall time and forward
    evaluations are part of the run's cost."""
    est = wfio.read_estimate(path)
    attrs = est["attrs"]
    row: dict[str, Any] = {"file": str(path), "seed": attrs.get("seed")}
    if est["true_damage"] is not None:
        row.update({k: wfio.finite_or_none(v)
                    for k, v in summarize(est["true_damage"], est["damage"], threshold).items()})
    else:
        row.update({k: None for k in ("E", "rms_error", "max_abs_error", "precision", "recall")})
    row["wall_time_s"] = wfio.finite_or_none(attrs.get("wall_time_s"))
    row["n_forward_evaluations"] = wfio.finite_or_none(attrs.get("n_forward_evaluations"))
    row["n_estimated"] = int(np.size(est["damage"]))
    if start is not None:
        first = wfio.read_estimate(start)["attrs"]
        row["start_file"] = str(start)
        for key in ("wall_time_s", "n_forward_evaluations"):
            extra = wfio.finite_or_none(first.get(key))
            if row[key] is not None and extra is not None:
                row[key] += extra
    return row


def pair_starts(files: list[str], starts: list[str] | None) -> list[str | None]:
    """For every estimate, the start estimate with the same GA seed (or None)."""
    if not starts:
        return [None] * len(files)
    by_seed = {wfio.read_estimate(p)["attrs"].get("seed"): p for p in starts}
    out = []
    for path in files:
        seed = wfio.read_estimate(path)["attrs"].get("seed")
        if seed not in by_seed:
            raise ValueError(f"{path}: no start estimate with GA seed {seed} among --starts")
        out.append(by_seed[seed])
    return out


def medians(runs: pd.DataFrame) -> dict[str, float | None]:
    """The median of every field of FIELDS over the runs with a value (None if none has)."""
    out: dict[str, float | None] = {}
    for key in FIELDS:
        known = pd.to_numeric(runs[key], errors="coerce").dropna()
        out[key] = float(np.median(known.to_numpy())) if len(known) else None
    return out


def median_index(runs: list[dict[str, Any]]) -> int:
    """Index of the run whose E is the (lower) median; the first run if no E is known."""
    known = [(r["E"], i) for i, r in enumerate(runs) if r["E"] is not None]
    if not known:
        return 0
    known.sort()
    return known[(len(known) - 1) // 2][1]


def scenario_metrics(files: list[str], scenario: str, method: str, threshold: float,
                     paper_E: float | None, speed_kmh: float, spectrum: str,
                     noise_level: float, starts: list[str] | None = None) -> dict[str, Any]:
    runs = [run_metrics(f, threshold, s) for f, s in zip(files, pair_starts(files, starts),
                                                          strict=True)]
    frame = pd.DataFrame(runs, columns=["file", "seed", *FIELDS, "n_estimated"])
    return {
        "scenario": scenario,
        "method": method,
        "speed_kmh": speed_kmh,
        "spectrum": spectrum,
        "noise_level": noise_level,
        "threshold": threshold,
        "E_paper": wfio.finite_or_none(paper_E),
        "n_seeds": len(runs),
        "n_estimated": runs[0]["n_estimated"],
        "median": medians(frame),
        "median_run": median_index(runs),
        "runs": runs,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("estimates", nargs="+", help="EST.h5 files of cmdea estimate")
    parser.add_argument("--scenario", required=True)
    parser.add_argument("--method", required=True)
    parser.add_argument("--paper-E", type=float, default=float("nan"),
                        help="the paper's E for this scenario (nan: none)")
    parser.add_argument("--threshold", type=float, default=DETECTION_THRESHOLD,
                        help="a unit is damaged when d > this (default "
                        f"{DETECTION_THRESHOLD:g})")
    parser.add_argument("--speed", type=float, required=True, help="km/h")
    parser.add_argument("--spectrum", required=True)
    parser.add_argument("--noise-level", type=float, required=True)
    parser.add_argument("--starts", nargs="+",
                        help="the estimates the runs refined (cmdea estimate --start), any "
                        "order: their cost is added to the runs' wall time and evaluations")
    parser.add_argument("-o", "--output", required=True)
    args = parser.parse_args(argv)
    try:
        data = scenario_metrics(args.estimates, args.scenario, args.method, args.threshold,
                                args.paper_E, args.speed, args.spectrum, args.noise_level,
                                args.starts)
    except (OSError, ValueError, KeyError) as exc:
        print(f"metrics: error: {exc}", file=sys.stderr)
        return 2
    wfio.write_json(args.output, data)
    m = data["median"]
    print(f"{args.scenario} {args.method}: median over {data['n_seeds']} seeds "
          f"E = {m['E']}, max |error| = {m['max_abs_error']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
