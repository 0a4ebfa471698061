"""Maps that explain a schedule: labels as ``dcmarl solve`` prints them, every marker in the
legend, a timeline whose segments add up to the episode's time split, the failure reason."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.grd import GRDPolicy
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.render import schedule_figure, schedule_timeline
from drone_charger_marl.simulator import Simulator
from drone_charger_marl.standard_set import get_deployment
from leaderboard.cli import main

PARTS = {
    "flight": "flight_time",
    "observe": "observing_time",
    "charge": "charging_time",
    "wait": "waiting_time",
}


def grd_stages(deployment_id: str) -> tuple[list, dict]:
    rec = run_episode(GRDPolicy(), get_deployment(deployment_id))
    return rec.stages, rec.metrics


@pytest.mark.parametrize("deployment_id", ["SA1/test/000", "SR1/test/006", "SR4/test/003"])
def test_timeline_adds_up_to_the_time_split(deployment_id: str) -> None:
    d = get_deployment(deployment_id)
    stages, metrics = grd_stages(deployment_id)
    sim, segments, failed_at = schedule_timeline(d, stages)
    assert sim.metrics()["total_time"] == metrics["total_time"]
    for state, key in PARTS.items():
        total = sum(s.end - s.start for s in segments if s.lane == "drone" and s.state == state)
        assert total == pytest.approx(metrics[key], abs=1e-9), state
    drone = sorted((s for s in segments if s.lane == "drone"), key=lambda s: s.start)
    for a, b in zip(drone, drone[1:]):  # the drone's segments tile its clock: no gap, no overlap
        assert b.start == pytest.approx(a.end, abs=1e-9)
    charger = sorted((s for s in segments if s.lane == "charger"), key=lambda s: s.start)
    for a, b in zip(charger, charger[1:]):
        assert b.start >= a.end - 1e-9
    assert (failed_at is None) == metrics["success"] or metrics["truncated"]


def test_opt_schedule_waits_less_than_grd_on_sa1_000() -> None:
    from baselines.optimal import solve

    d = get_deployment("SA1/test/000")
    _, opt, _ = schedule_timeline(d, solve(d).schedule)
    _, grd, _ = schedule_timeline(d, grd_stages(d.id)[0])

    def wait(segs):
        return sum(s.end - s.start for s in segs if s.lane == "drone" and s.state == "wait")

    assert wait(opt) < wait(grd)


def test_map_labels_and_legend() -> None:
    d = get_deployment("SA1/test/000")
    stages, _ = grd_stages(d.id)
    fig = schedule_figure(d, stages, title="GRD")
    ax_map, ax_time = fig.axes
    texts = {t.get_text() for t in ax_map.texts}
    assert {f"c{k}" for k in range(d.m)} <= texts and {f"p{k}" for k in range(1, d.n + 1)} <= texts
    legend = [t.get_text() for t in ax_map.get_legend().get_texts()]
    for wanted in ("PoI order", "depot c0", "charging point", "drone walk", "charger walk", "drone at the end",
                   "charger at the end", "charged here"):  # fmt: skip
        assert any(wanted in label for label in legend), (wanted, legend)
    assert [t.get_text() for t in ax_time.get_yticklabels()] == ["drone", "charger"]
    timeline_legend = [t.get_text() for t in ax_time.get_legend().get_texts()]
    assert timeline_legend == ["flight / travel", "observe", "charge", "wait"]
    assert "success" in ax_map.get_title()


def test_failed_episodes_say_why() -> None:
    d = get_deployment("SR1/test/006")  # GRD loops between two charging points until truncation
    stages, metrics = grd_stages(d.id)
    assert metrics["truncated"]
    assert "FAILED: truncated after" in schedule_figure(d, stages).axes[0].get_title()
    stopped = [{"drone_0": [1, 8.0], "charger_0": [0, 0.0]}]  # a trace that ends early: abandoned
    assert "FAILED: abandoned" in schedule_figure(d, stopped).axes[0].get_title()
    observe = {"drone_0": [1, 100.0], "charger_0": [0, 0.0]}  # observe, never charge: the battery runs out
    trace: list = []
    sim = Simulator(d)
    while not sim.finished:
        trace.append(observe)
        sim, _, failed_at = schedule_timeline(d, trace)
    assert sim.failed and failed_at is not None and np.isfinite(failed_at)
    title = schedule_figure(d, trace).axes[0].get_title()
    assert f"FAILED at stage {sim.stage}: {sim.failure}" in title


def test_render_and_solve_write_the_schedule_png(tmp_path, capsys) -> None:
    out = tmp_path / "grd.png"
    assert main(["render", "--deployment", "SR1/test/006", "--competitor", "GRD", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "(failure: truncated)" in capsys.readouterr().out
    opt = tmp_path / "opt.png"
    assert main(["solve", "--deployment", "SA1/test/000", "--render", str(opt)]) == 0
    assert opt.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
