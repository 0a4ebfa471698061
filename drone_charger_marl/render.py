"""Pictures of an episode: a map (PoIs in order, charging points, both walks, energy and
clock) for ``rgb_array``/``human``, a text summary for ``ansi``, and for a whole stage trace the
map with a timeline of both vehicles (``schedule_figure``: what ``dcmarl render``, ``dcmarl solve
--render`` and ``dcmarl plot``'s map draw)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from drone_charger_marl.deployment import Deployment
from drone_charger_marl.errors import InvalidActionError
from drone_charger_marl.simulator import Simulator


def render_ansi(sim: Simulator) -> str:
    """One-screen text state of the episode."""
    d = sim.deployment
    where = "depot" if sim.pos == 0 else (f"c{sim.pos}" if sim.pos < sim.m else f"p{sim.pos - sim.m + 1}")
    status = (
        "success"
        if sim.success
        else ("failed: " + str(sim.failure) if sim.failed else ("truncated" if sim.truncated else "running"))
    )
    lines = [
        f"{d.id}  stage {sim.stage}/{sim.max_stages}  {status}",
        f"drone   at {where:<6} energy {sim.energy:6.2f}/{sim.capacity:g}  clock {sim.t_d:8.2f}"
        f"  PoIs {sim.done}/{sim.n}",
        f"charger at c{sim.cp:<5} free at {sim.t_c:8.2f}",
        f"utility {sim.utility:.4f}  flight {sim.flight_time:.2f}  observing {sim.observing_time:.2f}"
        f"  charging {sim.charging_time:.2f}  waiting {sim.waiting_time:.2f}  stops {sim.charging_stops}",
    ]
    return "\n".join(lines) + "\n"


STATE_COLORS = {"flight": "#0072B2", "observe": "#009E73", "charge": "#E69F00", "wait": "#D55E00"}
"""Timeline colours (Okabe-Ito, as the leaderboard's time-assignment figure): flight / travel blue,
observing green, charging orange, waiting vermillion."""


def node_label(node: int, m: int) -> str:
    """A node's name as ``dcmarl solve`` prints it: c0 (the depot) .. c(m-1), p1 .. pn."""
    return f"c{node}" if node < m else f"p{node - m + 1}"


def episode_status(sim: Simulator, ended_early: bool = False) -> str:
    """``success``, or why the episode failed (depletion, stranded = Case C, truncated, abandoned)."""
    if sim.success:
        return "success"
    if sim.failed:
        what = {"depletion": "depletion (the chosen move needs more energy than the drone has)",
                "stranded": "stranded (Case C: no PoI or charging point reachable)"}  # fmt: skip
        return f"FAILED at stage {sim.stage}: {what.get(str(sim.failure), sim.failure)}"
    if sim.truncated:
        return f"FAILED: truncated after {sim.stage} stages"
    if ended_early:
        return f"FAILED: abandoned (the policy gave up after stage {sim.stage})"
    return f"running (stage {sim.stage})"


def draw_map(
    ax: Any, sim: Simulator, title: str | None = None, ended_early: bool = False, legend_below: bool = False
) -> None:
    """Draw the deployment and the walks so far on a matplotlib axis: PoIs numbered in visiting
    order (p1..pn), charging points labelled as ``dcmarl solve`` prints them (c0 = depot, c1, ...),
    both walks and both vehicles' positions, every marker in the legend; the title says the
    episode's status (and a failure's reason). ``legend_below`` puts the legend under the axis
    (outside the map) instead of in its corner."""
    d = sim.deployment
    xy = sim.nodes_xy
    m = d.m
    area = d.params.area_size
    ax.set_xlim(0, area)
    ax.set_ylim(0, area)
    ax.set_aspect("equal")
    ax.plot(
        d.poi_xy[:, 0], d.poi_xy[:, 1], color="0.75", lw=0.8, ls=":", zorder=1, label="PoI order (p1 → pn)"
    )
    done = np.arange(d.n) < sim.done
    ax.scatter(
        d.poi_xy[~done, 0],
        d.poi_xy[~done, 1],
        s=30,
        c="white",
        edgecolors="#0072B2",
        zorder=3,
        label="PoI, not observed",
    )
    ax.scatter(d.poi_xy[done, 0], d.poi_xy[done, 1], s=30, c="#0072B2", zorder=3, label="PoI, observed")
    for k, (x, y) in enumerate(d.poi_xy):
        ax.annotate(
            f"p{k + 1}", (x, y), xytext=(3, 3), textcoords="offset points", fontsize=7, color="#0072B2"
        )
    charged = np.asarray(sim.cp_charge) > 0.0
    ax.scatter(
        d.cp_xy[1:, 0],
        d.cp_xy[1:, 1],
        marker="s",
        s=42,
        c="#009E73",
        zorder=2,
        label="charging point c1..c(m-1)",
    )
    ax.scatter([d.cp_xy[0, 0]], [d.cp_xy[0, 1]], marker="s", s=80, c="black", zorder=2, label="depot c0")
    if charged.any():
        ax.scatter(
            d.cp_xy[charged, 0],
            d.cp_xy[charged, 1],
            marker="s",
            s=150,
            facecolors="none",
            edgecolors="#E69F00",
            linewidths=1.8,
            zorder=2,
            label="charged here",
        )
    for k, (x, y) in enumerate(d.cp_xy):
        ax.annotate(
            f"c{k}",
            (x, y),
            xytext=(4, -9),
            textcoords="offset points",
            fontsize=7,
            color="#006046",
            weight="bold",
        )
    walk = xy[sim.drone_path]
    ax.plot(walk[:, 0], walk[:, 1], "-", color="#333333", lw=1.4, zorder=4, label="drone walk")
    cwalk = xy[sim.charger_path]
    ax.plot(cwalk[:, 0], cwalk[:, 1], "--", color="#CC79A7", lw=1.5, zorder=4, label="charger walk")
    ax.scatter(
        [xy[sim.pos, 0]], [xy[sim.pos, 1]], marker="^", s=90, c="#333333", edgecolors="white", zorder=5,
        label=f"drone at the end ({node_label(sim.pos, m)})",
    )  # fmt: skip
    ax.scatter(
        [xy[sim.cp, 0]], [xy[sim.cp, 1]], marker="v", s=90, c="#CC79A7", edgecolors="black", zorder=5,
        label=f"charger at the end (c{sim.cp})",
    )  # fmt: skip
    status = episode_status(sim, ended_early)
    head = title or d.id
    ax.set_title(
        f"{head}\n{status}; objective {sim.objective:.5f}\nenergy {sim.energy:.1f}/{sim.capacity:g}, "
        f"clock {sim.t_d:.1f}, PoIs {sim.done}/{sim.n}, {sim.charging_stops} charging stops",
        fontsize=9,
        color="#B00000" if status.startswith("FAILED") else "black",
    )
    if legend_below:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.05), ncol=4, fontsize=7, frameon=False)
    else:
        ax.legend(loc="lower left", fontsize=6, framealpha=0.8)
    ax.tick_params(labelsize=7)


