"""How often the improved method's GA sends a vector it has already evaluated in the phase.

A memo of evaluated degree vectors would skip those simulations without changing the estimate
(the GA already keeps the value of a child equal to its own parent, and of every elite). This
counts, for one ``cmdea estimate --method improved`` run, the candidates whose bits equal a
vector evaluated earlier in the same phase, or earlier in the same call, by wrapping
``phased.phase_objective``; the estimate itself is unchanged. Usage, from a record made with
``cmdea simulate``:

    cmdea simulate --damage 11:0.2,31:0.4,51:0.6,71:0.8,91:1 -o measured.h5
    OPENBLAS_NUM_THREADS=1 python docs/ga_duplicates.py measured.h5 --seed 0

Prints the counts as one line on stderr.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from collections.abc import Callable

import numpy as np

import cmdea.estimation.phased as phased
from cmdea.cli import main

counts = {"phases": 0, "calls": 0, "candidates": 0, "seen_in_phase": 0, "seen_in_call": 0}
_objective = phased.phase_objective


def counting_objective(*args: object) -> Callable[[np.ndarray], np.ndarray]:
    objective = _objective(*args)
    seen: set[bytes] = set()
    counts["phases"] += 1

    def counted(population: np.ndarray) -> np.ndarray:
        counts["calls"] += 1
        this_call: set[bytes] = set()
        for row in population:
            key = row.tobytes()
            counts["candidates"] += 1
            if key in seen:
                counts["seen_in_phase"] += 1
            elif key in this_call:
                counts["seen_in_call"] += 1
            this_call.add(key)
        seen.update(this_call)
        return objective(population)

    return counted


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("measured")
    parser.add_argument("--seed", default="0")
    args = parser.parse_args()
    phased.phase_objective = counting_objective
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "improved.h5")
        status = main(["estimate", args.measured, "--method", "improved", "--seed", args.seed,
                       "--quiet", "-o", out])
    repeated = counts["seen_in_phase"] + counts["seen_in_call"]
    print(f"{counts}; repeated {repeated} of {counts['candidates']} "
          f"({100 * repeated / max(counts['candidates'], 1):.1f} %)", file=sys.stderr)
    sys.exit(status)
