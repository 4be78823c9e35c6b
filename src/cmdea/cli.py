"""The ``cmdea`` command line: simulate, add noise, estimate, effect index, benchmark.

Every command writes its output through a temporary file renamed on success. Bad input ends
with one line on stderr naming the field and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml

from cmdea import __version__


class UsageError(ValueError):
    """A command-line option out of range."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _build_model(config: dict, speed_kmh: float, x, z):
    from cmdea.config import model_parameters
    from cmdea.model import CoupledModel

    return CoupledModel(model_parameters(config), speed_kmh, x, z)


def _profile(config: dict, spectrum: str, seed: int):
    from cmdea import irregularity
    from cmdea.config import model_parameters

    if spectrum not in irregularity.SPECTRA:
        raise UsageError(
            f"--spectrum: {spectrum!r} is not one of {', '.join(irregularity.SPECTRA)}"
        )
    params = model_parameters(config)
    rng = np.random.default_rng(seed)
    return irregularity.sample_profile(
        spectrum, params.geometry.length, params.irregularity_spacing, rng
    )


def _check_speed(speed: float) -> None:
    if not (np.isfinite(speed) and speed > 0):
        raise UsageError(f"--speed: {speed} km/h must be > 0")


def _check_out(path: str) -> None:
    if Path(path).exists() and Path(path).is_dir():
        raise UsageError(f"-o: {path} is a directory")


def _progress(quiet: bool):
    def say(message: str) -> None:
        if not quiet:
            print(message, file=sys.stderr, flush=True)

    return say


# ------------------------------------------------------------------------------- commands
def cmd_irregularity(args) -> None:
    from cmdea.config import load_config
    from cmdea.hdf5io import atomic_h5, write_dataset

    _check_out(args.output)
    config = load_config(args.config)
    x, z = _profile(config, args.spectrum, args.seed)
    with atomic_h5(args.output) as fh:
        fh.attrs["config"] = yaml.safe_dump(config, sort_keys=False)
        fh.attrs["spectrum"] = args.spectrum
        fh.attrs["seed"] = args.seed
        grp = fh.create_group("irregularity")
        write_dataset(grp, "x_m", x, "m")
        write_dataset(grp, "z_m", z, "m", description="vertical rail profile, positive downward")


def cmd_simulate(args) -> None:
    from cmdea.config import load_config, model_parameters
    from cmdea.disengagement import full_damage, parse_damage_spec
    from cmdea.hdf5io import read_irregularity, write_measured

    _check_out(args.output)
    _check_speed(args.speed)
    config = load_config(args.config)
    params = model_parameters(config)
    estimated = parse_damage_spec(args.damage, params.geometry.n_estimated)
    if args.irregularity:
        x, z, irr_attrs = read_irregularity(args.irregularity)
        spectrum = str(irr_attrs.get("spectrum", "file"))
        seed = int(irr_attrs.get("seed", -1))
    else:
        x, z = _profile(config, args.spectrum, args.seed)
        spectrum, seed = args.spectrum, args.seed
    model = _build_model(config, args.speed, x, z)
    damage = full_damage(params.geometry, estimated)
    result = model.simulate(damage[None, :])
    write_measured(
        args.output,
        config_text=yaml.safe_dump(config, sort_keys=False),
        attrs={
            "speed_kmh": args.speed,
            "spectrum": spectrum,
            "seed": seed,
            "noise_level": 0.0,
            "first_estimated_unit": params.geometry.first_estimated_unit,
            "unit_length_m": params.geometry.unit_length,
            "rail_modes": model.n_rail,
            "time_step_s": model.h,
        },
        time_s=result.time_s,
        position_m=result.position_m,
        wheel_acceleration=result.wheel_acceleration[0],
        contact_force=result.contact_force[0],
        sampling_rate_hz=params.integration.sampling_rate,
        damage=damage,
        estimated_damage=estimated,
        irregularity_x=x,
        irregularity_z=z,
    )