@dataclasses.dataclass(frozen=True)
class Segment:
    """What one vehicle does over [start, end] in one stage of a schedule."""

    lane: str
    """"drone" or "charger"."""
    state: str
    """"flight" (the charger's travel too), "observe", "charge" or "wait"."""
    start: float
    end: float
    stage: int
    """1-based stage number."""
    label: str = ""
    """The node it concerns (p3, c2)."""


def schedule_timeline(deployment: Deployment, stages: Any) -> tuple[Simulator, list[Segment], float | None]:
    """Replay a stage trace (as stored in a submission or returned by ``solve``) and cut it into
    each vehicle's flight, observe, charge and wait segments; returns the finished simulator, the
    segments and the time a failure was detected (None without one). Malformed stages raise as
    ``episodes.replay_stages`` does."""
    from drone_charger_marl.spaces import parse_hybrid

    sim = Simulator(deployment)
    m = sim.m
    segments: list[Segment] = []
    failed_at: float | None = None
    for k, stage in enumerate(stages, 1):
        if sim.finished:
            raise InvalidActionError(f"stage {k - 1}: the episode already ended after stage {k - 2}.")
        try:
            a, tau = parse_hybrid(stage["drone_0"], 2, "drone_0")
            ck, tau_c = parse_hybrid(stage["charger_0"], m, "charger_0")
        except (KeyError, TypeError, ValueError) as e:
            raise InvalidActionError(f"stage {k - 1}: {e}") from e
        start, t_c, j, done = sim.t_d, sim.t_c, sim.cp, sim.done
        flight, observing = sim.flight_time, sim.observing_time
        result = sim.step(a, tau, ck, tau_c)
        if result.failure == "depletion":  # nothing was executed
            failed_at = start
            continue
        fl = sim.flight_time - flight
        depart = t_c if t_c > start else start
        travel = sim.t_charger[j][ck]
        if a == 1 and done < sim.n:
            tau = sim.observing_time - observing
            segments.append(Segment("drone", "flight", start, start + fl, k, f"p{done + 1}"))
            segments.append(Segment("drone", "observe", start + fl, start + fl + tau, k, f"p{done + 1}"))
            if travel > 0.0:
                segments.append(Segment("charger", "flight", depart, depart + travel, k, f"c{ck}"))
        elif a == 1:
            segments.append(Segment("drone", "flight", start, start + fl, k, "c0"))
        else:
            arrive_d, arrive_c = start + fl, depart + travel
            meet = max(arrive_d, arrive_c)
            end = sim.t_d
            segments.append(Segment("drone", "flight", start, arrive_d, k, f"c{ck}"))
            if meet > arrive_d:
                segments.append(Segment("drone", "wait", arrive_d, meet, k, f"c{ck}"))
            if travel > 0.0:
                segments.append(Segment("charger", "flight", depart, arrive_c, k, f"c{ck}"))
            if meet > arrive_c:
                segments.append(Segment("charger", "wait", arrive_c, meet, k, f"c{ck}"))
            if end > meet:
                segments.append(Segment("drone", "charge", meet, end, k, f"c{ck}"))
                segments.append(Segment("charger", "charge", meet, end, k, f"c{ck}"))
        if result.failure is not None:
            failed_at = sim.t_d
    return sim, segments, failed_at


