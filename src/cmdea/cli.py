"""The ``cmdea`` command line: simulate, measure, import, estimate, a line's map, bench.

Every command writes its output through a temporary file renamed on success. Bad input (a
:class:`cmdea.errors.InputError`) ends with one line on stderr naming the field and exit
status 2, never a traceback; any other exception is a bug and shows its traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from cmdea import __version__
from cmdea.errors import InputError, UsageError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _check_speed(speed: float) -> None:
    if not (np.isfinite(speed) and speed > 0):
        raise UsageError(f"--speed: {speed} km/h must be > 0")


def _check_out(path: str, option: str = "-o") -> None:
    if Path(path).exists() and Path(path).is_dir():
        raise UsageError(f"{option}: {path} is a directory")


def _progress(quiet: bool):
    def say(message: str) -> None:
        if not quiet:
            print(message, file=sys.stderr, flush=True)

    return say


# ------------------------------------------------------------------------------- commands
# Each checks its options, then calls its pipeline (cmdea.pipelines) with plain values.
def cmd_irregularity(args) -> None:
    from cmdea.config import load_config
    from cmdea.pipelines import irregularity

    _check_out(args.output)
    irregularity(load_config(args.config), args.spectrum, args.seed, args.output)


def cmd_simulate(args) -> None:
    from cmdea.config import load_config
    from cmdea.pipelines import simulate

    _check_out(args.output)
    _check_speed(args.speed)
    simulate(load_config(args.config), args.output, args.speed, args.damage, args.spectrum,
             args.seed, args.irregularity, args.lead_in_m)


def cmd_noise(args) -> None:
    from cmdea.pipelines import noise

    _check_out(args.output)
    if not (np.isfinite(args.level) and args.level >= 0):
        raise UsageError(f"--level: {args.level} must be >= 0 (0.05 = 5 % of the signal RMS)")
    noise(args.input, args.output, args.level, args.seed)


def _measure_options(args):
    """The measurement chain's settings, checked; None where the option is not given."""
    def check(name: str, value, ok, bound: str):
        if value is not None and not (np.isfinite(value) and ok(value)):
            raise UsageError(f"--{name}: {value:g} must be {bound}")

    check("noise-level", args.noise_level, lambda v: v >= 0, ">= 0 (0.01 = 1 % of the RMS)")
    check("noise-density", args.noise_density, lambda v: v >= 0, ">= 0 (m/s^2/sqrt(Hz))")
    check("lowpass-hz", args.lowpass_hz, lambda v: v > 0, "> 0 (Hz)")
    check("profile-error-mm", args.profile_error_mm, lambda v: v >= 0, ">= 0 (mm)")
    check("profile-min-wavelength-m", args.profile_min_wavelength_m, lambda v: v > 0, "> 0 (m)")
    check("profile-offset-m", args.profile_offset_m, lambda v: True, "finite (m)")
    check("speed-error", args.speed_error, lambda v: v > -1, "> -1 (0.005 = +0.5 %)")
    if args.lowpass_hz is not None and args.lowpass_order < 1:  # the order of a filter asked for
        raise UsageError(f"--lowpass-order: {args.lowpass_order} must be >= 1")
    from cmdea.pipelines import MeasureSettings

    return MeasureSettings(args.noise_level, args.noise_density, args.lowpass_hz,
                           args.lowpass_order, args.profile_error_mm,
                           args.profile_min_wavelength_m, args.profile_offset_m,
                           args.speed_error)


def cmd_measure(args) -> None:
    from cmdea.pipelines import measure

    _check_out(args.output)
    measure(args.input, args.output, _measure_options(args), args.seed)


def cmd_import(args) -> None:
    from cmdea.config import load_config
    from cmdea.pipelines.campaign import ImportRequest, import_record

    _check_out(args.output)
    if not (np.isfinite(args.register_window_m) and args.register_window_m > 0):
        raise UsageError(f"--register-window-m: {args.register_window_m:g} must be > 0 (m)")
    if args.first_slab_chainage_m is not None:
        if not np.isfinite(args.first_slab_chainage_m):
            raise UsageError(f"--first-slab-chainage-m: {args.first_slab_chainage_m} must be "
                             "finite (m)")
        if args.layout:
            raise UsageError("--first-slab-chainage-m: the layout file gives the slabs' starts")
    request = ImportRequest(args.acceleration, args.positions, args.profile, args.output,
                            args.layout, args.acceleration_unit, args.axle,
                            args.first_slab_chainage_m, not args.no_register,
                            args.register_window_m)
    import_record(load_config(args.config), request, _progress(args.quiet))