def cmd_noise(args) -> None:
    import h5py

    from cmdea.hdf5io import atomic_h5, read_measured
    from cmdea.noise import add_noise, snr_db

    _check_out(args.output)
    if not (np.isfinite(args.level) and args.level >= 0):
        raise UsageError(f"--level: {args.level} must be >= 0 (0.05 = 5 % of the signal RMS)")
    measured = read_measured(args.input)
    if measured["attrs"].get("noise_level", 0.0):
        raise UsageError(f"{args.input}: already holds a noisy signal; add noise to a clean one")
    clean = measured["signal/wheel_acceleration"]
    noisy = add_noise(clean, args.level, np.random.default_rng(args.seed))
    with h5py.File(args.input, "r") as src, atomic_h5(args.output) as dst:
        for key, value in src.attrs.items():
            dst.attrs[key] = value
        for name in src:
            src.copy(src[name], dst, name=name)
        del dst["signal/wheel_acceleration"]
        sig = dst["signal"]
        rate = measured["sampling_rate_hz"]
        ds = sig.create_dataset("wheel_acceleration", data=noisy)
        ds.attrs.update(
            units="m/s^2",
            sampling_rate_hz=rate,
            description="front wheelset vertical acceleration with measurement noise",
        )
        ds = sig.create_dataset("wheel_acceleration_clean", data=clean)
        ds.attrs.update(units="m/s^2", sampling_rate_hz=rate)
        dst.attrs["noise_level"] = args.level
        dst.attrs["noise_seed"] = args.seed
        dst.attrs["snr_db"] = snr_db(clean, noisy)


def cmd_effect_index(args) -> None:
    from cmdea.config import load_config, model_parameters
    from cmdea.disengagement import effect_index, full_damage
    from cmdea.hdf5io import atomic_h5, write_dataset

    _check_out(args.output)
    _check_speed(args.speed)
    config = load_config(args.config)
    params = model_parameters(config)
    geo = params.geometry
    unit = args.unit if args.unit is not None else geo.n_estimated // 2 + 1
    if not 1 <= unit <= geo.n_estimated:
        raise UsageError(f"--unit: {unit} is outside 1..{geo.n_estimated}")
    x, z = _profile(config, args.spectrum, args.seed)
    model = _build_model(config, args.speed, x, z)
    estimated = np.zeros((2, geo.n_estimated))
    estimated[1, unit - 1] = 1.0
    result = model.simulate(full_damage(geo, estimated))
    start = geo.estimated_start + (unit - 1) * geo.unit_length
    index = effect_index(
        result.position_m,
        result.wheel_acceleration[0],
        result.wheel_acceleration[1],
        start,
        geo.unit_length,
        5,
    )
    with atomic_h5(args.output) as fh:
        fh.attrs["config"] = yaml.safe_dump(config, sort_keys=False)
        fh.attrs.update(
            speed_kmh=args.speed,
            spectrum=args.spectrum,
            seed=args.seed,
            unit=unit,
            unit_start_m=start,
            unit_length_m=geo.unit_length,
        )
        grp = fh.create_group("effect")
        write_dataset(
            grp,
            "index",
            index[1:],
            "m^2/s^4",
            description="eu_i of the 1st..5th preceding unit (paper Eq. 12)",
        )
        write_dataset(grp, "index_own_unit", index[0], "m^2/s^4")
        write_dataset(grp, "preceding_unit", np.arange(1, 6), "1")
        write_dataset(grp, "position_m", result.position_m, "m")
        write_dataset(grp, "acceleration_healthy", result.wheel_acceleration[0], "m/s^2")
        write_dataset(grp, "acceleration_damaged", result.wheel_acceleration[1], "m/s^2")


def _read_estimate(path: str) -> np.ndarray:
    from cmdea.hdf5io import InputFileError, open_input

    with open_input(path) as fh:
        if "estimate/damage" not in fh:
            raise InputFileError(f"--start: {path} has no /estimate/damage")
        return fh["estimate/damage"][()]


