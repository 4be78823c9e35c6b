"""Real-coded genetic algorithm for the CA mortar disengagement degrees (paper Sections 3-4).

The estimation of one shifting-window phase is a bounded minimisation of the sum of squared
differences between the simulated and the measured wheel acceleration (paper Eq. 11) over a
few disengagement degrees d_i in [0, 1]. :func:`minimize_ga` minimises such an objective with
a population-based search and returns a :class:`scipy.optimize.OptimizeResult`.

The objective is batched: it receives a ``(m, n)`` array of candidate parameter vectors and
returns ``(m,)`` objective values, so the vehicle-track model can simulate the whole
population in one call. ``m`` varies from call to call (elites and unchanged copies are not
sent again); it is ``population_size`` in generation 0 and at most
``population_size - elite_count`` afterwards.

Operators, applied once per generation:

* **Selection** -- binary tournament: each parent is the better of two individuals drawn
  uniformly with replacement from the current population (ties go to the first draw).
* **Crossover** -- BLX-alpha blend crossover (Eshelman and Schaffer, 1993) with
  ``alpha = GAOptions.blend_alpha`` (0.5 by default). Parents are paired in order; each pair is
  crossed with probability ``crossover_probability``. A crossed pair ``a, b`` yields two
  children, each gene drawn independently and uniformly from
  ``[min(a, b) - alpha |a - b|, max(a, b) + alpha |a - b|]`` and clipped to the bounds. An
  uncrossed pair is copied unchanged.
* **Mutation** -- each gene of each child is, with probability ``mutation_probability``,
  displaced by a Gaussian step of standard deviation ``mutation_scale * (upper - lower)``
  (0.1 of the bound width by default) and clipped to the bounds. With ``mutation_shrink``
  ``s > 0`` the standard deviation in generation ``g`` (1 to ``max_generations``) is scaled by
  ``1 - s (g - 1) / max_generations``, a linear narrowing for a finer search late in the run;
  the default ``s = 0`` keeps it constant. Clipping puts probability mass exactly on the
  bounds, so a healthy unit (d = 0) and a fully disengaged one (d = 1) are reachable exactly.
* **Elitism** -- the ``elite_count`` best individuals pass to the next generation unchanged
  and keep their objective values; they are never evaluated again. A child that leaves
  crossover and mutation identical to its parent also keeps the parent's value.

Non-finite objective values (NaN, e.g. from an unstable simulation) are ranked as ``+inf``.

Stopping, checked after every generation:

* ``max_generations`` generations after the initial one have run (``status = 1``,
  ``success = False``, as scipy reports an exhausted iteration budget), or
* stall: the best objective found so far has not decreased by more than
  ``ftol * |f_ref|`` over the last ``stall_generations`` generations, with ``f_ref`` the best
  value ``stall_generations`` generations earlier (``status = 0``, ``success = True``), or
* the paper's a-priori rule (Section 3.3): with ``early_exit_if_first_best``, if row 0 of the
  initial population (for example the healthy state ``[0, 0]``) has the weakly lowest
  objective in generation 0 (and a finite one), it is returned at once (``status = 2``,
  ``success = True``).

Callback: ``callback(intermediate_result: OptimizeResult)`` is scipy's convention (the
parameter must carry that name; ``x``, ``fun``, ``nit``, ``nfev``, ``population`` and
``population_f`` of the best found so far); any other callable is called as
``callback(generation, best_f, best_x)``. Either is called after every generation, generation
0 included, and stops the run by raising ``StopIteration``: the best found so far is returned
with ``status = 99`` and ``success = False``, as :func:`scipy.optimize.minimize` reports it.

All random numbers come from the ``rng`` passed in, so a given seed reproduces a run bit for
bit. Without one (``rng=None``) a new generator seeded with :data:`DEFAULT_SEED` is used, so
that the same call gives the same bits every time rather than fresh entropy.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import OptimizeResult

__all__ = [
    "DEFAULT_SEED",
    "GAOptions",
    "blx_alpha_crossover",
    "elite_indices",
    "gaussian_mutation",
    "minimize_ga",
    "tournament_selection",
]

DEFAULT_SEED = 0
"""Seed of the generator :func:`minimize_ga` uses when called without ``rng``."""

_STATUS_STALL = 0
_STATUS_MAX_GENERATIONS = 1
_STATUS_PRIOR_ACCEPTED = 2
_STATUS_CALLBACK = 99  # scipy.optimize.minimize's status for a callback's StopIteration

_MESSAGES = {
    _STATUS_STALL: "Best objective stalled within ftol for stall_generations generations.",
    _STATUS_MAX_GENERATIONS: "Maximum number of generations reached.",
    _STATUS_PRIOR_ACCEPTED: "Row 0 of the initial population has the lowest objective.",
    _STATUS_CALLBACK: "`callback` raised `StopIteration`.",
}


def _is_int(value: object) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _is_real(value: object) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)


@dataclass(frozen=True)
class GAOptions:
    """Settings of :func:`minimize_ga`; defaults for the sizes and rates are the paper's Table 3.

    ``mutation_scale`` is the standard deviation of the Gaussian mutation step as a fraction of
    the bound width (0.1: a step of 0.1 in a disengagement degree). ``blend_alpha`` is the
    BLX-alpha extension of the parents' interval on each side, as a fraction of their distance.
    ``mutation_shrink`` in [0, 1] narrows the mutation step linearly over the generations (0: no
    narrowing).
    """

    population_size: int = 10
    max_generations: int = 100
    crossover_probability: float = 0.7
    mutation_probability: float = 0.25
    elite_count: int = 1
    stall_generations: int = 20
    ftol: float = 1e-6
    mutation_scale: float = 0.1
    blend_alpha: float = 0.5
    mutation_shrink: float = 0.0

    def validate(self) -> None:
        """Raise ValueError naming the first field outside its allowed range."""
        if not _is_int(self.population_size) or self.population_size < 2:
            raise ValueError(
                f"population_size must be an integer >= 2, got {self.population_size!r}"
            )
        if not _is_int(self.max_generations) or self.max_generations < 1:
            raise ValueError(
                f"max_generations must be an integer >= 1, got {self.max_generations!r}"
            )
        for name in ("crossover_probability", "mutation_probability"):
            value = getattr(self, name)
            if not _is_real(value) or not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be a number in [0, 1], got {value!r}")
        if not _is_int(self.elite_count) or not 0 <= self.elite_count <= self.population_size - 1:
            raise ValueError(
                f"elite_count must be an integer in [0, population_size - 1] = "
                f"[0, {self.population_size - 1}], got {self.elite_count!r}"
            )
        if not _is_int(self.stall_generations) or self.stall_generations < 1:
            raise ValueError(
                f"stall_generations must be an integer >= 1, got {self.stall_generations!r}"
            )
        if not _is_real(self.ftol) or not 0.0 <= self.ftol < np.inf:
            raise ValueError(f"ftol must be a finite number >= 0, got {self.ftol!r}")
        if not _is_real(self.mutation_scale) or not 0.0 < self.mutation_scale < np.inf:
            raise ValueError(
                f"mutation_scale must be a finite number > 0, got {self.mutation_scale!r}"
            )
        if not _is_real(self.mutation_shrink) or not 0.0 <= self.mutation_shrink <= 1.0:
            raise ValueError(
                f"mutation_shrink must be a number in [0, 1], got {self.mutation_shrink!r}"
            )
        if not _is_real(self.blend_alpha) or not 0.0 <= self.blend_alpha < np.inf:
            raise ValueError(f"blend_alpha must be a finite number >= 0, got {self.blend_alpha!r}")


def _bounds_arrays(bounds: tuple[float, float], n_params: int) -> tuple[np.ndarray, np.ndarray]:
    if len(bounds) != 2:
        raise ValueError(f"bounds must be a pair (lower, upper), got {bounds!r}")
    try:
        lower = np.broadcast_to(np.asarray(bounds[0], dtype=float), (n_params,)).copy()
        upper = np.broadcast_to(np.asarray(bounds[1], dtype=float), (n_params,)).copy()
    except ValueError as exc:
        raise ValueError(
            f"bounds entries must be scalars or length-{n_params} arrays, got {bounds!r}"
        ) from exc
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)) and np.all(lower < upper)):
        raise ValueError(f"bounds must be finite with lower < upper, got {bounds!r}")
    return lower, upper


def _evaluate(objective: Callable[[np.ndarray], np.ndarray], x: np.ndarray) -> np.ndarray:
    values = np.asarray(objective(x), dtype=float)
    if values.shape != (x.shape[0],):
        raise ValueError(
            f"objective must return shape ({x.shape[0]},) for a population of shape {x.shape}, "
            f"got {values.shape}"
        )
    return np.where(np.isnan(values), np.inf, values)


# ----------------------------------------------------------------------------- operators
def tournament_selection(
    fitness: np.ndarray, n_parents: int, rng: np.random.Generator
) -> np.ndarray:
    """Indices of ``n_parents`` parents, each the better of two individuals drawn uniformly
    with replacement (binary tournament; a tie goes to the first draw)."""
    contenders = rng.integers(0, fitness.size, size=(n_parents, 2))
    first_wins = fitness[contenders[:, 0]] <= fitness[contenders[:, 1]]
    return np.where(first_wins, contenders[:, 0], contenders[:, 1])


def blx_alpha_crossover(
    a: np.ndarray,
    b: np.ndarray,
    alpha: float,
    probability: float,
    lower: np.ndarray,
    upper: np.ndarray,
    rng: np.random.Generator,
) -> np.ndarray:
    """Two children per parent pair ``(a[k], b[k])``, rows interleaved (a-child, b-child).

    A pair is crossed with ``probability``: each child's gene is drawn uniformly from the
    parents' interval widened by ``alpha`` times their distance on each side (BLX-alpha,
    Eshelman and Schaffer 1993) and clipped to the bounds. An uncrossed pair is copied.
    """
    n_pairs, n_params = a.shape
    crossed = rng.random(n_pairs) < probability
    span = np.abs(a - b)
    low = np.minimum(a, b) - alpha * span
    high = np.maximum(a, b) + alpha * span
    u = rng.random((2, n_pairs, n_params))
    blend = np.clip(low + u * (high - low), lower, upper)
    children = np.empty((2 * n_pairs, n_params))
    children[0::2] = np.where(crossed[:, None], blend[0], a)
    children[1::2] = np.where(crossed[:, None], blend[1], b)
    return children


def gaussian_mutation(
    children: np.ndarray,
    probability: float,
    step: np.ndarray | float,
    lower: np.ndarray,
    upper: np.ndarray,
    rng: np.random.Generator,
) -> np.ndarray:
    """Each gene displaced with ``probability`` by a Gaussian step of standard deviation
    ``step`` and clipped to the bounds (so the bounds themselves are reachable exactly)."""
    mutate = rng.random(children.shape) < probability
    noise = rng.standard_normal(children.shape) * step
    return np.where(mutate, np.clip(children + noise, lower, upper), children)


def elite_indices(fitness: np.ndarray, count: int) -> np.ndarray:
    """The ``count`` best individuals (stable order: the earlier of equals first)."""
    return np.argsort(fitness, kind="stable")[:count]


# ----------------------------------------------------------------------------- the run
Callback = Callable[..., object]


def _notifier(callback: Callback | None) -> Callable[[OptimizeResult], bool]:
    """Call ``callback`` in its own convention; True when it asked to stop (StopIteration)."""
    if callback is None:
        return lambda state: False
    try:
        scipy_style = set(inspect.signature(callback).parameters) == {"intermediate_result"}
    except (TypeError, ValueError):  # a callable without an introspectable signature
        scipy_style = False

    def notify(state: OptimizeResult) -> bool:
        try:
            if scipy_style:
                callback(intermediate_result=state)
            else:
                callback(state.nit, state.fun, state.x)
        except StopIteration:
            return True
        return False

    return notify


@dataclass
class _Search:
    """The state of one run: the population, the best found so far and the counts."""

    population: np.ndarray
    fitness: np.ndarray
    nfev: int
    best_x: np.ndarray | None = None
    best_f: float = np.inf
    history: list[float] = field(default_factory=list)  # the best of each generation
    best_so_far: list[float] = field(default_factory=list)  # the best found, per generation

    def record(self) -> None:
        """Note this generation's best; keep it if it beats the best found so far."""
        index = int(np.argmin(self.fitness))
        value = float(self.fitness[index])
        self.history.append(value)
        if self.best_x is None or value < self.best_f:
            self.best_f = value
            self.best_x = self.population[index].copy()
        self.best_so_far.append(self.best_f)

    def intermediate(self, nit: int) -> OptimizeResult:
        return OptimizeResult(
            x=self.best_x.copy(),
            fun=self.best_f,
            nit=nit,
            nfev=self.nfev,
            population=self.population.copy(),
            population_f=self.fitness.copy(),
        )

    def result(self, status: int, nit: int, early_exit: bool = False) -> OptimizeResult:
        return OptimizeResult(
            x=self.best_x.copy(),
            fun=self.best_f,
            nfev=self.nfev,
            nit=nit,
            success=status not in (_STATUS_MAX_GENERATIONS, _STATUS_CALLBACK),
            status=status,
            message=_MESSAGES[status],
            history_best=np.asarray(self.history),
            early_exit=early_exit,
            population=self.population.copy(),
            population_f=self.fitness.copy(),
        )


