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


@pytest.fixture
def stop_loop_at(monkeypatch):
    """``calls = stop_loop_at(steps)``: the next ``OffPolicyLoop.run`` raises ``KeyboardInterrupt``
    right after its first checkpoint at or past ``steps`` env steps (a kill after a save), and later
    runs are left alone; ``calls`` lists the steps of the checkpoints it saw. For the resume tests of
    the learners on the off-policy loop."""
    from baselines.common import loop as loop_module

    original = loop_module.OffPolicyLoop.run

    def arm(steps: int) -> list[int]:
        calls: list[int] = []

        def stop_early(self, progress: bool = True):  # noqa: ANN001
            hook = self.save_checkpoint_hook

            def save_then_stop(state):  # noqa: ANN001
                hook(state)
                calls.append(self.state.steps)
                if self.state.steps >= steps:
                    raise KeyboardInterrupt

            self.save_checkpoint_hook = save_then_stop
            monkeypatch.setattr(loop_module.OffPolicyLoop, "run", original)  # one run only
            return original(self, progress)

        monkeypatch.setattr(loop_module.OffPolicyLoop, "run", stop_early)
        return calls

    return arm


@pytest.fixture
def evaluating(monkeypatch):
    """A flag whose ``.on`` is True while ``baselines.common.evaluation.evaluate_objective`` runs
    (the held-out evaluations, which a budget does not count), for the tests that count a learner's
    env steps. The learners import it by name: every module holding it is patched (a wrapper left by
    an earlier test included), and the modules first imported during the test are put back after."""
    import functools
    import inspect
    import sys
    import types

    import baselines.common.evaluation as evaluation

    flag = types.SimpleNamespace(on=False)
    original = inspect.unwrap(evaluation.evaluate_objective)

    @functools.wraps(original)
    def evaluate_objective(*args, **kwargs):  # noqa: ANN002, ANN003
        if flag.on:
            raise AssertionError("evaluate_objective nested in itself")
        flag.on = True
        try:
            return original(*args, **kwargs)
        finally:
            flag.on = False

    for module in list(sys.modules.values()):
        held = getattr(module, "evaluate_objective", None)
        if callable(held) and inspect.unwrap(held) is original:
            monkeypatch.setattr(module, "evaluate_objective", evaluate_objective)
    yield flag
    for module in list(sys.modules.values()):
        if getattr(module, "evaluate_objective", None) is evaluate_objective:
            module.evaluate_objective = original
