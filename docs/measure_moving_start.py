"""How far the model's static start is from a train that was already running.

Two passes of the nominal model (config/model.yaml) over one rail profile at 300 km/h: one run
from a 65 m lead-in (``cmdea simulate --lead-in-m 65``: the train already running when the
front wheel reaches the model's start), one from the model's static start on the same profile
(``--irregularity`` the first file). Printed: the RMS of their difference over 0.5 m bins of
the front wheel's travel from the start, as a share of the static pass's RMS, and where the
known track before the estimated units ends for the robust method's calibration.

    python docs/measure_moving_start.py [--workdir DIR]
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
from pathlib import Path

import h5py
import numpy as np

from cmdea.config import load_config, model_parameters


def _simulate(out: Path, *extra: str) -> None:
    subprocess.run(["cmdea", "simulate", "--config", "config/model.yaml", "--speed", "300",
                    *extra, "-o", str(out)], check=True, capture_output=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workdir", help="where the two passes go (default: a temporary one)")
    args = parser.parse_args()
    work = Path(args.workdir or tempfile.mkdtemp(prefix="moving-start-"))
    running, static = work / "running.h5", work / "static.h5"
    _simulate(running, "--spectrum", "china", "--seed", "10", "--lead-in-m", "65")
    _simulate(static, "--irregularity", str(running))
    with h5py.File(running) as a, h5py.File(static) as b:
        xa, ya = a["signal/position_m"][()], a["signal/wheel_acceleration"][()]
        xb, yb = b["signal/position_m"][()], b["signal/wheel_acceleration"][()]
    first = int(np.argmin(np.abs(xa - xb[0])))
    diff = ya[first : first + yb.size] - yb
    rms = np.sqrt(np.mean(yb**2))
    travel = xb - xb[0]
    print(f"front wheel starts at {xb[0]:.3f} m; static pass RMS {rms:.3f} m/s^2")
    for low in (0, 1, 2, 3, 4, 5, 6, 7, 7.5, 8, 10, 12, 15, 20, 25, 30):
        inside = (travel >= low) & (travel < low + 0.5)
        share = np.sqrt(np.mean(diff[inside] ** 2)) / rms
        print(f"  {low:5.1f}-{low + 0.5:4.1f} m: difference RMS {share:.2e} x the pass RMS")
    params = model_parameters(load_config("config/model.yaml"))
    geo = params.geometry
    guard = float(load_config("config/model.yaml")["estimation"]["robust_guard_units"]["value"])
    end = geo.estimated_start - guard * geo.unit_length
    print(f"estimated units start at {geo.estimated_start:.2f} m; the robust method's known-track "
          f"samples end at {end:.2f} m, {end - xb[0]:.2f} m of the front wheel's travel")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