def cmd_export(args) -> None:
    from cmdea.config import load_config
    from cmdea.pipelines.campaign import ExportRequest, export_record

    if Path(args.output).exists() and not Path(args.output).is_dir():
        raise UsageError(f"-o: {args.output} is a file, not a directory")
    if args.chainage_origin_m is not None and not np.isfinite(args.chainage_origin_m):
        raise UsageError(f"--chainage-origin-m: {args.chainage_origin_m} must be finite (m)")
    if not (np.isfinite(args.position_rate_hz) and args.position_rate_hz >= 0):
        raise UsageError(f"--position-rate-hz: {args.position_rate_hz:g} must be >= 0 (Hz; 0: "
                         "a fix per sample)")
    if not (np.isfinite(args.profile_spacing_m) and args.profile_spacing_m >= 0):
        raise UsageError(f"--profile-spacing-m: {args.profile_spacing_m:g} must be >= 0 (m; 0: "
                         "the record's own points)")
    request = ExportRequest(args.input, args.output, args.chainage_origin_m,
                            args.acceleration_unit, args.position_rate_hz,
                            args.profile_spacing_m, args.gzip)
    export_record(load_config(args.config), request, _progress(args.quiet))


def cmd_effect_index(args) -> None:
    from cmdea.config import load_config
    from cmdea.pipelines import effect_index

    _check_out(args.output)
    _check_speed(args.speed)
    effect_index(load_config(args.config), args.output, args.speed, args.spectrum, args.seed,
                 args.unit)


def cmd_compile(args) -> None:
    """The time-step loop in one precision compiled into numba's cache, or loaded from it
    (:func:`cmdea.pipelines.compile_kernel`), on a short track."""
    from cmdea.config import load_config
    from cmdea.pipelines import COMPILE_TRACK, compile_kernel

    _check_out(args.output)
    compile_kernel(load_config(args.config, overrides=COMPILE_TRACK), args.precision,
                   args.output)


def cmd_estimate(args) -> None:
    from cmdea.config import load_config
    from cmdea.estimation import METHODS, STARTS_FROM_IMPROVED
    from cmdea.pipelines import EstimateRequest, estimate

    _check_out(args.output)
    if args.method not in METHODS:
        raise UsageError(f"--method: {args.method!r} is not one of {', '.join(METHODS)}")
    if not (np.isfinite(args.threshold) and 0 <= args.threshold < 1):
        raise UsageError(f"--threshold: {args.threshold} must be in [0, 1)")
    if args.start and args.method not in STARTS_FROM_IMPROVED:
        raise UsageError("--start: only the refined and robust methods start from an estimate")
    if args.reference and args.method != "robust":
        raise UsageError("--reference: only the robust method takes reference passes")
    if not (np.isfinite(args.profile_error_mm) and args.profile_error_mm >= 0):
        raise UsageError(f"--profile-error-mm: {args.profile_error_mm} must be >= 0 and finite "
                         "(mm)")
    if args.profile_error_mm > 0 and args.method != "robust":
        raise UsageError("--profile-error-mm: only the robust method fits a profile correction")
    if args.save_start is not None:
        _check_save_start(args)
    _check_start_method(args)
    config = load_config(args.config)
    request = EstimateRequest(args.input, args.output, args.method, args.seed,
                              args.generations, args.start, args.save_start, args.reference,
                              args.threshold, args.start_method, args.profile_error_mm)
    estimate(config, request, _progress(args.quiet))


def _check_start_method(args) -> None:
    from cmdea.estimation import START_METHODS, STARTS_FROM_IMPROVED

    name = args.start_method
    if name is not None and name not in START_METHODS:
        raise UsageError(f"--start-method: {name!r} is not one of {', '.join(START_METHODS)}")
    if name is not None and (args.method not in STARTS_FROM_IMPROVED or args.start
                             or (args.save_start is not None and name != "improved")):
        raise UsageError("--start-method: only refined and robust take it, without --start "
                         "(and --save-start only with improved)")


def _check_save_start(args) -> None:
    """--save-start: refined only, without --start, to a file other than -o."""
    if args.method != "refined":
        raise UsageError("--save-start: only the refined method writes the improved estimate "
                         "it starts from")
    if args.start:
        raise UsageError("--save-start: the start is read from --start, not estimated")
    _check_out(args.save_start, "--save-start")
    if Path(args.save_start).resolve() == Path(args.output).resolve():
        raise UsageError(f"--save-start: {args.save_start} is also the -o file")


