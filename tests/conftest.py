"""Shared fixtures: a small hand-made deployment whose travel times are easy to check by hand."""

from __future__ import annotations

import numpy as np
import pytest

from drone_charger_marl.deployment import Deployment


def hand_deployment(
    pois: list[tuple[float, float]] | None = None,
    cps: list[tuple[float, float]] | None = None,
    tau_max: list[float] | None = None,
) -> Deployment:
    """Depot (500, 500); default PoIs 250 apart (10 time units of flight each)."""
    pois = pois or [(500.0, 750.0), (750.0, 750.0), (750.0, 500.0)]
    cps = cps or [(500.0, 500.0), (750.0, 1000.0)]
    tau_max = tau_max or [6.0, 7.0, 8.0][: len(pois)]
    return Deployment(
        id="hand/000",
        scenario="hand",
        type="A",
        seed=None,
        poi_xy=np.array(pois),
        tau_min=np.full(len(pois), 4.0),
        tau_max=np.array(tau_max),
        cp_xy=np.array(cps),
    )


@pytest.fixture
def hand() -> Deployment:
    return hand_deployment()


@pytest.fixture
def one_torch_thread():
    """torch on one CPU thread for the test, as the trainings run (restored afterwards); a module
    asks for it with ``pytestmark = pytest.mark.usefixtures("one_torch_thread")``."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
