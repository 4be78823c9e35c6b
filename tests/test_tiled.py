"""The register-tiled products (cmdea.tiled) against exact arithmetic.

Each element of ``tiled.matmul`` is defined as its terms summed in the order of k with one
fused multiply-add each (one rounding per term). The reference here computes that from
Python's exact rationals (fractions.Fraction), rounding each partial sum correctly to the
dtype, so it shares no code with the tiles: every tile shape (1, 2 and 4 vectors of rows,
1 to 6 columns), the scalar rows beyond the vectors and the split of a batch into column
groups must give exactly those bits.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from numba.core.errors import TypingError

from cmdea import tiled


def _rounded(exact: Fraction, dtype) -> np.floating:
    """``exact`` rounded to the nearest value of ``dtype`` (ties to even)."""
    double = float(exact)  # int / int: correctly rounded to float64
    if dtype == np.float64:
        return np.float64(double)
    near = np.float32(double)
    if float(near) == double:
        return near
    # Rounding twice errs only where the float64 lies on a float32 midpoint: decide there.
    other = np.nextafter(near, np.float32(np.inf if double > float(near) else -np.inf))
    if double != (float(near) + float(other)) / 2:
        return near
    low, high = sorted((near, other))
    if exact != Fraction(double):
        return high if exact > Fraction(double) else low
    return low if int(np.array(low).view(np.uint32)) % 2 == 0 else high


def _fused_in_order(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """c = a @ x, each element fma(a[i, k], x[k, j], partial) for k = 0, 1, ..., from 0."""
    dtype = a.dtype.type
    c = np.zeros((a.shape[0], x.shape[1]), a.dtype)
    for i in range(a.shape[0]):
        for j in range(x.shape[1]):
            partial = dtype(0.0)
            for k in range(a.shape[1]):
                exact = Fraction(float(a[i, k])) * Fraction(float(x[k, j]))
                partial = _rounded(exact + Fraction(float(partial)), dtype)
            c[i, j] = partial
    return c


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_every_tile_sums_its_terms_in_order_with_one_rounding_each(dtype):
    """Rows 3-40 (float32's 8-lane and float64's 4-lane vectors of one, two and four, and
    the scalar rows beyond them), batches of 1-13 (tiles of 1-6 columns, groups of columns),
    1 and 6 terms: the exact reference's bits, and the product to the dtype's rounding."""
    rng = np.random.default_rng(5)
    for m in (3, 5, 8, 12, 17, 24, 33, 40):
        for k in (1, 6):
            a = rng.standard_normal((m, k)).astype(dtype)
            for b in range(1, 14):
                x = rng.standard_normal((k, b)).astype(dtype)
                c = np.full((m, b), np.nan, dtype)
                tiled.matmul(np.ascontiguousarray(a.T), x, c)
                assert np.array_equal(c, _fused_in_order(a, x)), (m, k, b)
                exact = a.astype(np.float64) @ x.astype(np.float64)
                eps = np.finfo(dtype).eps
                assert np.abs(c - exact).max() <= 4 * k * eps * np.abs(a).max() * np.abs(x).max()


def test_the_kernels_block_shapes_sum_in_order():
    """The kernel's own sine block shapes (80 x 80, 160 x 40, 40 x 160) with batches of 1, 9
    and 10, against the exact reference on a sample of rows (the whole would take minutes in
    exact arithmetic)."""
    rng = np.random.default_rng(6)
    for dtype in (np.float32, np.float64):
        for m, k in ((80, 80), (160, 40), (40, 160)):
            a = rng.standard_normal((m, k)).astype(dtype)
            for b in (1, 9, 10):
                x = rng.standard_normal((k, b)).astype(dtype)
                c = np.full((m, b), np.nan, dtype)
                tiled.matmul(np.ascontiguousarray(a.T), x, c)
                rows = rng.choice(m, size=3, replace=False)
                assert np.array_equal(c[rows], _fused_in_order(a[rows], x)), (dtype, m, k, b)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_the_products_along_the_rows_sum_in_order_too(dtype):
    """``matmul_rows`` (vectorised along the rows of x and c, for the slab blocks: points per
    slab x 8 slab modes and back): 1-5 rows (tiles of two rows and one), 1-8 terms, rows of
    1-40 (tiles of four vectors and one, and the scalar columns beyond them), against the
    exact reference."""
    rng = np.random.default_rng(7)
    for m in (1, 2, 5):
        for k in (1, 8):
            a = rng.standard_normal((m, k)).astype(dtype)
            for n in (1, 3, 4, 8, 15, 16, 17, 33, 40):
                x = rng.standard_normal((k, n)).astype(dtype)
                c = np.full((m, n), np.nan, dtype)
                tiled.matmul_rows(a, x, c)
                assert np.array_equal(c, _fused_in_order(a, x)), (m, k, n)


def test_the_inputs_must_be_row_major_arrays_of_one_float_dtype():
    """A column-major operand, or mixed dtypes, are refused when the call is typed (the tiles
    read the buffers in row-major order), not computed wrong."""
    a_t = np.zeros((4, 8), np.float32)
    x = np.zeros((4, 3), np.float32)
    c = np.zeros((8, 3), np.float32)
    with pytest.raises(TypingError, match="the block must be a 2-D row-major float array"):
        tiled.matmul(np.asfortranarray(np.zeros((4, 8), np.float32)), x, c)
    with pytest.raises(TypingError, match="x must be a 2-D row-major float array"):
        tiled.matmul(a_t, np.asfortranarray(np.zeros((4, 3), np.float32)), c)
    with pytest.raises(TypingError, match="of one dtype"):
        tiled.matmul(a_t, x, np.zeros((8, 3)))
