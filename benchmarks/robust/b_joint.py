# ruff: noqa: E401, E402, E501, E701, E702, F403, F405  (research script for ROBUST_NOTES.md)
"""b) joint fit of nuisances + degrees over the whole pass vs refined with the nominal model."""
import sys
import time

import numpy as np
from common import *

from cmdea.estimation import Estimator
from cmdea.metrics import error_E, max_abs_error
from cmdea.robust_draft import JointProblem, degree_intervals, joint_fit

np.set_printoptions(precision=3, suppress=True, linewidth=160)

def prior_rounds(prob, fit, chi2=6.63, coef=None, rounds=4):
    """Healthy prior: Wald drop / score release, sigma from (optionally whitened) residuals."""
    for _ in range(rounds):
        se, _, _ = degree_intervals(fit, coef)
        free = fit.free.copy()
        wald = (fit.degrees / se) ** 2
        drop = free & (fit.degrees > 0) & (wald < chi2)
        # score for held units
        r = fit.residual; jd = fit.jac_degrees
        slope = jd.T @ r
        score = (slope / np.sqrt(np.sum(jd**2, 0)) / (se * np.sqrt(np.sum(jd**2, 0)))) ** 2  # approx
        release = (~free) & (slope < 0) & (score > chi2)
        if not drop.any() and not release.any():
            break
        free[drop] = False; free[release] = True
        d = fit.degrees.copy(); d[drop] = 0
        fit = joint_fit(prob, fit.theta, d, free)
    return fit

def metrics(true, est, thr=0.05):
    fa = int(np.sum((true == 0) & (est > thr)))
    return error_E(true, est), fa, max_abs_error(true, est)

if __name__ == "__main__":
    p, x, z, cal = setup()
    geo = p.geometry
    est_true = np.zeros(geo.n_estimated); est_true[[3, 4, 11, 17]] = [0.5, 0.3, 1.0, 0.2]
    dam = full_damage(geo, est_true)
    cases = {"none": {}, "pads+10": {0: 1.1}, "body+10": {3: 1.1}, "mortar-10": {1: 0.9},
             "primary+10": {2: 1.1}, "pads+10&body+10": {0: 1.1, 3: 1.1}}
    only = sys.argv[1:] or list(cases)
    for label in only:
        ch = cases[label]
        th = cal.nominal_values().copy()
        for k, v in ch.items(): th[k] = v
        mt = cal.model(th)
        clean_full = mt.simulate(dam[None]).wheel_acceleration[0]
        meas_full = add_noise(clean_full, 0.01, np.random.default_rng(1))
        t0 = time.perf_counter()
        ref = Estimator(cal.nominal, meas_full).run("refined", np.random.default_rng(0), start=np.zeros(geo.n_estimated))
        t_ref = time.perf_counter() - t0
        E, fa, mx = metrics(est_true, ref.damage)
        print(f"== {label}: refined E={E:.2e} FA={fa} max={mx:.3f} ({t_ref:.0f} s)")
        prob = JointProblem(cal, meas_full)
        t0 = time.perf_counter()
        fit = joint_fit(prob, cal.nominal_values(), np.zeros(geo.n_estimated))
        E, fa, mx = metrics(est_true, fit.degrees)
        print(f"   joint (no prior) E={E:.2e} FA={fa} max={mx:.3f} it={fit.iterations} passes={prob.passes} ({time.perf_counter()-t0:.0f} s)")
        print("   theta", fit.theta, "truth", th)
        fitp = prior_rounds(prob, fit)
        E, fa, mx = metrics(est_true, fitp.degrees)
        se, iv, cov = degree_intervals(fitp)
        print(f"   joint+prior(white) E={E:.2e} FA={fa} max={mx:.3f} passes={prob.passes} ({time.perf_counter()-t0:.0f} s)")
        sd_t = np.sqrt(np.diag(cov)[:6])
        print("   theta", fitp.theta, "se", sd_t)
        print("   d  ", fitp.degrees); print("   se ", se)
        np.savez(f"b_{label}.npz", theta=fitp.theta, d=fitp.degrees, r=fitp.residual, jt=fitp.jac_theta, jd=fitp.jac_degrees, free=fitp.free, truth=est_true, th=th, d0=fit.degrees, ref=ref.damage)
