"""The estimator: one measured pass, one of the methods in :data:`METHODS`."""

from __future__ import annotations

import time

import numpy as np

from cmdea.estimation.options import EstimationResult
from cmdea.estimation.phased import improved
from cmdea.estimation.refined import refine
from cmdea.estimation.regular import regular
from cmdea.estimation.windows import PassWindows

METHODS = ("improved", "regular", "refined")


class Estimator(PassWindows):
    """Estimates the degrees of the model's estimated units from one measured signal.

    ``Estimator(model, measured, known_damage=None, options=None, progress=None)``: the
    measured front-wheel acceleration must cover the model's pass; ``known_damage`` gives the
    degrees of the known units (the estimated ones are ignored).
    """

    def run(
        self,
        method: str,
        rng: np.random.Generator,
        start: np.ndarray | None = None,
    ) -> EstimationResult:
        """Estimate with ``method``; ``refined`` may start from a given improved estimate
        (``start``) instead of running the phased GA itself."""
        if method not in METHODS:
            raise ValueError(f"method: {method!r} is not one of {', '.join(METHODS)}")
        if start is not None:
            if method != "refined":
                raise ValueError("start: only the refined method starts from an estimate")
            start = self._checked_start(start)
        t0 = time.perf_counter()
        self.n_evaluations = self.n_samples_simulated = 0
        improved_damage = None
        if method == "improved":
            damage, phases = improved(self, rng)
        elif method == "regular":
            damage, phases = regular(self, rng)
        else:
            if start is None:
                improved_damage, phases = improved(self, rng)
            else:
                improved_damage, phases = start, []
            damage, refine_phases = refine(self, improved_damage)
            phases = phases + refine_phases
        return EstimationResult(
            damage,
            method,
            phases,
            self.n_evaluations,
            self.n_samples_simulated,
            time.perf_counter() - t0,
            improved_damage,
        )

    def _checked_start(self, start: np.ndarray) -> np.ndarray:
        n = self.geometry.n_estimated
        start = np.asarray(start, dtype=float)
        if start.shape != (n,) or not (
            np.all(np.isfinite(start)) and start.min() >= 0 and start.max() <= 1
        ):
            raise ValueError(f"start: needs {n} degrees in [0, 1]")
        return start
