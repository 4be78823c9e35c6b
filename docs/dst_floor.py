"""What a fast sine transform could save: scipy's pocketfft DST against the kernel's split products.

The couplings are type-II/III discrete sine transforms (points at (i + 1/2) L/N, modes
sin(k pi (i + 1/2) / N)), which the kernel computes as two half-size products each way
(``integration.SineSplit``). An O(N log N) transform could replace them; this script bounds
what it would give. Part 1: ``scipy.fft.dst`` (type 3: modes to points) on many vectors in one
call, so that Python's call overhead is spread out: the C library's own cost per transform, a
floor no numba-callable transform would beat. Part 2: the kernel's ``_to_points`` and
``_to_modes`` (fold, two half-size products, mirror) on the bench's model, per member, one
member and a batch of ten, in the precision the GA (single) and the records and fits (double)
use. Best of 5, process CPU, microseconds.

    OPENBLAS_NUM_THREADS=1 python docs/dst_floor.py
"""

from __future__ import annotations

import time

import numpy as np
import scipy.fft
from numba import njit
from threadpoolctl import threadpool_limits

from cmdea import integration
from cmdea_bench import _model


def _best(fn, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return min(times)


@njit
def _points_repeated(shapes, split, modal, points, sw, n):  # pragma: no cover - compiled
    for _ in range(n):
        integration._to_points(shapes, split, modal, points, sw)


@njit
def _modes_repeated(shapes_t, split, points, modal, sw, n):  # pragma: no cover - compiled
    for _ in range(n):
        integration._to_modes(shapes_t, split, points, modal, sw)


def pocketfft_floor() -> None:
    print("part 1: scipy.fft.dst type 3, one call on many vectors, us a transform")
    for dtype in (np.float32, np.float64):
        for n_points in (160, 320):  # the pads; the mortar points
            x = np.random.default_rng(0).standard_normal((20_000, n_points)).astype(dtype)
            t = _best(lambda x=x: scipy.fft.dst(x, type=3, axis=1, workers=1))
            print(f"  {np.dtype(dtype).name:8s} N = {n_points}: {t / len(x) * 1e6:.3f}")


def _per_member(shapes, shapes_t, split, n_batch: int, calls: int = 20_000) -> tuple[float, float]:
    """us a member of ``_to_points`` and of ``_to_modes`` with ``split``, a batch of n_batch."""
    sw = integration.make_split_work(split, n_batch)
    modal = np.random.default_rng(0).standard_normal((shapes.shape[1], n_batch))
    points = np.zeros((shapes.shape[0], n_batch))
    _points_repeated(shapes, split, modal, points, sw, 1)  # compile
    _modes_repeated(shapes_t, split, points, modal, sw, 1)
    t_points = _best(lambda: _points_repeated(shapes, split, modal, points, sw, calls))
    t_modes = _best(lambda: _modes_repeated(shapes_t, split, points, modal, sw, calls))
    per = 1e6 / calls / n_batch
    return t_points * per, t_modes * per


def split_products() -> None:
    print("part 2: the kernel's split products, us a member (bench's model)")
    data = _model()._data
    couplings = (("rail", data.pad_rail_shapes, data.pad_rail_shapes_t, data.rail_split),
                 ("support", data.support_shapes, data.support_shapes_t, data.support_split))
    for name, shapes, shapes_t, split in couplings:
        for precision in ("single", "double"):
            used = integration.single_precision_split(split) if precision == "single" else split
            for n_batch in (1, 10):
                to_points, to_modes = _per_member(shapes, shapes_t, used, n_batch)
                print(f"  {name:8s} {shapes.shape[0]} points x {shapes.shape[1]} modes, "
                      f"{precision}, batch {n_batch:2d}: to the points {to_points:.3f}, "
                      f"back {to_modes:.3f}")


if __name__ == "__main__":
    threadpool_limits(1)
    pocketfft_floor()
    split_products()
