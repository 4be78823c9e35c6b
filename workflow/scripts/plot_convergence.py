"""Paper Fig. 7a: best objective (paper Eq. 11) per generation in the phases that estimate the
damaged units, for the median-E run of a scenario and method.

    python plot_convergence.py results/metrics/baseline/improved.json -o fig7a.png fig7a.pdf
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import wfio  # noqa: E402

from cmdea.metrics import DETECTION_THRESHOLD  # noqa: E402

MAX_LINES = 10


def damaged_phases(phase_units: np.ndarray, truth: np.ndarray | None,
                   threshold: float) -> list[int]:
    """Phases (rows) whose unit range [first, last] (1-based) holds a damaged unit; without
    truth, or on a healthy track, the first phases."""
    n = len(phase_units)
    if truth is None or not np.any(truth > threshold):
        return list(range(min(n, MAX_LINES)))
    damaged = np.flatnonzero(truth > threshold) + 1
    rows = [k for k, (a, b) in enumerate(phase_units)
            if np.any((damaged >= min(a, b)) & (damaged <= max(a, b)))]
    return rows[:MAX_LINES]


def plot_convergence(metrics_path: str, threshold: float = DETECTION_THRESHOLD) -> plt.Figure:
    metrics = wfio.load_metrics(metrics_path)
    run = wfio.median_run(metrics)
    est = wfio.read_estimate(run["file"])
    history, phase_units = est["best_objective"], est["phase_units"]
    if history is None or phase_units is None:
        raise ValueError(f"{run['file']}: /estimate/history is missing")
    history = np.atleast_2d(history)
    phase_units = np.atleast_2d(phase_units)
    truth = est["true_damage"]

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    passes, seen = [], {}  # how many rows before this one covered the same units
    for a, b in phase_units:
        key = (int(a), int(b))
        seen[key] = seen.get(key, -1) + 1
        passes.append(seen[key])
    for k in damaged_phases(phase_units, truth, threshold):
        curve = history[k]
        generations = np.flatnonzero(np.isfinite(curve))
        if generations.size == 0:
            continue
        a, b = int(phase_units[k][0]), int(phase_units[k][1])
        label = f"phase {k + 1}: units {a}–{b}" if b != a else f"phase {k + 1}: unit {a}"
        if passes[k]:  # a later pass over the same units (the refinement sweeps)
            label += f", pass {passes[k] + 1}"
        if truth is not None and b - a < 6:
            d = [f"d{u} = {truth[u - 1]:g}" for u in range(a, b + 1) if truth[u - 1] > threshold]
            label += f" ({', '.join(d)})" if d else ""
        values = np.maximum(curve[generations], np.finfo(float).tiny)
        marker = "o" if generations.size == 1 else None
        ax.semilogy(generations, values, lw=1.2, marker=marker, label=label)
    ax.set_xlabel("generation (refinement passes: iteration) (-)" if any(passes)
                  else "generation (-)")
    units = est["objective_units"].replace("^2", "²").replace("^4", "⁴")
    ax.set_ylabel(f"best objective O = Σ(Ã − A')² ({units})")
    method = wfio.METHOD_LABELS.get(metrics["method"], metrics["method"])
    ax.set_title(f"Fig. 7a: {method}, {metrics['scenario']}: {wfio.error_label(metrics)}\n"
                 f"{wfio.scenario_label(metrics)}; GA seed {run['seed']} "
                 f"(median E of {metrics['n_seeds']})", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _inputs(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("metrics", help="JSON of metrics.py")
    parser.add_argument("--threshold", type=float, default=DETECTION_THRESHOLD)


def main(argv: list[str] | None = None) -> int:
    return wfio.figure_main("plot_convergence", __doc__, _inputs,
                            lambda args: plot_convergence(args.metrics, args.threshold), argv)


if __name__ == "__main__":
    raise SystemExit(main())
