"""Which storage of the sine blocks BLAS multiplies faster, at the kernel's sizes.

Part 1, products alone: numba calling BLAS (np.dot with an output, as the kernel does) on a
block stored row-major (C order) and on the same block stored column-major (F order: the
row-major transpose, seen transposed), for one member (gemv) and batches of 9-11 members
(gemm); the rail's 80 x 80 blocks, the support layer's 160 x 40 to its points and 40 x 160
back. Best of 7 x 20 000 calls, process CPU, microseconds a product.

Part 2, the kernel: a full pass, a batch of ten, a phase's window (470 samples, nine members)
and a batch of eleven, with the single-precision split stored row-major and column-major and
with the double-precision split, the three interleaved in one process (rounds in alternating
order), min and median of process CPU per member, and the ratios to the column-major single
split. The bench's model (100 units, 300 km/h, 228 rail modes).

    OPENBLAS_NUM_THREADS=1 python docs/blas_layouts.py [rounds]
"""

from __future__ import annotations

import sys
import time

import numpy as np
from numba import njit
from threadpoolctl import threadpool_limits

from cmdea_bench import _model

SHAPES = [(80, 80), (160, 40), (40, 160)]
BATCHES = [1, 9, 10, 11]


@njit(cache=False)
def _repeat_dot(a, b, out, n):  # pragma: no cover - compiled
    for _ in range(n):
        np.dot(a, b, out)


def _product_time(a: np.ndarray, b: np.ndarray, out: np.ndarray, calls: int = 20_000) -> float:
    _repeat_dot(a, b, out, 1)  # compile for these layouts
    best = np.inf
    for _ in range(7):
        t0 = time.process_time()
        _repeat_dot(a, b, out, calls)
        best = min(best, time.process_time() - t0)
    return best / calls * 1e6


def products() -> None:
    rng = np.random.default_rng(0)
    print("part 1: us a product, row-major block / column-major block")
    for dtype in (np.float64, np.float32):
        for rows, inner in SHAPES:
            block = rng.standard_normal((rows, inner)).astype(dtype)
            column_major = np.asfortranarray(block)
            cells = []
            for n in BATCHES:
                shape_in, shape_out = ((inner,), (rows,)) if n == 1 else ((inner, n), (rows, n))
                x = rng.standard_normal(shape_in).astype(dtype)
                out_c, out_f = np.zeros(shape_out, dtype), np.zeros(shape_out, dtype)
                t_c = _product_time(block, x, out_c)
                t_f = _product_time(column_major, x, out_f)
                cells.append(f"n={n}: {t_c:.2f} / {t_f:.2f}")
            print(f"  {np.dtype(dtype).name} {rows} x {inner}: " + " | ".join(cells), flush=True)


def _split_in(split, order):
    """The split with all its blocks, a single member's and a batch's, stored by ``order``."""
    odd, even, odd_t, even_t = (order(b) for b in (split.odd, split.even, split.odd_t,
                                                   split.even_t))
    return split._replace(odd=odd, even=even, odd_t=odd_t, even_t=even_t, odd_batch=odd,
                          even_batch=even, odd_t_batch=odd_t, even_t_batch=even_t)


def kernel(rounds: int) -> None:
    model = _model()
    single = model._kernel_data_in("single")
    layouts = {
        name: single._replace(rail_split=_split_in(single.rail_split, order),
                              support_split=_split_in(single.support_split, order))
        for name, order in (("single, row-major", np.ascontiguousarray),
                            ("single, column-major", np.asfortranarray))
    }
    layouts["single, as stored"] = single  # one member column-major, a batch as chosen
    layouts["double"] = model._data
    names = list(layouts)
    cases = []
    for n_batch, n_samples, label in ((1, None, "one pass"), (10, None, "batch of ten"),
                                      (9, 470, "phase window, nine"), (11, None, "batch of 11")):
        damage = np.zeros((n_batch, model.geometry.n_units))
        damage[:, 40:44] = np.linspace(0.1, 0.9, n_batch)[:, None]
        cases.append((label, n_batch, n_samples or model.n_samples - 1, damage,
                      model.static_state(damage)))
    times = {(case[0], name): [] for case in cases for name in names}
    signals = {}
    for k in range(rounds + 1):  # round 0 compiles
        for label, n_batch, n_samples, damage, state in cases:
            for name in names if k % 2 else names[::-1]:
                run_state = state.copy()
                t0 = time.process_time()
                acc = model._run(run_state, model._keep(damage), n_samples, data=layouts[name])[0]
                if k:
                    times[(label, name)].append((time.process_time() - t0) / n_batch)
                signals[(label, name)] = acc
    print(f"part 2: s per member, {rounds} rounds, min / median, and the ratio to the "
          "column-major single split (min / median)")
    for label, *_ in cases:
        ref = np.array(times[(label, "single, column-major")])
        ref_signal = signals[(label, "single, column-major")]
        print(f"  {label}:")
        for name in names:
            t = np.array(times[(label, name)])
            other = signals[(label, name)]
            print(f"    {name:21s} {t.min():.4f} / {np.median(t):.4f}  ratio "
                  f"{t.min() / ref.min():.3f} / {np.median(t) / np.median(ref):.3f}  largest "
                  f"difference {np.abs(other - ref_signal).max() / np.abs(other).max():.1e} "
                  "of the maximum", flush=True)


def main() -> None:
    threadpool_limits(1)
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 7
    products()
    kernel(rounds)


if __name__ == "__main__":
    sys.exit(main())
