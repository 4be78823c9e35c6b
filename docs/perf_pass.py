"""Passes of the bench's model (100 units, 300 km/h, 228 rail modes) for `perf record` to sample.

perf sees what the compiled time-step loop calls (BLAS, numba's runtime helpers) by symbol;
the loop itself and numba's small runtime helpers are anonymous executable memory ("[JIT]").
With ``--dump-jit DIR`` the script writes each small anonymous executable mapping of the
process to DIR/<address>.bin after the passes, so that a hot [JIT] address can be
disassembled (``objdump -D -b binary -mi386:x86-64 --adjust-vma=0x<address> <file>``): that is
how the reference counts of numba's runtime (``lock xadd``/``lock incq``/``lock decq``, a quarter
of a one-member pass before the kernel was compiled without them) were found.

    OPENBLAS_NUM_THREADS=1 perf record -o pass.data python docs/perf_pass.py single 1 30
    perf report -i pass.data --no-children --sort dso,symbol
"""

from __future__ import annotations

import argparse
import ctypes
import os
import sys
import time

import numpy as np
from threadpoolctl import threadpool_limits

from cmdea_bench import _model


def _dump_jit_pages(directory: str) -> None:
    """Every anonymous executable mapping up to 64 KiB, as DIR/<start address>.bin."""
    os.makedirs(directory, exist_ok=True)
    with open(f"/proc/{os.getpid()}/maps") as maps:
        for line in maps:
            fields = line.split()
            if fields[1] != "r-xp" or len(fields) != 5:  # named mappings have a path
                continue
            start, end = (int(x, 16) for x in fields[0].split("-"))
            if end - start <= 0x10000:
                with open(os.path.join(directory, f"{start:x}.bin"), "wb") as out:
                    out.write(ctypes.string_at(start, end - start))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("precision", choices=["double", "single"])
    parser.add_argument("batch", type=int, help="members per pass")
    parser.add_argument("passes", type=int)
    parser.add_argument("--dump-jit", metavar="DIR")
    args = parser.parse_args()
    threadpool_limits(1)
    model = _model()
    rng = np.random.default_rng(0)
    n_units = model.geometry.n_units
    damage = np.where(rng.random((args.batch, n_units)) < 0.1,
                      rng.random((args.batch, n_units)), 0.0)
    start = model.static_state(np.zeros((1, n_units))).select([0] * args.batch)
    model.simulate(damage, start, precision=args.precision)  # compiles or loads the kernel
    t0 = time.process_time()
    for _ in range(args.passes):
        model.simulate(damage, start, precision=args.precision)
    cpu = (time.process_time() - t0) / args.passes
    print(f"{args.precision}, batch {args.batch}: {cpu:.4f} s CPU a pass, "
          f"{cpu / model.n_steps * 1e6:.2f} us a step", file=sys.stderr)
    if args.dump_jit:
        _dump_jit_pages(args.dump_jit)


if __name__ == "__main__":
    main()
