"""Tests of the real-coded genetic algorithm in cmdea.ga."""

from __future__ import annotations

import numpy as np
import pytest

from cmdea.ga import GAOptions, minimize_ga


def bowl(centre: np.ndarray):
    """Quadratic bowl with its minimum 0 at ``centre``, batched over rows."""
    centre = np.asarray(centre, dtype=float)

    def objective(x: np.ndarray) -> np.ndarray:
        return np.sum((x - centre) ** 2, axis=1)

    return objective


class CountingObjective:
    """Wraps an objective and records the size of every batch it is sent."""

    def __init__(self, objective):
        self.objective = objective
        self.batches: list[int] = []

    def __call__(self, x: np.ndarray) -> np.ndarray:
        assert x.ndim == 2
        self.batches.append(x.shape[0])
        return self.objective(x)


CENTRE_2D = np.array([0.35, 0.8])
CENTRE_5D = np.array([0.1, 0.9, 0.5, 0.3, 0.7])


@pytest.mark.parametrize("seed", range(10))
def test_2d_bowl_with_paper_budget(seed: int) -> None:
    # Paper Table 3 budget (population 10, 100 generations), default stall rule.
    # Measured worst error over seeds 0-49: 4.0e-3 per coordinate.
    result = minimize_ga(bowl(CENTRE_2D), 2, np.random.default_rng(seed))
    assert np.max(np.abs(result.x - CENTRE_2D)) < 1e-2
    assert result.fun == pytest.approx(np.sum((result.x - CENTRE_2D) ** 2))
    assert np.all((result.x >= 0.0) & (result.x <= 1.0))


@pytest.mark.parametrize("seed", range(5))
def test_5d_bowl_with_larger_budget(seed: int) -> None:
    # Population 20, 300 generations, stall rule off. Measured worst error over seeds 0-19:
    # 7.3e-3 per coordinate.
    options = GAOptions(population_size=20, max_generations=300, stall_generations=300)
    result = minimize_ga(bowl(CENTRE_5D), 5, np.random.default_rng(seed), options=options)
    assert np.max(np.abs(result.x - CENTRE_5D)) < 2e-2
    assert result.nit == 300
    assert not result.success
    assert result.status == 1


def test_early_exit_when_first_row_is_best() -> None:
    options = GAOptions()
    counter = CountingObjective(bowl([0.0, 0.0]))
    result = minimize_ga(
        counter,
        2,
        np.random.default_rng(0),
        options=options,
        initial_population=np.array([[0.0, 0.0]]),
        early_exit_if_first_best=True,
    )
    assert result.early_exit
    assert result.success
    assert result.nit == 0
    np.testing.assert_array_equal(result.x, [0.0, 0.0])
    assert result.fun == 0.0
    assert result.nfev == options.population_size
    assert counter.batches == [options.population_size]
    assert result.history_best.shape == (1,)
    np.testing.assert_array_equal(result.population[0], [0.0, 0.0])


def test_no_early_exit_when_minimum_is_elsewhere() -> None:
    result = minimize_ga(
        bowl(CENTRE_2D),
        2,
        np.random.default_rng(0),
        initial_population=np.array([[0.0, 0.0]]),
        early_exit_if_first_best=True,
    )
    assert not result.early_exit
    assert result.nit > 0
    assert result.nfev > GAOptions().population_size
    assert np.max(np.abs(result.x - CENTRE_2D)) < 1e-2


def test_initial_population_rows_are_placed_first() -> None:
    seeds = np.array([[0.0, 0.0], [1.0, 1.0]])
    seen: list[np.ndarray] = []

    def objective(x: np.ndarray) -> np.ndarray:
        seen.append(x.copy())
        return np.sum(x, axis=1)

    minimize_ga(
        objective,
        2,
        np.random.default_rng(3),
        options=GAOptions(max_generations=1),
        initial_population=seeds,
    )
    np.testing.assert_array_equal(seen[0][:2], seeds)
    assert seen[0].shape == (10, 2)


def test_same_seed_same_result_bit_for_bit() -> None:
    options = GAOptions(population_size=12, max_generations=60)
    runs = [
        minimize_ga(bowl(CENTRE_5D), 5, np.random.default_rng(42), options=options)
        for _ in range(2)
    ]
    a, b = runs
    np.testing.assert_array_equal(a.x, b.x)
    assert a.fun == b.fun
    np.testing.assert_array_equal(a.history_best, b.history_best)
    np.testing.assert_array_equal(a.population, b.population)
    assert a.nfev == b.nfev and a.nit == b.nit


