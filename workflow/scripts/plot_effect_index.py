"""Paper Fig. 5: effect index of one disengaged unit (d = 1) on its preceding units.

(a) wheel acceleration over healthy and disengaged mortar around the unit; (b) the effect
index eu_i = sum over the samples of the i-th preceding unit of (A - A0)^2 (paper Eq. 12),
each bar labelled with its share of eu_1.

    python plot_effect_index.py results/effect/baseline.h5 -o fig5.png fig5.pdf
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import wfio  # noqa: E402


def plot_effect_index(path: str) -> plt.Figure:
    effect = wfio.read_effect_index(path)
    attrs = effect["attrs"]
    index, index_units = effect["index"], effect["index_units"]
    preceding, position = effect["preceding_unit"], effect["position_m"]
    damaged, healthy = effect["acceleration_damaged"], effect["acceleration_healthy"]
    unit_length = float(attrs.get("unit_length_m", 0.65))
    start = attrs.get("unit_start_m")

    fig, (ax, axb) = plt.subplots(1, 2, figsize=(11, 4.2),
                                  gridspec_kw={"width_ratios": [1.6, 1]})
    if start is not None:
        start = float(start)
        lo, hi = start - (len(index) + 1) * unit_length, start + 2.5 * unit_length
        window = (position >= lo) & (position <= hi)
        ax.axvspan(start, start + unit_length, color="tab:red", alpha=0.2, lw=0,
                   label=f"disengaged unit {attrs.get('unit', '')} (d = 1)")
        for i in range(1, len(index) + 1):
            edge = start - i * unit_length
            ax.axvline(edge, color="0.6", lw=0.6, ls=":")
            ax.text(edge + unit_length / 2, 0.98, f"{i}", transform=ax.get_xaxis_transform(),
                    ha="center", va="top", fontsize=8, color="0.3")
    else:
        window = np.ones(position.shape, dtype=bool)
    ax.plot(position[window], healthy[window], color="k", lw=0.9, label="healthy mortar")
    ax.plot(position[window], damaged[window], color="tab:red", lw=0.9, ls="--",
            label="one unit disengaged")
    ax.set_xlabel("front wheel position along the track (m)")
    ax.set_ylabel("wheel acceleration (m/s²)")
    ax.set_title("(a) wheel acceleration (numbers: preceding units i)", fontsize=10)
    ax.legend(fontsize=8, loc="lower left")
    ax.grid(alpha=0.3)

    bars = axb.bar(preceding, index, color="tab:blue", width=0.6)
    top = float(np.max(index)) if np.max(index) > 0 else 1.0
    for bar, value in zip(bars, index, strict=True):
        axb.text(bar.get_x() + bar.get_width() / 2, value + 0.02 * top,
                 f"{100 * value / top:.1f} %", ha="center", va="bottom", fontsize=8)
    axb.set_xticks(preceding)
    axb.set_xlabel("preceding unit i (-)")
    axb.set_ylabel(f"effect index eu_i ({index_units.replace('^2', '²').replace('^4', '⁴')})")
    axb.set_ylim(0, 1.15 * top)
    share3 = 100 * index[2] / index[0] if len(index) > 2 and index[0] > 0 else float("nan")
    axb.set_title(f"(b) effect index; eu_3 = {share3:.1f} % of eu_1 (paper: negligible)",
                  fontsize=10)
    axb.grid(alpha=0.3, axis="y")
    spectrum = wfio.SPECTRUM_LABELS.get(str(attrs.get("spectrum")), attrs.get("spectrum"))
    fig.suptitle(f"Fig. 5: effect of one disengaged unit (l = {unit_length:g} m, d = 1), "
                 f"{float(attrs.get('speed_kmh', float('nan'))):g} km/h, {spectrum}",
                 fontsize=11)
    fig.tight_layout()
    return fig


def _inputs(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("effect", help="EFFECT.h5 of cmdea effect-index")


def main(argv: list[str] | None = None) -> int:
    return wfio.figure_main("plot_effect_index", __doc__, _inputs,
                            lambda args: plot_effect_index(args.effect), argv)


if __name__ == "__main__":
    raise SystemExit(main())
