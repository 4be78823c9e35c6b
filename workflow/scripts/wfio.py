"""Shared helpers of the workflow scripts: atomic writes, estimate files, labels.

A script that fails leaves no output behind: every file is written under a temporary name in
the target directory and renamed once it is complete.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import h5py
import numpy as np

METHOD_LABELS = {
    "improved": "CMDEA (paper's improved GA)",
    "regular": "regular GA (paper's baseline)",
    "refined": "refined CMDEA (ours)",
}
SPECTRUM_LABELS = {
    "china": "China ballastless spectrum",
    "german-low": "German low-disturbance spectrum",
    "german-high": "German high-disturbance spectrum",
    "none": "smooth rail",
}


def _temporary(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    return Path(tmp)


def write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same directory."""
    path = Path(path)
    tmp = _temporary(path)
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_json(path: str | Path, data: Any) -> None:
    write_text(path, json.dumps(data, indent=2, allow_nan=False) + "\n")


def save_figure(fig: Any, paths: Iterable[str | Path], dpi: int = 150) -> None:
    """Save a matplotlib figure to every path, the format taken from its suffix."""
    for path in map(Path, paths):
        tmp = _temporary(path)
        try:
            fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", dpi=dpi,
                        bbox_inches="tight")
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)


def _text(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value


def read_attrs(node: h5py.HLObject) -> dict[str, Any]:
    return {key: _text(value) for key, value in node.attrs.items()}


def read_estimate(path: str | Path) -> dict[str, Any]:
    """An EST.h5 of ``cmdea estimate``: damage, truth (or None), history, root attributes."""
    with h5py.File(path, "r") as fh:
        if "estimate/damage" not in fh:
            raise ValueError(f"{path}: dataset /estimate/damage is missing")
        out: dict[str, Any] = {
            "damage": fh["estimate/damage"][()],
            "true_damage": fh["estimate/true_damage"][()]
            if "estimate/true_damage" in fh else None,
            "best_objective": fh["estimate/history/best_objective"][()]
            if "estimate/history/best_objective" in fh else None,
            "phase_units": fh["estimate/history/phase_units"][()]
            if "estimate/history/phase_units" in fh else None,
            "objective_units": _text(fh["estimate/history/best_objective"].attrs.get("units",
                                                                                     "m^2/s^4"))
            if "estimate/history/best_objective" in fh else "m^2/s^4",
            "attrs": read_attrs(fh),
        }
    return out


def finite_or_none(value: Any) -> float | None:
    """A float for JSON, None for a missing or non-finite value."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def load_metrics(path: str | Path) -> dict[str, Any]:
    with open(path) as fh:
        return json.load(fh)


def median_run(metrics: dict[str, Any]) -> dict[str, Any]:
    """The run (GA seed) whose E is the median of the seeds' (for an even count the lower)."""
    return metrics["runs"][metrics["median_run"]]


def seeds_text(counts: Iterable[int]) -> str:
    """'1 GA seed', '5 GA seeds', '3, 5 GA seeds'."""
    counts = sorted(set(counts))
    return f"{', '.join(map(str, counts))} GA seed{'' if counts == [1] else 's'}"


def format_E(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3g}" if value >= 0.01 else f"{value:.2e}"


def scenario_label(metrics: dict[str, Any]) -> str:
    """'300 km/h, China ballastless spectrum, 5 % noise (SNR 26.0 dB)'."""
    parts = [f"{metrics['speed_kmh']:g} km/h",
             SPECTRUM_LABELS.get(metrics["spectrum"], metrics["spectrum"])]
    level = metrics.get("noise_level") or 0.0
    if level > 0:
        parts.append(f"{100 * level:g} % noise (SNR {-20 * math.log10(level):.1f} dB)")
    else:
        parts.append("no noise")
    return ", ".join(parts)


def error_label(metrics: dict[str, Any]) -> str:
    """'E = 7.9e-04 (paper 8.10e-04)', the median E over the seeds beside the paper's."""
    text = f"E = {format_E(metrics['median']['E'])}"
    if metrics.get("E_paper") is not None:
        text += f" (paper {format_E(metrics['E_paper'])})"
    return text
