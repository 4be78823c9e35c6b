"""Make an example campaign of a line: the files a logger and a recording car deliver.

    python examples/line/make_campaign.py examples/line/line-100m.yaml -o DIR
    python examples/line/make_campaign.py examples/line/line-100m.yaml -o DIR --inspection 2027-09

From a recipe (examples/line/*.yaml: the line's length, its defects, the track's scatter, the
train's speed, the measurement chain, the logger's rate, the chainage origin, the seeds) the
project's own truth model simulates each inspection of the line (``cmdea simulate`` with a
truth model file that has track scatter, as the field study's), records it through a
campaign's chain (``cmdea measure``: sensor noise, anti-alias low-pass, the recording car's
profile error and registration offset, the odometer's speed error) and writes it as the CSV
files of the documented campaign layout (``cmdea export``):

    DIR/<inspection>/acceleration.csv.gz   time_s, one column per axle box (m/s2)
    DIR/<inspection>/positions.csv         time_s, chainage_m (the odometer's)
    DIR/<inspection>/profile.csv           chainage_m, level_mm (the recording car's)
    DIR/<inspection>/layout.csv            slab, start_chainage_m
    DIR/<inspection>/truth.csv             the answer key: chainage_from_m, chainage_to_m,
                                           slab, unit, degree of every estimated unit
    DIR/<inspection>/truth-model.yaml      the truth model the pass was simulated with

``cmdea import`` never reads truth.csv or truth-model.yaml. The line's slabs are the stretch
that is estimated plus the model's known slabs before it (geometry.known_slabs_before, 5)
and after it (known_slabs_after, 1): a 100 m stretch of 16 slabs is a line of 22 slabs.
Every inspection runs over the same track (one rail profile, one draw of the scatter); a
later inspection changes the degrees it names and draws its own measurement chain.

The same recipe gives the same bytes: every random draw comes from the recipe's seeds, and
the compressed file is written without a time stamp. Files are written to a temporary
directory beside DIR and moved into place at the end (with --inspection, that inspection's
directory alone: the inspections of a long line are simulated side by side). A bad recipe:
one line naming the entry, exit status 2.
"""

from __future__ import annotations

import argparse
import csv
import gzip
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from cmdea.config import ConfigError, load_config, model_parameters

CAMPAIGN_FILES = ("acceleration.csv.gz", "positions.csv", "profile.csv", "layout.csv")
# cmdea measure's options a recipe may set (measure: section)
MEASURE_OPTIONS = ("noise_level", "noise_density", "lowpass_hz", "lowpass_order",
                   "profile_error_mm", "profile_min_wavelength_m", "profile_offset_m",
                   "speed_error")


class RecipeError(ValueError):
    """A recipe entry that is missing or wrong; the message names it."""


# ------------------------------------------------------------------------------- the recipe
def _number(entry, name: str, *, low=None, high=None, integer=False) -> float:
    if isinstance(entry, bool) or not isinstance(entry, (int, float)):
        raise RecipeError(f"{name}: {entry!r} is not a number")
    if integer and int(entry) != entry:
        raise RecipeError(f"{name}: {entry!r} is not a whole number")
    if (low is not None and entry < low) or (high is not None and entry > high):
        raise RecipeError(f"{name}: {entry!r} is outside [{low}, {high}]")
    return int(entry) if integer else float(entry)


def _get(mapping: dict, key: str, where: str):
    if not isinstance(mapping, dict) or key not in mapping:
        raise RecipeError(f"{where}{key}: missing")
    return mapping[key]


def _defects(entries, name: str, n_units: int) -> dict[int, float]:
    """{unit: degree} of a list of {units: [...], degree: d} (units 1-based along the
    estimated stretch, as cmdea simulate --damage numbers them)."""
    if not isinstance(entries, list):
        raise RecipeError(f"{name}: a list of {{units: [...], degree: d}}")
    out: dict[int, float] = {}
    for i, entry in enumerate(entries):
        where = f"{name}[{i}]."
        units = _get(entry, "units", where)
        if not isinstance(units, list) or not units:
            raise RecipeError(f"{where}units: a non-empty list of unit numbers")
        degree = _number(_get(entry, "degree", where), f"{where}degree", low=0, high=1)
        for unit in units:
            out[_number(unit, f"{where}units", low=1, high=n_units, integer=True)] = degree
    return out


