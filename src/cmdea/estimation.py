"""CMDEA: the disengagement degrees from the measured front-wheel acceleration.

Three estimators share one objective, the sum of squared differences between simulated and
measured wheel acceleration (paper Eq. 11) over the samples a step compares:

``improved``
    The paper's CMDEA (Sec. 3.3): the estimated units are visited two at a time in phases
    of four units (two known, from the previous phase or the known slabs, then two
    estimated; later units taken as 0). Each phase starts from the dynamic state the previous
    phase handed over, simulated with the values it estimated; its GA population's first
    seed is [0, 0], and if that seed is the best of the initial population the phase ends at
    once with it (the prior that most mortar is healthy). Otherwise a real-coded GA
    (:func:`cmdea.ga.minimize_ga`) runs to its stopping rule. The samples compared are those
    while the front wheel is over the first ``compare_units`` of the phase's units; the
    simulation starts ``settle_units`` before the phase (see config/model.yaml for why).
``regular``
    The paper's baseline (Table 4): one GA over all units at once and the whole pass.
``refined``
    Ours: the improved estimate, then a bounded Levenberg-Marquardt fit of all units at once
    over the whole pass, so that no unit is estimated with its successors taken as 0 and no
    phase inherits the errors of the one before. The Jacobian comes from one batched pass
    per iteration (units far enough apart are perturbed together, as their effects on the
    signal do not overlap), and a unit returns to the healthy prior 0 unless keeping its degree
    lowers the objective significantly (a chi-square test against the residual variance).

The physics is a :class:`cmdea.model.CoupledModel`; the state at a phase's start is carried
from phase to phase, and every population is simulated in one batched call over just the
samples the phase needs.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from cmdea.ga import GAOptions, minimize_ga
from cmdea.model import CoupledModel, SimulationState

METHODS = ("improved", "regular", "refined")

Progress = Callable[[str], None]


@dataclass(frozen=True)
class EstimationOptions:
    ga: GAOptions = field(default_factory=GAOptions)
    phase_units: int = 4
    units_per_phase: int = 2
    compare_units: int = 4
    settle_units: int = 2
    initial_prior_beta: float = 1.0
    early_exit: bool = True
    refine_colour_spacing: int = 25
    refine_iterations: int = 10
    refine_ftol: float = 1e-6
    healthy_prior_chi2: float = 6.63

    def validate(self) -> None:
        self.ga.validate()
        if not (isinstance(self.units_per_phase, int) and self.units_per_phase >= 1):
            raise ValueError(f"estimation.units_per_phase: {self.units_per_phase} must be >= 1")
        if not (isinstance(self.phase_units, int) and self.phase_units >= self.units_per_phase):
            raise ValueError(
                f"estimation.phase_units: {self.phase_units} must be >= "
                f"units_per_phase ({self.units_per_phase})"
            )
        if not (
            isinstance(self.compare_units, int)
            and self.phase_units - self.units_per_phase < self.compare_units <= self.phase_units
        ):
            raise ValueError(
                f"estimation.compare_units: {self.compare_units} must be in "
                f"{self.phase_units - self.units_per_phase + 1}..{self.phase_units}"
            )
        if not (np.isfinite(self.initial_prior_beta) and self.initial_prior_beta >= 1.0):
            raise ValueError(
                f"estimation.initial_prior_beta: {self.initial_prior_beta} must be "
                ">= 1 (1 = uniform)"
            )
        for name in ("settle_units", "refine_iterations"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 0):
                raise ValueError(f"estimation.{name}: {value} must be a whole number >= 0")
        if not (
            isinstance(self.refine_colour_spacing, int)
            and self.refine_colour_spacing > self.phase_units - self.units_per_phase + 1
        ):
            raise ValueError(
                f"estimation.refine_colour_spacing: {self.refine_colour_spacing} "
                "must exceed the units a loose unit reaches ahead of itself"
            )
        if not (np.isfinite(self.healthy_prior_chi2) and self.healthy_prior_chi2 >= 0):
            raise ValueError(
                f"estimation.healthy_prior_chi2: {self.healthy_prior_chi2} must be >= 0"
            )


@dataclass
class PhaseRecord:
    units: tuple[int, ...]  # 1-based estimated-unit numbers
    best_objective: np.ndarray  # per generation (GA) or per iteration (refinement)
    estimate: np.ndarray
    early_exit: bool = False


@dataclass
class EstimationResult:
    damage: np.ndarray  # (n_estimated,)
    method: str
    phases: list[PhaseRecord]
    n_forward_evaluations: int  # damage vectors simulated (each batch member counts once)
    n_simulated_samples: int  # sum over those simulations of the samples they ran
    wall_time_s: float
    improved_damage: np.ndarray | None = None  # the refined method's starting point


class Estimator:
    """Estimates the degrees of the model's estimated units from one measured signal."""

    def __init__(
        self,
        model: CoupledModel,
        measured: np.ndarray,
        known_damage: np.ndarray | None = None,
        options: EstimationOptions | None = None,
        progress: Progress | None = None,
    ):
        self.model = model
        self.geometry = model.geometry
        self.options = options or EstimationOptions()
        self.options.validate()
        measured = np.asarray(measured, dtype=float)
        if measured.ndim != 1:
            raise ValueError("measured: must be a 1-D signal")
        if measured.size < model.n_samples:
            raise ValueError(
                f"measured: {measured.size} samples do not cover the estimated "
                f"units ({model.n_samples} needed)"
            )
        if not np.all(np.isfinite(measured)):
            raise ValueError("measured: the signal holds NaN or infinite samples")
        self.measured = measured[: model.n_samples]
        geo = self.geometry
        if geo.n_estimated % self.options.units_per_phase:
            raise ValueError(
                f"estimation.units_per_phase: {self.options.units_per_phase} does "
                f"not divide the {geo.n_estimated} estimated units"
            )
        base = np.zeros(geo.n_units) if known_damage is None else np.array(known_damage, float)
        base[geo.first_estimated_unit : geo.first_estimated_unit + geo.n_estimated] = 0.0
        self.known = base
        self.progress = progress or (lambda message: None)
        self.n_evaluations = 0
        self.n_samples_simulated = 0

    # ------------------------------------------------------------------------ helpers
    def sample_at(self, x: float) -> int:
        """Index of the first sample at which the front wheel is at or past x."""
        m = self.model
        n = int(np.ceil((x - m.front_start) * m.params.integration.sampling_rate / m.speed - 1e-9))
        return min(max(n, 0), m.n_samples - 1)

    def unit_position(self, estimated_index: int) -> float:
        """Start (m) of a 0-based estimated unit (negative: the known units before)."""
        return self.geometry.estimated_start + estimated_index * self.geometry.unit_length

    def full(self, estimated: np.ndarray) -> np.ndarray:
        """Model damage vectors (batch x n_units) from estimated-unit degrees (batch x N)."""
        estimated = np.atleast_2d(estimated)
        out = np.repeat(self.known[None, :], estimated.shape[0], axis=0)
        f = self.geometry.first_estimated_unit
        out[:, f : f + self.geometry.n_estimated] = estimated
        return out

    def simulate(self, estimated: np.ndarray, state: SimulationState, n_samples: int) -> np.ndarray:
        """Wheel acceleration (batch x n_samples) after ``state`` for each damage row."""
        damage = self.full(estimated)
        start = (
            state if state.batch_size == damage.shape[0] else state.select([0] * damage.shape[0])
        )
        result = self.model.simulate(damage, start, n_samples=n_samples)
        self.n_evaluations += damage.shape[0]
        self.n_samples_simulated += damage.shape[0] * n_samples
        return result.wheel_acceleration

    def advance(
        self, estimated: np.ndarray, state: SimulationState, n_samples: int
    ) -> SimulationState:
        """The state ``n_samples`` later, simulated with one estimated damage vector."""
        result = self.model.simulate(self.full(estimated), state, n_samples=n_samples)
        self.n_evaluations += 1
        self.n_samples_simulated += n_samples
        return result.state

    def lead_state(self, estimated: np.ndarray, start_sample: int) -> SimulationState:
        """State at ``start_sample`` from static equilibrium, with ``estimated`` degrees."""
        state = self.model.static_state(self.full(estimated))
        if start_sample:
            state = self.advance(estimated, state, start_sample)
        return state

    @property
    def lead_units(self) -> int:
        """Known units before estimated unit 1 that a simulation may start at."""
        return self.geometry.first_estimated_unit - int(
            np.ceil((self.model.front_start + 1e-9) / self.geometry.unit_length)
        )

    def phases(self) -> list[tuple[int, int]]:
        """(first estimated index, window start index) of each phase, 0-based."""
        per, lead = (
            self.options.units_per_phase,
            self.options.phase_units - self.options.units_per_phase,
        )
        return [(first, first - lead) for first in range(0, self.geometry.n_estimated, per)]

    def window_samples(self, window_start: int, window_end: int) -> tuple[int, int]:
        """(state sample, number of compared samples) for units [window_start, window_end)."""
        s0 = self.sample_at(self.unit_position(window_start))
        end = self.unit_position(window_end)
        s1 = min(self.sample_at(end) - 1, self.model.n_samples - 1)
        if end >= self.model.position_m[-1]:
            s1 = self.model.n_samples - 1
        return s0, max(s1 - s0, 1)

    # ------------------------------------------------------------------------ methods
    def run(self, method: str, rng: np.random.Generator,
            start: np.ndarray | None = None) -> EstimationResult:
        """Estimate with ``method``; ``refined`` may start from a given improved estimate
        (``start``) instead of running the phased GA itself."""
        if method not in METHODS:
            raise ValueError(f"--method: {method!r} is not one of {', '.join(METHODS)}")
        t0 = time.perf_counter()
        self.n_evaluations = self.n_samples_simulated = 0
        improved = None
        if method == "improved":
            damage, phases = self._improved(rng)
        elif method == "regular":
            damage, phases = self._regular(rng)
        else:
            if start is None:
                improved, phases = self._improved(rng)
            else:
                improved = np.asarray(start, dtype=float)
                if improved.shape != (self.geometry.n_estimated,) or not (
                        np.all(np.isfinite(improved)) and improved.min() >= 0
                        and improved.max() <= 1):
                    raise ValueError(f"--start: needs {self.geometry.n_estimated} degrees in "
                                     "[0, 1]")
                phases = []
            damage, refine_phases = self._refine(improved)
            phases = phases + refine_phases
        return EstimationResult(
            damage,
            method,
            phases,
            self.n_evaluations,
            self.n_samples_simulated,
            time.perf_counter() - t0,
            improved,
        )

    def _improved(self, rng: np.random.Generator) -> tuple[np.ndarray, list[PhaseRecord]]:
        opt = self.options
        per = opt.units_per_phase
        n = self.geometry.n_estimated
        estimate = np.zeros(n)
        records: list[PhaseRecord] = []
        plan = self.phases()
        state = None
        for k, (first, window_start) in enumerate(plan):
            # The phase's state sits settle_units before its window: the state carried over
            # was simulated with the phase's own units still at 0, and this far ahead of them
            # that assumption no longer shows in the compared samples.
            sim_start = max(window_start - opt.settle_units, -self.lead_units)
            s0, n_sim = self.window_samples(sim_start, window_start + opt.compare_units)
            c0 = self.sample_at(self.unit_position(window_start)) - s0
            if first + per == n:
                # The last phase: no unit follows, compare to the end of the signal.
                s0, n_sim = self.window_samples(sim_start, first + per + 1)
            if state is None:
                state = self.lead_state(estimate, s0)
            target = self.measured[s0 + 1 : s0 + 1 + n_sim]
            units = np.arange(first, first + per)

            def objective(population, units=units, state=state, n_sim=n_sim, target=target, c0=c0):
                trial = np.repeat(estimate[None, :], population.shape[0], axis=0)
                trial[:, units] = population
                acc = self.simulate(trial, state, n_sim)
                return np.sum((acc[:, c0:] - target[c0:]) ** 2, axis=1)

            def report(generation, best_f, best_x, k=k, units=units):
                if generation % 10 == 0:
                    self.progress(
                        f"improved: phase {k + 1}/{len(plan)} units "
                        f"{units[0] + 1}-{units[-1] + 1} generation {generation} "
                        f"best objective {best_f:.4e}"
                    )

            initial = np.zeros((opt.ga.population_size, per))
            # The a-priori probability that mortar is healthy: the first seed is [0, 0] and the
            # others are drawn from Beta(1, beta) (beta = 1: uniform in [0, 1]).
            initial[1:] = rng.beta(1.0, opt.initial_prior_beta, size=(initial.shape[0] - 1, per))
            result = minimize_ga(
                objective,
                per,
                rng,
                bounds=(0.0, 1.0),
                options=opt.ga,
                initial_population=initial,
                early_exit_if_first_best=opt.early_exit,
                callback=report,
            )
            estimate[units] = result.x
            records.append(
                PhaseRecord(
                    tuple(units + 1),
                    np.asarray(result.history_best),
                    result.x.copy(),
                    bool(result.early_exit),
                )
            )
            self.progress(
                f"improved: phase {k + 1}/{len(plan)} units {units[0] + 1}-"
                f"{units[-1] + 1}: d = {np.array2string(result.x, precision=4)} "
                f"({'prior [0, 0] kept' if result.early_exit else f'{result.nit} generations'})"
            )
            if k + 1 < len(plan):
                next_start = max(plan[k + 1][1] - opt.settle_units, -self.lead_units)
                s_next = self.sample_at(self.unit_position(next_start))
                state = self.advance(estimate, state, s_next - s0)
        return estimate, records

    def _regular(self, rng: np.random.Generator) -> tuple[np.ndarray, list[PhaseRecord]]:
        n = self.geometry.n_estimated
        lead = self.options.phase_units - self.options.units_per_phase
        s0, n_cmp = self.window_samples(-lead, n)
        state = self.lead_state(np.zeros(n), s0)
        target = self.measured[s0 + 1 : s0 + 1 + n_cmp]

        def objective(population):
            acc = self.simulate(population, state, n_cmp)
            return np.sum((acc - target) ** 2, axis=1)

        def report(generation, best_f, best_x):
            self.progress(f"regular: generation {generation} best objective {best_f:.4e}")

        result = minimize_ga(
            objective, n, rng, bounds=(0.0, 1.0), options=self.options.ga, callback=report
        )
        return result.x.copy(), [
            PhaseRecord(tuple(range(1, n + 1)), np.asarray(result.history_best), result.x.copy())
        ]

    def _refine(self, start: np.ndarray) -> tuple[np.ndarray, list[PhaseRecord]]:
        """Bounded Levenberg-Marquardt on all units at once over the whole pass.

        The Jacobian is sparse in a known way: a unit changes the signal from a few units before
        it to some units after it. Units ``refine_colour_spacing`` apart are therefore perturbed
        in the same simulation (Curtis-Powell-Reid colouring), so one batched pass of
        spacing + 1 damage vectors gives every column. Each step solves the bounded linearised
        problem exactly (scipy.optimize.lsq_linear). The prior for healthy mortar then holds at
        0 every unit whose degree is not significant (stepwise Wald and score tests at the
        healthy_prior_chi2 bound).
        """
        from scipy.optimize import lsq_linear

        opt = self.options
        n = self.geometry.n_estimated
        lead = opt.phase_units - opt.units_per_phase
        sim_start = max(-lead - opt.settle_units, -self.lead_units)
        s0 = self.sample_at(self.unit_position(sim_start))
        c0 = self.sample_at(self.unit_position(-lead)) - s0
        n_sim = self.model.n_samples - 1 - s0
        state = self.lead_state(np.zeros(n), s0)
        target = self.measured[s0 + 1 : s0 + 1 + n_sim][c0:]
        positions = self.model.position_m[s0 + 1 : s0 + 1 + n_sim][c0:]
        spacing = min(opt.refine_colour_spacing, n)
        back = lead + 1  # samples a unit affects before it: its preceding units
        unit_of_sample = np.floor(
            (positions - self.geometry.estimated_start) / self.geometry.unit_length + back
        ).astype(int)
        step = 1e-4

        def evaluate(x):
            h = np.where(x + step <= 1.0, step, -step)
            batch = np.repeat(x[None, :], spacing + 1, axis=0)
            for c in range(spacing):
                units = np.arange(c, n, spacing)
                batch[c + 1, units] += h[units]
            acc = self.simulate(batch, state, n_sim)[:, c0:]
            r = acc[0] - target
            jac = np.zeros((r.size, n))
            for c in range(spacing):
                diff = acc[c + 1] - acc[0]
                for i in range(c, n, spacing):
                    # Samples of unit i's band: from `back` units before it to `spacing - back`
                    # after, which the colouring keeps apart from the other units of colour c.
                    band = (unit_of_sample >= i) & (unit_of_sample < i + spacing)
                    jac[band, i] = diff[band] / h[i]
            return r, jac

        history: list[float] = []

        def fit(x, free, label):
            """Bounded Levenberg-Marquardt over the free units; the others stay as they are."""
            lam = 1e-3
            rejected = 0
            r, jac = evaluate(x)
            f = float(r @ r)
            history.append(f)
            for it in range(opt.refine_iterations):
                g = jac[:, free]
                scale = np.sqrt(np.maximum(np.sum(g**2, axis=0), 1e-300))
                a = np.vstack([g, np.sqrt(lam) * np.diag(scale)])
                b = np.concatenate([-r, np.zeros(g.shape[1])])
                dx = np.zeros(n)
                dx[free] = lsq_linear(a, b, bounds=(-x[free], 1.0 - x[free]), lsmr_tol="auto").x
                if np.max(np.abs(dx)) < 1e-5:
                    break
                x_new = np.clip(x + dx, 0.0, 1.0)
                r_new, jac_new = evaluate(x_new)
                f_new = float(r_new @ r_new)
                if f_new < f:
                    gain = (f - f_new) / max(f, 1e-300)
                    x, r, jac, f = x_new, r_new, jac_new, f_new
                    lam = max(lam / 3.0, 1e-9)
                    rejected = 0
                else:
                    gain = 1.0
                    lam *= 4.0
                    rejected += 1
                history.append(f)
                self.progress(f"refined: {label} iteration {it + 1} objective {f:.4e}")
                if gain < opt.refine_ftol or rejected == 3:
                    break
            return x, r, jac, f

        x = np.clip(start.astype(float), 0.0, 1.0)
        free = np.ones(n, dtype=bool)
        x, r, jac, f = fit(x, free, "fit")
        # The prior for healthy mortar, by stepwise testing: a free unit whose degree is not
        # significant (Wald statistic x^2 / var(x) below the chi-square bound, var from the
        # Gauss-Newton covariance, which accounts for neighbours that trade off against it)
        # goes back to 0; a unit held at 0 is released when the objective's slope says it is
        # significant (score statistic). Refit, until nothing changes.
        for round_ in range(4):
            sigma2 = f / max(r.size - np.count_nonzero(x), 1)
            changed = False
            idx = np.flatnonzero(free)
            if idx.size:
                h = jac[:, idx].T @ jac[:, idx]
                variance = sigma2 * np.diag(np.linalg.pinv(h, hermitian=True))
                wald = x[idx] ** 2 / np.maximum(variance, 1e-300)
                drop = idx[(x[idx] > 0) & (wald < opt.healthy_prior_chi2)]
                if drop.size:
                    x[drop] = 0.0
                    free[drop] = False
                    changed = True
            held = np.flatnonzero(~free)
            slope = jac[:, held].T @ r
            score = slope**2 / np.maximum(sigma2 * np.sum(jac[:, held] ** 2, axis=0), 1e-300)
            release = held[(slope < 0) & (score > opt.healthy_prior_chi2)]
            if release.size:
                free[release] = True
                changed = True
            if not changed:
                break
            self.progress(f"refined: prior round {round_ + 1}: {np.count_nonzero(~free)} "
                          "units held healthy")
            x, r, jac, f = fit(x, free, f"prior round {round_ + 1}")
        record = PhaseRecord(tuple(range(1, n + 1)), np.asarray(history), x.copy())
        self.progress(f"refined: objective {f:.4e} after {len(history) - 1} iterations")
        return x, [record]
