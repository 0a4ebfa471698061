"""The leaderboard's figures (matplotlib, no pyplot state): objective per scenario with
CIs, completion time, time assignment, training reward curves (the paper's figures),
performance profiles, and a deployment map with a competitor's replayed schedule."""

from __future__ import annotations

import io
import warnings
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from drone_charger_marl.constants import SCENARIOS
from drone_charger_marl.errors import UnknownNameError
from drone_charger_marl.standard_set import get_deployment
from leaderboard import scores
from leaderboard.ranking import TIME_PARTS, RowKey, group_cells, strata_of
from leaderboard.store import Store

if TYPE_CHECKING:
    from matplotlib.figure import Figure

FIGURES = ("objective", "time", "assignment", "profile", "map")
Cells = dict[RowKey, dict[tuple[int, str], dict[str, Any]]]

CAPTIONS = {
    "objective": "Mean objective u(E)/t(E) per scenario on the test split, one bar per competitor (mean over "
    "its seeds and the scenario's 50 test deployments; a failed episode counts 0); error bars: 95% "
    "stratified bootstrap CI over seeds and deployments.",
    "time": "Mean task-completion time t(E) per scenario, over successful episodes only; a competitor with no "
    "successful episode in a scenario has no bar there.",
    "assignment": "Where the time of successful episodes goes: mean flight, observing, charging and waiting "
    "time per competitor (stacked; the bar's length is the mean completion time), one panel per scenario.",
    "profile": "Performance profiles: the fraction of a competitor's (seed, deployment) runs whose objective "
    "divided by the deployment's optimum exceeds tau (failures score 0); higher and further right is better.",
    "map": "A deployment with one stored episode of a competitor replayed on it: PoIs in visiting order, "
    "charging points c0 (depot) to c(m-1), both walks, and a timeline of what each vehicle does when.",
}
"""What each figure shows, for captions (the HTML board prints them under the figures)."""

PALETTE = (
    "#000000",  # Okabe-Ito: black
    "#E69F00",  # orange
    "#D55E00",  # vermillion
    "#0072B2",  # blue
    "#56B4E9",  # sky blue
    "#009E73",  # bluish green
    "#CC79A7",  # reddish purple
    "#F0E442",  # yellow
    "#332288",  # Paul Tol's muted: indigo
    "#882255",  # wine
    "#999933",  # olive
    "#44AA99",  # teal
    "#CC6677",  # rose
    "#888888",  # grey
)
"""Colour-blind-safe colours (Okabe-Ito's eight, then Paul Tol's muted ones that differ from them):
14 distinct colours; past them the colours repeat with a hatch and another line style."""
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*", "<", ">", "h", "p", "d", "8")
HATCHES = ("", "//", "..", "xx")
LINESTYLES = ("-", "--", ":", "-.")
STYLE_ORDER = (
    "OPT",
    "GRD",
    "GRD-ED",
    "HaDMC",
    "HaDMC-AAE",
    "HaDMC-ML",
    "DQN",
    "TD3",
    "PPO-Mask",
    "HPPO",
    "HyAR",
)
"""The built-in competitors' places in ``PALETTE`` (OPT, the upper bound, in black), so a competitor
has the same colour in every figure and on every board; other names take the next places in name
order."""


def competitor_styles(names: Sequence[str]) -> dict[str, dict[str, Any]]:
    """name -> {color, hatch, linestyle, marker}: distinct for every name in ``names``."""
    others = sorted(n for n in set(names) if n not in STYLE_ORDER)
    slot = {n: STYLE_ORDER.index(n) for n in set(names) if n in STYLE_ORDER}
    slot.update((n, len(STYLE_ORDER) + k) for k, n in enumerate(others))
    styles = {}
    for name, i in slot.items():
        cycle = i // len(PALETTE)
        styles[name] = {
            "color": PALETTE[i % len(PALETTE)],
            "hatch": HATCHES[cycle % len(HATCHES)],
            "linestyle": LINESTYLES[cycle % len(LINESTYLES)],
            "marker": MARKERS[i % len(MARKERS)],
        }
    return styles


def _ordered(cells: Cells) -> list[RowKey]:
    """Row keys in the styles' order (OPT, GRD, GRD-ED, HaDMC, ..., then other names)."""
    rank = {n: i for i, n in enumerate(STYLE_ORDER)}
    return sorted(cells, key=lambda k: (rank.get(k[0], len(rank)), k[0], k[1], k[2] or "", k[3] or ""))


def _styles(cells: Cells) -> dict[RowKey, dict[str, Any]]:
    by_name = competitor_styles([k[0] for k in cells])
    return {k: by_name[k[0]] for k in cells}


def mpl_text(text: str) -> str:
    """``text`` as literal matplotlib text: every ``$`` escaped, so no name turns mathtext on (a
    name such as ``$\\frac{$`` would otherwise make ``savefig`` raise)."""
    return str(text).replace("$", r"\$")