def read_recipe(path: str) -> dict:
    """The recipe, checked; RecipeError naming the entry."""
    try:
        with open(path) as fh:
            recipe = yaml.safe_load(fh)
    except OSError as exc:
        raise RecipeError(f"recipe: cannot read {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise RecipeError(f"recipe: {path} is not valid YAML ({exc.__class__.__name__})") from None
    if not isinstance(recipe, dict):
        raise RecipeError(f"recipe: {path} must hold a mapping")
    known = {"name", "description", "model", "estimated_slabs", "chainage_origin_m",
             "speed_kmh", "spectrum", "lead_in_m", "record_end_margin_m", "logger_rate_hz",
             "seeds", "variability", "measure", "defects", "inspections"}
    for key in recipe:
        if key not in known:
            raise RecipeError(f"{key}: not an entry of a campaign recipe")
    _number(_get(recipe, "estimated_slabs", ""), "estimated_slabs", low=1, integer=True)
    _number(_get(recipe, "chainage_origin_m", ""), "chainage_origin_m", low=0)
    _number(_get(recipe, "speed_kmh", ""), "speed_kmh", low=1, high=500)
    _number(_get(recipe, "logger_rate_hz", ""), "logger_rate_hz", low=1)
    _number(recipe.get("lead_in_m", 0), "lead_in_m", low=0)
    _number(recipe.get("record_end_margin_m", 0.65), "record_end_margin_m", low=0)
    seeds = _get(recipe, "seeds", "")
    for key in ("profile", "scatter"):
        _number(_get(seeds, key, "seeds."), f"seeds.{key}", low=0, integer=True)
    measure = recipe.get("measure", {}) or {}
    if not isinstance(measure, dict):
        raise RecipeError("measure: a mapping of cmdea measure options")
    for key, value in measure.items():
        if key not in MEASURE_OPTIONS:
            raise RecipeError(f"measure.{key}: not a cmdea measure option "
                              f"({', '.join(MEASURE_OPTIONS)})")
        _number(value, f"measure.{key}")
    inspections = _get(recipe, "inspections", "")
    if not isinstance(inspections, list) or not inspections:
        raise RecipeError("inspections: a non-empty list")
    names = set()
    for i, inspection in enumerate(inspections):
        where = f"inspections[{i}]."
        name = str(_get(inspection, "name", where))
        if not name or "/" in name or name in names:
            raise RecipeError(f"{where}name: {name!r} is empty, has a '/' or is used twice")
        names.add(name)
        _number(_get(inspection, "seed", where), f"{where}seed", low=0, integer=True)
        for key, value in (inspection.get("measure") or {}).items():
            if key not in MEASURE_OPTIONS:
                raise RecipeError(f"{where}measure.{key}: not a cmdea measure option")
            _number(value, f"{where}measure.{key}")
    return recipe


# ----------------------------------------------------------------------------- the campaign
def line_geometry(recipe: dict, model_path: str) -> dict:
    """The line's slabs and units from the recipe and the nominal model."""
    nominal = load_config(model_path)
    before = int(nominal["geometry"]["known_slabs_before"]["value"])
    after = int(nominal["geometry"]["known_slabs_after"]["value"])
    estimated = int(recipe["estimated_slabs"])
    return {"slabs": before + estimated + after, "known_before": before,
            "known_after": after, "estimated_slabs": estimated,
            "slab_length": float(nominal["slab"]["length"]["value"]),
            "units_per_slab": int(nominal["ca_mortar"]["units_per_slab"]["value"])}


def truth_model(recipe: dict, model_path: str, geometry: dict) -> dict:
    """The truth model file: the nominal model on the line's slabs, simulated at the
    logger's rate, running on past the last estimated unit, with the recipe's scatter."""
    source = f"example campaign {recipe.get('name', '')}".rstrip()
    overrides = {
        "geometry": {
            "slabs": {"value": geometry["slabs"], "unit": "-",
                      "source": f"{source}: {geometry['known_before']} known + "
                                f"{geometry['estimated_slabs']} estimated + "
                                f"{geometry['known_after']} known slabs"},
            "end_margin": {"value": float(recipe.get("record_end_margin_m", 0.65)),
                           "unit": "m", "source": f"{source}: the record runs on past the "
                                                  "last estimated unit"}},
        "integration": {
            "sampling_rate": {"value": float(recipe["logger_rate_hz"]), "unit": "Hz",
                              "source": f"{source}: the logger's rate"}},
    }
    if recipe.get("variability"):
        overrides["variability"] = {"seed": int(recipe["seeds"]["scatter"]),
                                    **recipe["variability"]}
    config = load_config(model_path, overrides)
    for section, entries in overrides.items():  # merge keeps the nominal source: say why
        if section != "variability":
            for key, entry in entries.items():
                config[section][key]["source"] = entry["source"]
    model_parameters(config)  # the truth must be a model the package accepts
    return config


def inspection_degrees(recipe: dict, geometry: dict) -> list[dict[int, float]]:
    """Per inspection {unit: degree}: the recipe's defects, then each inspection's changes
    laid over the previous inspection's (a defect grows, a new one appears)."""
    n_units = geometry["estimated_slabs"] * geometry["units_per_slab"]
    degrees = _defects(recipe.get("defects", []), "defects", n_units)
    out = []
    for i, inspection in enumerate(recipe["inspections"]):
        degrees = {**degrees, **_defects(inspection.get("changes", []),
                                         f"inspections[{i}].changes", n_units)}
        out.append(dict(degrees))
    return out


def write_truth(path: Path, degrees: dict[int, float], geometry: dict, origin: float) -> None:
    """truth.csv: every estimated unit with its chainage, its slab (layout id: the line's
    slab number), its unit within the slab and its degree (0: healthy)."""
    per_slab, length = geometry["units_per_slab"], geometry["slab_length"]
    unit_length = length / per_slab
    with open(path, "w", newline="") as fh:
        out = csv.writer(fh, lineterminator="\n")
        out.writerow(["chainage_from_m", "chainage_to_m", "slab", "unit", "degree"])
        for k in range(geometry["estimated_slabs"] * per_slab):
            slab = geometry["known_before"] + k // per_slab + 1
            start = origin + (slab - 1) * length + (k % per_slab) * unit_length
            out.writerow([f"{start:.3f}", f"{start + unit_length:.3f}", slab,
                          k % per_slab + 1, f"{degrees.get(k + 1, 0.0):g}"])


def _run(command: list[str], log) -> None:
    start = time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True)
    log(f"  {' '.join(command)}  ({time.perf_counter() - start:.1f} s)")
    if result.returncode != 0:
        sys.stderr.write(result.stdout + result.stderr)
        raise RuntimeError(f"{command[0]} {command[1]} failed (exit {result.returncode})")


