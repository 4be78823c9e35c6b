"""How far the wheel acceleration of the estimator's model is from a finer rail basis.

The rail is modal (simply supported modes over the model's length) and ``rail.modes: auto``
takes as many modes as the explicit integration's stability limit allows at the output rate:
the faster the rate, the more modes. This script simulates one pass of the paper's track
(Eq. 10's damage, China profile seed 1, 300 km/h, no noise) at 10 kHz (the model's rate), 20 and
40 kHz, each with its automatic mode count, and with the 10 kHz count pinned at 20 kHz; the
faster passes are taken at every 2nd / 4th sample (the outputs share t = 0), and every
difference is an RMS over the pass relative to the 40 kHz one's RMS, whole band and by band.

    OPENBLAS_NUM_THREADS=1 python docs/rail_modes_convergence.py
"""

from __future__ import annotations

import copy

import numpy as np
from scipy.signal import butter, sosfiltfilt

from cmdea import config as cfg
from cmdea.irregularity import sample_profile
from cmdea.model import CoupledModel

DAMAGE = {11: 0.2, 31: 0.4, 51: 0.6, 71: 0.8, 91: 1.0}


def _pass(rate_hz: float, modes: int | str = "auto") -> tuple[np.ndarray, int]:
    config = copy.deepcopy(cfg.load_config(cfg.default_config_path()))
    config["integration"]["sampling_rate"]["value"] = rate_hz
    config["rail"]["modes"]["value"] = modes
    params = cfg.model_parameters(config)
    x, z = sample_profile("china", params.geometry.length + 10.0, 0.05, np.random.default_rng(1))
    model = CoupledModel(params, 300.0, x, z)
    damage = np.zeros(model.geometry.n_units)  # Eq. 10 numbers the estimated units
    for unit, degree in DAMAGE.items():
        damage[model.geometry.first_estimated_unit + unit - 1] = degree
    return np.ravel(model.simulate(damage).wheel_acceleration), model.layout.n_rail


def main() -> None:
    ten, n10 = _pass(10_000.0)
    twenty, n20 = _pass(20_000.0)
    pinned, _ = _pass(20_000.0, n10)
    forty, n40 = _pass(40_000.0)
    n = ten.size
    ref = forty[::4][:n]
    rms = lambda v: float(np.sqrt(np.mean(v**2)))  # noqa: E731
    rows = [(f"10 kHz, {n10} modes", ten), (f"20 kHz, {n20} modes", twenty[::2][:n]),
            (f"20 kHz, {n10} modes (pinned)", pinned[::2][:n])]
    bands = [(None, 100.0), (100.0, 200.0), (200.0, None)]
    print(f"against 40 kHz, {n40} modes: relative RMS difference, whole pass / by band (Hz)")
    print("pass                      whole   0-100  100-200  >200")
    for name, signal in rows:
        cells = [rms(signal - ref) / rms(ref)]
        for low, high in bands:
            if low is None:
                sos = butter(4, high, "lowpass", fs=10_000.0, output="sos")
            elif high is None:
                sos = butter(4, low, "highpass", fs=10_000.0, output="sos")
            else:
                sos = butter(4, [low, high], "bandpass", fs=10_000.0, output="sos")
            cells.append(rms(sosfiltfilt(sos, signal - ref)) / rms(ref))
        print(f"{name:25s} " + "  ".join(f"{c:6.2%}" for c in cells))


if __name__ == "__main__":
    main()
