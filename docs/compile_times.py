"""Where a cold compile of the kernel goes: numba's compile timers of every compiled function.

The bench's model (100 units, 300 km/h, 228 rail modes) is built and its static state found
(which compiles the double-precision force evaluation, ``integration.accelerations``), then one
pass of a batch of two is run in the given precision (which compiles the time-step loop,
``integration.zhai_run``, and what it calls). Run it with an empty cache, or it only loads:

    NUMBA_CACHE_DIR=$(mktemp -d) OPENBLAS_NUM_THREADS=1 python docs/compile_times.py double

Printed per compiled signature of ``integration`` and ``tiled``: numba's ``compiler_lock``
timer (seconds holding the compiler: typing, lowering and LLVM, *including* the callees it
compiled first) and its ``llvm_lock`` timer (the LLVM part of it), longest first. A caller's
time contains its callees', so the rows do not add up; the whole is the process's CPU time.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numba.core.registry import CPUDispatcher
from threadpoolctl import threadpool_limits

from cmdea import integration, tiled
from cmdea_bench import _model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("precision", choices=["double", "single"])
    parser.add_argument("--rows", type=int, default=20, help="longest signatures printed")
    args = parser.parse_args()
    threadpool_limits(1)
    t0 = time.process_time()
    model = _model()
    n_units = model.geometry.n_units
    damage = np.zeros((2, n_units))
    damage[:, 10] = 0.3
    start = model.static_state(np.zeros((1, n_units))).select([0, 0])
    t1 = time.process_time()
    model.simulate(damage, start, precision=args.precision)
    t2 = time.process_time()
    print(f"model and static state {t1 - t0:.1f} s CPU, first {args.precision} pass "
          f"{t2 - t1:.1f} s CPU")
    rows = []
    for module in (integration, tiled):
        for name, obj in vars(module).items():
            if not isinstance(obj, CPUDispatcher):
                continue
            for cres in obj.overloads.values():
                timers = (cres.metadata or {}).get("timers", {})
                rows.append((timers.get("compiler_lock", 0.0), timers.get("llvm_lock", 0.0),
                             f"{module.__name__}.{name}"))
    print(f"{len(rows)} compiled signatures; compiler s, of it LLVM s, function:")
    for compiler, llvm, name in sorted(rows, reverse=True)[: args.rows]:
        print(f"{compiler:7.2f} {llvm:7.2f}  {name}")


if __name__ == "__main__":
    main()
