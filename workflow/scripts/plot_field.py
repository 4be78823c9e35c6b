"""Figures of the field study, PNG and PDF each, into ``--outdir``:

mismatch: median E (bars: the quantiles of the table) and false alarms per km against each
mismatch, one column per mismatched quantity, one line per method, the reference scenario at
0 on every axis; pod: probability of detection by true degree, one panel per method, one line
per scenario; estimate: one estimate over the truth, with the truth's scatter fields (CA
mortar stiffness per unit, rail pad stiffness per pad) drawn beneath.

    python plot_field.py --summary summary.csv --pod pod.csv --mismatch '{...}' \
        --reference ideal --pod-scenarios ideal,field --estimate EST.h5 --measured MEAS.h5 \
        --outdir results/field/figures
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import wfio  # noqa: E402

from cmdea.hdf5io import open_input  # noqa: E402


def _label(method: str) -> str:
    return wfio.METHOD_LABELS.get(method, method)


def mismatch_figure(summary: pd.DataFrame, mismatch: dict, reference: str):
    """E and false alarms per km against each mismatched quantity."""
    parameters = list(dict.fromkeys(m["parameter"] for m in mismatch.values()))
    fig, axes = plt.subplots(2, max(1, len(parameters)), figsize=(3.2 * max(1, len(parameters)),
                             6), squeeze=False, sharey="row")
    quantiles = sorted(c for c in summary.columns if c.startswith("E_q"))
    q_low, q_high = (quantiles[0], quantiles[-1]) if len(quantiles) >= 2 else (None, None)
    for j, parameter in enumerate(parameters):
        points = {n: m for n, m in mismatch.items() if m["parameter"] == parameter}
        unit = next(iter(points.values()))["unit"]
        if reference in set(summary["scenario"]):
            points[reference] = {"change": 0.0}
        for method in dict.fromkeys(summary["method"]):
            rows = summary[(summary["method"] == method) & summary["scenario"].isin(points)]
            if rows.empty:
                continue
            x = np.array([points[s]["change"] for s in rows["scenario"]], float)
            order = np.argsort(x)
            rows, x = rows.iloc[order], x[order]
            E = rows["E"].to_numpy(float)
            yerr = None
            if q_low is not None:
                yerr = np.vstack([E - rows[q_low].to_numpy(float),
                                  rows[q_high].to_numpy(float) - E])
            axes[0, j].errorbar(x, E, yerr=yerr, marker="o", capsize=3, label=_label(method))
            axes[1, j].plot(x, rows["false_alarms_per_km"].to_numpy(float), marker="o",
                            label=_label(method))
        axes[0, j].set_yscale("log")
        axes[0, j].set_title(parameter)
        axes[1, j].set_xlabel(f"change of the truth ({unit})")
    axes[0, 0].set_ylabel("E (paper Eq. 13), median")
    axes[1, 0].set_ylabel("false alarms per km of healthy track")
    axes[0, 0].legend(fontsize="small")
    fig.tight_layout()
    return fig


def pod_figure(pod: pd.DataFrame, scenarios: list[str]):
    methods = list(dict.fromkeys(pod["method"]))
    fig, axes = plt.subplots(1, len(methods), figsize=(4.5 * len(methods), 3.8), squeeze=False,
                             sharey=True)
    for ax, method in zip(axes[0], methods, strict=True):
        for scenario in scenarios:
            rows = pod[(pod["method"] == method) & (pod["scenario"] == scenario)
                       & pod["pod"].notna()]  # an empty bin has no rate: the line skips it
            if rows.empty:
                continue
            centre = 0.5 * (rows["degree_low"] + rows["degree_high"])
            ax.plot(centre, rows["pod"], marker="o", alpha=0.8,
                    label=f"{scenario} ({int(rows['units'].sum())} damaged units)")
        ax.axhline(0.9, color="grey", lw=0.8, ls="--")
        ax.set_title(_label(method))
        ax.set_xlabel("true disengagement degree d (bin centre)")
        ax.set_ylim(-0.05, 1.05)
    axes[0, 0].set_ylabel("probability of detection")
    axes[0, 0].legend(fontsize="small", title="scenario")
    fig.tight_layout()
    return fig


def _truth_fields(path: str | Path) -> dict:
    """The truth's unit and pad positions, scatter factors and the estimated stretch."""
    with open_input(path) as fh:
        track = fh["truth/track"]
        out = {k: track[k][()] for k in ("unit_position_m", "pad_position_m",
                                         "ca_stiffness_factor", "pad_stiffness_factor")
               if k in track}
        attrs = dict(fh["truth"].attrs)
    # the estimator model's index of estimated unit 1 (x = 0 at its slab 1, the lead-in before)
    out["first_unit"] = int(attrs["first_estimated_unit"])
    out["unit_length_m"] = float(attrs["unit_length_m"])
    return out