def _deterministic_gzip(directory: Path) -> None:
    """acceleration.csv.gz compressed without a time stamp or file name, whichever of
    acceleration.csv or .csv.gz cmdea export wrote: the same recipe, the same bytes."""
    plain, packed = directory / "acceleration.csv", directory / "acceleration.csv.gz"
    if packed.exists():
        with gzip.open(packed, "rb") as fh:
            data = fh.read()
    else:
        data = plain.read_bytes()
        plain.unlink()
    with open(packed, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", filename="",
                                                 mtime=0, compresslevel=9) as fh:
        fh.write(data)


def measure_options(recipe: dict, inspection: dict) -> list[str]:
    options = {**(recipe.get("measure") or {}), **(inspection.get("measure") or {})}
    out = []
    for key in MEASURE_OPTIONS:
        if options.get(key) is not None:
            out += [f"--{key.replace('_', '-')}", f"{options[key]!r}"]
    return out


def make_campaign(recipe_path: str, output: str, only: str | None = None, log=print) -> None:
    """Every inspection of the recipe into ``output`` (replaced whole), or with ``only`` that
    inspection alone into ``output``/NAME (the others left as they are)."""
    recipe = read_recipe(recipe_path)
    names = [str(i["name"]) for i in recipe["inspections"]]
    if only is not None and only not in names:
        raise RecipeError(f"--inspection {only}: not an inspection of {recipe_path} "
                          f"({', '.join(names)})")
    model_path = recipe.get("model", "config/model.yaml")
    geometry = line_geometry(recipe, model_path)
    origin = float(recipe["chainage_origin_m"])
    truth = truth_model(recipe, model_path, geometry)
    degrees = inspection_degrees(recipe, geometry)
    out = Path(output)
    out.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    umask = os.umask(0)
    os.umask(umask)
    work.chmod(0o777 & ~umask)  # mkdtemp's 0700 would stay on the campaign's directory
    try:
        header = (f"# Truth model of example campaign {recipe.get('name', recipe_path)}, "
                  f"written by examples/line/make_campaign.py from {recipe_path}\n")
        truth_file = work / "truth-model.yaml"
        truth_file.write_text(header + yaml.safe_dump(truth, sort_keys=False))
        log(f"{recipe_path}: a line of {geometry['slabs']} slabs "
            f"({geometry['known_before']} known, {geometry['estimated_slabs']} estimated, "
            f"{geometry['known_after']} known), {geometry['slabs'] * geometry['slab_length']:g} m"
            f" from chainage {origin:g} m, simulated at {recipe['logger_rate_hz']:g} Hz")
        for inspection, damage in zip(recipe["inspections"], degrees, strict=True):
            name = str(inspection["name"])
            if only is not None and name != only:
                continue
            log(f"inspection {name}: "
                + (", ".join(f"{u}:{d:g}" for u, d in sorted(damage.items())) or "healthy"))
            directory = work / name
            directory.mkdir()
            simulated, measured = work / f"{name}.simulate.h5", work / f"{name}.measure.h5"
            _run(["cmdea", "simulate", "--config", str(truth_file),
                  "--speed", f"{float(inspection.get('speed_kmh', recipe['speed_kmh']))!r}",
                  "--spectrum", str(recipe.get("spectrum", "china")),
                  "--seed", str(int(recipe["seeds"]["profile"])),
                  "--lead-in-m", f"{float(recipe.get('lead_in_m', 0))!r}",
                  "--damage", ",".join(f"{u}:{d!r}" for u, d in sorted(damage.items())),
                  "-o", str(simulated)], log)
            _run(["cmdea", "measure", str(simulated), *measure_options(recipe, inspection),
                  "--seed", str(int(inspection["seed"])), "-o", str(measured)], log)
            # the truth model's geometry: the layout's slabs are the line's, not the
            # nominal model's 16
            _run(["cmdea", "export", str(measured), "--chainage-origin-m", f"{origin!r}",
                  "--config", str(truth_file), "--gzip", "-o", str(directory)], log)
            _deterministic_gzip(directory)
            missing = [f for f in CAMPAIGN_FILES if not (directory / f).is_file()]
            if missing:
                raise RuntimeError(f"cmdea export wrote no {', '.join(missing)} in {directory}")
            write_truth(directory / "truth.csv", damage, geometry, origin)
            shutil.copyfile(truth_file, directory / "truth-model.yaml")
            simulated.unlink()
            measured.unlink()
        truth_file.unlink()
        if only is not None:
            out.mkdir(exist_ok=True)
            if (out / only).exists():
                shutil.rmtree(out / only)
            os.replace(work / only, out / only)
        else:
            if out.exists():
                shutil.rmtree(out)
            os.replace(work, out)
    finally:
        if work.exists():
            shutil.rmtree(work)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recipe", help="the campaign's recipe (examples/line/*.yaml)")
    parser.add_argument("-o", "--output", required=True, help="directory of the campaign")
    parser.add_argument("--inspection", metavar="NAME",
                        help="make this inspection alone, into DIR/NAME")
    args = parser.parse_args(argv)
    try:
        make_campaign(args.recipe, args.output, args.inspection)
    except (RecipeError, ConfigError) as exc:
        print(f"make_campaign: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f"make_campaign: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