def test_different_seeds_different_populations() -> None:
    options = GAOptions(max_generations=5)
    a = minimize_ga(bowl(CENTRE_2D), 2, np.random.default_rng(1), options=options)
    b = minimize_ga(bowl(CENTRE_2D), 2, np.random.default_rng(2), options=options)
    assert not np.array_equal(a.population, b.population)


def test_whole_population_in_one_call_and_honest_nfev() -> None:
    options = GAOptions(stall_generations=1000)
    counter = CountingObjective(bowl(CENTRE_2D))
    result = minimize_ga(counter, 2, np.random.default_rng(7), options=options)
    assert len(counter.batches) <= options.max_generations + 1
    assert counter.batches[0] == options.population_size
    # Elites are never sent again: later batches hold at most P - elite_count rows.
    assert max(counter.batches[1:]) <= options.population_size - options.elite_count
    assert result.nfev == sum(counter.batches)
    assert result.nit == options.max_generations


def test_history_best_non_increasing_with_elitism() -> None:
    for seed in range(5):
        result = minimize_ga(
            bowl(CENTRE_5D),
            5,
            np.random.default_rng(seed),
            options=GAOptions(max_generations=80, stall_generations=1000),
        )
        history = result.history_best
        assert history.shape == (result.nit + 1,)
        assert np.all(np.diff(history) <= 0.0)
        assert history[-1] == result.fun


def test_stall_stops_a_flat_objective() -> None:
    options = GAOptions(stall_generations=5)
    result = minimize_ga(lambda x: np.ones(len(x)), 3, np.random.default_rng(0), options=options)
    assert result.success
    assert result.status == 0
    assert result.nit == 5


def test_callback_receives_every_generation() -> None:
    calls: list[tuple[int, float]] = []

    def callback(generation: int, best_f: float, best_x: np.ndarray) -> None:
        assert best_x.shape == (2,)
        calls.append((generation, best_f))

    result = minimize_ga(
        bowl(CENTRE_2D),
        2,
        np.random.default_rng(0),
        options=GAOptions(max_generations=15, stall_generations=1000),
        callback=callback,
    )
    assert [g for g, _ in calls] == list(range(16))
    assert calls[-1][1] == result.fun


def test_nan_objective_values_rank_last() -> None:
    def objective(x: np.ndarray) -> np.ndarray:
        values = np.sum((x - CENTRE_2D) ** 2, axis=1)
        return np.where(x[:, 0] > 0.9, np.nan, values)

    result = minimize_ga(objective, 2, np.random.default_rng(0))
    assert np.isfinite(result.fun)
    assert np.max(np.abs(result.x - CENTRE_2D)) < 1e-2


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("population_size", 1),
        ("crossover_probability", -0.1),
        ("crossover_probability", 1.5),
        ("mutation_probability", -0.1),
        ("mutation_probability", 1.5),
        ("max_generations", 0),
        ("elite_count", 10),
        ("elite_count", -1),
        ("stall_generations", 0),
        ("ftol", -1.0),
        ("mutation_scale", 0.0),
        ("mutation_shrink", 1.5),
        ("blend_alpha", -0.5),
    ],
)
def test_options_validate_names_the_field(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        GAOptions(**{field: value}).validate()


def test_default_options_are_valid_and_paper_values() -> None:
    options = GAOptions()
    options.validate()
    assert options.population_size == 10
    assert options.max_generations == 100
    assert options.crossover_probability == 0.7
    assert options.mutation_probability == 0.25


def test_minimize_ga_validates_options() -> None:
    with pytest.raises(ValueError, match="population_size"):
        minimize_ga(bowl(CENTRE_2D), 2, np.random.default_rng(0), options=GAOptions(1))


def test_bad_inputs_raise() -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="initial_population"):
        minimize_ga(bowl(CENTRE_2D), 2, rng, initial_population=np.zeros((1, 3)))
    with pytest.raises(ValueError, match="outside bounds"):
        minimize_ga(bowl(CENTRE_2D), 2, rng, initial_population=np.array([[0.0, 2.0]]))
    with pytest.raises(ValueError, match="initial_population"):
        minimize_ga(bowl(CENTRE_2D), 2, rng, early_exit_if_first_best=True)
    with pytest.raises(ValueError, match="objective must return"):
        minimize_ga(lambda x: np.zeros(3), 2, rng)
    with pytest.raises(ValueError, match="bounds"):
        minimize_ga(bowl(CENTRE_2D), 2, rng, bounds=(1.0, 0.0))
    with pytest.raises(TypeError, match="rng"):
        minimize_ga(bowl(CENTRE_2D), 2, 0)  # type: ignore[arg-type]