def estimate_figure(estimate: dict, truth: dict, threshold: float, title: str):
    n = len(estimate["damage"])
    L = truth["unit_length_m"]
    x = (truth["first_unit"] + np.arange(n) + 0.5) * L
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True,
                                      gridspec_kw={"height_ratios": [2, 1]})
    top.bar(x, estimate["true_damage"], width=0.9 * L, color="0.8", label="true degree")
    interval = estimate.get("interval_95")
    if interval is not None:  # the robust method's 95 % intervals and its flags
        interval = np.asarray(interval, dtype=float)
        d = np.asarray(estimate["damage"], dtype=float)
        top.errorbar(x, d, yerr=[d - interval[:, 0], interval[:, 1] - d], fmt="none",
                     ecolor="C3", elinewidth=0.8, capsize=2, label="95 % interval")
        if estimate.get("flagged") is not None:
            flagged = np.asarray(estimate["flagged"], bool)
            top.plot(x[flagged], d[flagged], "v", ms=7, mfc="none", color="k",
                     label="flagged damaged")
    top.plot(x, estimate["damage"], "o", ms=4, color="C3", label="estimate")
    top.axhline(threshold, color="grey", lw=0.8, ls="--", label=f"threshold {threshold:g}")
    top.set_ylabel("disengagement degree d")
    top.set_title(title)
    top.legend(fontsize="small", ncol=3)
    lo, hi = x[0] - L, x[-1] + L
    for key, pos, label, style in (
            ("ca_stiffness_factor", "unit_position_m",
             "CA mortar stiffness per unit / truth's mean", "-"),
            ("pad_stiffness_factor", "pad_position_m", "rail pad stiffness per pad / truth's mean",
             "."),):
        if key in truth:
            inside = (truth[pos] >= lo) & (truth[pos] <= hi)
            bottom.plot(truth[pos][inside], truth[key][inside], style, label=label,
                        drawstyle="steps-mid" if style == "-" else "default")
    bottom.axhline(1.0, color="grey", lw=0.8)
    # the realised scatter: a lognormal field of mean 1 about the truth's (uniformly changed)
    # value, not the truth over the estimator's nominal value
    bottom.set_ylabel("scatter factor (1)")
    bottom.set_xlabel("position along the track x (m)")
    bottom.legend(fontsize="small")
    fig.tight_layout()
    return fig


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--summary", required=True)
    parser.add_argument("--pod", required=True)
    parser.add_argument("--mismatch", required=True, help="JSON {scenario: mismatch}")
    parser.add_argument("--reference", required=True)
    parser.add_argument("--pod-scenarios", required=True, help="comma-separated")
    parser.add_argument("--estimate", required=True)
    parser.add_argument("--measured", required=True, help="the estimate's measured file")
    parser.add_argument("--threshold", type=float, default=0.05)
    parser.add_argument("--outdir", required=True)
    args = parser.parse_args(argv)
    out = Path(args.outdir)
    try:
        summary = pd.read_csv(args.summary)
        pod = pd.read_csv(args.pod)
        est = wfio.read_estimate(args.estimate)
        truth = _truth_fields(args.measured)
        attrs = est["attrs"]
        title = (f"{Path(args.measured).stem}: {_label(str(attrs.get('method')))}, "
                 f"E = {wfio.format_E(wfio.finite_or_none(attrs.get('E')))}")
        figures = {
            "mismatch": mismatch_figure(summary, json.loads(args.mismatch), args.reference),
            "pod": pod_figure(pod, [s for s in args.pod_scenarios.split(",") if s]),
            "estimate": estimate_figure(est, truth, args.threshold, title),
        }
    except (OSError, ValueError, KeyError) as exc:
        print(f"plot_field: error: {exc}", file=sys.stderr)
        return 2
    for name, fig in figures.items():
        wfio.save_figure(fig, [out / f"{name}.png", out / f"{name}.pdf"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
