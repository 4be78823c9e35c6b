"""The slab track under one rail (paper Sec. 2.2, Fig. 1b), in modal coordinates.

* Rail: Euler beam, simply supported over the model length L, mass-normalised modes
  Y_k(x) = sqrt(2/(m_r L)) sin(k pi x / L) (Eq. 6 with m_t read as the rail mass m_r), modal
  stiffness (EI/m_r)(k pi/L)^4.
* Rail pads: discrete spring-dampers every 0.65 m, at the centre of each 0.65 m bay.
* Track slabs: 6.5 m free-free Euler beams, each with its bounce, pitch and bending modes,
  mass-normalised. A rigid slab would spread the effect of one loose unit over the whole slab;
  the bending modes keep it local (paper Fig. 5).
* CA mortar: 10 units of 0.65 m per slab, a distributed spring-damper between slab and support
  layer, integrated by the midpoint rule on ``points_per_unit`` points per unit. Unit i acts
  with (1 - d_i) of its stiffness and damping (Eq. 8-9, read as the attached width b_i/b_0).
* Support layer (hydraulically bound layer): a continuous Euler beam, simply supported over L,
  on a uniform subgrade (Winkler spring-damper), which therefore stays diagonal in its modes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Roots of cos(bL) cosh(bL) = 1 (free-free beam); beyond these (2n+1) pi / 2 is exact to 1e-9.
_FREE_FREE_ROOTS = (
    4.730040744862704,
    7.853204624095838,
    10.995607838001671,
    14.137165491257464,
    17.278759657399480,
    20.420352245626059,
)


@dataclass(frozen=True)
class TrackParameters:
    """Per-rail track properties (SI units: Pa, m^4, kg/m, N/m, N s/m, N/m^2, N s/m^2)."""

    rail_youngs_modulus: float
    rail_second_moment: float
    rail_mass_per_length: float
    pad_stiffness: float
    pad_damping: float
    pad_spacing: float
    slab_length: float
    slab_mass: float
    slab_youngs_modulus: float
    slab_second_moment: float
    slab_bending_modes: int
    ca_stiffness_per_length: float
    ca_damping_per_length: float
    unit_length: float
    units_per_slab: int
    ca_points_per_unit: int
    support_mass_per_length: float
    support_youngs_modulus: float
    support_second_moment: float
    support_mode_half_wavelength: float
    support_damping_ratio: float
    subgrade_stiffness_per_length: float
    subgrade_damping_per_length: float


@dataclass(frozen=True)
class TrackGeometry:
    """Which slabs the model holds and which of their units are estimated."""

    slabs: int
    known_slabs_before: int
    known_slabs_after: int
    units_per_slab: int
    slab_length: float

    @property
    def length(self) -> float:
        """Model length L (m)."""
        return self.slabs * self.slab_length

    @property
    def n_units(self) -> int:
        """Number of CA mortar units in the model."""
        return self.slabs * self.units_per_slab

    @property
    def unit_length(self) -> float:
        return self.slab_length / self.units_per_slab

    @property
    def estimated_slabs(self) -> int:
        return self.slabs - self.known_slabs_before - self.known_slabs_after

    @property
    def n_estimated(self) -> int:
        """Number of estimated units (100 in the paper)."""
        return self.estimated_slabs * self.units_per_slab

    @property
    def first_estimated_unit(self) -> int:
        """0-based model index of estimated unit 1."""
        return self.known_slabs_before * self.units_per_slab

    @property
    def estimated_start(self) -> float:
        """Position of the start of estimated unit 1 (m)."""
        return self.known_slabs_before * self.slab_length

    @property
    def estimated_end(self) -> float:
        """Position of the end of the last estimated unit (m)."""
        return (self.slabs - self.known_slabs_after) * self.slab_length


@dataclass(frozen=True)
class TrackScatter:
    """Track scatter: multiplicative factors on the nominal values of the parameters.

    One factor per rail pad (``pad_*``, pads in order along the track) and one per CA mortar
    unit (``ca_*``, units in model order; a unit's factor acts on all its quadrature points).
    None means 1 everywhere. The mortar factors multiply the healthy value, the damage (1 - d)
    acts on top of them.
    """

    pad_stiffness: np.ndarray | None = None  # (pads,)
    pad_damping: np.ndarray | None = None  # (pads,)
    ca_stiffness: np.ndarray | None = None  # (units,)
    ca_damping: np.ndarray | None = None  # (units,)

    def factors(self, name: str, size: int) -> np.ndarray | None:
        """The named factors checked against their count; None when absent or all ones."""
        value = getattr(self, name)
        if value is None:
            return None
        f = np.asarray(value, dtype=float)
        if f.shape != (size,):
            raise ValueError(f"scatter.{name}: {f.size} factors given, the model has {size}")
        if not np.all(np.isfinite(f)) or (f.min() <= 0 if "stiffness" in name else f.min() < 0):
            bound = "> 0" if "stiffness" in name else ">= 0"
            raise ValueError(f"scatter.{name}: every factor must be finite and {bound}")
        return None if np.all(f == 1.0) else f


def rail_mode_shapes(
    x: np.ndarray, n_modes: int, length: float, mass_per_length: float
) -> np.ndarray:
    """Y_k(x) for k = 1..n_modes, shape (len(x), n_modes)."""
    k = np.arange(1, n_modes + 1)
    return np.sqrt(2.0 / (mass_per_length * length)) * np.sin(np.outer(x, k) * np.pi / length)


def simply_supported_omega2(
    n_modes: int, length: float, ei: float, mass_per_length: float
) -> np.ndarray:
    """Squared natural circular frequencies (rad/s)^2 of a simply supported Euler beam."""
    k = np.arange(1, n_modes + 1)
    return ei / mass_per_length * (k * np.pi / length) ** 4


def free_free_roots(n_bending: int) -> np.ndarray:
    """beta_n L of the first n bending modes of a free-free beam."""
    roots = list(_FREE_FREE_ROOTS[:n_bending])
    for n in range(len(roots), n_bending):
        roots.append((2 * n + 3) * np.pi / 2)
    return np.array(roots)


def free_free_mode_shapes(
    s: np.ndarray, n_bending: int, length: float, mass: float
) -> tuple[np.ndarray, np.ndarray]:
    """Mass-normalised modes of a free-free uniform beam at local positions s in [0, length].

    Returns (shapes of shape (len(s), 2 + n_bending), beta L of the bending modes). Column 0 is
    bounce, column 1 pitch about the centre, then the bending modes. The bending shape is
    cosh + cos - sigma (sinh + sin), evaluated in a form that does not lose digits for the
    higher modes (1 - sigma is of order exp(-beta L)).
    """
    s = np.asarray(s, dtype=float)
    rho = mass / length
    shapes = np.empty((s.size, 2 + n_bending))
    shapes[:, 0] = 1.0 / np.sqrt(mass)
    shapes[:, 1] = np.sqrt(12.0 / (mass * length**2)) * (s - length / 2)
    roots = free_free_roots(n_bending)
    # Normalisation: integral of rho phi^2 over the beam by Gauss-Legendre quadrature.
    nodes, weights = np.polynomial.legendre.leggauss(64)
    xq = (nodes + 1) * length / 2
    wq = weights * length / 2
    for n, bl in enumerate(roots):
        shapes[:, 2 + n] = _free_free_bending(s, bl, length)
        norm = np.sqrt(rho * np.sum(wq * _free_free_bending(xq, bl, length) ** 2))
        shapes[:, 2 + n] /= norm
    return shapes, roots


def _free_free_bending(s: np.ndarray, bl: float, length: float) -> np.ndarray:
    b = bl / length
    sh, ch = np.sinh(bl), np.cosh(bl)
    sigma = (ch - np.cos(bl)) / (sh - np.sin(bl))
    one_minus_sigma = (-np.exp(-bl) - np.sin(bl) + np.cos(bl)) / (sh - np.sin(bl))
    bx = b * s
    return (
        np.cos(bx)
        - sigma * np.sin(bx)
        + 0.5 * (one_minus_sigma * np.exp(bx) + (1 + sigma) * np.exp(-bx))
    )


def free_free_omega2(n_bending: int, length: float, ei: float, mass: float) -> np.ndarray:
    """Squared circular frequencies of the slab's modes: 0, 0 (rigid), then bending."""
    beta = free_free_roots(n_bending) / length
    return np.concatenate([[0.0, 0.0], ei / (mass / length) * beta**4])
