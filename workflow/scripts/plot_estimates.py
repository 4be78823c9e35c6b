"""Estimated against actual disengagement degree per unit (paper Fig. 7b, 8, 9, 10).

One panel per metrics file (scenario and method), each showing the median-E run of its GA
seeds: actual degrees as black circles, estimated ones as red stars, as in the paper. The
panel title gives the median E over the seeds beside the paper's E.

    python plot_estimates.py results/metrics/speed250/improved.json \
        results/metrics/speed360/improved.json -o fig8.png fig8.pdf
"""

from __future__ import annotations

import argparse
import math
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import wfio  # noqa: E402

PANEL_LETTERS = "abcdefghijklmnopqrstuvwxyz"


def figure_title(output: str, metrics: list[dict]) -> str:
    """'Fig. 8, refined CMDEA (ours)' from the output name, or the scenario for others."""
    methods = sorted({m["method"] for m in metrics})
    method = ", ".join(wfio.METHOD_LABELS.get(m, m) for m in methods)
    match = re.fullmatch(r"fig(\d+[a-z]?)(_\w+)?", Path(output).stem)
    where = f"median-E run of {wfio.seeds_text(m['n_seeds'] for m in metrics)}"
    if match:
        return f"Fig. {match.group(1)}: {method} ({where})"
    if len(metrics) == 1:
        return f"{metrics[0]['scenario']}: {method} ({where})"
    return f"{method} ({where})"


def plot_estimates(metrics_paths: list[str], title: str | None = None) -> plt.Figure:
    metrics = [wfio.load_metrics(p) for p in metrics_paths]
    n = len(metrics)
    ncols = 1 if n == 1 else 2
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(7.5 if n == 1 else 12, 4.2 * nrows),
                             squeeze=False, sharey=True)
    for k, (ax, m) in enumerate(zip(axes.flat, metrics, strict=False)):
        run = wfio.median_run(m)
        est = wfio.read_estimate(run["file"])
        estimate = est["damage"]
        units = np.arange(1, estimate.size + 1)
        if est["true_damage"] is not None:
            ax.plot(units, est["true_damage"], "o", mfc="none", mec="k", ms=6,
                    label="actual")
        ax.plot(units, estimate, "*", color="tab:red", ms=6,
                label=f"estimated (GA seed {run['seed']})")
        prefix = f"({PANEL_LETTERS[k]}) " if n > 1 else ""
        max_err = m["median"]["max_abs_error"]
        max_text = "n/a" if max_err is None else f"{max_err:.3f}"
        ax.set_title(f"{prefix}{wfio.scenario_label(m)}\n{wfio.error_label(m)}, "
                     f"max |error| = {max_text}", fontsize=9)
        ax.set_xlabel("estimated CA mortar unit (-)")
        ax.set_xlim(0, estimate.size + 1)
        ax.set_ylim(-0.05, 1.1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    for ax in axes[:, 0]:
        ax.set_ylabel("disengagement degree d (-)")
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def _inputs(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("metrics", nargs="+", help="JSON files of metrics.py, one per panel")
    parser.add_argument("--title", help="figure title (default: from the output name)")


def _figure(args: argparse.Namespace) -> plt.Figure:
    title = args.title or figure_title(args.output[0],
                                       [wfio.load_metrics(p) for p in args.metrics])
    return plot_estimates(args.metrics, title)


def main(argv: list[str] | None = None) -> int:
    return wfio.figure_main("plot_estimates", __doc__, _inputs, _figure, argv)


if __name__ == "__main__":
    raise SystemExit(main())
