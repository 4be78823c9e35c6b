"""Where the time of a pass goes: the compiled kernel with one part of the force evaluation left
out at a time, CPU time of a full pass (the bench's model: 100 units, 300 km/h, 228 rail modes).

A sampling profiler cannot see inside the compiled time-step loop, so each variant is the
kernel's own source (src/cmdea/integration.py) with a ``return`` put before a part, compiled
afresh in this process; the difference of two variants is the cost of the part between them.
A variant integrates a wrong model (forces left out): only its time means anything. Printed per
variant: best of 3 passes for one member, best of 2 for a batch of 10 (per vector).

    OPENBLAS_NUM_THREADS=1 python docs/profile_kernel.py [double|single] [batch]

``single``: the sine products in single precision, as the GA methods simulate; ``batch``: the
members of the batch timed beside one member (10 by default; the GA's windows have 9).
"""

from __future__ import annotations

import importlib.util
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

import cmdea.integration
from cmdea.model import _dof_major
from cmdea_bench import _model

_NO_FORCES = "        accelerations(X, V, A, contact, step, keep, data, members, work)\n"
# The sine products of the one-pass couplings (integration._split_block_coupling), by their
# lines. (Leaving out the slab-side products instead left a model that runs slower than the
# whole kernel: a wrong model's numbers, not a cost; that variant is not listed.)
_SINE_PRODUCTS = [
    "    tiled.matmul(split.odd_t, base[:n_odd], half_sum)\n",
    "    tiled.matmul(split.even_t, base[n_odd:], half_diff)\n",
    "    tiled.matmul(split.odd, half_sum, base[:n_odd])\n",
    "    tiled.matmul(split.even, half_diff, base[n_odd:])\n",
]

# (name, [(a line of integration.py, what replaces it)]); the difference of two rows is a part
CUTS = [
    ("Zhai update only (no force evaluation)", [(_NO_FORCES, "")]),
    ("+ sine table, contact, vehicle", [("    # Free modal terms, and the wheel loads", None),
                                        ("    # Rail pads: compression force", None)]),
    ("+ free modal terms", [("    # Rail pads: compression force", None)]),
    ("+ rail pads", [("    # CA mortar: compression force", None)]),
    ("+ CA mortar: the whole kernel", []),
    ("the whole kernel without the sine products", [(line, "") for line in _SINE_PRODUCTS]),
]


def _variant(edits: list[tuple[str, str | None]], index: int):
    """The kernel module with ``edits`` (a line and its replacement; None: an early return
    before the line)."""
    source = Path(cmdea.integration.__file__).read_text().replace("cache=True", "cache=False")
    for line, replacement in edits:
        assert source.count(line) == 1, f"{line.strip()!r} not found once: update this script"
        source = source.replace(line, "    return\n" + line if replacement is None else replacement)
    path = Path(tempfile.mkdtemp()) / f"kernel_variant_{index}.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _time(kernel, model, data, n_batch: int, repeat: int) -> float:
    damage = np.zeros((n_batch, model.geometry.n_units))
    damage[:, 40:44] = 0.5
    state = model.static_state(damage)
    keep = _dof_major(model._keep(damage))
    n = model.n_samples - 1
    best = np.inf
    for _ in range(repeat + 1):  # the first call compiles
        X, V, A, A_prev = (_dof_major(a) for a in (state.X, state.V, state.A, state.A_prev))
        contact = _dof_major(state.contact)
        out = (np.zeros((n, n_batch)), np.zeros((n, n_batch, 4)), np.zeros((n, n_batch, 10)))
        work = kernel.make_work(data, model.geometry.slabs, n_batch)
        t0 = time.process_time()
        kernel.zhai_run(X, V, A, A_prev, contact, True, 0, n, model.h, 0.5, 0.5, 1, *out, keep,
                        data, kernel.shared_members(), work)
        best = min(best, time.process_time() - t0)
    return best / n_batch


def main() -> None:
    precision = sys.argv[1] if len(sys.argv) > 1 else "double"
    n_batch = int(sys.argv[2]) if len(sys.argv) > 2 else 10
    threadpool_limits(1)
    model = _model()
    data = model._kernel_data_in(precision)
    print(f"{precision} precision; {'variant':34s} {'one member':>11s} "
          f"{f'batch of {n_batch}':>12s}  (CPU s per vector)")
    for i, (name, edits) in enumerate(CUTS):
        kernel = _variant(edits, i)
        one, batch = _time(kernel, model, data, 1, 3), _time(kernel, model, data, n_batch, 2)
        print(f"{name:45s} {one:11.4f} {batch:12.4f}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
