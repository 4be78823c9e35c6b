"""Regression check of a metrics table against a committed reference.

    python tests/regression/check_metrics.py REFERENCE.csv NEW.csv [--paper]
    python tests/regression/check_metrics.py NEW.csv --paper

Both files are ``results/summary/metrics.csv`` tables (columns scenario, method, E, E_paper,
max_abs_error, precision, recall, wall_time_s; one row per scenario and method, medians over
the GA seeds). For every row of the reference, the new table must hold the same scenario and
method, and

* E (paper Eq. 13)       new <= (1 + E_REL_TOL) * reference + E_ABS_TOL
* max_abs_error          new <= reference + MAX_ABS_TOL
* precision, recall      new >= reference - SCORE_TOL (no drop)

The tolerances allow for last-digit differences of the floating-point arithmetic between
machines, which can steer a genetic algorithm onto another path; an estimator that gets worse
fails. Improvements pass and are reported (update the reference when they are intended).
Wall time depends on the machine: it is printed, and checked only with --time-factor.

With --paper, every row of NEW whose method is the paper's CMDEA ("improved") or ours
("refined") and that has an E_paper must also meet E <= E_paper (the full reproduction).

Exit status: 0 all pass, 1 a metric got worse, 2 unreadable input.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

E_REL_TOL = 0.25
E_ABS_TOL = 2.0e-4
MAX_ABS_TOL = 0.02
SCORE_TOL = 1.0e-9
PAPER_METHODS = ("improved", "refined")
COLUMNS = ("scenario", "method", "E", "E_paper", "max_abs_error", "precision", "recall",
           "wall_time_s")

Row = dict[str, float | str | None]


def read_table(path: str | Path) -> dict[tuple[str, str], Row]:
    """{(scenario, method): row} with numbers as floats and empty cells as None."""
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise ValueError(f"{path}: column(s) {', '.join(missing)} missing")
        table: dict[tuple[str, str], Row] = {}
        for line, raw in enumerate(reader, start=2):
            row: Row = {"scenario": raw["scenario"], "method": raw["method"]}
            for col in COLUMNS[2:]:
                text = (raw[col] or "").strip()
                try:
                    row[col] = float(text) if text else None
                except ValueError:
                    raise ValueError(f"{path}:{line}: {col} = {text!r} is not a number") from None
            table[(raw["scenario"], raw["method"])] = row
    return table


def _known(*values: float | str | None) -> bool:
    return all(isinstance(v, float) and math.isfinite(v) for v in values)


def compare(reference: dict[tuple[str, str], Row], new: dict[tuple[str, str], Row],
            paper: bool = False, time_factor: float | None = None) -> tuple[list[str], list[str]]:
    """(failures, notes): one line per metric that got worse, and per improvement."""
    failures: list[str] = []
    notes: list[str] = []
    for key, ref in reference.items():
        name = f"{key[0]}/{key[1]}"
        if key not in new:
            failures.append(f"{name}: missing from the new table")
            continue
        row = new[key]
        e_ref, e_new = ref["E"], row["E"]
        if _known(e_ref):
            bound = (1 + E_REL_TOL) * e_ref + E_ABS_TOL
            if not _known(e_new) or e_new > bound:
                failures.append(f"{name}: E = {e_new} > {bound:.4e} "
                                f"(reference {e_ref:.4e} x {1 + E_REL_TOL:g} + {E_ABS_TOL:g})")
            elif e_new < e_ref:
                notes.append(f"{name}: E improved {e_ref:.4e} -> {e_new:.4e}")
        m_ref, m_new = ref["max_abs_error"], row["max_abs_error"]
        if _known(m_ref):
            if not _known(m_new) or m_new > m_ref + MAX_ABS_TOL:
                failures.append(f"{name}: max_abs_error = {m_new} > reference {m_ref:.4g} "
                                f"+ {MAX_ABS_TOL:g}")
        for col in ("precision", "recall"):
            s_ref, s_new = ref[col], row[col]
            if _known(s_ref) and (not _known(s_new) or s_new < s_ref - SCORE_TOL):
                failures.append(f"{name}: {col} dropped {s_ref:.4g} -> {s_new}")
        t_ref, t_new = ref["wall_time_s"], row["wall_time_s"]
        if _known(t_ref, t_new):
            if time_factor is not None and t_new > time_factor * t_ref:
                failures.append(f"{name}: wall_time_s = {t_new:.3g} > {time_factor:g} x "
                                f"reference {t_ref:.3g}")
            else:
                notes.append(f"{name}: wall time {t_new:.3g} s (reference {t_ref:.3g} s)")
    if reference:
        for key in sorted(new.keys() - reference.keys()):
            notes.append(f"{key[0]}/{key[1]}: not in the reference (not checked)")
    if paper:
        for (scenario, method), row in new.items():
            if method in PAPER_METHODS and _known(row["E_paper"]):
                if not _known(row["E"]) or row["E"] > row["E_paper"]:
                    failures.append(f"{scenario}/{method}: E = {row['E']} > paper's "
                                    f"{row['E_paper']:.4e}")
                else:
                    notes.append(f"{scenario}/{method}: E = {row['E']:.4e} <= paper's "
                                 f"{row['E_paper']:.4e}")
    return failures, notes


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tables", nargs="+", metavar="CSV",
                        help="REFERENCE.csv NEW.csv, or only NEW.csv with --paper")
    parser.add_argument("--paper", action="store_true",
                        help="also require E <= E_paper for the improved and refined rows")
    parser.add_argument("--time-factor", type=float,
                        help="also fail when a wall time exceeds this multiple of the reference")
    args = parser.parse_args(argv)
    if len(args.tables) > 2 or (len(args.tables) == 1 and not args.paper):
        parser.error("give REFERENCE.csv NEW.csv, or NEW.csv --paper")
    try:
        new = read_table(args.tables[-1])
        reference = read_table(args.tables[0]) if len(args.tables) == 2 else {}
    except (OSError, ValueError) as exc:
        print(f"check_metrics: error: {exc}", file=sys.stderr)
        return 2
    failures, notes = compare(reference, new, args.paper, args.time_factor)
    for line in notes:
        print(f"  ok    {line}")
    for line in failures:
        print(f"  WORSE {line}")
    print(f"check_metrics: {len(reference)} reference rows, {len(new)} new rows, "
          f"{len(failures)} failure(s) "
          f"(tolerances: E x {1 + E_REL_TOL:g} + {E_ABS_TOL:g}, max_abs_error + {MAX_ABS_TOL:g}, "
          "precision and recall must not drop)")
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
