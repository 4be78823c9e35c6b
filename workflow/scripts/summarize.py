"""The metrics table: one row per scenario and method, medians over the GA seeds.

    python summarize.py results/metrics/*/*.json --csv metrics.csv --md metrics.md

The CSV has exactly the columns of ``COLUMNS``; an empty cell is a value that is not known
(no paper value, or no truth to compare with).
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
from typing import Any

import wfio

COLUMNS = ("scenario", "method", "E", "E_paper", "max_abs_error", "precision", "recall",
           "wall_time_s")


def rows(metrics: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    for m in metrics:
        med = m["median"]
        out.append({"scenario": m["scenario"], "method": m["method"], "E": med["E"],
                    "E_paper": m["E_paper"], "max_abs_error": med["max_abs_error"],
                    "precision": med["precision"], "recall": med["recall"],
                    "wall_time_s": med["wall_time_s"], "n_seeds": m["n_seeds"],
                    "n_estimated": m["n_estimated"], "threshold": m["threshold"]})
    return out


def _cell(value: Any, fmt: str) -> str:
    if value is None:
        return ""
    if isinstance(value, str):
        return value
    return format(value, fmt)


CSV_FORMATS = {"E": ".6e", "E_paper": ".6e", "max_abs_error": ".6g", "precision": ".6g",
               "recall": ".6g", "wall_time_s": ".4g"}
MD_FORMATS = {"E": ".3e", "E_paper": ".3e", "max_abs_error": ".3f", "precision": ".2f",
              "recall": ".2f", "wall_time_s": ".1f"}


def to_csv(table: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(COLUMNS)
    for row in table:
        writer.writerow([_cell(row[c], CSV_FORMATS.get(c, "")) for c in COLUMNS])
    return buf.getvalue()


def to_markdown(table: list[dict[str, Any]]) -> str:
    units = sorted({row["n_estimated"] for row in table})
    thresholds = sorted({row["threshold"] for row in table})
    lines = [
        "| " + " | ".join(COLUMNS) + " |",
        "| " + " | ".join("---" if c in ("scenario", "method") else "---:" for c in COLUMNS)
        + " |",
    ]
    for row in table:
        lines.append("| " + " | ".join(_cell(row[c], MD_FORMATS.get(c, "")) or "–"
                                       for c in COLUMNS) + " |")
    lines += [
        "",
        f"Medians over {wfio.seeds_text(row['n_seeds'] for row in table)}; "
        f"{', '.join(map(str, units))} estimated units. E is the paper's Eq. 13 as printed, "
        "sqrt(sum (d_i - d~_i)^2) / N; E_paper is the value the paper reports for the "
        "scenario (the refined estimator is compared with the paper's CMDEA). max_abs_error is "
        "the largest |d_i - d~_i| of any unit; precision and recall are those of flagging "
        f"damaged units (d > {', '.join(f'{t:g}' for t in thresholds)}); "
        "wall_time_s is one estimation on one core (for the refined estimator including the "
        "phased GA it starts from).",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("metrics", nargs="+", help="JSON files of metrics.py")
    parser.add_argument("--csv", required=True)
    parser.add_argument("--md", required=True)
    args = parser.parse_args(argv)
    try:
        table = rows([wfio.load_metrics(p) for p in args.metrics])
    except (OSError, ValueError, KeyError) as exc:
        print(f"summarize: error: {exc}", file=sys.stderr)
        return 2
    wfio.write_text(args.csv, to_csv(table))
    wfio.write_text(args.md, to_markdown(table))
    print(to_markdown(table))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