def _seed_rows(
    initial_population: np.ndarray | None,
    n_params: int,
    size: int,
    lower: np.ndarray,
    upper: np.ndarray,
    early_exit_if_first_best: bool,
) -> np.ndarray:
    """The given rows of generation 0, checked (shape, bounds)."""
    if initial_population is None:
        if early_exit_if_first_best:
            raise ValueError("early_exit_if_first_best requires an initial_population")
        return np.empty((0, n_params))
    seeds = np.array(initial_population, dtype=float, ndmin=2)
    if seeds.ndim != 2 or seeds.shape[1] != n_params or not 1 <= seeds.shape[0] <= size:
        raise ValueError(
            f"initial_population must have shape (k, {n_params}) with 1 <= k <= "
            f"population_size = {size}, got {np.shape(initial_population)}"
        )
    if not np.all((seeds >= lower) & (seeds <= upper)):
        raise ValueError("initial_population has values outside bounds")
    return seeds


def _generation(
    search: _Search,
    objective: Callable[[np.ndarray], np.ndarray],
    generation: int,
    options: GAOptions,
    lower: np.ndarray,
    upper: np.ndarray,
    rng: np.random.Generator,
) -> None:
    """Replace the population by the next: elites, then selected, crossed, mutated children."""
    population, fitness = search.population, search.fitness
    n_children = options.population_size - options.elite_count
    n_pairs = (n_children + 1) // 2
    elites = elite_indices(fitness, options.elite_count)
    parents = tournament_selection(fitness, 2 * n_pairs, rng)
    children = blx_alpha_crossover(
        population[parents[0::2]],
        population[parents[1::2]],
        options.blend_alpha,
        options.crossover_probability,
        lower,
        upper,
        rng,
    )[:n_children]
    parents = parents[:n_children]
    shrink = 1.0 - options.mutation_shrink * (generation - 1) / options.max_generations
    step = options.mutation_scale * (upper - lower) * shrink
    children = gaussian_mutation(children, options.mutation_probability, step, lower, upper, rng)

    # Only children that differ from their parent are evaluated; the others keep its value.
    children_f = fitness[parents].copy()
    changed = np.any(children != population[parents], axis=1)
    if np.any(changed):
        children_f[changed] = _evaluate(objective, children[changed])
        search.nfev += int(np.count_nonzero(changed))
    search.population = np.vstack([population[elites], children])
    search.fitness = np.concatenate([fitness[elites], children_f])


