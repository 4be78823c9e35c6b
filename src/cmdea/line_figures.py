"""Figures of a line's condition map (matplotlib, Agg): the degrees along the chainage with
their 95 % intervals, the flagged units and the slab boundaries; and two inspections of the
same line compared.

They are drawn to be read at a glance on 100 m (150 units, each visible) as on several km
(thousands of units): degrees as steps one unit wide, the intervals as a band, and the
flagged units repeated in a strip of their own under the plot, so that a single flagged unit
of 0.65 m stays visible on a 1 km axis, where it is one pixel wide. Slab boundaries are lines
where a slab is at least a few pixels wide, ticks on the strip where it is not.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.ticker import FuncFormatter, MaxNLocator  # noqa: E402

FLAG_COLOUR = "#c0392b"
DISAGREE_COLOUR = "#e67e22"
SECOND_COLOUR = "#8e44ad"
WIDTH_IN = 13.0  # inches: a landscape page
# flagged units labelled with their chainage up to this many
_LABELLED_FLAGS = 30
# slab boundaries as lines when the slabs are at least this many to the inch of axis
_SLABS_PER_INCH_FOR_LINES = 8.0


def chainage_label(chainage_m: float, _pos=None) -> str:
    """km+m chainage, the way a line's kilometre posts read: 12+345.0 (12 km 345 m)."""
    sign = "-" if chainage_m < 0 else ""
    c = abs(chainage_m)
    km = int(c // 1000)
    metres = c - 1000 * km
    return f"{sign}{km}+{metres:05.1f}" if metres % 1 else f"{sign}{km}+{metres:03.0f}"


def _steps(table: dict, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Values as a step curve over the units' chainage spans (a NaN breaks it at gaps)."""
    lo = np.asarray(table["chainage_from_m"], dtype=float)
    hi = np.asarray(table["chainage_to_m"], dtype=float)
    x = np.column_stack([lo, hi]).ravel()
    y = np.repeat(np.asarray(values, dtype=float), 2)
    return x, y


def _spans(table: dict, mask: np.ndarray) -> list[tuple[float, float]]:
    """Chainage spans (from, to) of runs of consecutive units where ``mask`` holds."""
    lo, hi = table["chainage_from_m"], table["chainage_to_m"]
    out: list[tuple[float, float]] = []
    for i in np.flatnonzero(mask):
        if out and abs(out[-1][1] - lo[i]) < 1e-6:
            out[-1] = (out[-1][0], hi[i])
        else:
            out.append((float(lo[i]), float(hi[i])))
    return out


def _min_visible(span_m: float) -> float:
    """A marker width (m) of about 2 pixels at 100 dpi on the figure's axis."""
    return span_m / (WIDTH_IN * 100) * 2.0


def _chainage_axis(ax, lo: float, hi: float) -> None:
    ax.set_xlim(lo, hi)
    ax.xaxis.set_major_locator(MaxNLocator(nbins=12, steps=[1, 2, 2.5, 5, 10]))
    ax.xaxis.set_major_formatter(FuncFormatter(chainage_label))
    ax.set_xlabel("chainage (km+m)")


def _slab_boundaries(ax, strip, starts: np.ndarray, slab_length: float, lo: float,
                     hi: float, width_in: float) -> bool:
    """Slab boundaries: lines on the plot where slabs are wide enough, else ticks on the
    strip; True when drawn as lines."""
    edges = np.append(starts, starts[-1] + slab_length)
    edges = edges[(edges >= lo - 1e-6) & (edges <= hi + 1e-6)]
    per_inch = edges.size / width_in
    if per_inch <= _SLABS_PER_INCH_FOR_LINES:
        for e in edges:
            ax.axvline(e, color="0.72", lw=0.7, ls=(0, (4, 3)), zorder=0)
            strip.axvline(e, color="0.72", lw=0.7, ls=(0, (4, 3)), zorder=0)
        return True
    strip.vlines(edges, 0.0, 0.18, color="0.45", lw=0.4)
    return False


def _flag_strip(strip, table: dict, span_m: float, label: str = "flagged") -> None:
    """The strip under the plot: flagged units red (at least 2 px wide), overlap units whose
    segments' estimates disagree orange below them."""
    wide = _min_visible(span_m)
    for a, b in _spans(table, np.asarray(table["flagged"], dtype=bool)):
        mid, w = 0.5 * (a + b), max(b - a, wide)
        strip.axvspan(mid - w / 2, mid + w / 2, ymin=0.45, ymax=1.0, color=FLAG_COLOUR, lw=0)
    agrees = np.asarray(table.get("overlap_agrees", np.full(len(table["degree"]), -1)))
    for a, b in _spans(table, agrees == 0):
        mid, w = 0.5 * (a + b), max(b - a, wide)
        strip.axvspan(mid - w / 2, mid + w / 2, ymin=0.2, ymax=0.42, color=DISAGREE_COLOUR,
                      lw=0)
    strip.set_yticks([0.72, 0.31])
    strip.set_yticklabels([label, "overlap\ndisagrees" if label == "flagged" else ""],
                          fontsize=8)
    strip.set_ylim(0, 1)
    strip.tick_params(axis="y", length=0)


def _degree_curve(ax, table: dict, colour: str, label: str, band_label: str | None,
                  lw: float = 1.0, alpha: float = 1.0) -> None:
    x, y = _steps(table, table["degree"])
    low, high = np.asarray(table["interval_low"]), np.asarray(table["interval_high"])
    if np.any(np.isfinite(low)):
        _, yl = _steps(table, low)
        _, yh = _steps(table, high)
        ax.fill_between(x, yl, yh, color=colour, alpha=0.25, lw=0, label=band_label)
    ax.plot(x, y, color=colour, lw=lw, alpha=alpha, label=label)


def _label_units(ax, table: dict, mask: np.ndarray, top: np.ndarray) -> None:
    """Each marked unit's chainage above it (where to go), when they are few enough."""
    if not 0 < mask.sum() <= _LABELLED_FLAGS:
        return
    mid = 0.5 * (np.asarray(table["chainage_from_m"]) + np.asarray(table["chainage_to_m"]))
    for i in np.flatnonzero(mask):
        ax.annotate(chainage_label(float(table["chainage_from_m"][i])),
                    (mid[i], float(top[i])), xytext=(0, 5), textcoords="offset points",
                    rotation=90, fontsize=7, ha="center", va="bottom", color=FLAG_COLOUR)


def condition_map(table: dict, slab_start_chainage_m: np.ndarray, slab_length: float,
                  truth: dict | None = None, title: str | None = None,
                  threshold: float | None = None):
    """The condition map of a line: a matplotlib Figure of the degrees of ``table`` (a line
    map's columns) along the chainage, their 95 % intervals, the flagged units, the slab
    boundaries and ``truth`` (chainage_from_m, chainage_to_m, degree) if given."""
    lo, hi = float(table["chainage_from_m"][0]), float(table["chainage_to_m"][-1])
    fig, (ax, strip) = plt.subplots(2, 1, figsize=(WIDTH_IN, 5.2), sharex=True,
                                    gridspec_kw={"height_ratios": [5, 1], "hspace": 0.05})
    lines = _slab_boundaries(ax, strip, np.asarray(slab_start_chainage_m, dtype=float),
                             slab_length, lo, hi, WIDTH_IN * 0.8)
    _degree_curve(ax, table, "#1f4e79", "estimated degree d", "95 % interval")
    if truth is not None:
        tx, ty = _steps(truth, truth["degree"])
        ax.plot(tx, ty, color="black", lw=0.9, ls="--", label="truth")
    flagged = np.asarray(table["flagged"], dtype=bool)
    if flagged.any():
        mid = 0.5 * (np.asarray(table["chainage_from_m"]) + np.asarray(table["chainage_to_m"]))
        degree = np.asarray(table["degree"])
        ax.plot(mid[flagged], degree[flagged], "v", ms=5,
                color=FLAG_COLOUR, label=f"flagged ({int(flagged.sum())} units)", ls="none")
        top = np.where(np.isfinite(table["interval_high"]), table["interval_high"], degree)
        _label_units(ax, table, flagged, top)
    if threshold is not None:
        ax.axhline(threshold, color="0.5", lw=0.6, ls=":", label=f"d = {threshold:g}")
    ax.set_ylim(-0.03, 1.4)  # room above d = 1 for the chainage labels
    ax.set_yticks(np.linspace(0, 1, 6))
    ax.set_ylabel("disengagement degree d (-)")
    handles, labels = ax.get_legend_handles_labels()
    handles.append(Patch(color=DISAGREE_COLOUR))
    labels.append("overlap: segments disagree")
    if lines:
        handles.append(plt.Line2D([], [], color="0.72", lw=0.7, ls=(0, (4, 3))))
        labels.append("slab boundary")
    else:
        handles.append(plt.Line2D([], [], color="0.45", lw=0.4))
        labels.append("slab boundary (ticks)")
    # above the plot, where it hides no unit
    ax.legend(handles, labels, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=7,
              fontsize=8, frameon=False, borderaxespad=0.2)
    n = len(table["degree"])
    fig.suptitle(f"{title + ': ' if title else ''}CA mortar condition, {n} units over "
                 f"{hi - lo:.1f} m ({chainage_label(lo)} to {chainage_label(hi)})",
                 fontsize=10, x=0.07, ha="left", y=0.985)
    ax.grid(axis="y", color="0.92")
    _flag_strip(strip, table, hi - lo)
    _chainage_axis(strip, lo, hi)
    fig.subplots_adjust(left=0.07, right=0.99, top=0.88, bottom=0.11)
    return fig


def intervals_disjoint(a: dict, b: dict) -> np.ndarray:
    """Units whose two 95 % intervals do not overlap (False where either has none)."""
    with np.errstate(invalid="ignore"):
        return np.asarray((a["interval_high"] < b["interval_low"])
                          | (b["interval_high"] < a["interval_low"]), dtype=bool)


def compare_maps(a: dict, b: dict, slab_start_chainage_m: np.ndarray, slab_length: float,
                 labels: tuple[str, str] = ("first inspection", "second inspection")):
    """Two inspections of one line: both degrees with their intervals, the change (second
    minus first) and the units whose intervals do not overlap (a change beyond the
    estimates' uncertainty) marked on both panels and in the strip."""
    lo, hi = float(a["chainage_from_m"][0]), float(a["chainage_to_m"][-1])
    fig, (ax, dax, strip) = plt.subplots(
        3, 1, figsize=(WIDTH_IN, 7.2), sharex=True,
        gridspec_kw={"height_ratios": [4, 2.4, 0.9], "hspace": 0.08})
    starts = np.asarray(slab_start_chainage_m, dtype=float)
    _slab_boundaries(ax, strip, starts, slab_length, lo, hi, WIDTH_IN * 0.8)
    _slab_boundaries(dax, strip, starts, slab_length, lo, hi, WIDTH_IN * 0.8)
    # the first broad and pale under the second, so that both show where they coincide
    _degree_curve(ax, a, "#5b9bd5", labels[0], f"{labels[0]}: 95 % interval", lw=3.0,
                  alpha=0.8)
    _degree_curve(ax, b, SECOND_COLOUR, labels[1], f"{labels[1]}: 95 % interval", lw=1.0)
    ax.set_ylim(-0.03, 1.4)
    ax.set_yticks(np.linspace(0, 1, 6))
    ax.set_ylabel("degree d (-)")
    ax.grid(axis="y", color="0.92")
    changed = intervals_disjoint(a, b)
    mid = 0.5 * (np.asarray(a["chainage_from_m"]) + np.asarray(a["chainage_to_m"]))
    change = np.asarray(b["degree"], dtype=float) - np.asarray(a["degree"], dtype=float)
    x, y = _steps(a, change)
    dax.axhline(0, color="0.6", lw=0.6)
    dax.plot(x, y, color="0.2", lw=1.0, label=f"change ({labels[1]} - {labels[0]})")
    if changed.any():
        ax.plot(mid[changed], np.asarray(b["degree"])[changed], "o", mfc="none", ms=7,
                color=FLAG_COLOUR, ls="none",
                label=f"intervals do not overlap ({int(changed.sum())} units)")
        dax.plot(mid[changed], change[changed], "o", mfc="none", ms=7, color=FLAG_COLOUR,
                 ls="none", label="intervals do not overlap")
    top = np.fmax(np.asarray(a["degree"], dtype=float), np.asarray(b["degree"], dtype=float))
    _label_units(ax, a, changed, top)
    reach = max(0.1, float(np.nanmax(np.abs(change))) * 1.15) if change.size else 1.0
    dax.set_ylim(-reach, reach)
    dax.set_ylabel("change in d (-)")
    dax.grid(axis="y", color="0.92")
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=5, fontsize=8, frameon=False,
              borderaxespad=0.2)
    dax.legend(loc="upper left", ncol=2, fontsize=8, framealpha=0.9)
    fig.suptitle(f"{labels[0]} and {labels[1]}: {len(a['degree'])} units over {hi - lo:.1f} m "
                 f"({chainage_label(lo)} to {chainage_label(hi)})", fontsize=10, x=0.07,
                 ha="left", y=0.985)
    _flag_strip(strip, {**b, "flagged": changed,
                        "overlap_agrees": np.full(changed.size, -1)}, hi - lo,
                label="changed")
    _chainage_axis(strip, lo, hi)
    fig.subplots_adjust(left=0.07, right=0.99, top=0.91, bottom=0.08)
    return fig


def save(fig, path: str | Path, dpi: int = 100) -> None:
    """``fig`` as a PNG (or the format of the suffix) at ``path``, written atomically."""
    from cmdea.hdf5io import atomic_path

    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png")
    plt.close(fig)
