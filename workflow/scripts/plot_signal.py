"""Paper Fig. 4: the simulated ('measured') front-wheel acceleration of one pass.

A simulated file (``cmdea simulate`` / ``cmdea noise``) or a measured one (``cmdea measure``,
the truth read from its ``/truth``).

Top: wheel acceleration against the front wheel's position, the estimated section shaded.
Bottom: the disengagement degree of every estimated unit on the same position axis.

    python plot_signal.py results/simulate/baseline.h5 -o fig4.png fig4.pdf
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import wfio  # noqa: E402

from cmdea.hdf5io import read_measured, read_truth  # noqa: E402
from cmdea.metrics import DETECTION_THRESHOLD  # noqa: E402


def damaged_runs(estimated: np.ndarray, threshold: float) -> list[tuple[int, int]]:
    """(first, last) 0-based indices of runs of adjacent damaged units of equal degree."""
    runs: list[tuple[int, int]] = []
    for i in np.flatnonzero(estimated > threshold):
        if runs and runs[-1][1] == i - 1 and estimated[i] == estimated[i - 1]:
            runs[-1] = (runs[-1][0], int(i))
        else:
            runs.append((int(i), int(i)))
    return runs


def plot_signal(path: str, threshold: float = DETECTION_THRESHOLD) -> plt.Figure:
    measured = read_measured(path)
    position = measured["signal/position_m"]
    acceleration = measured["signal/wheel_acceleration"]
    acc_units = measured["units"]["signal/wheel_acceleration"] or "m/s^2"
    truth = read_truth(path)  # /track of a simulated file, /truth of a measured one
    if truth is None:
        raise ValueError(f"{path}: holds no truth (/track/estimated_damage) to draw")
    estimated, sim = truth["estimated_damage"], truth["attrs"]
    unit_length = float(sim["unit_length_m"])
    start = int(sim["first_estimated_unit"]) * unit_length
    edges = start + unit_length * np.arange(estimated.size + 1)

    fig, (ax, axd) = plt.subplots(2, 1, figsize=(9, 5.2), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1.2]})
    ax.axvspan(edges[0], edges[-1], color="0.92", zorder=0, label="estimated units")
    for i in np.flatnonzero(estimated > threshold):
        for a in (ax, axd):
            a.axvspan(edges[i], edges[i + 1], color="tab:red", alpha=0.25, lw=0, zorder=1)
    ax.plot(position, acceleration, color="tab:blue", lw=0.6, label="front wheel")
    ax.set_ylabel(f"wheel acceleration ({acc_units.replace('^2', '²')})")
    # a simulated file's noise, or the noise the sensor of a measured one added (NaN: none)
    noise = measured["attrs"].get("noise_level", sim.get("measure_noise_level")) or 0.0
    noise = float(noise) if np.isfinite(noise) else 0.0
    what = "measured (cmdea measure)" if "measure_seed" in sim else "simulated ('measured')"
    title = (f"Fig. 4: {what} wheel acceleration, {sim['speed_kmh']:g} km/h, "
             f"{wfio.SPECTRUM_LABELS.get(str(sim['spectrum']), sim['spectrum'])}")
    if noise > 0:
        title += f", {100 * noise:g} % noise"
    ax.set_title(title, fontsize=10)
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)

    axd.stairs(estimated, edges, color="tab:red", fill=True, alpha=0.6)
    for first, last in damaged_runs(estimated, threshold):
        units = f"{first + 1}" if first == last else f"{first + 1}–{last + 1}"
        axd.annotate(f"{units}: {estimated[first]:g}",
                     ((edges[first] + edges[last + 1]) / 2, estimated[first]),
                     xytext=(0, 2), textcoords="offset points", ha="center", va="bottom",
                     fontsize=7)
    axd.set_ylim(0, 1.35)
    axd.set_ylabel("degree d (-)")
    axd.set_xlabel("front wheel position along the track (m)")
    axd.grid(alpha=0.3)
    axd.set_xlim(position[0], position[-1])
    fig.tight_layout()
    return fig


def _inputs(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("measured", help="simulated or measured HDF5 file (cmdea simulate, "
                        "cmdea noise, cmdea measure)")
    parser.add_argument("--threshold", type=float, default=DETECTION_THRESHOLD)


def main(argv: list[str] | None = None) -> int:
    return wfio.figure_main("plot_signal", __doc__, _inputs,
                            lambda args: plot_signal(args.measured, args.threshold), argv)


if __name__ == "__main__":
    raise SystemExit(main())
