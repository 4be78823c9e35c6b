# ruff: noqa: E401, E402, E501, E701, E702, F403, F405  (research script for ROBUST_NOTES.md)
import dataclasses
import time

import numpy as np

from cmdea.config import load_config, model_parameters
from cmdea.irregularity import sample_profile
from cmdea.model import CoupledModel

p = model_parameters(load_config())
x, z = sample_profile("china", p.geometry.length, p.irregularity_spacing, np.random.default_rng(7))
m = CoupledModel(p, 300.0, x, z)
p2 = dataclasses.replace(p, rail_modes=m.n_rail)
t = time.perf_counter(); m2 = CoupledModel(p2, 300.0, x, z); s = m2.static_state(); tb = time.perf_counter() - t
for b in (1, 26):
    d = np.zeros((b, p.geometry.n_units))
    t = time.perf_counter(); m2.simulate(d, s.select([0] * b)); print("100 units: batch", b, f"{time.perf_counter()-t:.2f} s", flush=True)
print(f"build (fixed modes) + static {tb:.2f} s, n_samples {m.n_samples}, n_dof {m.n_dof}")
