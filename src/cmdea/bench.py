"""``cmdea bench``: speed and memory of the forward model and the estimators, as JSON.

All timings are on one core (BLAS limited to one thread) and after compilation unless said
otherwise; comparisons are ratios measured side by side in the same run.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable

import numpy as np

PAPER_IMPROVED_S = 15 * 3600.0  # paper Table 4, MATLAB on a 4 GHz processor
PAPER_REGULAR_S = 150 * 3600.0
PAPER_DAMAGE = "11:0.2,31:0.4,51:0.6,71:0.8,91:1"


def _best_of(fn: Callable[[], object], repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _model(overrides: dict | None = None, speed: float = 300.0, seed: int = 0):
    from cmdea.config import load_config, model_parameters
    from cmdea.irregularity import sample_profile
    from cmdea.model import CoupledModel

    params = model_parameters(load_config(overrides=overrides))
    x, z = sample_profile(
        "china", params.geometry.length, params.irregularity_spacing, np.random.default_rng(seed)
    )
    return CoupledModel(params, speed, x, z)


def _rk45_comparison(model, duration_s: float, progress) -> dict:
    """Zhai's method against scipy's RK45 on the same model over the start of the pass.

    The reference is DOP853 at rtol 1e-10. RK45's tolerance is tightened by decades until
    its wheel-acceleration error is no larger than Zhai's at the model's time step; the two
    run times over the same interval give the ratio.
    """
    from scipy.integrate import solve_ivp

    from cmdea import integration

    n_samples = int(round(duration_s * model.params.integration.sampling_rate))
    state = model.static_state()
    n = model.n_dof
    args = list(model._kernel_args())
    work = model._work(1)
    keep = np.ones((model.ca_x.size, 1))
    spline = None
    if np.any(model.irregularity_z != 0):
        from scipy.interpolate import CubicSpline

        spline = CubicSpline(model.irregularity_x, model.irregularity_z)
    lags = model.wheel_lags

    def rhs(t, y):
        x_w = (model.front_start + model.speed * t - lags)[None, :]
        z_w = spline(x_w) if spline is not None else np.zeros_like(x_w)
        args[0], args[1] = x_w, z_w
        X = y[:n].reshape(n, 1).copy()
        V = y[n:].reshape(n, 1).copy()
        A = np.zeros((n, 1))
        integration.accelerations(X, V, A, np.zeros((4, 1)), 0, keep, *args, *work)
        return np.concatenate([y[n:], A[:, 0]])

    y0 = np.concatenate([state.X[0], state.V[0]])
    t_eval = model.time_s[1 : n_samples + 1]
    T = float(t_eval[-1])

    def wheel_acc(sol):
        return np.array([rhs(t, sol.y[:, i])[n + 6] for i, t in enumerate(sol.t)])

    progress("bench: reference solution (DOP853, rtol 1e-10)")
    ref = solve_ivp(rhs, (0.0, T), y0, method="DOP853", rtol=1e-10, atol=1e-14, t_eval=t_eval)
    a_ref = wheel_acc(ref)
    t_zhai = _best_of(lambda: model.simulate(state=state, n_samples=n_samples), 3)
    a_zhai = model.simulate(state=state, n_samples=n_samples).wheel_acceleration[0]
    err_zhai = float(np.sqrt(np.mean((a_zhai - a_ref) ** 2)))
    rows = []
    chosen = None
    for rtol in (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8):
        t0 = time.perf_counter()
        sol = solve_ivp(
            rhs, (0.0, T), y0, method="RK45", rtol=rtol, atol=rtol * 1e-6, t_eval=t_eval
        )
        elapsed = time.perf_counter() - t0
        err = float(np.sqrt(np.mean((wheel_acc(sol) - a_ref) ** 2)))
        rows.append(
            {
                "rtol": rtol,
                "time_s": elapsed,
                "rms_error_m_s2": err,
                "rhs_evaluations": int(sol.nfev),
            }
        )
        progress(f"bench: RK45 rtol {rtol:g}: {elapsed:.2f} s, error {err:.3e} m/s^2")
        if err <= err_zhai:
            chosen = rows[-1]
            break
    result = {
        "interval_s": T,
        "zhai_time_s": t_zhai,
        "zhai_rms_error_m_s2": err_zhai,
        "rk45_runs": rows,
        "signal_rms_m_s2": float(np.sqrt(np.mean(a_ref**2))),
    }
    if chosen is not None:
        result["rk45_time_s"] = chosen["time_s"]
        result["speedup_vs_rk45"] = chosen["time_s"] / t_zhai
    else:
        result["speedup_vs_rk45_lower_bound"] = rows[-1]["time_s"] / t_zhai
        result["note"] = "RK45 did not reach Zhai's accuracy at rtol 1e-8"
    return result


def _estimation_run(method: str, progress) -> dict:
    """Simulate the paper's case and time `cmdea estimate` in a fresh process."""
    with tempfile.TemporaryDirectory() as tmp:
        measured = os.path.join(tmp, "measured.h5")
        out = os.path.join(tmp, "estimate.h5")
        subprocess.run(
            [
                sys.executable,
                "-m",
                "cmdea.cli",
                "simulate",
                "--damage",
                PAPER_DAMAGE,
                "-o",
                measured,
            ],
            check=True,
        )
        progress(f"bench: cmdea estimate --method {method} (paper's case, seed 0)")
        t0 = time.perf_counter()
        subprocess.run(
            [
                sys.executable,
                "-m",
                "cmdea.cli",
                "estimate",
                measured,
                "--method",
                method,
                "--seed",
                "0",
                "--quiet",
                "-o",
                out,
            ],
            check=True,
            env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"},
        )
        wall = time.perf_counter() - t0
        import h5py

        with h5py.File(out, "r") as fh:
            return {
                "wall_time_s_process": wall,
                "wall_time_s_estimation": float(fh.attrs["wall_time_s"]),
                "E": float(fh.attrs["E"]),
                "n_forward_evaluations": int(fh.attrs["n_forward_evaluations"]),
            }


