"""The kernel's small products: OpenBLAS (as the kernel called it) against cmdea.tiled.

For each of the kernel's block shapes and batch sizes (the sine blocks, the slab blocks, and
the rail under the four wheels, whose batch product the kernel also tiles): µs a product
(best of ``rounds`` x 20 000 calls, wall time, BLAS one thread) through
``integration._matmul`` (numba's BLAS call:
gemv for one column, gemm otherwise; for a batch the block row-major as OpenBLAS's Haswell
kernels ran it fastest, for one member in single precision column-major) and through the
tiled product, and whether the two give the same bits.

    OPENBLAS_NUM_THREADS=1 python docs/tiled_products.py [rounds]
"""

from __future__ import annotations

import sys
import time

import numpy as np
from numba import njit
from threadpoolctl import threadpool_limits

from cmdea import tiled
from cmdea.integration import _matmul

CALLS = 20_000


@njit(nogil=True)
def _blas(a, x, c, n):  # pragma: no cover - compiled
    for _ in range(n):
        _matmul(a, x, c)


@njit(nogil=True)
def _tiled(a_t, x, c, n):  # pragma: no cover - compiled
    for _ in range(n):
        tiled.matmul(a_t, x, c)


@njit(nogil=True)
def _tiled_rows(a, x, c, n):  # pragma: no cover - compiled
    for _ in range(n):
        tiled.matmul_rows(a, x, c)


def _best(fn, args, rounds: int) -> float:
    fn(*args, 1)
    best = np.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn(*args, CALLS)
        best = min(best, (time.perf_counter() - t0) / CALLS)
    return best * 1e6


def main() -> None:
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    threadpool_limits(1)
    rng = np.random.default_rng(0)
    print("sine blocks (rows x terms x batch): OpenBLAS us, tiled us, ratio, same bits")
    for dtype in (np.float32, np.float64):
        for m, k in ((80, 80), (160, 40), (40, 160)):
            for b in (1, 2, 5, 9, 10):
                a = rng.standard_normal((m, k)).astype(dtype)
                x = rng.standard_normal((k, b)).astype(dtype)
                one_f = dtype == np.float32 and b == 1
                a_blas = np.asfortranarray(a) if one_f else np.ascontiguousarray(a)
                c_blas, c_tiled = np.zeros((m, b), dtype), np.zeros((m, b), dtype)
                t_blas = _best(_blas, (a_blas, x, c_blas), rounds)
                t_tiled = _best(_tiled, (np.ascontiguousarray(a.T), x, c_tiled), rounds)
                print(f"{np.dtype(dtype).name} {m:3d} x {k:3d} x {b:2d}: {t_blas:6.2f} "
                      f"{t_tiled:6.2f} {t_blas / t_tiled:5.2f}x "
                      f"{np.array_equal(c_blas, c_tiled)}", flush=True)
    print("slab blocks, float64 (rows x terms x slabs * batch): OpenBLAS us, tiled us, ratio, "
          "same bits")
    for m, k in ((10, 8), (20, 8), (8, 10), (8, 20)):
        for n in (16, 144, 160):
            a = rng.standard_normal((m, k))
            x = rng.standard_normal((k, n))
            c_blas, c_tiled = np.zeros((m, n)), np.zeros((m, n))
            t_blas = _best(_blas, (a, x, c_blas), rounds)
            t_tiled = _best(_tiled_rows, (a, x, c_tiled), rounds)
            print(f"float64 {m:3d} x {k:3d} x {n:3d}: {t_blas:6.2f} {t_tiled:6.2f} "
                  f"{t_blas / t_tiled:5.2f}x {np.array_equal(c_blas, c_tiled)}", flush=True)
    print("the rail under the four wheels (the contact), float64 (4 x rail modes x batch): "
          "OpenBLAS us, tiled us, ratio, same bits")
    for b in (2, 5, 9, 10):
        sines = rng.standard_normal((4, 228))
        x = rng.standard_normal((228, b))
        c_blas, c_tiled = np.zeros((4, b)), np.zeros((4, b))
        t_blas = _best(_blas, (sines, x, c_blas), rounds)
        t_tiled = _best(_tiled, (np.ascontiguousarray(sines.T), x, c_tiled), rounds)
        print(f"float64   4 x 228 x {b:2d}: {t_blas:6.2f} {t_tiled:6.2f} "
              f"{t_blas / t_tiled:5.2f}x {np.array_equal(c_blas, c_tiled)}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
