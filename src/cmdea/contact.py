"""Wheel–rail contact: Hertz non-linear elastic contact (paper Eq. 3).

p = (dz / G)^(3/2) for dz > 0, else 0 (loss of contact), with dz = wheel - rail - irregularity
(downward positive). G from the published fits (Zhai, Vehicle-Track Coupled Dynamics):
worn (LM) tread G = 3.86 R^-0.115 x 1e-8 m/N^(2/3), conical G = 4.57 R^-0.149 x 1e-8.
"""

from __future__ import annotations

import numpy as np

TREADS = ("worn", "conical")


def hertz_coefficient(wheel_radius: float, tread: str = "worn") -> float:
    """Hertzian contact coefficient G in m/N^(2/3) for a wheel radius in m."""
    if tread == "worn":
        return 3.86 * wheel_radius**-0.115 * 1e-8
    if tread == "conical":
        return 4.57 * wheel_radius**-0.149 * 1e-8
    raise ValueError(f"contact.tread: {tread!r} is not one of {', '.join(TREADS)}")


def hertz_force(compression: np.ndarray | float, g: float) -> np.ndarray:
    """Contact force (N) for a compression dz (m); zero where the wheel has lost contact."""
    dz = np.maximum(np.asarray(compression, dtype=float), 0.0)
    return (dz / g) ** 1.5


def hertz_tangent_stiffness(force: float, g: float) -> float:
    """dp/d(dz) at a contact force (N/m): 1.5 p^(1/3) / G."""
    return 1.5 * force ** (1.0 / 3.0) / g
