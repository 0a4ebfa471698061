"""Pictures of an episode: a map (PoIs in order, charging points, both walks, energy and
clock) for ``rgb_array``/``human``, and a text summary for ``ansi``."""

from __future__ import annotations

from typing import Any

import numpy as np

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


def draw_map(ax: Any, sim: Simulator, title: str | None = None) -> None:
    """Draw the deployment and the walks so far on a matplotlib axis."""
    d = sim.deployment
    xy = sim.nodes_xy
    area = d.params.area_size
    ax.set_xlim(0, area)
    ax.set_ylim(0, area)
    ax.set_aspect("equal")
    ax.plot(d.poi_xy[:, 0], d.poi_xy[:, 1], color="0.85", lw=0.8, zorder=1)
    done = np.arange(d.n) < sim.done
    ax.scatter(
        d.poi_xy[~done, 0], d.poi_xy[~done, 1], s=28, c="white", edgecolors="tab:blue", zorder=3, label="PoI"
    )
    ax.scatter(d.poi_xy[done, 0], d.poi_xy[done, 1], s=28, c="tab:blue", zorder=3, label="observed")
    for k, (x, y) in enumerate(d.poi_xy):
        ax.annotate(str(k + 1), (x, y), xytext=(3, 3), textcoords="offset points", fontsize=6)
    ax.scatter(
        d.cp_xy[1:, 0], d.cp_xy[1:, 1], marker="s", s=40, c="tab:green", zorder=2, label="charging point"
    )
    ax.scatter([d.cp_xy[0, 0]], [d.cp_xy[0, 1]], marker="s", s=70, c="black", zorder=2, label="depot")
    walk = xy[sim.drone_path]
    ax.plot(walk[:, 0], walk[:, 1], "-", color="tab:orange", lw=1.4, zorder=4, label="drone")
    cwalk = xy[sim.charger_path]
    ax.plot(cwalk[:, 0], cwalk[:, 1], "--", color="tab:red", lw=1.2, zorder=4, label="charger")
    ax.scatter([xy[sim.pos, 0]], [xy[sim.pos, 1]], marker="^", s=80, c="tab:orange", zorder=5)
    ax.scatter([xy[sim.cp, 0]], [xy[sim.cp, 1]], marker="v", s=80, c="tab:red", zorder=5)
    head = title or d.id
    ax.set_title(
        f"{head}\nenergy {sim.energy:.1f}/{sim.capacity:g}  clock {sim.t_d:.1f}  "
        f"PoIs {sim.done}/{sim.n}  objective {sim.objective:.5f}",
        fontsize=8,
    )
    ax.legend(loc="lower left", fontsize=6, framealpha=0.8)
    ax.tick_params(labelsize=6)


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
