"""The sine couplings as half-size products (integration.SineSplit) and the slab sides as
products over all slabs (integration.SlabBlocks).

Self-consistency checks (the code against itself): the split products equal the dense
matrix products of the same shapes, the blocks the per-point loop; the physics checks of
the model run through both.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from cmdea import integration, tiled, track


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


def test_the_slabs_of_the_model_share_their_shapes(smooth_model):
    """Every slab carries its pads and mortar points at the same places: the blocks serve."""
    data = smooth_model._data
    assert data.pad_blocks.exact and data.ca_blocks.exact


@pytest.mark.parametrize("n_batch", [1, 3])
@pytest.mark.parametrize("coupling", ["pads", "mortar"])
def test_slab_blocks_equal_the_per_point_loop(smooth_model, coupling, n_batch):
    """Self-consistency: the slab side by the blocks' two products equals the per-point loop
    (forces at the points and the slabs' modal forces) to 1e-12."""
    data = smooth_model._data
    if coupling == "pads":
        point_slab, shapes, blocks, sign, kept = (
            data.pad_slab, data.pad_slab_shapes, data.pad_blocks, 1.0, False
        )
    else:
        point_slab, shapes, blocks, sign, kept = (
            data.ca_slab, data.ca_slab_shapes, data.ca_blocks, -1.0, True
        )
    n_slabs = smooth_model.geometry.slabs
    nm = data.n_slab_modes
    rng = np.random.default_rng(5)
    other = rng.standard_normal((point_slab.size, n_batch))
    slab_modal = rng.standard_normal((nm, n_slabs * n_batch))
    keep = rng.uniform(0.0, 1.0, (point_slab.size, n_batch))
    results = []
    for b in (blocks, integration.no_blocks()):
        points, modal = other.copy(), slab_modal.copy()
        a_slab = np.zeros((n_slabs * nm, n_batch))
        scratch = np.zeros((b.shapes.shape[0], n_slabs * n_batch))
        integration._slab_side(points, modal, keep, sign, kept, point_slab, shapes, b, scratch,
                               a_slab)
        results.append((points, a_slab))
    (p_blocks, a_blocks), (p_loop, a_loop) = results
    assert np.abs(p_blocks - p_loop).max() <= 1e-12 * np.abs(p_loop).max()
    assert np.abs(a_blocks - a_loop).max() <= 1e-12 * np.abs(a_loop).max()
    # and the loop against the dense matrix of the slab shapes, written out here
    dense = np.zeros((point_slab.size, n_slabs * nm))
    for i, j in enumerate(point_slab):
        dense[i, j * nm : (j + 1) * nm] = shapes[i]
    slab_dofs = slab_modal.reshape(nm, n_slabs, n_batch).transpose(1, 0, 2).reshape(-1, n_batch)
    force = sign * (other - dense @ slab_dofs) * (keep if kept else 1.0)
    assert np.abs(p_loop - force).max() <= 1e-12 * np.abs(force).max()
    assert np.abs(a_loop - sign * dense.T @ force).max() <= 1e-12 * np.abs(a_loop).max()


def test_slabs_of_other_layouts_fall_back_to_the_loop():
    """Unequal point counts, points out of slab order or other shapes: no blocks."""
    shapes = np.tile(np.arange(1.0, 4.0), (6, 1))  # 6 points, 3 modes, all alike
    assert integration.slab_blocks(np.repeat(np.arange(3), 2), shapes, 3).exact
    assert not integration.slab_blocks(np.array([0, 0, 0, 1, 2, 2]), shapes, 3).exact
    assert not integration.slab_blocks(np.array([0, 1, 0, 1, 2, 2]), shapes, 3).exact
    other = shapes.copy()
    other[3, 1] *= 1.0 + 1e-9
    assert not integration.slab_blocks(np.repeat(np.arange(3), 2), other, 3).exact


@pytest.mark.parametrize("n_batch", [1, 3])
@pytest.mark.parametrize("coupling", ["pads", "mortar"])
def test_one_pass_coupling_equals_the_dense_products(smooth_model, coupling, n_batch):
    """Self-consistency: the one-pass coupling of a split sine side and a blocked slab side
    (integration._split_block_coupling) equals the dense shapes written out here:
    F = sign (S r - P s) [x keep], a_slab += sign P^T F, a_other += other_sign S^T F."""
    data = smooth_model._data
    if coupling == "pads":
        shapes, split, point_slab, slab_shapes, blocks = (
            data.pad_rail_shapes, data.rail_split, data.pad_slab, data.pad_slab_shapes,
            data.pad_blocks,
        )
        sign, kept, other_sign = 1.0, False, -1.0
    else:
        shapes, split, point_slab, slab_shapes, blocks = (
            data.support_shapes, data.support_split, data.ca_slab, data.ca_slab_shapes,
            data.ca_blocks,
        )
        sign, kept, other_sign = -1.0, True, 1.0
    assert split.exact and blocks.exact
    n_slabs = smooth_model.geometry.slabs
    nm = data.n_slab_modes
    n_points, n_modes = shapes.shape
    rng = np.random.default_rng(11)
    modal = rng.standard_normal((n_modes, n_batch))
    slab_modal = rng.standard_normal((nm, n_slabs * n_batch))
    keep = rng.uniform(0.0, 1.0, (n_points, n_batch))
    a_slab0 = rng.standard_normal((n_slabs * nm, n_batch))
    a_other0 = rng.standard_normal((n_modes, n_batch))
    a_slab, a_other = a_slab0.copy(), a_other0.copy()
    integration._split_block_coupling(
        modal.copy(), split, integration.make_split_work(split, n_batch), blocks,
        np.zeros((blocks.shapes.shape[0], n_slabs * n_batch)), slab_modal.copy(), keep, sign,
        kept, a_slab, a_other, other_sign,
    )
    dense = np.zeros((n_points, n_slabs * nm))
    for i, j in enumerate(point_slab):
        dense[i, j * nm : (j + 1) * nm] = slab_shapes[i]
    slab_dofs = slab_modal.reshape(nm, n_slabs, n_batch).transpose(1, 0, 2).reshape(-1, n_batch)
    force = sign * (shapes @ modal - dense @ slab_dofs) * (keep if kept else 1.0)
    want_slab = a_slab0 + sign * dense.T @ force
    want_other = a_other0 + other_sign * shapes.T @ force
    assert np.abs(a_slab - want_slab).max() <= 1e-12 * np.abs(want_slab).max()
    assert np.abs(a_other - want_other).max() <= 1e-12 * np.abs(want_other).max()


def test_single_precision_sine_products_stay_within_their_rounding(rough_model):
    """``precision="single"``: the four sine products in float32, the rest in double. A
    self-consistency check against the double-precision pass (which the physics checks
    cover): another computation (the bits differ), within the rounding of float32 products
    (measured 4e-7 of the maximum for one member and 1.5e-6 for a batch of ten on the bench's
    track; bound 1e-5, where a wrong fold, sign or half would be of order 1), the same bits
    from the same inputs, and the double path untouched."""
    from cmdea.model import ModelError

    rng = np.random.default_rng(3)
    n = rough_model.geometry.n_units
    damage = np.where(rng.random((3, n)) < 0.3, rng.random((3, n)), 0.0)
    double = rough_model.simulate(damage).wheel_acceleration
    single = rough_model.simulate(damage, precision="single").wheel_acceleration
    scale = np.abs(double).max()
    assert 0 < np.abs(single - double).max() <= 1e-5 * scale
    assert np.array_equal(single, rough_model.simulate(damage, precision="single")
                          .wheel_acceleration)
    assert np.array_equal(double, rough_model.simulate(damage).wheel_acceleration)
    data = rough_model._kernel_data_in("single")
    assert data.rail_split.odd.dtype == np.float32 and data.support_split.even_t.dtype == np.float32
    assert rough_model._data.rail_split.odd.dtype == np.float64
    # The single blocks are the double ones rounded, all four row-major as the double ones
    # (the tiled products read a block's transpose: integration._to_points).
    for name in ("odd", "even", "odd_t", "even_t"):
        for split in ("rail_split", "support_split"):
            block = getattr(getattr(data, split), name)
            exact = getattr(getattr(rough_model._data, split), name)
            assert block.flags.c_contiguous and exact.flags.c_contiguous
            assert np.array_equal(block, exact.astype(np.float32))
    with pytest.raises(ModelError, match="^precision: 'half' is not one of double, single"):
        rough_model.simulate(damage, precision="half")


def _split_products(shapes, shapes_t, split, modal, points):
    """The split's products to the points and back for a batch (its columns)."""
    n_batch = modal.shape[1]
    to_points = np.zeros((shapes.shape[0], n_batch))
    to_modes = np.zeros((shapes.shape[1], n_batch))
    integration._to_points(shapes, split, np.ascontiguousarray(modal), to_points,
                           integration.make_split_work(split, n_batch))
    integration._to_modes(shapes_t, split, np.ascontiguousarray(points), to_modes,
                          integration.make_split_work(split, n_batch))
    return to_points, to_modes


@pytest.mark.parametrize("precision", ["single", "double"])
def test_a_member_of_a_batch_gets_the_bits_it_gets_in_any_other_batch(rough_model, precision):
    """The split products of a batch (``_to_points``, ``_to_modes``: the kernel's calls of the
    four blocks, through the tiled product of cmdea.tiled) sum every term in order with one
    fused multiply-add, so a member's bits do not depend on the batch it is simulated in:
    batches of two to thirteen give each member what a batch of two made of it and another
    gives it, and what it gets alone, in double and in single precision.
    Self-consistency; checked on the products rather than on whole passes, which would compile
    the time-step loop once more."""
    rng = np.random.default_rng(11)
    data = rough_model._data
    for name, shapes, shapes_t in (
            ("rail_split", data.pad_rail_shapes, data.pad_rail_shapes_t),
            ("support_split", data.support_shapes, data.support_shapes_t)):
        split = getattr(data, name)
        assert split.exact
        if precision == "single":
            split = integration.single_precision_split(split)
        modal = rng.standard_normal((shapes.shape[1], 13))
        points = rng.standard_normal((shapes.shape[0], 13))

        def products(columns, shapes=shapes, shapes_t=shapes_t, split=split, modal=modal,
                     points=points):
            return _split_products(shapes, shapes_t, split, modal[:, columns],
                                   points[:, columns])

        pairs = [products([j, (j + 1) % 13]) for j in range(13)]
        for n_batch in range(2, 14):
            to_points, to_modes = products(list(range(n_batch)))
            for j in range(n_batch):
                assert np.array_equal(to_points[:, j], pairs[j][0][:, 0]), (name, n_batch, j)
                assert np.array_equal(to_modes[:, j], pairs[j][1][:, 0]), (name, n_batch, j)
        exact = shapes @ modal[:, :1]  # the products are the shapes', to float32's rounding
        alone = products([0])
        assert np.abs(alone[0] - exact).max() <= 1e-5 * np.abs(exact).max()
        assert np.array_equal(alone[0][:, 0], pairs[0][0][:, 0])
        assert np.array_equal(alone[1][:, 0], pairs[0][1][:, 0])


@njit
def _numba_dot(a, b, out):  # pragma: no cover - compiled
    """numba's own np.dot with an output (reference counting on), as the kernel called it."""
    if b.shape[1] == 1:
        np.dot(a, b.reshape(b.shape[0]), out.reshape(out.shape[0]))
    else:
        np.dot(a, b, out)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("order", ["C", "F"])
@pytest.mark.parametrize("shape", [(80, 80), (160, 40), (40, 160), (10, 8), (8, 20), (1, 7)])
@pytest.mark.parametrize("n_batch", [1, 2, 9])
def test_the_kernels_blas_call_gives_numbas_np_dot_bits(dtype, order, shape, n_batch):
    """Self-consistency: the kernel's product (integration._matmul, compiled without reference
    counting, through its own call of numba's BLAS lowering) gives the bits of numba's
    np.dot(a, b, out), for the kernel's sine and slab block sizes and a one-row block, both
    storages, one member (gemv) and batches (gemm)."""
    rng = np.random.default_rng(11)
    a = np.asarray(rng.standard_normal(shape).astype(dtype), order=order)
    b = rng.standard_normal((shape[1], n_batch)).astype(dtype)
    ours = np.full((shape[0], n_batch), np.nan, dtype)
    reference = np.full((shape[0], n_batch), np.nan, dtype)
    integration._matmul(a, b, ours)
    _numba_dot(a, b, reference)
    assert np.array_equal(ours, reference)
    assert np.allclose(ours, a.astype(np.float64) @ b, rtol=0.0,
                       atol=1e-5 * np.abs(a).sum(axis=1).max() * np.abs(b).max())


def test_every_kernel_is_compiled_without_reference_counting():
    """Every compiled function of the kernel, and of its tiled products, runs without numba's
    reference counting (the atomic counts cost a quarter of a one-member pass;
    integration.KERNEL)."""
    kernels = [f for f in vars(integration).values() if hasattr(f, "targetoptions")]
    assert len(kernels) >= 16
    tiles = list(tiled._TILES.values())
    kernels += [f for f in vars(tiled).values() if hasattr(f, "targetoptions")] + tiles
    assert len(tiles) == 13 and len(kernels) >= 16 + 13 + 3
    assert [f.__name__ for f in kernels if f.targetoptions.get("_nrt", True)] == []
