"""Nuisance calibration: factors applied to the model, the configured nuisances, the nominal
signal (the fits are tested in test_robust.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cmdea.calibration import Calibration, Nuisance, apply_factors, nuisances_from_config
from cmdea.config import ConfigError, estimation_options, load_config
from cmdea.irregularity import sample_profile
from cmdea.model import CoupledModel, ModelError, simulate_models

PADS_BODY = (
    Nuisance("rail_pad.stiffness", 0.6, 1.5, 1e-3, "-"),
    Nuisance("vehicle.car_body_mass", 0.7, 1.5, 1e-3, "-"),
)


@pytest.fixture(scope="module")
def calibration(short_params):
    x, z = sample_profile("china", short_params.geometry.length,
                          short_params.irregularity_spacing, np.random.default_rng(7))
    return Calibration(short_params, 300.0, x, z, PADS_BODY)


def test_factors_scale_the_named_parameters(short_params):
    p = apply_factors(short_params, {"rail_pad.stiffness": 1.1, "vehicle.car_body_mass": 1.2})
    assert p.track.pad_stiffness == pytest.approx(1.1 * short_params.track.pad_stiffness)
    assert p.vehicle.car_body_mass == pytest.approx(1.2 * short_params.vehicle.car_body_mass)
    assert p.vehicle.car_body_pitch_inertia == pytest.approx(
        1.2 * short_params.vehicle.car_body_pitch_inertia)
    assert p.track.ca_stiffness_per_length == short_params.track.ca_stiffness_per_length
    with pytest.raises(ValueError, match="calibrate: 'rail.mass'"):
        apply_factors(short_params, {"rail.mass": 1.1})
    with pytest.raises(ValueError, match="calibrate.speed"):
        Nuisance("speed", 1.01, 1.03, 1e-4, "-").validate()


def test_nominal_values_give_the_nominal_signal(calibration, rough_model):
    """Self-consistency: at its nominal values the calibrated model is the plain model with
    the calibration's rail mode count, and that count (stable with pads 50 % stiffer) changes
    the wheel acceleration by under 1 % of its RMS."""
    signal, _ = calibration.signals(calibration.nominal_values(),
                                    np.zeros((1, rough_model.geometry.n_units)))
    same = CoupledModel(calibration.params, 300.0, rough_model.irregularity_x,
                        rough_model.irregularity_z)
    plain = same.simulate().wheel_acceleration[0, : calibration.n_samples]
    np.testing.assert_allclose(signal[0], plain, rtol=0, atol=1e-9 * np.abs(plain).max())
    auto = rough_model.simulate().wheel_acceleration[0, : calibration.n_samples]
    assert calibration.params.rail_modes <= rough_model.n_rail
    assert np.sqrt(np.mean((auto - plain) ** 2)) < 0.01 * np.sqrt(np.mean(auto**2))


def test_configured_nuisances(short_params):
    """The ``estimation.calibrate`` entry: the six defaults as configured, bad entries named."""
    options = estimation_options(load_config())
    assert [n.name for n in options.calibrate] == [
        "rail_pad.stiffness", "ca_mortar.stiffness_per_length",
        "vehicle.primary_stiffness_per_axle_box", "vehicle.car_body_mass", "speed", "offset"]
    assert options.calibrate[-1].unit == "m" and options.calibrate[-1].nominal == 0.0
    with pytest.raises(ValueError, match="estimation.calibrate.rail.mass"):
        nuisances_from_config({"rail.mass": {"lower": 0.5, "upper": 1.5}})
    with pytest.raises(ValueError, match="estimation.calibrate.speed: the range"):
        nuisances_from_config({"speed": {"lower": 1.01, "upper": 1.5}})
    speed = {"speed": {"lower": 1.01}}
    bad = load_config(overrides={"estimation": {"calibrate": {"value": speed}}})
    with pytest.raises(ConfigError, match="estimation.calibrate.speed: needs lower and upper"):
        estimation_options(bad)


def test_nuisance_steps_as_one_batch_equal_their_own_simulations(short_params):
    """Self-consistency: the shifted models of every default nuisance (pads, mortar, primary
    suspension, car body, speed, offset) run as members of one batch give each model's own
    simulation to round-off, and so the forward-difference Jacobian of separate passes."""
    x, z = sample_profile("china", short_params.geometry.length,
                          short_params.irregularity_spacing, np.random.default_rng(7))
    cal = Calibration(short_params, 300.0, x, z)
    damage = np.zeros(short_params.geometry.n_units)
    damage[3] = 0.6
    theta = cal.nominal_values() + np.array([0.1, -0.05, 0.05, 0.2, 0.01, 0.3])
    models = [cal.model(theta), cal.model(cal.nominal_values())]
    together = simulate_models(models, damage, cal.n_samples - 1)
    for model, signal in zip(models, together, strict=True):
        own = model.simulate(damage[None, :]).wheel_acceleration[0, : cal.n_samples]
        np.testing.assert_allclose(signal, own, rtol=0, atol=1e-11 * np.abs(own).max())
    assert np.abs(together[0] - together[1]).max() > 1e-3 * np.abs(together[1]).max()

    base, jac = cal.nuisance_jacobian(theta, damage)
    upper = cal.bounds()[1]
    for k, nuisance in enumerate(cal.nuisances):
        h = nuisance.step if theta[k] + nuisance.step <= upper[k] else -nuisance.step
        shifted = theta.copy()
        shifted[k] += h
        column = (cal.signals(shifted, damage)[0][0] - base) / h
        np.testing.assert_allclose(jac[:, k], column, rtol=0,
                                   atol=1e-6 * np.abs(column).max())


def test_models_of_other_track_modes_do_not_share_a_batch(rough_model):
    """Models that differ in more than the member parameters (here the rail mode count) are
    refused with a message naming what differs."""
    fewer = dataclasses.replace(rough_model.params, rail_modes=rough_model.n_rail - 10)
    other = CoupledModel(fewer, 300.0, rough_model.irregularity_x, rough_model.irregularity_z)
    with pytest.raises(ModelError, match="differ in rail_omega2"):
        simulate_models([rough_model, other], np.zeros(rough_model.geometry.n_units), 10)