def cmd_line(args) -> None:
    """``cmdea line split|stitch|map|compare``: a line in segments."""
    from cmdea.pipelines import line

    say = _progress(args.quiet)
    if args.line_command == "split":
        from cmdea.config import load_config

        if Path(args.output).exists() and not Path(args.output).is_dir():
            raise UsageError(f"-o: {args.output} is not a directory")
        line.split(load_config(args.config), args.record, args.output, args.segment_slabs,
                   args.overlap_slabs, say)
    elif args.line_command == "stitch":
        _check_out(args.output)
        if args.csv is not None:
            _check_out(args.csv, "--csv")
        if not (np.isfinite(args.threshold) and 0 <= args.threshold < 1):
            raise UsageError(f"--threshold: {args.threshold} must be in [0, 1)")
        line.stitch(args.segments, args.estimates, args.output, args.csv, args.threshold, say)
    elif args.line_command == "map":
        _check_out(args.output)
        line.line_map(args.map, args.output, args.truth, say)
    else:
        _check_out(args.output)
        line.compare(args.first, args.second, args.output, say)


def cmd_bench(args) -> None:
    import json

    from cmdea_bench import paper_damage, run_bench

    damage = args.damage if args.damage is not None else paper_damage()
    report = run_bench(
        quick=args.quick,
        damage=None if args.no_estimation else damage,
        progress=_progress(args.quiet),
    )
    json.dump(report, sys.stdout, indent=2)
    sys.stdout.write("\n")


# ------------------------------------------------------------------------------- parser
def _common_options(p: argparse.ArgumentParser, spectrum: bool = True,
                    speed: bool = True) -> None:
    """--config, and --speed, --spectrum and the irregularity --seed where asked for."""
    from cmdea.irregularity import SPECTRA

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


def _add_measure(sub) -> None:
    """``cmdea measure``: the measurement chain's options."""
    p = sub.add_parser("measure", help="a campaign's record of a simulated pass: sensor, "
                       "odometer, recording car; the truth kept in /truth")
    p.add_argument("input", help="a cmdea simulate output (clean)")
    p.add_argument("--noise-level", type=float,
                   help="the paper's white noise, this share of the clean RMS (0.01 = 1 %%)")
    p.add_argument("--noise-density", type=float,
                   help="sensor noise density, m/s^2/sqrt(Hz) (white to the Nyquist frequency)")
    p.add_argument("--lowpass-hz", type=float,
                   help="sensor and anti-aliasing filter: Butterworth -3 dB frequency, causal")
    p.add_argument("--lowpass-order", type=int, default=4, help="Butterworth order (default 4)")
    p.add_argument("--profile-error-mm", type=float,
                   help="RMS error of the recording car's profile, mm")
    p.add_argument("--profile-min-wavelength-m", type=float,
                   help="shortest wavelength the recording car reports, m")
    p.add_argument("--profile-offset-m", type=float,
                   help="longitudinal registration error of the profile, m")
    p.add_argument("--speed-error", type=float,
                   help="odometer: the file says v (1 + E) and positions grow at that speed")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the sensor noise (the profile error uses [seed, 1])")
    p.add_argument("-o", "--output", required=True)
    p.set_defaults(func=cmd_measure)