def test_without_rng_a_fixed_seed_gives_the_same_bits() -> None:
    from cmdea.ga import DEFAULT_SEED

    options = GAOptions(max_generations=20)
    a = minimize_ga(bowl(CENTRE_2D), 2, options=options)
    b = minimize_ga(bowl(CENTRE_2D), 2, None, options=options)
    seeded = minimize_ga(bowl(CENTRE_2D), 2, np.random.default_rng(DEFAULT_SEED), options=options)
    for run in (b, seeded):
        np.testing.assert_array_equal(a.population, run.population)
        np.testing.assert_array_equal(a.history_best, run.history_best)
        assert a.fun == run.fun and a.nfev == run.nfev


def test_scipy_style_callback_receives_an_optimize_result_and_stops_the_run() -> None:
    seen: list[tuple[int, float, int]] = []

    def callback(intermediate_result) -> None:
        assert intermediate_result.x.shape == (2,)
        assert intermediate_result.population.shape == (10, 2)
        seen.append((intermediate_result.nit, intermediate_result.fun, intermediate_result.nfev))
        if intermediate_result.nit == 7:
            raise StopIteration

    counter = CountingObjective(bowl(CENTRE_2D))
    result = minimize_ga(
        counter,
        2,
        np.random.default_rng(0),
        options=GAOptions(max_generations=50, stall_generations=1000),
        callback=callback,
    )
    assert [g for g, _, _ in seen] == list(range(8))
    assert result.nit == 7 and result.status == 99 and not result.success
    assert "StopIteration" in result.message
    assert result.fun == seen[-1][1] and result.nfev == seen[-1][2] == sum(counter.batches)
    assert result.history_best.shape == (8,)
    # The generations before the stop are those of an unstopped run with the same seed.
    full = minimize_ga(
        bowl(CENTRE_2D), 2, np.random.default_rng(0),
        options=GAOptions(max_generations=50, stall_generations=1000),
    )
    np.testing.assert_array_equal(result.history_best, full.history_best[:8])


def test_positional_callback_can_stop_the_run_too() -> None:
    def callback(generation: int, best_f: float, best_x: np.ndarray) -> None:
        if generation == 0:
            raise StopIteration

    counter = CountingObjective(bowl(CENTRE_2D))
    result = minimize_ga(counter, 2, np.random.default_rng(0), callback=callback)
    assert result.nit == 0 and result.status == 99
    assert counter.batches == [GAOptions().population_size]


def test_blend_alpha_widens_the_children_interval() -> None:
    from cmdea.ga import blx_alpha_crossover

    a = np.full((2000, 1), 0.4)
    b = np.full((2000, 1), 0.6)
    lower, upper = np.zeros(1), np.ones(1)
    narrow = blx_alpha_crossover(a, b, 0.0, 1.0, lower, upper, np.random.default_rng(0))
    wide = blx_alpha_crossover(a, b, 0.5, 1.0, lower, upper, np.random.default_rng(0))
    assert narrow.min() >= 0.4 and narrow.max() <= 0.6
    # alpha = 0.5: drawn uniformly from [0.3, 0.7], half of the children outside [0.4, 0.6].
    outside = np.mean((wide < 0.4) | (wide > 0.6))
    assert 0.45 < outside < 0.55 and wide.min() >= 0.3 and wide.max() <= 0.7
    uncrossed = blx_alpha_crossover(a, b, 0.5, 0.0, lower, upper, np.random.default_rng(0))
    np.testing.assert_array_equal(uncrossed[0::2], a)
    np.testing.assert_array_equal(uncrossed[1::2], b)


def test_blend_alpha_changes_the_run() -> None:
    runs = [
        minimize_ga(bowl(CENTRE_2D), 2, np.random.default_rng(3),
                    options=GAOptions(max_generations=10, blend_alpha=alpha))
        for alpha in (0.0, 0.5)
    ]
    assert not np.array_equal(runs[0].population, runs[1].population)


def test_tournament_mutation_and_elitism_operators() -> None:
    from cmdea.ga import elite_indices, gaussian_mutation, tournament_selection

    fitness = np.array([3.0, 1.0, 2.0, 1.0])
    parents = tournament_selection(fitness, 1000, np.random.default_rng(0))
    # The worst individual wins only against itself: a quarter of its draws, squared.
    assert 0.03 < np.mean(parents == 0) < 0.1
    np.testing.assert_array_equal(elite_indices(fitness, 2), [1, 3])
    x = np.full((50, 3), 0.5)
    lower, upper = np.zeros(3), np.ones(3)
    rng = np.random.default_rng(0)
    np.testing.assert_array_equal(gaussian_mutation(x, 0.0, 0.1, lower, upper, rng), x)
    moved = gaussian_mutation(x, 1.0, 10.0, lower, upper, rng)
    assert np.all((moved >= 0) & (moved <= 1)) and np.any(moved == 0) and np.any(moved == 1)
