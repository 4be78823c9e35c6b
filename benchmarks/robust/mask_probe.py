# ruff: noqa: E401, E402, E501, E701, E702, F403, F405  (research script for ROBUST_NOTES.md)
import numpy as np
from common import *

p, x, z, cal = setup()
geo = p.geometry
m = cal.model(cal.nominal_values())
for label, est in (("all d=1", 1.0), ("unit1 d=1", np.eye(geo.n_estimated)[0]), ("last d=1", np.eye(geo.n_estimated)[-1]), ("all d=0.2", 0.2)):
    d = np.zeros((2, geo.n_units)); d[1] = full_damage(geo, est)
    acc = m.simulate(d).wheel_acceleration
    diff = np.abs(acc[1] - acc[0]); rms = np.sqrt(np.mean(acc[0]**2))
    pos = m.position_m
    edges = np.arange(22, 47, 1.0)
    env = [diff[(pos >= a) & (pos < a + 1)].max() / rms if np.any((pos >= a) & (pos < a + 1)) else np.nan for a in edges]
    print(label, "estimated", geo.estimated_start, geo.estimated_end)
    print(" ".join(f"{a:.0f}:{e:.1e}" for a, e in zip(edges, env, strict=True)))
