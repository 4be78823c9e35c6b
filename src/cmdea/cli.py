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
def _config_text(config: dict) -> str:
    return yaml.safe_dump(config, sort_keys=False)


def cmd_irregularity(args) -> None:
    from cmdea.config import load_config
    from cmdea.hdf5io import write_irregularity

    _check_out(args.output)
    config = load_config(args.config)
    x, z = _profile(config, args.spectrum, args.seed)
    write_irregularity(args.output, config_text=_config_text(config), spectrum=args.spectrum,
                       seed=args.seed, x=x, z=z)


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
        config_text=_config_text(config),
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
    from cmdea.hdf5io import read_measured, write_noisy
    from cmdea.noise import add_noise, snr_db

    _check_out(args.output)
    if not (np.isfinite(args.level) and args.level >= 0):
        raise UsageError(f"--level: {args.level} must be >= 0 (0.05 = 5 % of the signal RMS)")
    measured = read_measured(args.input)
    if measured["attrs"].get("noise_level", 0.0):
        raise UsageError(f"{args.input}: already holds a noisy signal; add noise to a clean one")
    clean = measured["signal/wheel_acceleration"]
    noisy = add_noise(clean, args.level, np.random.default_rng(args.seed))
    write_noisy(args.input, args.output, noisy=noisy, noise_attrs={
        "noise_level": args.level, "noise_seed": args.seed, "snr_db": snr_db(clean, noisy)})


def cmd_effect_index(args) -> None:
    from cmdea.config import load_config, model_parameters
    from cmdea.disengagement import effect_index, full_damage
    from cmdea.hdf5io import write_effect_index

    _check_out(args.output)
    _check_speed(args.speed)
    config = load_config(args.config)
    geo = model_parameters(config).geometry
    unit = args.unit if args.unit is not None else geo.n_estimated // 2 + 1
    if not 1 <= unit <= geo.n_estimated:
        raise UsageError(f"--unit: {unit} is outside 1..{geo.n_estimated}")
    x, z = _profile(config, args.spectrum, args.seed)
    model = _build_model(config, args.speed, x, z)
    estimated = np.zeros((2, geo.n_estimated))
    estimated[1, unit - 1] = 1.0
    result = model.simulate(full_damage(geo, estimated))
    start = geo.estimated_start + (unit - 1) * geo.unit_length
    healthy, damaged = result.wheel_acceleration[0], result.wheel_acceleration[1]
    index = effect_index(result.position_m, healthy, damaged, start, geo.unit_length, 5)
    write_effect_index(
        args.output,
        config_text=_config_text(config),
        attrs={"speed_kmh": args.speed, "spectrum": args.spectrum, "seed": args.seed,
               "unit": unit, "unit_start_m": start, "unit_length_m": geo.unit_length},
        index=index, position_m=result.position_m, healthy=healthy, damaged=damaged,
    )


def _read_start(path: str) -> np.ndarray:
    from cmdea.hdf5io import InputFileError, read_estimate

    try:
        return read_estimate(path)["damage"]
    except InputFileError as exc:
        raise UsageError(f"--start: {exc}") from None


def _measured_model(config: dict, path: str):
    """The measured file ``path`` and the model of its pass; UsageError naming the file."""
    from cmdea.config import model_parameters
    from cmdea.hdf5io import read_measured
    from cmdea.measured import MeasuredFileError, check_before_model, check_pass

    measured = read_measured(path)
    try:
        speed = check_before_model(measured, model_parameters(config))
        model = _build_model(config, speed, measured["irregularity/x_m"],
                             measured["irregularity/z_m"])
        check_pass(measured, model)
    except MeasuredFileError as exc:
        raise UsageError(f"{path}: {exc}") from None
    return measured, model


def _reference(config: dict, path: str, model):
    """A reference pass for the robust method: refused in one line unless it is a pass over
    the same track layout at the same sampling rate (any speed in the model's range)."""
    from cmdea.config import values

    measured = _read_measured_or_usage(path, "--reference")
    try:
        theirs = values(yaml.safe_load(str(measured["attrs"]["config"])) or {}).get("geometry")
    except (yaml.YAMLError, AttributeError, TypeError, KeyError):
        theirs = None
    if theirs != values(config)["geometry"]:
        raise UsageError(f"--reference: {path}: another track layout (its /config geometry "
                         "differs from the estimate's)")
    rate = measured["sampling_rate_hz"]
    ours = model.params.integration.sampling_rate
    if abs(rate - ours) > 1e-9 * ours:
        raise UsageError(f"--reference: {path}: sampling rate {rate:g} Hz, the measured pass's "
                         f"{ours:g} Hz")
    _, ref_model = _measured_model(config, path)
    return ref_model, measured["signal/wheel_acceleration"], measured["track/damage"]


