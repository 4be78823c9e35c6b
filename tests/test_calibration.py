"""Nuisance calibration on the short track: factors applied, recovered, and fitted with degrees."""

from __future__ import annotations

import numpy as np
import pytest

from cmdea.calibration import Calibration, Nuisance, apply_factors
from cmdea.irregularity import sample_profile
from cmdea.model import CoupledModel
from cmdea.noise import add_noise
from cmdea.robust_draft import JointProblem, degree_intervals, joint_fit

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


def _data(calibration, truth, damage, seed=1):
    model = calibration.model(np.array(truth))
    clean = model.simulate(damage[None]).wheel_acceleration[0]
    return add_noise(clean, 0.01, np.random.default_rng(seed))


def test_factors_recovered_within_their_standard_errors(calibration):
    """Healthy short track, pads 10 % stiffer and car body 10 % heavier, 1 % noise: the joint
    fit recovers both factors within 3 standard errors, each known to better than 1 %."""
    geo = calibration.params.geometry
    truth = np.array([1.1, 1.1])
    measured = _data(calibration, truth, np.zeros(geo.n_units))
    problem = JointProblem(calibration, measured)
    fit = joint_fit(problem, calibration.nominal_values(), np.zeros(geo.n_estimated))
    _, _, cov = degree_intervals(fit)
    se = np.sqrt(np.diag(cov)[:2])
    assert np.all(se < 0.01)
    assert np.all(np.abs(fit.theta - truth) < 3 * se), (fit.theta, se)


def test_joint_fit_leaves_only_the_noise_floor(calibration):
    """Pads 10 % stiffer and car body 10 % heavier, two loose units, 1 % noise. The degrees
    fitted jointly with the factors are those fitted with the factors held at the truth
    (within half a standard error: what is left is the noise's doing, not the mismatch's);
    holding the factors at their nominal values instead gives significant false alarms."""
    geo = calibration.params.geometry
    true = np.zeros(geo.n_estimated)
    true[[2, 6]] = [0.6, 0.3]
    damage = np.zeros(geo.n_units)
    damage[geo.first_estimated_unit : geo.first_estimated_unit + geo.n_estimated] = true
    truth = np.array([1.1, 1.1])
    measured = _data(calibration, truth, damage)
    fits = {}
    for label, theta, fit_theta in (("joint", calibration.nominal_values(), np.ones(2, bool)),
                                    ("oracle", truth, np.zeros(2, bool)),
                                    ("nominal", calibration.nominal_values(), np.zeros(2, bool))):
        fit = joint_fit(JointProblem(calibration, measured), theta, np.zeros(geo.n_estimated),
                        fit_theta=fit_theta, iterations=30)
        fits[label] = (fit, degree_intervals(fit, fit_theta=fit_theta)[0])
    joint, se = fits["joint"]
    assert np.all(np.abs(joint.degrees - fits["oracle"][0].degrees) < 0.5 * se)
    nominal, se_nominal = fits["nominal"]
    significant = (nominal.degrees > 0.05) & (nominal.degrees > 2.58 * se_nominal)
    assert np.count_nonzero(significant & (true == 0)) >= 1