def _stalled(search: _Search, generation: int, options: GAOptions) -> bool:
    """The best found has not improved by more than ftol over stall_generations."""
    if generation < options.stall_generations:
        return False
    reference = search.best_so_far[generation - options.stall_generations]
    return bool(
        np.isfinite(reference) and reference - search.best_f <= options.ftol * abs(reference)
    )


def minimize_ga(
    objective: Callable[[np.ndarray], np.ndarray],
    n_params: int,
    rng: np.random.Generator | None = None,
    bounds: tuple[float, float] = (0.0, 1.0),
    options: GAOptions = GAOptions(),  # noqa: B008 - frozen, immutable default
    initial_population: np.ndarray | None = None,
    early_exit_if_first_best: bool = False,
    callback: Callback | None = None,
) -> OptimizeResult:
    """Minimise a batched ``objective`` over a box with a real-coded genetic algorithm.

    Parameters
    ----------
    objective
        Maps a ``(m, n_params)`` population to its ``(m,)`` objective values in one call.
    n_params
        Number of parameters (genes) per individual.
    rng
        Source of every random draw; None: ``numpy.random.default_rng(DEFAULT_SEED)``.
    bounds
        ``(lower, upper)``, scalars or arrays of length ``n_params``; ``lower < upper``.
    options
        Algorithm settings, validated on entry.
    initial_population
        ``(k, n_params)`` rows (``k <= population_size``) placed first in generation 0, within
        ``bounds``; the remaining rows are drawn uniformly in ``bounds``.
    early_exit_if_first_best
        Return row 0 of ``initial_population`` after generation 0 if its objective is the
        weakly lowest of that generation (the paper's a-priori healthy-state rule).
    callback
        ``callback(intermediate_result)`` (scipy's convention, an OptimizeResult) or
        ``callback(generation, best_f, best_x)``, after each generation, generation 0
        included, with the best found so far; raising StopIteration stops the run.

    Returns
    -------
    OptimizeResult
        ``x``, ``fun`` (best found), ``nfev`` (individuals sent to ``objective``), ``nit``
        (generations run after generation 0), ``success``, ``status``, ``message``,
        ``history_best`` (best objective of the population in each generation, generation 0
        first; non-increasing when ``elite_count >= 1``), ``early_exit``, ``population`` and
        ``population_f`` (the last generation, NaN values shown as ``inf``).
    """
    options.validate()
    if not _is_int(n_params) or n_params < 1:
        raise ValueError(f"n_params must be an integer >= 1, got {n_params!r}")
    if rng is None:
        rng = np.random.default_rng(DEFAULT_SEED)
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator or None, got {type(rng).__name__}")
    lower, upper = _bounds_arrays(bounds, n_params)
    size = options.population_size
    seeds = _seed_rows(
        initial_population, n_params, size, lower, upper, early_exit_if_first_best
    )
    random_rows = lower + rng.random((size - seeds.shape[0], n_params)) * (upper - lower)
    population = np.vstack([seeds, random_rows])
    search = _Search(population, _evaluate(objective, population), size)
    search.record()
    notify = _notifier(callback)
    if notify(search.intermediate(0)):
        return search.result(_STATUS_CALLBACK, 0)

    fitness = search.fitness
    if early_exit_if_first_best and np.isfinite(fitness[0]) and fitness[0] <= fitness.min():
        search.best_x, search.best_f = population[0].copy(), float(fitness[0])
        return search.result(_STATUS_PRIOR_ACCEPTED, 0, early_exit=True)

    for generation in range(1, options.max_generations + 1):
        _generation(search, objective, generation, options, lower, upper, rng)
        search.record()
        if notify(search.intermediate(generation)):
            return search.result(_STATUS_CALLBACK, generation)
        if _stalled(search, generation, options):
            return search.result(_STATUS_STALL, generation)
    return search.result(_STATUS_MAX_GENERATIONS, options.max_generations)