def _read_measured_or_usage(path: str, option: str) -> dict:
    from cmdea.hdf5io import InputFileError, read_measured

    try:
        return read_measured(path)
    except InputFileError as exc:
        raise UsageError(f"{option}: {exc}") from None


def _robust_output(result) -> dict | None:
    fit = result.robust
    if fit is None:
        return None
    return {"names": fit.names, "values": fit.values, "standard_errors": fit.standard_errors,
            "units": fit.units, "std": fit.std, "interval_95": fit.interval_95,
            "flagged": fit.flagged, "flag_z": fit.flag_z, "reference_state": fit.reference_state}


def _write_estimate(args, config: dict, measured: dict, result, scores: dict) -> None:
    from cmdea.hdf5io import write_estimate

    width = max(len(p.best_objective) for p in result.phases)
    history = np.full((len(result.phases), width), np.nan)
    for i, phase in enumerate(result.phases):
        history[i, : len(phase.best_objective)] = phase.best_objective
    attrs = {
        "method": args.method,
        "seed": args.seed,
        "speed_kmh": float(measured["attrs"]["speed_kmh"]),
        "spectrum": str(measured["attrs"].get("spectrum", "")),
        "noise_level": float(measured["attrs"].get("noise_level", 0.0)),
        "wall_time_s": result.wall_time_s,
        "n_forward_evaluations": result.n_forward_evaluations,
        "n_simulated_samples": result.n_simulated_samples,
        "source_file": str(args.input),
        **scores,
    }
    write_estimate(
        args.output,
        config_text=_config_text(config),
        attrs=attrs,
        damage=result.damage,
        true_damage=measured["track/estimated_damage"],
        improved_damage=result.improved_damage,
        best_objective=history,
        phase_units=np.array([[p.units[0], p.units[-1]] for p in result.phases]),
        early_exit=np.array([p.early_exit for p in result.phases]),
        robust=_robust_output(result),
    )


def cmd_estimate(args) -> None:
    from cmdea import metrics
    from cmdea.config import estimation_options, load_config
    from cmdea.estimation import METHODS, Estimator

    _check_out(args.output)
    if args.method not in METHODS:
        raise UsageError(f"--method: {args.method!r} is not one of {', '.join(METHODS)}")
    if not (np.isfinite(args.threshold) and 0 <= args.threshold < 1):
        raise UsageError(f"--threshold: {args.threshold} must be in [0, 1)")
    if args.start and args.method != "refined":
        raise UsageError("--start: only the refined method starts from an estimate")
    if args.reference and args.method != "robust":
        raise UsageError("--reference: only the robust method takes reference passes")
    config = load_config(args.config)
    options = estimation_options(config, args.generations)
    measured, model = _measured_model(config, args.input)
    references = [_reference(config, path, model) for path in args.reference]
    start = _read_start(args.start) if args.start else None
    say = _progress(args.quiet)
    estimator = Estimator(model, measured["signal/wheel_acceleration"], measured["track/damage"],
                          options, progress=say)
    say(f"estimate: {args.method}, {model.geometry.n_estimated} units, seed {args.seed}")
    result = estimator.run(args.method, np.random.default_rng(args.seed), start=start,
                           references=references)
    truth = measured["track/estimated_damage"]
    scores = metrics.summarize(truth, result.damage, args.threshold) if truth is not None else {}
    _write_estimate(args, config, measured, result, scores)
    if scores:
        say(
            f"estimate: E = {scores['E']:.4e}, max |error| = {scores['max_abs_error']:.4f}, "
            f"{result.wall_time_s:.1f} s, {result.n_forward_evaluations} simulations"
        )
    if result.robust is not None:
        say(f"estimate: {int(result.robust.flagged.sum())} units flagged damaged "
            f"(d - {result.robust.flag_z:g} std > 0)")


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
    from cmdea.estimation import METHODS
    from cmdea.irregularity import SPECTRA
    from cmdea.metrics import DETECTION_THRESHOLD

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
                help=f"{' | '.join(SPECTRA)} (default china)",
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
    p.add_argument("--method", default="improved",
                   help=f"{' | '.join(METHODS)} (default improved)")
    p.add_argument("--seed", type=int, default=0, help="GA seed")
    p.add_argument("--generations", type=int, help="override estimation max_generations")
    p.add_argument("--start", help="refined only: start from this estimate file's /estimate/damage "
                   "(e.g. the improved estimate with the same seed) instead of running the GA")
    p.add_argument("--reference", action="append", default=[], metavar="REF.h5",
                   help="robust only: an earlier measured pass of the same train over the same "
                   "stretch (any speed); the degrees reported are those developed since. "
                   "Repeatable, oldest first")
    p.add_argument("--threshold", type=float, default=DETECTION_THRESHOLD,
                   help="a unit counts as damaged when d > this, for the precision and recall "
                   f"against a known truth (default {DETECTION_THRESHOLD:g}, the workflow's "
                   "detection_threshold)")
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
