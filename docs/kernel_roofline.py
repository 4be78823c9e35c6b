"""How far each part of the time-step loop is from what this core can do: a roofline of the pass.

For each part of the force evaluation (the cuts of ``docs/profile_kernel.py``: the kernel with
one part left out at a time, CPU time of a pass, per member of a batch) the script counts the
work a step must do in that part (fused multiply-adds of its products; bytes its elementwise
loops must read and write at least, every array element once) and divides it by this core's
ceilings, measured in the same process:

- products: OpenBLAS's sgemm / dgemm on 1024 x 1024 matrices, one thread (the rate a large
  product reaches; the kernel's products are 40-160 rows and 1-10 columns);
- elementwise loops: a compiled loop x += h v + c a over arrays of the kernel's state size
  (n_dof x batch, float64), bytes read and written per second; the same loop over as many
  bytes as the sine products' shape blocks hold (they are read at every step: for one member
  in double, 300 kB from L2, what a matrix-vector product is bound by).

The ceiling of a part is the time perfect code would take at those rates (a lower bound: no
latency, no loop overhead); measured / ceiling says how far the part is from it, and the sum of
the ceilings is the floor of this formulation's pass on this core. Only the time of the cuts
is measured; the work counts come from the model's shapes (printed with them).

    OPENBLAS_NUM_THREADS=1 python docs/kernel_roofline.py [double|single] [batch]

Defaults: ``single 9``, a GA window's batch as the improved method simulates it (its sine
products in single precision, nine new children a generation).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from numba import njit
from threadpoolctl import threadpool_limits

sys.path.insert(0, str(Path(__file__).parent))
import profile_kernel  # noqa: E402  (the cuts of the kernel, docs/profile_kernel.py)

from cmdea.integration import N_VEHICLE, N_WHEELS  # noqa: E402
from cmdea_bench import _best_of_both, _model  # noqa: E402

F32, F64 = 4, 8  # bytes


def _best(fn, repeat: int = 5) -> float:
    """Best process CPU time of ``repeat`` calls."""
    return _best_of_both(fn, repeat)[1]


def gemm_rate(dtype) -> float:
    """Multiply-adds per second of a 1024^3 gemm, one thread."""
    a = np.random.default_rng(0).standard_normal((1024, 1024)).astype(dtype)
    b, c = a.copy(), np.empty_like(a)
    np.matmul(a, b, out=c)
    return 1024**3 / _best(lambda: np.matmul(a, b, out=c))


@njit(fastmath=True, nogil=True)
def _stream(x, v, a, h, c, n):  # pragma: no cover - compiled
    for _ in range(n):
        for i in range(x.size):
            x[i] += h * v[i] + c * a[i]


def stream_rate(n_elements: int) -> float:
    """Bytes per second of an elementwise loop (3 reads, 1 write of float64) over three arrays
    of ``n_elements``."""
    x, v, a = (np.full(n_elements, 1e-3) for _ in range(3))
    calls = max(1, 20_000_000 // n_elements)
    _stream(x, v, a, 1e-4, 0.0, 1)
    return 4 * F64 * n_elements * calls / _best(lambda: _stream(x, v, a, 1e-4, 0.0, calls))


def work_counts(model, single: bool, n_batch: int) -> dict[str, tuple[float, float, float]]:
    """Per member and step: (multiply-adds in the split's precision, multiply-adds in double,
    bytes) of each part, from the model's shapes (the sine products' bytes: their shape blocks,
    read once a step for the whole batch)."""
    data = model._data
    n_rail = data.rail_omega2.size
    n_support = data.support_omega2.size
    n_slab_dof = model.n_dof - N_VEHICLE - n_rail - n_support
    n_dof = model.n_dof
    sw = F32 if single else F64

    def sine_products(split) -> int:  # four half-size products: to the points and back
        return 2 * (split.odd.size + split.even.size)

    def slab_side(blocks) -> int:  # the slab shapes at the points, each way, every slab
        return 2 * blocks.shapes.size * (n_slab_dof // data.n_slab_modes)

    def coupling_bytes(split, kept: bool) -> int:
        n_modes = split.fold_index.size
        n_base = split.odd.shape[1] + split.even.shape[1]
        half = split.odd.shape[0]
        fold = n_modes * F64 + n_base * sw  # the modal values read, the base written
        pair = 2 * 2 * sw + 2 * 2 * F64 + (2 * F64 if kept else 0)  # half sums, slab side, keep
        fold_back = n_base * sw + 2 * n_modes * F64
        return fold + half * pair + fold_back + 3 * n_slab_dof * F64  # + the slab accumulation

    return {
        "Zhai update": (0, 0, 7 * n_dof * F64),
        "sine table, contact, vehicle": (
            0, N_WHEELS * n_rail + 2 * N_VEHICLE**2, (n_rail + 3 * N_VEHICLE) * F64),
        "free modal terms": (
            0, N_WHEELS * n_rail, (4 * n_rail + 5 * n_slab_dof + 4 * n_support) * F64),
        "sine products (pads and mortar)": (
            sine_products(data.rail_split) + sine_products(data.support_split), 0,
            (sine_products(data.rail_split) + sine_products(data.support_split)) * sw / n_batch),
        "rest of the pads and mortar": (
            0, slab_side(data.pad_blocks) + slab_side(data.ca_blocks),
            coupling_bytes(data.rail_split, False) + coupling_bytes(data.support_split, True)),
    }


def main() -> None:
    precision = sys.argv[1] if len(sys.argv) > 1 else "single"
    n_batch = int(sys.argv[2]) if len(sys.argv) > 2 else 9
    threadpool_limits(1)
    model = _model()
    single = precision == "single"
    rate_split = gemm_rate(np.float32 if single else np.float64)
    rate_double = gemm_rate(np.float64)
    rate_bytes = stream_rate(model.n_dof * n_batch)
    counts = work_counts(model, single, n_batch)
    block_bytes = counts["sine products (pads and mortar)"][2] * n_batch
    rate_blocks = stream_rate(int(block_bytes) // (3 * F64))
    print(f"ceilings: gemm {'float32' if single else 'float64'} {rate_split / 1e9:.1f} G "
          f"multiply-adds/s, float64 {rate_double / 1e9:.1f} G/s; elementwise "
          f"{rate_bytes / 1e9:.1f} GB/s at {model.n_dof} x {n_batch} float64, "
          f"{rate_blocks / 1e9:.1f} GB/s over {block_bytes / 1e3:.0f} kB (the sine blocks)")

    data = model._kernel_data_in(precision)
    cut = []
    for i, (name, edits) in enumerate(profile_kernel.CUTS):
        kernel = profile_kernel._variant(edits, i)
        cut.append(profile_kernel._time(kernel, model, data, n_batch, 2))
        print(f"  cut {i}: {name}: {cut[-1]:.4f} s per vector", file=sys.stderr, flush=True)
    steps = model.n_samples - 1
    measured = {  # s per member-step, from the cuts' differences
        "Zhai update": cut[0],
        "sine table, contact, vehicle": cut[1] - cut[0],
        "free modal terms": cut[2] - cut[1],
        "sine products (pads and mortar)": cut[4] - cut[5],
        "rest of the pads and mortar": cut[5] - cut[2],
    }
    print(f"{precision} sine products, batch of {n_batch}, us per member and step "
          f"({steps} steps a pass)")
    print(f"{'part':34s} {'measured':>9s} {'work':>28s} {'ceiling':>8s} {'ratio':>6s}")
    total_ceiling = 0.0
    for name, (fma_split, fma_double, n_bytes) in counts.items():
        t = measured[name] / steps * 1e6
        rate = rate_blocks if name.startswith("sine products") else rate_bytes
        ceiling = max(fma_split / rate_split + fma_double / rate_double, n_bytes / rate) * 1e6
        total_ceiling += ceiling
        work = f"{fma_split + fma_double:6.0f} FMA {n_bytes / 1e3:5.1f} kB"
        print(f"{name:34s} {t:9.3f} {work:>28s} {ceiling:8.3f} {t / ceiling:6.1f}")
    whole = cut[4] / steps * 1e6
    print(f"{'the whole pass':34s} {whole:9.3f} {'':>28s} {total_ceiling:8.3f} "
          f"{whole / total_ceiling:6.1f}")


if __name__ == "__main__":
    sys.exit(main())
