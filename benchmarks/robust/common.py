# ruff: noqa: E401, E402, E501, E701, E702, F403, F405  (research script for ROBUST_NOTES.md)
"""Research helpers (not library code)."""
import numpy as np
from scipy.optimize import lsq_linear

from cmdea.calibration import DEFAULT_NUISANCES, Calibration
from cmdea.config import load_config, model_parameters
from cmdea.irregularity import sample_profile
from cmdea.noise import add_noise

CI = {"geometry": {"slabs": 8, "known_slabs_before": 5, "known_slabs_after": 1}}

def setup(overrides=CI, profile_seed=7, speed=300.0, nuisances=DEFAULT_NUISANCES):
    p = model_parameters(load_config(overrides=overrides))
    x, z = sample_profile("china", p.geometry.length, p.irregularity_spacing,
                          np.random.default_rng(profile_seed))
    cal = Calibration(p, speed, x, z, nuisances)
    return p, x, z, cal

def full_damage(geo, est):
    d = np.zeros(geo.n_units)
    f = geo.first_estimated_unit
    d[f:f + geo.n_estimated] = est
    return d

def truth_signal(cal, theta_true, damage_full, noise, seed, profile=None):
    """Truth: the model with theta_true (scatter through damage_full), noise level noise."""
    th = np.asarray(theta_true, float)
    m = cal.model(th) if profile is None else None
    acc = m.simulate(damage_full[None]).wheel_acceleration[0]
    clean = acc[: cal.n_samples]
    return add_noise(clean, noise, np.random.default_rng(seed)), clean

def known_mask(cal, guard_units=4):
    """Front wheel over the known track before, guard_units before estimated unit 1."""
    geo = cal.params.geometry
    pos = cal.nominal.position_m[: cal.n_samples]
    return pos < geo.estimated_start - guard_units * geo.unit_length

def known_mask_influence(cal, threshold=1e-3):
    """Samples where loosening every estimated unit (d=1) changes the signal by less than
    threshold x the signal RMS: the front wheel over the known track."""
    geo = cal.params.geometry
    d0 = np.zeros((2, geo.n_units)); d0[1] = full_damage(geo, 1.0)
    s, _ = cal.signals(cal.nominal_values(), d0[:1])
    m = cal.model(cal.nominal_values())
    acc = m.simulate(d0).wheel_acceleration[:, : cal.n_samples]
    diff = np.abs(acc[1] - acc[0])
    rms = np.sqrt(np.mean(acc[0] ** 2))
    # widen: any sample within 50 samples of an affected one is affected
    bad = diff > threshold * rms
    from scipy.ndimage import binary_dilation
    bad = binary_dilation(bad, iterations=50)
    return ~bad

def fit_theta(cal, meas, mask, damage_full, free, theta0=None, iters=15, prior_sd=None):
    """Bounded LM on the free nuisances over the mask samples, damage held."""
    theta = cal.nominal_values() if theta0 is None else np.array(theta0, float)
    lo, hi = cal.bounds()
    lam = 1e-4
    base, J = cal.nuisance_jacobian(theta, damage_full)
    r = (base - meas)[mask]; J = J[mask]
    f = r @ r
    for _ in range(iters):
        g = J[:, free]
        sc = np.sqrt(np.sum(g**2, axis=0))
        a = np.vstack([g, np.sqrt(lam) * np.diag(sc)])
        b = np.concatenate([-r, np.zeros(g.shape[1])])
        dx = np.zeros_like(theta)
        dx[free] = lsq_linear(a, b, bounds=(lo[free] - theta[free], hi[free] - theta[free])).x
        tn = np.clip(theta + dx, lo, hi)
        bn, Jn = cal.nuisance_jacobian(tn, damage_full)
        rn = (bn - meas)[mask]; fn = rn @ rn
        if fn < f:
            gain = (f - fn) / f
            theta, r, J, f = tn, rn, Jn[mask], fn
            lam = max(lam / 3, 1e-9)
            if gain < 1e-9 or np.max(np.abs(dx)) < 1e-7:
                break
        else:
            lam *= 4
            if lam > 1e6:
                break
    return theta, r, J, f

def gn_stats(J, r, free, sigma2=None):
    g = J[:, free]
    n, p = g.shape
    if sigma2 is None:
        sigma2 = (r @ r) / (n - p)
    cov = sigma2 * np.linalg.inv(g.T @ g)
    se = np.sqrt(np.diag(cov))
    corr = cov / np.outer(se, se)
    return se, corr