def _add_campaign(sub) -> None:
    """``cmdea import`` and ``cmdea export``: a campaign's files to a record and back."""
    units = ("m/s2", "g")
    p = sub.add_parser("import", help="a campaign's files (acceleration, positions, profile, "
                       "layout: CSV or Parquet) as a measured record of the model's sampling")
    p.add_argument("--acceleration", required=True, metavar="F",
                   help="time_s and one column per axle box, e.g. 'axle_1 [g]' (positive "
                   "downward)")
    p.add_argument("--positions", required=True, metavar="F",
                   help="time_s, chainage_m: odometer or GNSS fixes at any rate")
    p.add_argument("--profile", required=True, metavar="F",
                   help="chainage_m, level_mm: the recording car's longitudinal level, "
                   "positive downward")
    p.add_argument("--layout", metavar="F", help="slab, start_chainage_m (default: regular "
                   "slabs of the model's slab.length)")
    p.add_argument("--config", help="model YAML overriding config/model.yaml (its "
                   "integration.sampling_rate and slab.length)")
    p.add_argument("--acceleration-unit", choices=units,
                   help="unit of axle columns whose header gives none")
    p.add_argument("--axle", metavar="NAME", help="the axle estimated from (default: the "
                   "first column after time_s)")
    p.add_argument("--first-slab-chainage-m", type=float, metavar="C",
                   help="without --layout: the first slab's start (default: the profile's "
                   "first chainage)")
    p.add_argument("--no-register", action="store_true",
                   help="take the profile's chainage as given (no registration)")
    p.add_argument("--register-window-m", type=float, default=60.0, metavar="M",
                   help="length of record the registration simulates and compares (default "
                   "60)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("-o", "--output", required=True)
    p.set_defaults(func=cmd_import)

    p = sub.add_parser("export", help="a measured record as a campaign's files (CSV, full "
                       "precision)")
    p.add_argument("input", help="a cmdea measure or cmdea import output")
    p.add_argument("--chainage-origin-m", type=float, metavar="C",
                   help="chainage of the record's x = 0 (default: its chainage_origin_m)")
    p.add_argument("--config", help="model YAML overriding config/model.yaml (slab.length, "
                   "and geometry.slabs for a record without a layout)")
    p.add_argument("--acceleration-unit", choices=units, default="m/s2",
                   help="unit of the acceleration file (default m/s2)")
    p.add_argument("--position-rate-hz", type=float, default=100.0, metavar="HZ",
                   help="rate of the position fixes (default 100; 0: one per sample)")
    p.add_argument("--profile-spacing-m", type=float, default=0.25, metavar="M",
                   help="spacing of the profile's points (default 0.25; 0: the record's own "
                   "points)")
    p.add_argument("--gzip", action="store_true", help="acceleration.csv.gz")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("-o", "--output", required=True, metavar="DIR")
    p.set_defaults(func=cmd_export)


def _add_line(sub) -> None:
    """``cmdea line``: a line of any length in overlapping segments."""
    from cmdea.metrics import DETECTION_THRESHOLD

    p = sub.add_parser("line", help="a line of any length: split a record into overlapping "
                       "segments, stitch their estimates into one map, draw it")
    lsub = p.add_subparsers(dest="line_command", required=True, parser_class=_Parser)
    q = lsub.add_parser("split", help="cut a line record into segment records and configs")
    q.add_argument("record", help="a measured file of the whole line (cmdea measure / import)")
    q.add_argument("--config", help="the model YAML (its known slabs before/after are each "
                   "segment's margins; its geometry.slabs the line's for a record without "
                   "line_slabs)")
    q.add_argument("--segment-slabs", type=int, default=10,
                   help="estimated slabs per segment (default 10: the paper's 16-slab model)")
    q.add_argument("--overlap-slabs", type=int, default=2,
                   help="estimated slabs consecutive segments share (default 2)")
    q.add_argument("--quiet", action="store_true", help="no progress on stderr")
    q.add_argument("-o", "--output", required=True, help="directory of the segments")
    q = lsub.add_parser("stitch", help="the segments' estimates as one table of the line")
    q.add_argument("segments", help="segments.csv of cmdea line split")
    q.add_argument("estimates", nargs="+", help="one estimate file per segment, in order")
    q.add_argument("--csv", help="also write the table as CSV here")
    q.add_argument("--threshold", type=float, default=DETECTION_THRESHOLD,
                   help="estimates without intervals (refined): flagged when d > this "
                   f"(default {DETECTION_THRESHOLD:g})")
    q.add_argument("--quiet", action="store_true")
    q.add_argument("-o", "--output", required=True, help="the line map (HDF5)")
    q = lsub.add_parser("map", help="the condition map figure along the chainage")
    q.add_argument("map", help="a line map of cmdea line stitch")
    q.add_argument("--truth", help="truth.csv: chainage_from_m, chainage_to_m, degree")
    q.add_argument("--quiet", action="store_true")
    q.add_argument("-o", "--output", required=True, help="the figure (PNG)")
    q = lsub.add_parser("compare", help="two inspections of the same line compared")
    q.add_argument("first", help="the earlier inspection's line map")
    q.add_argument("second", help="the later inspection's line map")
    q.add_argument("--quiet", action="store_true")
    q.add_argument("-o", "--output", required=True, help="the figure (PNG)")
    p.set_defaults(func=cmd_line)


def build_parser() -> argparse.ArgumentParser:
    from cmdea.estimation import DEFAULT_START_METHOD, METHODS, START_METHODS
    from cmdea.metrics import DETECTION_THRESHOLD

    parser = _Parser(prog="cmdea", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"cmdea {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("irregularity", help="sample a rail profile")
    _common_options(p, speed=False)
    p.add_argument("-o", "--output", required=True)
    p.set_defaults(func=cmd_irregularity)

    p = sub.add_parser("simulate", help="simulate a pass: the 'measured' wheel acceleration")
    _common_options(p)
    p.add_argument("--irregularity", help="HDF5 file with /irregularity/x_m and z_m")
    p.add_argument("--damage", default="", help="unit:degree,... e.g. 11:0.2,31:0.4")
    p.add_argument("--lead-in-m", type=float, default=0.0,
                   help="m of approach run before the model's pass, on healthy slabs ahead of "
                   "slab 1 (default 0: the pass starts from static equilibrium)")
    p.add_argument("-o", "--output", required=True)
    p.set_defaults(func=cmd_simulate)

    _add_measure(sub)
    _add_campaign(sub)

    p = sub.add_parser("noise", help="add Gaussian noise at a fraction of the signal RMS")
    p.add_argument("input")
    p.add_argument("--level", type=float, required=True, help="0.05 = 5 %% of the RMS")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("-o", "--output", required=True)
    p.set_defaults(func=cmd_noise)

    p = sub.add_parser("effect-index", help="paper Fig. 5: effect of one unit with d = 1")
    _common_options(p)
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
    p.add_argument("--start", help="refined and robust: start from this estimate file's "
                   "/estimate/damage (e.g. the improved estimate with the same seed) instead "
                   "of computing a start (--start-method)")
    p.add_argument("--save-start", metavar="IMPROVED.h5",
                   help="refined only, without --start: run the improved method first, write "
                   "its estimate here (the file --method improved writes) and refine it, in "
                   "one process: the -o file is the one --start IMPROVED.h5 gives")
    p.add_argument("--start-method", metavar="NAME",
                   help=f"refined and robust, without --start: {' | '.join(START_METHODS)} "
                   f"(default {DEFAULT_START_METHOD}; improved: the paper's phased GA)")
    p.add_argument("--reference", action="append", default=[], metavar="REF.h5",
                   help="robust only: an earlier measured pass of the same train over the same "
                   "stretch (any speed); the degrees reported are those developed since. "
                   "Repeatable, oldest first")
    p.add_argument("--profile-error-mm", type=float, default=0.0, metavar="S",
                   help="robust only: the given profile's stated error (mm, the recording "
                   "car's accuracy): a B-spline correction of the profile with that prior SD "
                   "per coefficient is fitted with the degrees, shared by the --reference "
                   "passes, and written to /estimate/profile_correction (default 0: the "
                   "profile taken as exact)")
    p.add_argument("--threshold", type=float, default=DETECTION_THRESHOLD,
                   help="a unit counts as damaged when d > this, for the precision and recall "
                   f"against a known truth (default {DETECTION_THRESHOLD:g}, the workflow's "
                   "detection_threshold)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("-o", "--output", required=True)
    p.set_defaults(func=cmd_estimate)

    _add_line(sub)

    p = sub.add_parser("compile", help="compile the time-step loop into numba's cache (or "
                       "load it) in one precision; a JSON record of what was done")
    p.add_argument("--config", help="model YAML overriding config/model.yaml")
    p.add_argument("--precision", choices=("double", "single"), required=True,
                   help="of the sine products: double (records, fits), single (the GA methods)")
    p.add_argument("-o", "--output", required=True)
    p.set_defaults(func=cmd_compile)

    p = sub.add_parser("bench", help="speed and memory figures as JSON")
    p.add_argument("--quick", action="store_true", help="short track, for a smoke run")
    p.add_argument("--no-estimation", action="store_true", help="forward model only")
    p.add_argument("--damage", help="case the estimators are timed on (unit:degree,...; default "
                   "the paper's case, Eq. 10)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    import os

    from threadpoolctl import threadpool_limits

    # One BLAS thread per process: the workflow runs one job per core, and the timings and
    # targets are per core. CMDEA_BLAS_THREADS overrides it.
    threadpool_limits(int(os.environ.get("CMDEA_BLAS_THREADS", "1")))
    try:
        args.func(args)
    except InputError as exc:  # the user's to fix; any other exception is a bug: its traceback
        sys.stderr.write(f"cmdea {args.command}: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("cmdea: interrupted\n")
        return 130
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
