"""The vehicle: a 10-DOF multi-rigid-body car (paper Sec. 2.1, Fig. 1a).

Degrees of freedom, in this order (displacements positive downward, pitch in rad with a point
at longitudinal offset ``a`` (positive forward) moving by ``z + a * phi``):

    0 car body bounce, 1 car body pitch,
    2 front bogie bounce, 3 front bogie pitch, 4 rear bogie bounce, 5 rear bogie pitch,
    6..9 wheelset bounce, front to rear.

The car is the whole car: each wheelset carries two wheel loads, one on each rail (Eq. 4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

N_DOF = 10
N_WHEELSETS = 4
FIRST_WHEELSET_DOF = 6  # the front wheelset, whose acceleration is the measured signal
WHEEL_DOFS = np.arange(FIRST_WHEELSET_DOF, FIRST_WHEELSET_DOF + N_WHEELSETS)
PITCH_DOFS = (1, 3, 5)


@dataclass(frozen=True)
class VehicleParameters:
    """Masses in kg, inertias in kg m^2, stiffness in N/m, damping in N s/m, lengths in m."""

    car_body_mass: float
    bogie_mass: float
    wheelset_mass: float
    car_body_pitch_inertia: float
    bogie_pitch_inertia: float
    primary_stiffness_per_axle_box: float
    axle_boxes_per_wheelset: int
    primary_damping_per_axle_box: float
    secondary_stiffness_per_bogie: float
    secondary_damping_per_bogie: float
    half_wheelbase: float
    half_bogie_pivot_distance: float
    wheel_radius: float

    @property
    def primary_stiffness(self) -> float:
        """Primary vertical stiffness of one wheelset (both axle boxes), N/m."""
        return self.primary_stiffness_per_axle_box * self.axle_boxes_per_wheelset

    @property
    def primary_damping(self) -> float:
        """Primary vertical damping of one wheelset (both axle boxes), N s/m."""
        return self.primary_damping_per_axle_box * self.axle_boxes_per_wheelset

    def wheel_offsets(self) -> np.ndarray:
        """Longitudinal offsets of the four wheelsets from the car centre, front first (m)."""
        lc, lt = self.half_bogie_pivot_distance, self.half_wheelbase
        return np.array([lc + lt, lc - lt, -lc + lt, -lc - lt])

    def wheel_lags(self) -> np.ndarray:
        """Distance of each wheelset behind the front wheelset (m): 0, 2 l_t, 2 l_c, 2(l_c+l_t)."""
        offsets = self.wheel_offsets()
        return offsets[0] - offsets

    def static_wheel_load(self, gravity: float) -> float:
        """Static load of one wheel on one rail, N: (m_c/8 + m_t/4 + m_w/2) g."""
        return (self.car_body_mass / 8 + self.bogie_mass / 4 + self.wheelset_mass / 2) * gravity


def mass_vector(p: VehicleParameters) -> np.ndarray:
    """Diagonal of the vehicle mass matrix M_v (kg, kg m^2)."""
    return np.array(
        [p.car_body_mass, p.car_body_pitch_inertia]
        + [p.bogie_mass, p.bogie_pitch_inertia] * 2
        + [p.wheelset_mass] * 4,
        dtype=float,
    )


def _suspension_matrix(p: VehicleParameters, primary: float, secondary: float) -> np.ndarray:
    """Assemble K_v (or C_v) from the primary and secondary element values.

    Each element connects an upper point (z_upper + a phi_upper) with a lower body; the matrix
    is sum over elements of value * b b^T with b the element's elongation operator.
    """
    lc, lt = p.half_bogie_pivot_distance, p.half_wheelbase
    matrix = np.zeros((N_DOF, N_DOF))
    elements = []
    for bogie, a in enumerate((lc, -lc)):
        b = np.zeros(N_DOF)
        b[0], b[1], b[2 + 2 * bogie] = 1.0, a, -1.0
        elements.append((secondary, b))
        for k, e in enumerate((lt, -lt)):
            b = np.zeros(N_DOF)
            b[2 + 2 * bogie], b[3 + 2 * bogie] = 1.0, e
            b[FIRST_WHEELSET_DOF + 2 * bogie + k] = -1.0
            elements.append((primary, b))
    for value, b in elements:
        matrix += value * np.outer(b, b)
    return matrix


def stiffness_matrix(p: VehicleParameters) -> np.ndarray:
    """K_v of Eq. 1 (N/m, N m/rad)."""
    return _suspension_matrix(p, p.primary_stiffness, p.secondary_stiffness_per_bogie)


def damping_matrix(p: VehicleParameters) -> np.ndarray:
    """C_v of Eq. 1 (N s/m)."""
    return _suspension_matrix(p, p.primary_damping, p.secondary_damping_per_bogie)


def gravity_forces(p: VehicleParameters, gravity: float) -> np.ndarray:
    """Gravity part of p_v in Eq. 4 (N; zero for the pitch DOFs)."""
    m = mass_vector(p)
    forces = m * gravity
    forces[list(PITCH_DOFS)] = 0.0
    return forces


def natural_modes(
    p: VehicleParameters, wheel_support_stiffness: float
) -> tuple[np.ndarray, np.ndarray]:
    """Undamped natural frequencies (Hz, ascending) and mode shapes of the car.

    The wheelsets rest on a vertical spring ``wheel_support_stiffness`` (N/m per wheelset, e.g.
    the linearised contact and track in series, or 0 for a free car: then the lowest modes are
    rigid-body modes).
    """
    from scipy.linalg import eigh

    k = stiffness_matrix(p).copy()
    k[WHEEL_DOFS, WHEEL_DOFS] += wheel_support_stiffness
    w2, modes = eigh(k, np.diag(mass_vector(p)))
    return np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi), modes
