"""The leaderboard's figures (matplotlib, no pyplot state): objective per scenario with
CIs, completion time, time assignment, training reward curves (the paper's figures),
performance profiles, and a deployment map with a competitor's replayed schedule."""

from __future__ import annotations

import io
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from drone_charger_marl.constants import SCENARIOS
from drone_charger_marl.errors import UnknownNameError
from drone_charger_marl.simulator import Simulator
from drone_charger_marl.standard_set import get_deployment
from leaderboard import scores
from leaderboard.ranking import TIME_PARTS, RowKey, group_cells, strata_of
from leaderboard.store import Store

FIGURES = ("objective", "time", "assignment", "profile", "map")
Cells = dict[RowKey, dict[tuple[int, str], dict[str, Any]]]


def _label(key: RowKey, kinds: dict[RowKey, str]) -> str:
    name, version, budget = key
    mark = " †" if kinds.get(key) == "oracle" else ""
    return f"{name} {version}" + (f" ({budget})" if budget else "") + mark


def _kinds(cells: Cells) -> dict[RowKey, str]:
    return {k: next(iter(v.values()))["kind"] for k, v in cells.items()}


def _new(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _scenarios(cells: Cells) -> list[str]:
    present = {e["scenario"] for c in cells.values() for e in c.values()}
    return [s for s in SCENARIOS if s in present]


def objective_figure(cells: Cells, *, n_boot: int = 1000, seed: int = 0) -> Figure:
    """Mean objective per scenario and competitor, 95% stratified bootstrap CI as error bars."""
    kinds, scen = _kinds(cells), _scenarios(cells)
    fig = _new(max(6.0, 1.2 * len(scen)), 3.6)
    ax = fig.add_subplot()
    width = 0.8 / max(len(cells), 1)
    x = np.arange(len(scen))
    for i, (key, c) in enumerate(sorted(cells.items())):
        strata = strata_of(c, lambda e: e["objective"])
        mean, low, high = [], [], []
        for s in scen:
            if s in strata:
                iv, _ = scores.stratified_bootstrap({s: strata[s]}, n_boot=n_boot, seed=seed)
                mean.append(iv.point), low.append(iv.point - iv.low), high.append(iv.high - iv.point)
            else:
                mean.append(np.nan), low.append(0.0), high.append(0.0)
        ax.bar(
            x + (i - (len(cells) - 1) / 2) * width,
            mean,
            width,
            yerr=[low, high],
            capsize=2,
            label=_label(key, kinds),
        )
    ax.set_xticks(x, scen)
    ax.set_ylabel("objective u(E)/t(E)")
    ax.set_title("Objective per scenario (test split, 95% CI)")
    ax.legend(fontsize=7)
    return fig


def time_figure(cells: Cells) -> Figure:
    """Mean task-completion time t(E) of successful episodes per scenario and competitor."""
    kinds, scen = _kinds(cells), _scenarios(cells)
    fig = _new(max(6.0, 1.2 * len(scen)), 3.6)
    ax = fig.add_subplot()
    width = 0.8 / max(len(cells), 1)
    x = np.arange(len(scen))
    for i, (key, c) in enumerate(sorted(cells.items())):
        vals = []
        for s in scen:
            t = [e["total_time"] for e in c.values() if e["scenario"] == s and e["success"]]
            vals.append(np.mean(t) if t else np.nan)
        ax.bar(x + (i - (len(cells) - 1) / 2) * width, vals, width, label=_label(key, kinds))
    ax.set_xticks(x, scen)
    ax.set_ylabel("completion time t(E)")
    ax.set_title("Task-completion time per scenario (successful episodes)")
    ax.legend(fontsize=7)
    return fig


def assignment_figure(cells: Cells) -> Figure:
    """Time assignment (flight, observing, charging, waiting) stacked, one panel per scenario."""
    kinds, scen = _kinds(cells), _scenarios(cells)
    cols = min(4, max(len(scen), 1))
    rows = (len(scen) + cols - 1) // cols
    fig = _new(3.2 * cols, 2.8 * max(rows, 1))
    keys = sorted(cells)
    for j, s in enumerate(scen):
        ax = fig.add_subplot(rows, cols, j + 1)
        bottom = np.zeros(len(keys))
        for part in TIME_PARTS:
            vals = []
            for key in keys:
                v = [e[part] for e in cells[key].values() if e["scenario"] == s and e["success"]]
                vals.append(np.mean(v) if v else 0.0)
            ax.bar(range(len(keys)), vals, bottom=bottom, label=part.removesuffix("_time"))
            bottom += np.array(vals)
        ax.set_xticks(range(len(keys)), [_label(k, kinds) for k in keys], rotation=30, ha="right", fontsize=6)
        ax.set_title(s, fontsize=9)
        if j == 0:
            ax.set_ylabel("time")
            ax.legend(fontsize=6)
    fig.suptitle("Time assignment (successful episodes)")
    return fig


def profile_figure(cells: Cells, optimum: Callable[[str], float] | None) -> Figure:
    """Performance profiles: fraction of runs scoring above tau, for tau in [0, 1].

    Scores are objective / optimum; without optima, objective / best objective any stored
    competitor reached on that deployment (said in the axis label).
    """
    kinds = _kinds(cells)
    best: dict[str, float] = {}
    for c in cells.values():
        for e in c.values():
            best[e["deployment_id"]] = max(best.get(e["deployment_id"], 0.0), e["objective"])
    use_opt = optimum is not None and all(scores.known_optimum(optimum, d) for d in best)

    def ref(did: str) -> float | None:
        r = scores.known_optimum(optimum, did) if use_opt else best[did]
        return r if r else None

    taus = np.linspace(0.0, 1.0, 101)
    fig = _new(5.5, 3.8)
    ax = fig.add_subplot()
    for key, c in sorted(cells.items()):
        vals = [e["objective"] / r for e in c.values() if (r := ref(e["deployment_id"])) is not None]
        if vals:
            ax.plot(taus, scores.performance_profile(np.array(vals), taus), label=_label(key, kinds))
    ax.set_xlabel("tau (" + ("objective / optimum" if use_opt else "objective / best stored objective") + ")")
    ax.set_ylabel("fraction of runs with score > tau")
    ax.set_title("Performance profiles (test split)")
    ax.legend(fontsize=7)
    return fig


def map_figure(store: Store, competitor: str, deployment_id: str) -> Figure:
    """A deployment with the schedule of ``competitor``'s latest stored episode on it (replayed)."""
    from drone_charger_marl.episodes import replay_stages
    from drone_charger_marl.render import draw_map

    split = deployment_id.split("/")[1] if deployment_id.count("/") == 2 else "test"
    matches = [
        e
        for e in store.episodes(split)
        if e["competitor"] == competitor and e["deployment_id"] == deployment_id
    ]
    if not matches:
        raise UnknownNameError(
            f"no stored episode of competitor ({competitor!r}) on deployment ({deployment_id!r}) in {str(store.path)!r}."
        )
    e = max(matches, key=lambda e: e["submission_id"])
    doc = store.document(e["submission_id"])
    stages = next(
        ep["stages"] for r in doc["results"] for ep in r["episodes"] if ep["deployment_id"] == deployment_id
    )
    d = get_deployment(deployment_id)
    sim = Simulator(d)
    replay_stages(d, stages, sim=sim)
    fig = _new(6.0, 6.0)
    draw_map(
        fig.add_subplot(), sim, title=f"{deployment_id} - {competitor} {e['version']} (seed {e['seed']})"
    )
    return fig


def binned_curve(
    runs: Sequence[tuple[np.ndarray, np.ndarray]], total_steps: int, bins: int = 20
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(bin centres, mean over runs, min, max) of each run's mean value per step bin.

    A run with no point in a bin leaves that bin out of its statistics (NaN if no run has one).
    """
    edges = np.linspace(0, total_steps, bins + 1)
    per_run = np.full((len(runs), bins), np.nan)
    for i, (steps, values) in enumerate(runs):
        idx = np.clip(np.searchsorted(edges, steps, side="right") - 1, 0, bins - 1)
        for b in range(bins):
            hit = values[idx == b]
            if hit.size:
                per_run[i, b] = hit.mean()
    centres = (edges[:-1] + edges[1:]) / 2
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a bin no run reached stays NaN
        return centres, np.nanmean(per_run, 0), np.nanmin(per_run, 0), np.nanmax(per_run, 0)


def reward_curve_figure(
    curves: dict[str, dict[str, list[tuple[np.ndarray, np.ndarray]]]],
    scenarios: Sequence[str],
    total_steps: int,
    bins: int = 20,
) -> Figure:
    """The paper's reward-curve figures: training episode return against env steps, one panel
    per scenario, one line per competitor (mean over seeds; band: min-max over seeds)."""
    fig = _new(3.4 * max(len(scenarios), 1), 3.2)
    for j, s in enumerate(scenarios):
        ax = fig.add_subplot(1, max(len(scenarios), 1), j + 1)
        for name in sorted(curves):
            runs = curves[name].get(s)
            if not runs:
                continue
            x, mean, lo, hi = binned_curve(runs, total_steps, bins)
            (line,) = ax.plot(x, mean, label=f"{name} ({len(runs)} seed{'s' if len(runs) > 1 else ''})")
            ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.2)
        ax.set_title(s, fontsize=9)
        ax.set_xlabel("env steps")
        if j == 0:
            ax.set_ylabel("episode return")
            ax.legend(fontsize=6)
    return fig


def png_bytes(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def summary_figures(
    store: Store, optimum: Callable[[str], float] | None, split: str = "test"
) -> dict[str, Figure]:
    """The four aggregate figures of the stored ``split`` (empty when the store is)."""
    cells = group_cells(store.episodes(split))
    if not cells:
        return {}
    return {
        "objective": objective_figure(cells),
        "time": time_figure(cells),
        "assignment": assignment_figure(cells),
        "profile": profile_figure(cells, optimum),
    }