def draw_timeline(
    ax: Any, segments: Sequence[Segment], failed_at: float | None = None, t_end: float | None = None
) -> None:
    """Two lanes over time, drone above charger: flight (travel), observe, charge and wait
    segments coloured as ``STATE_COLORS``, observed PoIs and charging points named on wide
    enough segments, a cross where a failure was detected."""
    from matplotlib.patches import Patch

    lanes = {"drone": 1.0, "charger": 0.0}
    end = max([s.end for s in segments] + [t_end or 0.0, failed_at or 0.0, 1.0])
    for seg in segments:
        width = seg.end - seg.start
        if width <= 0.0:
            continue
        y = lanes[seg.lane]
        ax.broken_barh(
            [(seg.start, width)],
            (y - 0.35, 0.7),
            facecolors=STATE_COLORS[seg.state],
            edgecolor="white",
            linewidth=0.3,
        )
        if seg.state in ("observe", "charge") and seg.lane == "drone" and width > end / 60:
            ax.text(seg.start + width / 2, y, seg.label, ha="center", va="center", fontsize=6, color="white")
    handles = [Patch(color=c, label={"flight": "flight / travel"}.get(k, k)) for k, c in STATE_COLORS.items()]
    if failed_at is not None:
        (cross,) = ax.plot([failed_at], [1.0], "x", color="#B00000", markersize=12, mew=3, label="failure")
        handles.append(cross)
    ax.set_yticks([1.0, 0.0], ["drone", "charger"], fontsize=8)
    ax.set_ylim(-0.6, 1.6)
    ax.set_xlim(0.0, end * 1.01)
    ax.set_xlabel("time", fontsize=8)
    ax.tick_params(axis="x", labelsize=7)
    ax.grid(axis="x", alpha=0.3)
    ax.set_title("timeline: what each vehicle does when (idle time in white)", fontsize=8)
    ax.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.32),
        ncol=len(handles),
        fontsize=7,
        frameon=False,
    )


def schedule_figure(deployment: Deployment, stages: Any, title: str | None = None) -> Any:
    """A matplotlib ``Figure``: the map of a replayed schedule, with its timeline underneath."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    sim, segments, failed_at = schedule_timeline(deployment, stages)
    fig = Figure(figsize=(8.6, 10.4), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 1, height_ratios=(5.6, 1.3))
    draw_map(fig.add_subplot(grid[0]), sim, title, ended_early=not sim.finished, legend_below=True)
    draw_timeline(fig.add_subplot(grid[1]), segments, failed_at, t_end=sim.t_d)
    return fig


def save_schedule_png(deployment: Deployment, stages: Any, path: str, title: str | None = None) -> None:
    """Write ``schedule_figure`` (map and timeline of a stage trace) to a PNG file."""
    schedule_figure(deployment, stages, title).savefig(path)


class MapRenderer:
    """Draws the map into one reusable figure (offscreen unless ``human``)."""

    def __init__(self, human: bool = False, size: float = 6.0) -> None:
        import matplotlib

        if not human:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self.fig = Figure(figsize=(size, size), dpi=100)
            FigureCanvasAgg(self.fig)
        else:
            import matplotlib.pyplot as plt

            plt.ion()
            self.fig = plt.figure(figsize=(size, size), dpi=100)
        self.human = human
        self.ax = self.fig.add_subplot(1, 1, 1)
        self._matplotlib = matplotlib

    def reset(self) -> None:
        self.ax.clear()

    def draw(self, sim: Simulator) -> np.ndarray | None:
        self.ax.clear()
        draw_map(self.ax, sim)
        self.fig.canvas.draw()
        if self.human:
            import matplotlib.pyplot as plt

            plt.pause(0.001)
            return None
        return np.asarray(self.fig.canvas.buffer_rgba())[:, :, :3].copy()

    def close(self) -> None:
        if self.human:
            import matplotlib.pyplot as plt

            plt.close(self.fig)


def save_map_png(sim: Simulator, path: str, title: str | None = None) -> None:
    """Write the deployment and the episode's walks to a PNG file."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 7), dpi=120)
    FigureCanvasAgg(fig)
    draw_map(fig.add_subplot(1, 1, 1), sim, title)
    fig.tight_layout()
    fig.savefig(path)
