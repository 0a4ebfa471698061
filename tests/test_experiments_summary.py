"""experiments/summary.py's paired comparison (``--versus``) of stored runs with a scheduler."""

from __future__ import annotations

import re

from baselines.grd import GRDPolicy
from baselines.grd_ed import GRDEDPolicy
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.standard_set import load_deployments
from experiments.summary import paired


def _numbers(line: str) -> list[float]:
    return [float(x) for x in re.findall(r"[-+]?\d+\.\d+", line)]


def test_paired_comparison_with_itself_and_with_a_better_scheduler() -> None:
    deps = load_deployments("SA2", "test")[:6]
    grd = [run_episode(GRDPolicy(), d) for d in deps]
    line = paired(grd, "GRD")
    assert "higher on 0/6" in line
    ours, theirs, ratio, diff, low, high = _numbers(line)
    assert ours == theirs and ratio == 1.0 and diff == low == high == 0.0
    line = paired([run_episode(GRDEDPolicy(), d) for d in deps], "GRD")
    ours, theirs, ratio, diff, low, high = _numbers(line)
    assert ratio > 1.0 and 0.0 < low <= diff <= high  # GRD-ED never waits longer than GRD
