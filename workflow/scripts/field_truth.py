"""The truth model file of a field scenario and realisation, for ``cmdea simulate`` only.

The estimator's model file (with config/model.yaml's defaults), the scenario's ``truth:``
entries laid over it ({value: ...} or a bare number as in a model file, or {factor: f}, f
times the estimator model's value), and the scenario's track scatter with the realisation's
seed. The truth pass runs on past the estimator's pass (``--end-margin-m``, the truth's
geometry.end_margin): a campaign records past the inspected stretch, and an estimator whose
odometer reads slow needs the record to reach beyond the positions it believes. The whole
model is written, each changed entry's source saying what changed it, so that the file alone
tells what the truth was.

    python field_truth.py --model config/model.yaml --scenario pads_p10 \
        --truth '{"rail_pad": {"stiffness": {"factor": 1.1}}}' --scatter-seed 11 \
        --end-margin-m 1.95 -o truth.yaml
"""

from __future__ import annotations

import argparse
import json
import sys

import wfio
import yaml

from cmdea.config import VARIABILITY, ConfigError, load_config, model_parameters, values


def truth_overrides(model: dict, truth: dict, scenario: str) -> dict:
    """``truth`` as model-file entries: factors resolved against ``model``'s values, every
    entry's source naming the scenario. ValueError naming the entry if it is not a parameter."""
    nominal = values(model)
    out: dict = {}
    for section, entries in truth.items():
        if section == VARIABILITY:
            continue
        if section not in nominal or not isinstance(entries, dict):
            raise ValueError(f"truth.{section}: not a section of the model file")
        for key, entry in entries.items():
            if key not in nominal[section]:
                raise ValueError(f"truth.{section}.{key}: not a parameter of the model file")
            base = model[section][key]
            if isinstance(entry, dict) and "factor" in entry:
                value = float(f"{entry['factor'] * float(nominal[section][key]):.12g}")
                why = f"{entry['factor']:g} x the estimator model's {nominal[section][key]:g}"
            else:
                value = entry["value"] if isinstance(entry, dict) else entry
                why = f"{value}"
            out.setdefault(section, {})[key] = {
                "value": value, "unit": base.get("unit", "-") if isinstance(base, dict) else "-",
                "source": f"field scenario {scenario}: {why}"}
    return out


def truth_config(model_path: str, truth: dict, scenario: str, scatter_seed: int,
                 end_margin_m: float | None = None) -> dict:
    """The full truth model (a mapping for a model file); ``end_margin_m`` (m past the last
    estimated unit) replaces the model's end margin unless the scenario's truth sets it."""
    model = load_config(model_path)
    overrides = truth_overrides(model, truth, scenario)
    if end_margin_m is not None and "end_margin" not in overrides.get("geometry", {}):
        overrides.setdefault("geometry", {})["end_margin"] = {
            "value": float(end_margin_m), "unit": "m",
            "source": "field study: the record runs on past the estimator's pass "
                      "(field.record_end_margin_m)"}
    if truth.get(VARIABILITY):
        overrides[VARIABILITY] = {"seed": scatter_seed, **truth[VARIABILITY]}
    config = load_config(model_path, overrides)
    for section, entries in overrides.items():  # merge keeps the nominal source: say why
        if section != VARIABILITY:
            for key, entry in entries.items():
                config[section][key]["source"] = entry["source"]
    model_parameters(config)  # the truth must be a model the package accepts
    return config


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", required=True, help="the estimator's model file")
    parser.add_argument("--truth", required=True, help="the scenario's truth entries (JSON)")
    parser.add_argument("--scatter-seed", type=int, required=True)
    parser.add_argument("--scenario", required=True)
    parser.add_argument("--end-margin-m", type=float,
                        help="m the truth pass runs past the last estimated unit")
    parser.add_argument("-o", "--output", required=True)
    args = parser.parse_args(argv)
    try:
        if args.end_margin_m is not None and not args.end_margin_m >= 0:
            raise ValueError(f"--end-margin-m: {args.end_margin_m} must be >= 0 (m)")
        config = truth_config(args.model, json.loads(args.truth), args.scenario,
                              args.scatter_seed, args.end_margin_m)
    except (ValueError, ConfigError) as exc:
        print(f"field_truth: error: {exc}", file=sys.stderr)
        return 2
    header = (f"# Truth model of field scenario {args.scenario} (scatter seed "
              f"{args.scatter_seed}), written by workflow/scripts/field_truth.py\n")
    wfio.write_text(args.output, header + yaml.safe_dump(config, sort_keys=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
