"""The random damage pattern of one field-study realisation, from its seed.

A pattern is ``count`` defects, each a run of ``length`` adjacent CA mortar units of one
degree, with at least ``gap`` healthy units between two defects; count, length and degree are
drawn uniformly from their ranges and the defects placed uniformly over the estimated units,
all from one numpy Generator seeded with ``--seed``. The record (JSON) holds the draw's
settings, the defects and the unit:degree spec that ``cmdea simulate --damage`` takes (also
written alone with ``--spec``).

    python field_damage.py --seed 13 --units 100 --count 3 6 --length-units 1 3 \
        --degree 0.1 1 --gap-units 3 -o damage.json --spec damage.txt
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import wfio


def draw_pattern(rng: np.random.Generator, n_units: int, count: tuple[int, int],
                 length_units: tuple[int, int], degree: tuple[float, float],
                 gap_units: int) -> list[dict]:
    """Defects ``{"first_unit", "length_units", "degree"}`` (units 1-based, degree rounded to
    3 decimals), in track order; ValueError naming the setting if they cannot fit."""
    n = int(rng.integers(count[0], count[1] + 1))
    lengths = rng.integers(length_units[0], length_units[1] + 1, size=n)
    degrees = np.round(rng.uniform(degree[0], degree[1], size=n), 3)
    slack = n_units - int(lengths.sum()) - gap_units * (n - 1)
    if slack < 0:
        raise ValueError(f"--count: {n} defects of {lengths.tolist()} units with {gap_units} "
                         f"units between them do not fit on {n_units} units")
    # the free units before each defect: n sorted draws from 0..slack spread the slack
    offsets = np.sort(rng.integers(0, slack + 1, size=n))
    first = offsets + np.concatenate(([0], np.cumsum(lengths[:-1] + gap_units)))
    return [{"first_unit": int(f) + 1, "length_units": int(k), "degree": float(d)}
            for f, k, d in zip(first, lengths, degrees, strict=True)]


def damage_spec(defects: list[dict]) -> str:
    """'12:0.4,13:0.4,40:0.9' for cmdea simulate --damage."""
    return ",".join(f"{d['first_unit'] + i}:{d['degree']:g}" for d in defects
                    for i in range(d["length_units"]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--units", type=int, required=True, help="estimated units")
    parser.add_argument("--count", type=int, nargs=2, required=True, metavar=("MIN", "MAX"))
    parser.add_argument("--length-units", type=int, nargs=2, required=True,
                        metavar=("MIN", "MAX"))
    parser.add_argument("--degree", type=float, nargs=2, required=True, metavar=("MIN", "MAX"))
    parser.add_argument("--gap-units", type=int, required=True)
    parser.add_argument("-o", "--output", required=True)
    parser.add_argument("--spec", help="also write the unit:degree spec alone to this file")
    args = parser.parse_args(argv)
    try:
        defects = draw_pattern(np.random.default_rng(args.seed), args.units, tuple(args.count),
                               tuple(args.length_units), tuple(args.degree), args.gap_units)
    except ValueError as exc:
        print(f"field_damage: error: {exc}", file=sys.stderr)
        return 2
    spec = damage_spec(defects)
    wfio.write_json(args.output, {
        "seed": args.seed, "units": args.units, "count": args.count,
        "length_units": args.length_units, "degree": args.degree,
        "gap_units": args.gap_units, "defects": defects, "spec": spec})
    if args.spec:
        wfio.write_text(args.spec, spec + "\n")
    print(spec)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