def _label(key: RowKey, kinds: dict[RowKey, str]) -> str:
    """The legend text: name, version, budget, and the training where two rows differ only in it."""
    name, version, budget, training = key
    twins = sum(k[:3] == key[:3] for k in kinds) > 1
    detail = ", ".join(x for x in (budget, training if twins else None) if x)
    mark = " †" if kinds.get(key) == "oracle" else ""
    return mpl_text(f"{name} {version}" + (f" ({detail})" if detail else "") + mark)


def _kinds(cells: Cells) -> dict[RowKey, str]:
    return {k: next(iter(v.values()))["kind"] for k, v in cells.items()}


def _new(width: float, height: float) -> Figure:
    """A figure with its own Agg canvas; matplotlib is imported here, so that the CLI's ``--help``
    (which lists ``FIGURES``) does not pay for it."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _row_major(items: list[Any], ncol: int) -> list[Any]:
    """Reorder ``items`` so that a legend of ``ncol`` columns (filled column by column) reads
    them row by row."""
    rows = -(-len(items) // ncol)
    grid = [items[i * ncol : (i + 1) * ncol] for i in range(rows)]
    return [row[j] for j in range(ncol) for row in grid if j < len(row)]


def _legend_below(fig: Figure, ax: Any, count: int) -> None:
    """The competitors' legend in rows under the axes (in the styles' order), so it covers no data."""
    handles, labels = ax.get_legend_handles_labels()
    ncol = min(max(count, 1), 6)
    fig.legend(
        _row_major(handles, ncol),
        _row_major(labels, ncol),
        loc="outside lower center",
        ncol=ncol,
        fontsize=10,
        frameon=False,
    )


def _scenarios(cells: Cells) -> list[str]:
    present = {e["scenario"] for c in cells.values() for e in c.values()}
    return [s for s in SCENARIOS if s in present]


def _bar_style(style: dict[str, Any]) -> dict[str, Any]:
    return {"color": style["color"], "hatch": style["hatch"], "edgecolor": "white" if not style["hatch"] else "0.2",
            "linewidth": 0.4}  # fmt: skip


def objective_figure(cells: Cells, *, n_boot: int = 1000, seed: int = 0) -> Figure:
    """Mean objective per scenario and competitor, 95% stratified bootstrap CI as error bars."""
    kinds, scen, styles, keys = _kinds(cells), _scenarios(cells), _styles(cells), _ordered(cells)
    fig = _new(12.0, 5.2)
    ax = fig.add_subplot()
    width = 0.84 / max(len(keys), 1)
    x = np.arange(len(scen))
    for i, key in enumerate(keys):
        strata = strata_of(cells[key], lambda e: e["objective"])
        mean, low, high = [], [], []
        for s in scen:
            if s in strata:
                iv, _ = scores.stratified_bootstrap({s: strata[s]}, n_boot=n_boot, seed=seed)
                mean.append(iv.point), low.append(iv.point - iv.low), high.append(iv.high - iv.point)
            else:
                mean.append(np.nan), low.append(0.0), high.append(0.0)
        ax.bar(
            x + (i - (len(keys) - 1) / 2) * width,
            mean,
            width,
            yerr=[low, high],
            capsize=1.5,
            error_kw={"elinewidth": 0.8, "ecolor": "0.3"},
            label=_label(key, kinds),
            **_bar_style(styles[key]),
        )
    ax.set_xticks(x, scen, fontsize=11)
    ax.set_ylabel("objective u(E)/t(E)", fontsize=11)
    ax.set_title("Mean objective per scenario (test split; error bars: 95% CI)", fontsize=12)
    ax.grid(axis="y", alpha=0.3)
    _legend_below(fig, ax, len(keys))
    return fig


def time_figure(cells: Cells) -> Figure:
    """Mean task-completion time t(E) of successful episodes per scenario and competitor."""
    kinds, scen, styles, keys = _kinds(cells), _scenarios(cells), _styles(cells), _ordered(cells)
    fig = _new(12.0, 5.2)
    ax = fig.add_subplot()
    width = 0.84 / max(len(keys), 1)
    x = np.arange(len(scen))
    for i, key in enumerate(keys):
        vals = []
        for s in scen:
            t = [e["total_time"] for e in cells[key].values() if e["scenario"] == s and e["success"]]
            vals.append(np.mean(t) if t else np.nan)
        ax.bar(
            x + (i - (len(keys) - 1) / 2) * width,
            vals,
            width,
            label=_label(key, kinds),
            **_bar_style(styles[key]),
        )
    ax.set_xticks(x, scen, fontsize=11)
    ax.set_ylabel("completion time t(E)", fontsize=11)
    ax.set_title("Mean task-completion time per scenario (successful episodes only)", fontsize=12)
    ax.grid(axis="y", alpha=0.3)
    _legend_below(fig, ax, len(keys))
    return fig


PART_COLORS = {
    "flight_time": "#0072B2",
    "observing_time": "#009E73",
    "charging_time": "#E69F00",
    "waiting_time": "#D55E00",
}
"""Time parts (Okabe-Ito): flight blue, observing green, charging orange, waiting vermillion."""


def assignment_figure(cells: Cells) -> Figure:
    """Time assignment (flight, observing, charging, waiting) stacked, one panel per scenario:
    horizontal bars, one per competitor, named on the left."""
    kinds, scen, keys = _kinds(cells), _scenarios(cells), _ordered(cells)
    cols = min(4, max(len(scen), 1))
    rows = (len(scen) + cols - 1) // cols
    fig = _new(12.0, 0.9 + max(rows, 1) * (0.8 + 0.24 * len(keys)))
    y = np.arange(len(keys))[::-1]
    first = None
    for j, s in enumerate(scen):
        ax = fig.add_subplot(rows, cols, j + 1, sharey=first)
        first = first or ax
        left = np.zeros(len(keys))
        for part in TIME_PARTS:
            vals = []
            for key in keys:
                v = [e[part] for e in cells[key].values() if e["scenario"] == s and e["success"]]
                vals.append(np.mean(v) if v else 0.0)
            ax.barh(
                y, vals, left=left, color=PART_COLORS[part], label=part.removesuffix("_time"), height=0.75
            )
            left += np.array(vals)
        ax.set_yticks(y, [_label(k, kinds) for k in keys], fontsize=9)
        if j % cols:
            ax.tick_params(labelleft=False)
        ax.set_title(s, fontsize=11)
        ax.set_xlabel("time", fontsize=9)
        ax.tick_params(axis="x", labelsize=8)
        ax.grid(axis="x", alpha=0.3)
    if first is not None:
        handles, labels = first.get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=10, frameon=False)
    fig.suptitle(
        "Time assignment of successful episodes (mean per competitor; no bar: no success)", fontsize=12
    )
    return fig


def profile_figure(cells: Cells, optimum: Callable[[str], float] | None) -> Figure:
    """Performance profiles: fraction of runs scoring above tau, for tau in [0, 1].

    Scores are objective / optimum; without optima, objective / best objective any stored
    competitor reached on that deployment (said in the axis label).
    """
    kinds, styles, keys = _kinds(cells), _styles(cells), _ordered(cells)
    best: dict[str, float] = {}
    for c in cells.values():
        for e in c.values():
            best[e["deployment_id"]] = max(best.get(e["deployment_id"], 0.0), e["objective"])
    use_opt = optimum is not None and all(scores.known_optimum(optimum, d) for d in best)

    def ref(did: str) -> float | None:
        r = scores.known_optimum(optimum, did) if use_opt else best[did]
        return r if r else None

    taus = np.linspace(0.0, 1.0, 101)
    fig = _new(12.0, 5.6)
    ax = fig.add_subplot()
    for key in keys:
        vals = [e["objective"] / r for e in cells[key].values() if (r := ref(e["deployment_id"])) is not None]
        if vals:
            st = styles[key]
            ax.plot(
                taus,
                scores.performance_profile(np.array(vals), taus),
                label=_label(key, kinds),
                color=st["color"],
                linestyle=st["linestyle"],
                marker=st["marker"],
                markevery=(keys.index(key) % 10, 10),
                markersize=5,
                linewidth=1.6,
            )
    ax.set_xlabel(
        "tau (" + ("objective / optimum" if use_opt else "objective / best stored objective") + ")",
        fontsize=11,
    )
    ax.set_ylabel("fraction of runs with score > tau", fontsize=11)
    ax.set_title("Performance profiles (test split)", fontsize=12)
    ax.grid(alpha=0.3)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=9, frameon=False)
    return fig


def map_figure(store: Store, competitor: str, deployment_id: str) -> Figure:
    """A deployment with the schedule of ``competitor``'s latest stored episode on it (replayed):
    the map and the vehicles' timeline (``drone_charger_marl.render.schedule_figure``)."""
    from drone_charger_marl.render import schedule_figure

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
    return schedule_figure(
        get_deployment(deployment_id),
        stages,
        title=mpl_text(f"{deployment_id} - {competitor} {e['version']} (seed {e['seed']})"),
    )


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
    fig = _new(max(12.0, 3.4 * max(len(scenarios), 1)), 4.2)
    styles = competitor_styles(list(curves))
    rank = {n: i for i, n in enumerate(STYLE_ORDER)}
    for j, s in enumerate(scenarios):
        ax = fig.add_subplot(1, max(len(scenarios), 1), j + 1)
        for name in sorted(curves, key=lambda n: (rank.get(n, len(rank)), n)):
            runs = curves[name].get(s)
            if not runs:
                continue
            x, mean, lo, hi = binned_curve(runs, total_steps, bins)
            st = styles[name]
            ax.plot(
                x,
                mean,
                label=mpl_text(f"{name} ({len(runs)} seed{'s' if len(runs) > 1 else ''})"),
                color=st["color"],
                linestyle=st["linestyle"],
                marker=st["marker"],
                markevery=4,
                markersize=4,
            )
            ax.fill_between(x, lo, hi, color=st["color"], alpha=0.15)
        ax.set_title(s, fontsize=11)
        ax.set_xlabel("env steps", fontsize=9)
        ax.grid(alpha=0.3)
        if j == 0:
            ax.set_ylabel("episode return", fontsize=10)
            ax.legend(fontsize=8)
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
