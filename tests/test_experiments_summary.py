"""experiments/summary.py's paired comparison (``--versus``) of stored runs with a scheduler."""

from __future__ import annotations

import re

from baselines.grd import GRDPolicy
from baselines.grd_ed import GRDEDPolicy
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.standard_set import load_deployments
from experiments.summary import paired, scheduler_objectives, verdict


def _numbers(line: str) -> list[float]:
    return [float(x) for x in re.findall(r"[-+]?\d+\.\d+", line)]


def test_paired_comparison_with_itself_and_with_a_better_scheduler() -> None:
    deps = load_deployments("SA2", "test")[:6]
    grd = [run_episode(GRDPolicy(), d) for d in deps]
    line = paired(grd, "GRD", scheduler_objectives(grd, "GRD"))
    assert "higher on 0/6" in line
    ours, theirs, ratio, diff, low, high = _numbers(line)
    assert ours == theirs and ratio == 1.0 and diff == low == high == 0.0
    grd_ed = [run_episode(GRDEDPolicy(), d) for d in deps]
    line = paired(grd_ed, "GRD", scheduler_objectives(grd_ed, "GRD"))
    ours, theirs, ratio, diff, low, high = _numbers(line)
    assert ratio > 1.0 and 0.0 < low <= diff <= high  # GRD-ED never waits longer than GRD


def test_the_verdict_over_seeds_is_the_leaderboards_call() -> None:
    deps = load_deployments("SA2", "test")[:6]
    grd = {d.id: run_episode(GRDPolicy(), d).metrics["objective"] for d in deps}
    grd_ed = [run_episode(GRDEDPolicy(), d) for d in deps]
    plain = [run_episode(GRDPolicy(), d) for d in deps]
    assert verdict("SA2", {0: grd_ed, 1: grd_ed}, "GRD", grd).split(": ")[1].startswith("beats GRD")
    assert verdict("SA2", {0: plain, 1: plain}, "GRD", grd).split(": ")[1].startswith("ties with GRD")
    mixed = verdict("SA2", {0: grd_ed, 1: plain}, "GRD", grd)  # one seed no better: the seeds' spread counts
    _, low, _ = _numbers(mixed.split("difference")[1])
    assert low <= 0.0 and "ties with GRD" in mixed
