"""Shared fixtures: the iCub control plant and its standing configuration."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="session")
def icub_plant():
    from ocra_drake.robots.icub import make_icub_control_plant

    return make_icub_control_plant()


@pytest.fixture(scope="session")
def standing_q(icub_plant):
    from ocra_drake.robots.icub import icub_standing_positions

    return icub_standing_positions(icub_plant)


@pytest.fixture()
def rng():
    return np.random.default_rng(1234)
