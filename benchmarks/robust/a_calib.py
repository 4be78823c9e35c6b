# ruff: noqa: E401, E402, E501, E701, E702, F403, F405  (research script for ROBUST_NOTES.md)
"""a) nuisance factors fitted on the known samples only."""
import time

import numpy as np
from common import *

np.set_printoptions(precision=3, suppress=True, linewidth=150)
p, x, z, cal = setup()
geo = p.geometry
names = cal.names
mask = known_mask(cal)
pos = cal.nominal.position_m[: cal.n_samples]
print("known samples", mask.sum(), "of", mask.size, "positions", pos[mask].min(), pos[~mask].min(), pos[~mask].max(), pos[mask].max())
est = np.zeros(geo.n_estimated); est[[3, 4, 11, 17]] = [0.5, 0.3, 1.0, 0.2]
dam = full_damage(geo, est)
cases = {"pads+10": {0: 1.1}, "body+10": {3: 1.1}, "mortar-10": {1: 0.9}, "primary+10": {2: 1.1}}
allfree = np.ones(len(names), bool)
for label, ch in cases.items():
    th = cal.nominal_values().copy()
    for k, v in ch.items(): th[k] = v
    meas, clean = truth_signal(cal, th, dam, 0.01, 1)
    # Jacobian at the truth on the known samples: identifiability
    t0 = time.perf_counter()
    theta, r, J, f = fit_theta(cal, meas, mask, dam * 0, allfree)
    se, corr = gn_stats(J, r, allfree)
    print(f"\n== {label}: truth {th}  ({time.perf_counter()-t0:.1f} s)")
    print("fit  ", theta); print("se   ", se); print("(fit-true)/se", (theta - th) / se)
    print("corr\n", corr)