def cmd_estimate(args) -> None:
    from cmdea import metrics
    from cmdea.config import estimation_options, load_config, model_parameters
    from cmdea.estimation import METHODS, Estimator
    from cmdea.hdf5io import atomic_h5, read_measured, write_dataset

    _check_out(args.output)
    if args.method not in METHODS:
        raise UsageError(f"--method: {args.method!r} is not one of {', '.join(METHODS)}")
    config = load_config(args.config)
    options = estimation_options(config, args.generations)
    params = model_parameters(config)
    measured = read_measured(args.input)
    acc = measured["signal/wheel_acceleration"]
    if acc.ndim != 1 or acc.size == 0:
        raise UsageError(f"{args.input}: /signal/wheel_acceleration must be a 1-D signal")
    if not np.all(np.isfinite(acc)):
        raise UsageError(f"{args.input}: /signal/wheel_acceleration holds NaN or infinite samples")
    rate = measured["sampling_rate_hz"]
    if abs(rate - params.integration.sampling_rate) > 1e-9 * rate:
        raise UsageError(
            f"{args.input}: sampling_rate_hz {rate:g} disagrees with the config's "
            f"integration.sampling_rate {params.integration.sampling_rate:g}"
        )
    speed = float(measured["attrs"]["speed_kmh"])
    _check_speed(speed)
    profile_end = float(measured["irregularity/x_m"][-1])
    if profile_end < params.geometry.length - 1e-6:
        raise UsageError(
            f"{args.input}: the measured track is {profile_end:g} m long, the "
            f"config's model {params.geometry.length:g} m; estimate with the "
            "--config the file was simulated with"
        )
    # Like the paper, the speed and the rail profile are taken as known: in the field they come
    # from the train's odometry and a track recording car.
    model = _build_model(config, speed, measured["irregularity/x_m"], measured["irregularity/z_m"])
    if acc.size < model.n_samples:
        raise UsageError(
            f"{args.input}: the signal has {acc.size} samples, too short to cover "
            f"the estimated units ({model.n_samples} needed at {speed:g} km/h)"
        )
    position = measured["signal/position_m"]
    if (
        position.size < model.n_samples
        or np.max(np.abs(position[: model.n_samples] - model.position_m)) > 1e-6
    ):
        raise UsageError(
            f"{args.input}: /signal/position_m disagrees with the model's pass at "
            f"{speed:g} km/h (front wheel from {model.front_start:.3f} m); the "
            "speed, geometry or sampling rate of the file and the config differ"
        )
    known = measured["track/damage"]
    if known is not None and known.size != params.geometry.n_units:
        raise UsageError(
            f"{args.input}: /track/damage has {known.size} units, the config's "
            f"track {params.geometry.n_units}"
        )
    start = None
    if args.start:
        if args.method != "refined":
            raise UsageError("--start: only the refined method starts from an estimate")
        start = _read_estimate(args.start)
    say = _progress(args.quiet)
    estimator = Estimator(model, acc, known, options, progress=say)
    say(f"estimate: {args.method}, {params.geometry.n_estimated} units, seed {args.seed}")
    result = estimator.run(args.method, np.random.default_rng(args.seed), start=start)
    truth = measured["track/estimated_damage"]
    scores = metrics.summarize(truth, result.damage) if truth is not None else {}
    width = max(len(p.best_objective) for p in result.phases)
    history = np.full((len(result.phases), width), np.nan)
    for i, phase in enumerate(result.phases):
        history[i, : len(phase.best_objective)] = phase.best_objective
    phase_units = np.array([[p.units[0], p.units[-1]] for p in result.phases])
    with atomic_h5(args.output) as fh:
        fh.attrs["config"] = yaml.safe_dump(config, sort_keys=False)
        fh.attrs.update(
            method=args.method,
            seed=args.seed,
            speed_kmh=speed,
            spectrum=str(measured["attrs"].get("spectrum", "")),
            noise_level=float(measured["attrs"].get("noise_level", 0.0)),
            wall_time_s=result.wall_time_s,
            n_forward_evaluations=result.n_forward_evaluations,
            n_simulated_samples=result.n_simulated_samples,
            source_file=str(args.input),
        )
        for key, value in scores.items():
            fh.attrs[key] = value
        est = fh.create_group("estimate")
        write_dataset(
            est,
            "damage",
            result.damage,
            "1",
            description="estimated disengagement degree of units 1..N",
        )
        if truth is not None:
            write_dataset(est, "true_damage", truth, "1")
        if result.improved_damage is not None:
            write_dataset(
                est,
                "improved_damage",
                result.improved_damage,
                "1",
                description="the phased GA estimate the refinement started from",
            )
        hist = est.create_group("history")
        write_dataset(
            hist,
            "best_objective",
            history,
            "m^2/s^4",
            description="best objective per generation (GA phases) or iteration "
            "(refinement), one row per phase, NaN-padded",
        )
        write_dataset(
            hist,
            "phase_units",
            phase_units,
            "1",
            description="first and last estimated unit of each phase (1-based)",
        )
        write_dataset(hist, "early_exit", np.array([p.early_exit for p in result.phases]), "1")
    if scores:
        say(
            f"estimate: E = {scores['E']:.4e}, max |error| = {scores['max_abs_error']:.4f}, "
            f"{result.wall_time_s:.1f} s, {result.n_forward_evaluations} simulations"
        )