def run_bench(
    quick: bool = False,
    include_estimation: bool = True,
    progress: Callable[[str], None] = lambda m: None,
) -> dict:
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    report: dict = {
        "machine": {"cores": os.cpu_count(), "blas_threads": 1, "python": sys.version.split()[0]}
    }
    overrides = (
        {"geometry": {"slabs": 6, "known_slabs_before": 4, "known_slabs_after": 1}}
        if quick
        else None
    )
    t0 = time.perf_counter()
    model = _model(overrides)
    report["model_build_s"] = time.perf_counter() - t0
    damage = np.zeros((1, model.geometry.n_units))
    t0 = time.perf_counter()
    model.simulate(damage)
    first = time.perf_counter() - t0
    progress(f"bench: full pass, {model.n_rail} rail modes, {model.n_steps} steps")
    single = _best_of(lambda: model.simulate(damage), 3)
    static = _best_of(lambda: model.static_state(damage), 3)
    # A population, as the estimators simulate it: ten damage vectors from one state.
    rng = np.random.default_rng(0)
    batch = np.where(rng.random((10, model.geometry.n_units)) < 0.1,
                     rng.random((10, model.geometry.n_units)), 0.0)
    start = model.static_state(damage).select([0] * 10)
    batch_t = _best_of(lambda: model.simulate(batch, start), 2)
    tracemalloc.start()
    model.simulate(damage)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    report["forward"] = {
        "track_length_m": model.geometry.length,
        "speed_kmh": model.speed_kmh,
        "rail_modes": model.n_rail,
        "degrees_of_freedom": model.n_dof,
        "time_steps": model.n_steps,
        "stability_ratio": model.stability_ratio,
        "first_call_s_including_compile_or_cache_load": first,
        "full_pass_s": single,
        "static_equilibrium_s": static,
        "full_pass_target_s": 0.15,
        "batch_of_10_s_per_vector": batch_t / 10,
        "batch_note": "ten damage vectors integrated over the full pass from one state",
        "batch_target_s_per_vector": 0.1,
        "full_pass_allocated_peak_mb": peak / 2**20,
        "process_peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "memory_target_mb": 500,
    }
    progress(f"bench: full pass {single:.3f} s, batch {batch_t / 10:.3f} s per vector")
    report["rk45"] = _rk45_comparison(model, 0.005 if quick else 0.02, progress)
    if include_estimation and not quick:
        improved = _estimation_run("improved", progress)
        improved["target_s"] = 60.0
        improved["paper_time_s"] = PAPER_IMPROVED_S
        improved["speedup_vs_paper"] = PAPER_IMPROVED_S / improved["wall_time_s_process"]
        regular = _estimation_run("regular", progress)
        regular["target_s"] = 300.0
        regular["paper_time_s"] = PAPER_REGULAR_S
        regular["speedup_vs_paper"] = PAPER_REGULAR_S / regular["wall_time_s_process"]
        report["estimation"] = {"improved": improved, "regular": regular}
    return report
