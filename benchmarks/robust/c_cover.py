# ruff: noqa: E401, E402, E501, E701, E702, F403, F405  (research script for ROBUST_NOTES.md)
"""c) residual correlation under an uncalibrated mismatch; intervals white vs AR(p)."""
import sys

import numpy as np
from common import *

from cmdea.calibration import apply_factors
from cmdea.metrics import error_E
from cmdea.model import CoupledModel
from cmdea.robust_draft import JointProblem, ar_coefficients, degree_intervals, joint_fit

np.set_printoptions(precision=3, suppress=True, linewidth=160)
p, x, z, cal = setup()
geo = p.geometry
est_true = np.zeros(geo.n_estimated); est_true[[3, 4, 11, 17]] = [0.5, 0.3, 1.0, 0.2]
dam = full_damage(geo, est_true)
import os

PERR = float(os.environ.get('PERR', '0'))
extra = dict(a.split("=") for a in sys.argv[1:]) if len(sys.argv) > 1 else {"vehicle.primary_damping_per_axle_box": "1.3", "vehicle.secondary_stiffness_per_bogie": "1.2"}
truth_f = {"rail_pad.stiffness": 1.1, **{k: float(v) for k, v in extra.items()}}
# the profile the estimator gets differs from the truth's by a 0.1 mm RMS long-wave error
from cmdea.irregularity import sample_profile

xe, ze = sample_profile("china", p.geometry.length, p.irregularity_spacing, np.random.default_rng(99))
ze = ze * (1e-4 / np.sqrt(np.mean(ze**2)))
mt = CoupledModel(apply_factors(cal.params, truth_f), 300.0, x, z + (PERR / 0.1) * np.interp(x, xe, ze))
clean = mt.simulate(dam[None]).wheel_acceleration[0]
mask = known_mask(cal)[: cal.n_samples]
print("truth factors", truth_f)
tot = {"white": [0, 0, 0], "ar": [0, 0, 0]}
for seed in (1, 2, 3):
    meas = add_noise(clean, 0.01, np.random.default_rng(seed))
    prob = JointProblem(cal, meas)
    fit = joint_fit(prob, cal.nominal_values(), np.zeros(geo.n_estimated))
    r = fit.residual
    rk = r[mask]; rk = rk - rk.mean()
    acf = [rk[:-k] @ rk[k:] / (rk @ rk) for k in (1, 2, 3, 5, 10)]
    noise_sd = 0.01 * np.sqrt(np.mean(clean**2))
    print(f"seed {seed}: theta {fit.theta} E={error_E(est_true, fit.degrees):.2e} resid rms/noise={np.sqrt(np.mean(r**2))/noise_sd:.3f} known acf(1,2,3,5,10)={np.round(acf,3)}")
    for label, coef in (("white", None), ("ar", ar_coefficients(rk, 4))):
        se, iv, _ = degree_intervals(fit, coef)
        lower = fit.degrees - 1.96 * se
        cover = (est_true >= iv[:, 0] - 1e-12) & (est_true <= iv[:, 1] + 1e-12)
        flag = lower > 0
        fa = int(np.sum(flag & (est_true == 0))); miss = int(np.sum(~flag & (est_true > 0)))
        tot[label][0] += cover.sum(); tot[label][1] += fa; tot[label][2] += miss
        print(f"   {label}: coverage {cover.mean():.2f} flagged-FA {fa} missed {miss} median se {np.median(se):.4f}")
n = 3 * geo.n_estimated
for k, v in tot.items():
    print(f"TOTAL {k}: coverage {v[0]/n:.3f} FA {v[1]} missed {v[2]} over {n} unit-estimates")
