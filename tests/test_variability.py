"""Tests of cmdea.variability: the lognormal Markov fields' sample mean, CoV and correlation
length against the requested ones (over many draws), and the variability section's parser."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cmdea.variability import (
    SCATTERED,
    FieldSpec,
    VariabilityError,
    lognormal_field,
    parse_variability,
    scatter_factors,
)

SPACING = 0.65  # pads and units, m
N_POSITIONS = 160  # the paper's 16 slabs
N_DRAWS = 400


def _draws(cov: float, length: float, seed: int = 0) -> np.ndarray:
    x = (np.arange(N_POSITIONS) + 0.5) * SPACING
    rng = np.random.default_rng(seed)
    return np.array([lognormal_field(x, cov, length, rng) for _ in range(N_DRAWS)])


def _fitted_correlation_length(f: np.ndarray) -> float:
    """Least-squares fit of rho(k dx) = exp(-k dx / l) to the ensemble autocorrelation of the
    factor field at the lags where it is above 0.1 (lag 0 excluded)."""
    d = (f - f.mean()) / f.std()
    lags, logs = [], []
    for k in range(1, N_POSITIONS // 4):
        rho = float(np.mean(d[:, :-k] * d[:, k:]))
        if rho < 0.1:
            break
        lags.append(k * SPACING)
        logs.append(math.log(rho))
    lags, logs = np.array(lags), np.array(logs)
    return -float(np.sum(lags * lags) / np.sum(lags * logs))  # fit through rho(0) = 1


@pytest.mark.parametrize(("cov", "length"), [(0.10, 0.65), (0.05, 3.25), (0.20, 1.3)])
def test_sample_mean_cov_and_correlation_length(cov, length):
    f = _draws(cov, length)
    assert f.mean() == pytest.approx(1.0, abs=0.01)
    assert f.std() / f.mean() == pytest.approx(cov, rel=0.15)
    assert _fitted_correlation_length(f) == pytest.approx(length, rel=0.15)


def test_field_is_lognormal_with_the_moment_relations():
    f = _draws(0.3, 0.65).ravel()
    s2 = math.log1p(0.3**2)
    assert np.log(f).std() == pytest.approx(math.sqrt(s2), rel=0.03)
    assert np.log(f).mean() == pytest.approx(-0.5 * s2, abs=0.01)
    assert f.min() > 0.0


def test_zero_cov_gives_ones_and_same_draw_count():
    rng_a, rng_b = np.random.default_rng(1), np.random.default_rng(1)
    x = np.arange(10) * 0.65
    assert np.all(lognormal_field(x, 0.0, 1.0, rng_a) == 1.0)
    lognormal_field(x, 0.1, 1.0, rng_b)
    assert rng_a.standard_normal() == rng_b.standard_normal()


@pytest.mark.parametrize(
    ("cov", "length", "field"),
    [(-0.1, 1.0, "cov"), (0.1, 0.0, "correlation_length_m"), (0.1, -1.0, "correlation_length_m")],
)
def test_bad_field_raises_naming_the_field(cov, length, field):
    with pytest.raises(ValueError, match=field):
        lognormal_field(np.arange(5.0), cov, length, np.random.default_rng(0))


def test_parse_the_issue_example():
    spec = parse_variability(
        {
            "seed": 21,
            "rail_pad.stiffness": {"cov": 0.10, "correlation_length_m": 0.65},
            "ca_mortar.stiffness_per_length": {"cov": 0.05, "correlation_length_m": 3.25},
        }
    )
    assert spec.seed == 21
    assert spec.fields == {
        "rail_pad.stiffness": FieldSpec(0.10, 0.65),
        "ca_mortar.stiffness_per_length": FieldSpec(0.05, 3.25),
    }
    assert parse_variability(None) is None
    assert parse_variability({}) is None


@pytest.mark.parametrize(
    ("section", "message"),
    [
        ({"seed": 1, "rail_pad.stiffness": {"cov": -0.1, "correlation_length_m": 1}},
         "variability.rail_pad.stiffness.cov"),
        ({"seed": 1, "ca_mortar.damping_per_length": {"cov": 0.1, "correlation_length_m": 0}},
         "variability.ca_mortar.damping_per_length.correlation_length_m"),
        ({"seed": 1, "rail_pad.spacing": {"cov": 0.1, "correlation_length_m": 1}},
         "variability.rail_pad.spacing: unknown key"),
        ({"rail_pad.damping": {"cov": 0.1, "correlation_length_m": 1}}, "variability.seed"),
        ({"seed": 1, "rail_pad.damping": {"cov": 0.1}},
         "variability.rail_pad.damping.correlation_length_m: missing"),
        ({"seed": 1, "rail_pad.damping": 0.1}, "variability.rail_pad.damping: must be a mapping"),
        ({"seed": "x"}, "variability.seed"),
    ],
)
def test_parse_refuses_bad_sections_naming_the_field(section, message):
    with pytest.raises(VariabilityError, match=message.replace(".", r"\.")):
        parse_variability(section)


def test_scatter_factors_shapes_streams_and_defaults():
    pad_x = (np.arange(160) + 0.5) * 0.65
    unit_x = (np.arange(160) + 0.5) * 0.65
    both = parse_variability(
        {
            "seed": 3,
            "rail_pad.stiffness": {"cov": 0.1, "correlation_length_m": 0.65},
            "ca_mortar.stiffness_per_length": {"cov": 0.05, "correlation_length_m": 3.25},
        }
    )
    pads_only = parse_variability(
        {"seed": 3, "rail_pad.stiffness": {"cov": 0.1, "correlation_length_m": 0.65}}
    )
    a = scatter_factors(both, pad_x, unit_x)
    b = scatter_factors(pads_only, pad_x, unit_x)
    assert set(a) == {"pad_stiffness", "pad_damping", "ca_stiffness", "ca_damping"}
    assert a["pad_stiffness"].shape == (160,) and a["ca_stiffness"].shape == (160,)
    # Each field has its own stream: dropping the mortar field leaves the pad field as it was.
    assert a["pad_stiffness"].tobytes() == b["pad_stiffness"].tobytes()
    assert np.all(a["pad_damping"] == 1.0) and np.all(b["ca_stiffness"] == 1.0)
    assert np.all(scatter_factors(None, pad_x, unit_x)["ca_damping"] == 1.0)


def test_scattered_names_are_entries_of_the_model_config():
    import yaml

    from cmdea.config import default_config_path

    with open(default_config_path()) as fh:
        config = yaml.safe_load(fh)
    for name in SCATTERED:
        section, key = name.split(".")
        assert "value" in config[section][key], name
