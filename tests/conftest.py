"""Shared fixtures: a short track (6 slabs, 10 estimated units) keeps the suite quick."""

from __future__ import annotations

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from cmdea.config import load_config, model_parameters
from cmdea.model import CoupledModel

# One BLAS thread, as the cmdea command uses: the modal couplings are small products for which
# a second thread costs more than it gives, and the suite runs on 2 cores.
threadpool_limits(1)

SHORT_TRACK = {"geometry": {"slabs": 6, "known_slabs_before": 4, "known_slabs_after": 1}}


@pytest.fixture(scope="session")
def short_config() -> dict:
    return load_config(overrides=SHORT_TRACK)


@pytest.fixture(scope="session")
def short_params(short_config):
    return model_parameters(short_config)


@pytest.fixture(scope="session")
def smooth_model(short_params) -> CoupledModel:
    return CoupledModel(short_params, 300.0)


@pytest.fixture(scope="session")
def rough_model(short_params) -> CoupledModel:
    from cmdea.irregularity import sample_profile

    x, z = sample_profile(
        "china",
        short_params.geometry.length,
        short_params.irregularity_spacing,
        np.random.default_rng(7),
    )
    return CoupledModel(short_params, 300.0, x, z)