def cmd_bench(args) -> None:
    import json
    from pathlib import Path

    import yaml

    from cmdea_bench import run_bench

    damage = args.damage
    workflow_config = Path("config/config.yaml")  # the paper's case lives in the workflow config
    if damage is None and not args.no_estimation and workflow_config.is_file():
        with open(workflow_config) as fh:
            damage = (yaml.safe_load(fh) or {}).get("damage")
    report = run_bench(
        quick=args.quick,
        damage=None if args.no_estimation else damage,
        progress=_progress(args.quiet),
    )
    json.dump(report, sys.stdout, indent=2)
    sys.stdout.write("\n")


# ------------------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="cmdea", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"cmdea {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def common(p, spectrum=True, speed=True):
        p.add_argument("--config", help="model YAML overriding config/model.yaml")
        if speed:
            p.add_argument("--speed", type=float, default=300.0, help="km/h (default 300)")
        if spectrum:
            p.add_argument(
                "--spectrum",
                default="china",
                help="china | german-low | german-high | none (default china)",
            )
            p.add_argument("--seed", type=int, default=0, help="irregularity seed (default 0)")

    p = sub.add_parser("irregularity", help="sample a rail profile")
    common(p, speed=False)
    p.add_argument("-o", "--output", required=True)
    p.set_defaults(func=cmd_irregularity)

    p = sub.add_parser("simulate", help="simulate a pass: the 'measured' wheel acceleration")
    common(p)
    p.add_argument("--irregularity", help="HDF5 file with /irregularity/x_m and z_m")
    p.add_argument("--damage", default="", help="unit:degree,... e.g. 11:0.2,31:0.4")
    p.add_argument("-o", "--output", required=True)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("noise", help="add Gaussian noise at a fraction of the signal RMS")
    p.add_argument("input")
    p.add_argument("--level", type=float, required=True, help="0.05 = 5 %% of the RMS")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("-o", "--output", required=True)
    p.set_defaults(func=cmd_noise)

    p = sub.add_parser("effect-index", help="paper Fig. 5: effect of one unit with d = 1")
    common(p)
    p.add_argument("--unit", type=int, help="estimated unit (default: the middle one)")
    p.add_argument("-o", "--output", required=True)
    p.set_defaults(func=cmd_effect_index)

    p = sub.add_parser("estimate", help="estimate the disengagement degrees from a measurement")
    p.add_argument("input")
    p.add_argument("--config", help="model/estimation YAML overriding config/model.yaml")
    p.add_argument("--method", default="improved", help="improved | regular | refined")
    p.add_argument("--seed", type=int, default=0, help="GA seed")
    p.add_argument("--generations", type=int, help="override estimation max_generations")
    p.add_argument("--start", help="refined only: start from this estimate file's /estimate/damage "
                   "(e.g. the improved estimate with the same seed) instead of running the GA")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("-o", "--output", required=True)
    p.set_defaults(func=cmd_estimate)

    p = sub.add_parser("bench", help="speed and memory figures as JSON")
    p.add_argument("--quick", action="store_true", help="short track, for a smoke run")
    p.add_argument("--no-estimation", action="store_true", help="forward model only")
    p.add_argument("--damage", help="case the estimators are timed on (unit:degree,...; default "
                   "the damage of config/config.yaml when run from the repository)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    from cmdea.config import ConfigError
    from cmdea.disengagement import DamageSpecError
    from cmdea.hdf5io import InputFileError
    from cmdea.model import ModelError

    parser = build_parser()
    args = parser.parse_args(argv)
    import os

    from threadpoolctl import threadpool_limits

    # One BLAS thread per process: the workflow runs one job per core, and the timings and
    # targets are per core. CMDEA_BLAS_THREADS overrides it.
    threadpool_limits(int(os.environ.get("CMDEA_BLAS_THREADS", "1")))
    try:
        args.func(args)
    except (UsageError, ConfigError, ModelError, DamageSpecError, InputFileError) as exc:
        sys.stderr.write(f"cmdea {args.command}: error: {exc}\n")
        return 2
    except ValueError as exc:  # from the physics' own argument checks
        sys.stderr.write(f"cmdea {args.command}: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("cmdea: interrupted\n")
        return 130
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
