"""Draft of the robust estimator: nuisance factors and degrees fitted jointly, with intervals.

Parameters z = (theta, d): the nuisance values of a :class:`cmdea.calibration.Calibration`
and the estimated units' degrees. One iteration simulates, with the model at the current
theta, one coloured batch of damage vectors (units ``spacing`` apart perturbed together, as in
the refined estimator) and one pass per nuisance; each step solves the bounded linearised
problem exactly. Standard errors come from the Gauss-Newton curvature after prewhitening the
residuals with an AR(p) model, because under model mismatch the residuals are coloured.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear
from scipy.signal import lfilter

from cmdea.calibration import Calibration


@dataclass
class JointFit:
    theta: np.ndarray
    degrees: np.ndarray
    residual: np.ndarray
    jac_theta: np.ndarray
    jac_degrees: np.ndarray
    free: np.ndarray  # units not held at the healthy prior
    objective: float
    iterations: int
    passes: int  # simulations run (a coloured batch counts once)


class JointProblem:
    """Residuals and Jacobians of the whole pass for nuisance values and degrees."""

    def __init__(self, calibration: Calibration, measured: np.ndarray,
                 known_damage: np.ndarray | None = None, spacing: int = 25,
                 back_units: int = 3, step: float = 1e-4,
                 reference_degrees: np.ndarray | None = None):
        self.cal = calibration
        geo = calibration.params.geometry
        self.geo = geo
        measured = np.asarray(measured, dtype=float)
        if measured.size < calibration.n_samples:
            raise ValueError(f"measured: {measured.size} samples, {calibration.n_samples} needed")
        self.measured = measured[: calibration.n_samples]
        self.known = np.zeros(geo.n_units) if known_damage is None else np.array(known_damage)
        self.spacing = min(spacing, geo.n_estimated)
        self.back = back_units
        self.step = step
        self.passes = 0
        # The local track state a reference pass fixed: attached fraction (1 - g) per unit,
        # so that degrees are those developed since: 1 - keep = 1 - (1 - g)(1 - d).
        self.reference = (np.zeros(geo.n_estimated) if reference_degrees is None
                          else np.asarray(reference_degrees, dtype=float))

    def full(self, degrees: np.ndarray) -> np.ndarray:
        degrees = np.atleast_2d(degrees)
        out = np.repeat(self.known[None, :], degrees.shape[0], axis=0)
        f = self.geo.first_estimated_unit
        out[:, f : f + self.geo.n_estimated] = 1.0 - (1.0 - self.reference) * (1.0 - degrees)
        return out

    def evaluate(self, theta: np.ndarray, degrees: np.ndarray):
        """(residual, d r / d theta, d r / d degrees) over the whole pass."""
        n = self.geo.n_estimated
        h = np.where(degrees + self.step <= 1.0, self.step, -self.step)
        batch = np.repeat(degrees[None, :], self.spacing + 1, axis=0)
        for c in range(self.spacing):
            batch[c + 1, c::self.spacing] += h[c::self.spacing]
        acc, _ = self.cal.signals(theta, self.full(batch))
        self.passes += 1
        r = acc[0] - self.measured
        model = self.cal.model(theta)
        pos = model.position_m[: r.size]
        unit_of_sample = np.floor((pos - self.geo.estimated_start) / self.geo.unit_length
                                  + self.back).astype(int)
        jd = np.zeros((r.size, n))
        for c in range(self.spacing):
            diff = acc[c + 1] - acc[0]
            for i in range(c, n, self.spacing):
                band = (unit_of_sample >= i) & (unit_of_sample < i + self.spacing)
                jd[band, i] = diff[band] / h[i]
        _, jt = self.cal.nuisance_jacobian(theta, self.full(degrees)[0], base=acc[0])
        self.passes += len(self.cal.nuisances)
        return r, jt, jd


def joint_fit(problem: JointProblem, theta: np.ndarray, degrees: np.ndarray,
              free: np.ndarray | None = None, fit_theta: np.ndarray | None = None,
              iterations: int = 12, ftol: float = 1e-7) -> JointFit:
    """Bounded Levenberg-Marquardt over the nuisances and the free units."""
    n = problem.geo.n_estimated
    p = theta.size
    free = np.ones(n, bool) if free is None else free.copy()
    fit_theta = np.ones(p, bool) if fit_theta is None else fit_theta
    lo_t, hi_t = problem.cal.bounds()
    lo = np.concatenate([lo_t, np.zeros(n)])
    hi = np.concatenate([hi_t, np.ones(n)])
    z = np.concatenate([theta, np.where(free, degrees, 0.0)])
    active = np.concatenate([fit_theta, free])
    r, jt, jd = problem.evaluate(z[:p], z[p:])
    f = float(r @ r)
    lam, done = 1e-3, 0
    for it in range(1, iterations + 1):
        done = it
        g = np.hstack([jt, jd])[:, active]
        scale = np.sqrt(np.maximum(np.sum(g**2, axis=0), 1e-300))
        a = np.vstack([g, np.sqrt(lam) * np.diag(scale)])
        b = np.concatenate([-r, np.zeros(g.shape[1])])
        dz = np.zeros_like(z)
        dz[active] = lsq_linear(a, b, bounds=(lo[active] - z[active], hi[active] - z[active]),
                                lsmr_tol="auto").x
        z_new = np.clip(z + dz, lo, hi)
        r_new, jt_new, jd_new = problem.evaluate(z_new[:p], z_new[p:])
        f_new = float(r_new @ r_new)
        if f_new < f:
            gain = (f - f_new) / f
            z, r, jt, jd, f = z_new, r_new, jt_new, jd_new, f_new
            lam = max(lam / 3.0, 1e-9)
            if gain < ftol:
                break
        else:
            lam *= 4.0
            if lam > 1e4:
                break
    return JointFit(z[:p], z[p:], r, jt, jd, free, f, done, problem.passes)


# ------------------------------------------------------------------ residual model
def ar_coefficients(residual: np.ndarray, order: int) -> np.ndarray:
    """AR(order) coefficients a (r_t = sum a_k r_{t-k} + e_t) by Yule-Walker."""
    x = residual - residual.mean()
    acf = np.array([x[: x.size - k] @ x[k:] for k in range(order + 1)]) / x.size
    from scipy.linalg import solve_toeplitz

    return solve_toeplitz(acf[:order], acf[1 : order + 1])


def prewhiten(a: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
    """Apply the AR whitening filter 1 - sum a_k z^-k along axis 0."""
    return lfilter(np.concatenate([[1.0], -coefficients]), [1.0], a, axis=0)


def degree_intervals(fit: JointFit, coefficients: np.ndarray | None = None,
                     fit_theta: np.ndarray | None = None, z95: float = 1.959964):
    """(standard error per unit, 95 % intervals (n, 2)) from the whitened curvature.

    Units held at the healthy prior get the standard error of their column alone, so that
    their interval says how large a degree the data could hide there.
    """
    p = fit.theta.size
    fit_theta = np.ones(p, bool) if fit_theta is None else fit_theta
    g = np.hstack([fit.jac_theta[:, fit_theta], fit.jac_degrees[:, fit.free]])
    r = fit.residual
    if coefficients is not None and coefficients.size:
        g, r = prewhiten(g, coefficients), prewhiten(r, coefficients)
    k = g.shape[1]
    sigma2 = float(r @ r) / max(r.size - k, 1)
    cov = sigma2 * np.linalg.pinv(g.T @ g, hermitian=True)
    n = fit.degrees.size
    se = np.empty(n)
    se[fit.free] = np.sqrt(np.diag(cov)[fit_theta.sum():])
    held = ~fit.free
    jd = fit.jac_degrees[:, held]
    if coefficients is not None and coefficients.size and jd.shape[1]:
        jd = prewhiten(jd, coefficients)
    se[held] = np.sqrt(sigma2 / np.maximum(np.sum(jd**2, axis=0), 1e-300))
    d = fit.degrees
    interval = np.column_stack([np.clip(d - z95 * se, 0, 1), np.clip(d + z95 * se, 0, 1)])
    return se, interval, cov
