"""Track scatter (a stiffness and damping per pad and per mortar unit) and refused passes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cmdea import contact, track
from cmdea.model import CoupledModel, ModelError
from cmdea.track import TrackScatter


def _scaled_params(params, factor, n_rail):
    tp = params.track
    scaled = dataclasses.replace(
        tp,
        pad_stiffness=tp.pad_stiffness * factor,
        pad_damping=tp.pad_damping * factor,
        ca_stiffness_per_length=tp.ca_stiffness_per_length * factor,
        ca_damping_per_length=tp.ca_damping_per_length * factor,
    )
    return dataclasses.replace(params, track=scaled, rail_modes=n_rail)


def _lognormal_scatter(model, rng, cov=0.2):
    n_pads, n_units = len(model.pad_x), model.geometry.n_units
    return TrackScatter(
        pad_stiffness=rng.lognormal(0.0, cov, n_pads),
        pad_damping=rng.lognormal(0.0, cov, n_pads),
        ca_stiffness=rng.lognormal(0.0, cov, n_units),
        ca_damping=rng.lognormal(0.0, cov, n_units),
    )


def test_no_scatter_and_unit_factors_are_the_same_model(short_params, rough_model):
    """Factors all 1 take the uniform path: the same bits as no scatter at all."""
    n_pads, n_units = len(rough_model.pad_x), rough_model.geometry.n_units
    ones = TrackScatter(np.ones(n_pads), np.ones(n_pads), np.ones(n_units), np.ones(n_units))
    model = CoupledModel(
        short_params, 300.0, rough_model.irregularity_x, rough_model.irregularity_z, ones
    )
    damage = np.zeros((1, n_units))
    damage[0, 44] = 0.6
    a = model.simulate(damage).wheel_acceleration
    b = rough_model.simulate(damage).wheel_acceleration
    assert np.array_equal(a, b)


def test_uniform_scatter_equals_scaled_parameters(short_params, rough_model):
    """Self-consistency (the code against itself): factors of 1.1 on every pad and unit (the
    per-pad, per-point path of the kernel) equal the uniform model with 1.1x the parameters
    (the modal fast path)."""
    n_rail = rough_model.n_rail - 10  # the same rail modes for both, stable at 1.1x pads
    factor = 1.1
    n_pads, n_units = len(rough_model.pad_x), rough_model.geometry.n_units
    scatter = TrackScatter(*(np.full(n, factor) for n in (n_pads, n_pads, n_units, n_units)))
    x, z = rough_model.irregularity_x, rough_model.irregularity_z
    scattered = CoupledModel(dataclasses.replace(short_params, rail_modes=n_rail), 300.0, x, z,
                             scatter)
    scaled = CoupledModel(_scaled_params(short_params, factor, n_rail), 300.0, x, z)
    rng = np.random.default_rng(5)
    damage = np.where(rng.random((3, n_units)) < 0.3, rng.random((3, n_units)), 0.0)
    a = scattered.simulate(damage).wheel_acceleration
    b = scaled.simulate(damage).wheel_acceleration
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-8 * np.abs(b).max())
    m1, k1, c1 = scattered.linear_matrices(damage[0])
    m2, k2, c2 = scaled.linear_matrices(damage[0])
    np.testing.assert_allclose(k1, k2, rtol=0, atol=1e-12 * np.abs(k2).max())
    np.testing.assert_allclose(c1, c2, rtol=0, atol=1e-12 * np.abs(c2).max())


def test_scattered_forces_match_assembled_matrices(short_params, smooth_model):
    """Self-consistency: the kernel's per-pad, per-point forces equal -K x - C v + gravity
    from the assembled matrices with the same scatter (contact off)."""
    rng = np.random.default_rng(1)
    model = CoupledModel(short_params, 300.0, scatter=_lognormal_scatter(smooth_model, rng))
    n = model.n_dof
    X = rng.normal(size=n) * 1e-4
    V = rng.normal(size=n) * 1e-3
    X[6:10] = -1.0  # wheels lifted: no contact
    damage = np.zeros(model.geometry.n_units)
    damage[44] = 0.7
    mass, K, C = model.linear_matrices(damage)
    gravity = np.zeros(n)
    gravity[:10] = model.vehicle_gravity
    for batch in (1, 3):  # the single-member and the batched loops
        A = model.accelerations_at(np.tile(X, (batch, 1)), np.tile(V, (batch, 1)), 0, damage)
        for a in A:
            np.testing.assert_allclose(
                a, (gravity - K @ X - C @ V) / mass, rtol=1e-9, atol=1e-9 * np.abs(a).max()
            )


def test_scattered_static_equilibrium_solves_the_dense_system(short_params, smooth_model):
    """Static state with scatter: K X = gravity + G p with K the dense matrix of
    linear_matrices and p the Hertz forces of the state's own compressions (K alone is
    singular, the car resting on the contacts only: the equation is checked as a residual)."""
    rng = np.random.default_rng(2)
    model = CoupledModel(short_params, 300.0, scatter=_lognormal_scatter(smooth_model, rng, 0.3))
    damage = np.zeros((1, model.geometry.n_units))
    damage[0, 43:46] = [0.3, 1.0, 0.5]
    state = model.static_state(damage)
    _, K, _ = model.linear_matrices(damage[0])
    tp = model.params.track
    yw = track.rail_mode_shapes(
        model.wheel_x[0], model.n_rail, model.geometry.length, tp.rail_mass_per_length
    )
    rail = slice(10, 10 + model.n_rail)
    G = np.zeros((model.n_dof, 4))
    B = np.zeros((4, model.n_dof))
    for j in range(4):
        G[6 + j, j], G[rail, j] = -2.0, yw[j]
        B[j, 6 + j], B[j, rail] = 1.0, -yw[j]
    p = contact.hertz_force(B @ state.X[0], model.hertz_g)
    np.testing.assert_allclose(state.contact[0], p, rtol=1e-9)
    f = np.zeros(model.n_dof)
    f[:10] = model.vehicle_gravity
    residual = K @ state.X[0] - f - G @ p
    scale = np.abs(K) @ np.abs(state.X[0]) + np.abs(f) + np.abs(G) @ p
    assert np.max(np.abs(residual) / scale) < 1e-9


def test_rail_on_uniformly_scattered_pads_matches_beam_on_elastic_foundation(short_params):
    """Outside reference: the rail on pads all of stiffness 1.3 k_p (through the per-pad path,
    slab held) deflects as the beam on an elastic foundation of k = 1.3 k_p / L_p,
    w0 = P beta / (2k), beta = (k / 4EI)^(1/4), within 2 % (as for the nominal pads)."""
    tp = short_params.track
    n_pads = round(short_params.geometry.length / tp.pad_spacing)
    scatter = TrackScatter(pad_stiffness=np.full(n_pads, 1.3))
    params = dataclasses.replace(short_params, rail_modes=70)
    model = CoupledModel(params, 300.0, scatter=scatter)
    _, K, _ = model.linear_matrices()
    rail = slice(10, 10 + model.n_rail)
    K_rail = K[rail, rail]  # rail modes and pads, the slab held fixed
    L = model.geometry.length
    P = model.static_wheel_load

    def deflection(x0):
        y = track.rail_mode_shapes(np.array([x0]), model.n_rail, L, tp.rail_mass_per_length)[0]
        return float(y @ np.linalg.solve(K_rail, y * P))

    k = 1.3 * tp.pad_stiffness / tp.pad_spacing
    beta = (k / (4 * tp.rail_youngs_modulus * tp.rail_second_moment)) ** 0.25
    w_boef = P * beta / (2 * k)
    x_pad = model.pad_x[len(model.pad_x) // 2]
    for x0 in (x_pad, x_pad + tp.pad_spacing / 2):
        assert abs(deflection(x0) / w_boef - 1) < 0.02


def test_rail_mode_count_leaves_the_model_unchanged(smooth_model):
    before = (smooth_model.n_rail, smooth_model.pad_rail_shapes.copy())
    assert smooth_model.max_stable_rail_modes() == smooth_model.n_rail
    assert smooth_model.n_rail == before[0]
    assert np.array_equal(smooth_model.pad_rail_shapes, before[1])


def test_bad_scatter_is_refused(short_params, smooth_model):
    with pytest.raises(ModelError, match="scatter.pad_stiffness"):
        CoupledModel(short_params, 300.0, scatter=TrackScatter(pad_stiffness=np.ones(3)))
    bad = np.ones(smooth_model.geometry.n_units)
    bad[0] = -0.1
    with pytest.raises(ModelError, match="scatter.ca_damping"):
        CoupledModel(short_params, 300.0, scatter=TrackScatter(ca_damping=bad))


@pytest.mark.parametrize("speed", [0.001, 0.5, 501.0, float("nan"), -10.0])
def test_speed_outside_the_stated_range_is_refused(short_params, speed):
    with pytest.raises(ModelError, match="speed.*integration.min_speed_kmh"):
        CoupledModel(short_params, speed)


def test_pass_beyond_max_steps_is_refused_before_allocating(short_params):
    few = dataclasses.replace(short_params.integration, max_steps=1000)
    with pytest.raises(ModelError, match="integration.max_steps"):
        CoupledModel(dataclasses.replace(short_params, integration=few), 300.0)
    # the full track at the lowest speed: 2.7 million steps, refused at once
    from cmdea.config import load_config, model_parameters

    with pytest.raises(ModelError, match="integration.max_steps"):
        CoupledModel(model_parameters(load_config()), 1.0)


def test_cli_refuses_a_crawling_train(tmp_path, capsys):
    from cmdea.cli import main

    out = tmp_path / "slow.h5"
    assert main(["simulate", "--speed", "0.001", "--spectrum", "none", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "speed" in err and len(err.splitlines()) == 1, err
    assert not out.exists()


def test_packaged_model_config_is_the_repository_copy():
    from pathlib import Path

    from cmdea.config import default_config_path

    repo = Path(__file__).resolve().parents[1] / "config" / "model.yaml"
    assert default_config_path().read_text() == repo.read_text()
