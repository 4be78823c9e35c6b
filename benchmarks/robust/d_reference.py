# ruff: noqa: E401, E402, E501, E701, E702, F403, F405  (research script for ROBUST_NOTES.md)
"""d) reference pass: per-unit mortar scatter (emulated through the damage vector) fixed by an
earlier healthy pass at another speed; degrees developed since from the later pass."""
import sys
import time

import numpy as np
from common import *

from cmdea.calibration import DEFAULT_NUISANCES, Calibration
from cmdea.metrics import error_E, max_abs_error
from cmdea.robust_draft import JointProblem, degree_intervals, joint_fit

np.set_printoptions(precision=3, suppress=True, linewidth=160)
seed = int(sys.argv[1]) if len(sys.argv) > 1 else 5
p, x, z, cal300 = setup()
geo = p.geometry
rng = np.random.default_rng(seed)
# per-unit mortar factor f <= 1 on every unit (known ones too): 1 - |N(0, 0.05)|
f_unit = 1.0 - np.minimum(np.abs(rng.normal(0, 0.05, geo.n_units)), 0.3)
d_new = np.zeros(geo.n_estimated); d_new[[3, 11, 17]] = [0.5, 1.0, 0.2]
fe = geo.first_estimated_unit
keep2 = f_unit.copy(); keep2[fe:fe + geo.n_estimated] *= 1 - d_new
no_mortar = tuple(n for n in DEFAULT_NUISANCES if n.name != "ca_mortar.stiffness_per_length")
cal280 = Calibration(p, 280.0, x, z, no_mortar)
cal2 = Calibration(p, 300.0, x, z, no_mortar)
th_ref = cal280.nominal_values(); th_ref[0] = 1.05           # pads at the reference date
th_2 = cal2.nominal_values(); th_2[0] = 1.10                 # pads at the later date
import os

from cmdea.irregularity import sample_profile

PERR = float(os.environ.get("PERR", "0"))  # mm RMS of the profile error (both passes)
xe, ze = sample_profile("china", p.geometry.length, p.irregularity_spacing, np.random.default_rng(99))
zt = z + PERR * 1e-3 * np.interp(x, xe, ze) / np.sqrt(np.mean(ze**2))
def truth_model(speed, th):
    from cmdea.calibration import apply_factors
    from cmdea.model import CoupledModel
    c = cal280 if speed == 280.0 else cal2
    vals = dict(zip(c.names, th, strict=True))
    pp = apply_factors(c.params, vals)
    return CoupledModel(pp, speed, x, zt)
cal280.model_t = truth_model(280.0, th_ref); cal2.model_t = truth_model(300.0, th_2)
meas_ref = add_noise(cal280.model_t.simulate((1 - f_unit)[None]).wheel_acceleration[0], 0.01, rng)
meas_2 = add_noise(cal2.model_t.simulate((1 - keep2)[None]).wheel_acceleration[0], 0.01, rng)
g_true = 1 - f_unit[fe:fe + geo.n_estimated]
def report(label, d, se=None):
    fa = int(np.sum((d_new == 0) & (d > 0.05)))
    s = f"{label}: E={error_E(d_new, d):.2e} FA(d>0.05)={fa} max={max_abs_error(d_new, d):.3f}"
    if se is not None:
        lo, hi = d - 1.96 * se, d + 1.96 * se
        cov = np.mean((d_new >= np.clip(lo, 0, 1) - 1e-12) & (d_new <= hi + 1e-12))
        flag = lo > 0
        s += f" coverage={cov:.2f} flagged healthy={int(np.sum(flag & (d_new == 0)))} missed={int(np.sum(~flag & (d_new > 0)))}"
    print(s, flush=True)
t0 = time.perf_counter()
# A: no reference, default nuisances (mortar factor included)
fitA = joint_fit(JointProblem(Calibration(p, 300.0, x, z), meas_2), DEFAULT_NUISANCES and cal300.nominal_values(), np.zeros(geo.n_estimated))
seA, _, _ = degree_intervals(fitA)
report("no reference", fitA.degrees, seA); print("  theta", fitA.theta, f"({time.perf_counter()-t0:.0f} s)")
# B: reference fit -> g (no prior: scatter is everywhere), then developed degrees
t0 = time.perf_counter()
pref = JointProblem(cal280, meas_ref)
fitR = joint_fit(pref, cal280.nominal_values(), np.zeros(geo.n_estimated))
seR, _, _ = degree_intervals(fitR)
print("  reference theta", fitR.theta, "truth", th_ref)
print("  g fitted - true", fitR.degrees - g_true, "se", seR)
p2 = JointProblem(cal2, meas_2, reference_degrees=fitR.degrees)
fitB = joint_fit(p2, cal2.nominal_values(), np.zeros(geo.n_estimated))
seB, _, _ = degree_intervals(fitB)
# developed degree's se including the reference's: d = 1 - (1 - d_eff)/(1 - g)
se_tot = np.sqrt(seB**2 + (seR * (1 - fitB.degrees) / np.maximum(1 - fitR.degrees, 1e-3))**2)
report("reference (se of pass 2 only)", fitB.degrees, seB)
report("reference (se incl. reference)", fitB.degrees, se_tot)
print("  theta", fitB.theta, "truth", th_2, f"({time.perf_counter()-t0:.0f} s)")
print("  d", fitB.degrees)
