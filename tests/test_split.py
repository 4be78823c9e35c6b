"""The sine couplings as half-size products (integration.SineSplit).

Self-consistency checks (the code against itself): the split products equal the dense
matrix products of the same shapes; the physics checks of the model run through the split.
"""

from __future__ import annotations

import numpy as np
import pytest

from cmdea import integration, track


@pytest.mark.parametrize("n_batch", [1, 3])
@pytest.mark.parametrize("coupling", ["rail", "support"])
def test_split_products_equal_dense(smooth_model, coupling, n_batch):
    """Self-consistency: S r and S^T f by the split equal the dense products to 1e-12."""
    data = smooth_model._data
    if coupling == "rail":
        shapes, shapes_t, split = data.pad_rail_shapes, data.pad_rail_shapes_t, data.rail_split
    else:
        shapes, shapes_t, split = data.support_shapes, data.support_shapes_t, data.support_split
    assert split.exact
    rng = np.random.default_rng(3)
    n_points, n_modes = shapes.shape
    sw = integration.make_split_work(split, n_batch)
    modal = rng.standard_normal((n_modes, n_batch))
    points = np.zeros((n_points, n_batch))
    integration._to_points(shapes, split, modal, points, sw)
    dense = shapes @ modal
    assert np.abs(points - dense).max() <= 1e-12 * np.abs(dense).max()
    f = rng.standard_normal((n_points, n_batch))
    back = np.zeros((n_modes, n_batch))
    integration._to_modes(shapes_t, split, f, back, sw)
    dense_t = shapes_t @ f
    assert np.abs(back - dense_t).max() <= 1e-12 * np.abs(dense_t).max()


def test_rail_modes_above_the_pad_count_fold(smooth_model):
    """The automatic rail-mode count exceeds the pad count: the fold is exercised."""
    assert smooth_model.n_rail > len(smooth_model.pad_x)
    assert smooth_model._data.rail_split.exact


@pytest.mark.parametrize(
    "x_shift, n_points", [(0.1, 40), (0.0, 41)], ids=["off midpoints", "odd count"]
)
def test_other_geometry_falls_back_to_dense(x_shift, n_points):
    """Points not at (i + 1/2) dx, or an odd count: the dense products serve."""
    length = 26.0
    x = (np.arange(n_points) + 0.5 + x_shift) * length / n_points
    shapes = track.rail_mode_shapes(x, 60, length, 60.64)
    assert not integration.sine_split(shapes, x, length).exact


def test_split_rebuilds_the_shapes():
    """Self-consistency: the fold and mirror rebuild every mode, the vanishing ones too."""
    length, n_points = 26.0, 40
    x = (np.arange(n_points) + 0.5) * length / n_points
    shapes = track.rail_mode_shapes(x, 170, length, 60.64)  # modes up to 4N + 10
    split = integration.sine_split(shapes, x, length)
    assert split.exact
    rebuilt = integration.dense_from_split(split, n_points)
    assert np.abs(rebuilt - shapes).max() <= 1e-12 * np.abs(shapes).max()
