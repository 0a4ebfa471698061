"""OPT solve times per scenario and at scale, and how far GRD and GRD-ED are from optimal.

Run: ``python benchmarks/solver.py`` (``--quick`` for fewer deployments, ``--no-ratios`` to
skip the heuristics). Goals (issue 3): SA4 median <= 20 ms, n = 320 (m = 128) <= 2 s.
Times are wall-clock on this machine, so each is also printed as a ratio to a reference
measured in the same run: one GRD episode on the same deployment (a pure-Python simulator
run), which makes numbers from a busy machine comparable.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from baselines.grd import GRDPolicy
from baselines.grd_ed import GRDEDPolicy
from baselines.optimal import solve
from drone_charger_marl import constants as C
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.generation import generate_deployment
from drone_charger_marl.optima import optimal_objective
from drone_charger_marl.standard_set import load_deployments

GOAL_SA4_MEDIAN_S = 0.020
GOAL_N320_S = 2.0


def timed(fn, *args):  # noqa: ANN001, ANN202
    start = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - start


def scenario_times(quick: bool) -> dict[str, float]:
    print(f"{'scenario':<9}{'median ms':>11}{'max ms':>9}{'x GRD ep':>10}{'rounds':>8}{'max gap':>10}")
    medians = {}
    for s in C.SCENARIOS:
        deps = load_deployments(s, "test")[: 10 if quick else None]
        times, refs, rounds, gaps = [], [], [], []
        for d in deps:
            sol, t = timed(solve, d)
            _, ref = timed(run_episode, GRDPolicy(), d)
            times.append(t)
            refs.append(ref)
            rounds.append(sol.iterations)
            gaps.append(sol.gap)
        med = statistics.median(times)
        medians[s] = med
        print(
            f"{s:<9}{med * 1e3:>11.2f}{max(times) * 1e3:>9.2f}{med / statistics.median(refs):>10.1f}"
            f"{max(rounds):>8d}{max(gaps):>10.1e}"
        )
    return medians


def scaling(quick: bool) -> dict[int, float]:
    print(f"\n{'n':>5}{'m':>5}{'median s':>10}{'max s':>8}{'x GRD ep':>10}{'rounds':>8}")
    worst = {}
    for n in (80, 160, 320):
        m = int(0.4 * n)
        times, refs, rounds = [], [], []
        for seed in range(2 if quick else 3):
            d = generate_deployment("A", n, m, seed=seed)
            sol, t = timed(solve, d)
            _, ref = timed(run_episode, GRDPolicy(), d)
            times.append(t)
            refs.append(ref)
            rounds.append(sol.iterations)
        worst[n] = max(times)
        print(
            f"{n:>5}{m:>5}{statistics.median(times):>10.3f}{max(times):>8.3f}"
            f"{statistics.median(times) / statistics.median(refs):>10.1f}{max(rounds):>8d}"
        )
    return worst


def ratios() -> None:
    print(
        f"\n{'scenario':<9}{'GRD/OPT':>9}{'GRD-ED/OPT':>12}{'GRD fails':>11}   (test split, mean of per-deployment ratios)"
    )
    for s in C.SCENARIOS:
        g, e = [], []
        for d in load_deployments(s, "test"):
            opt = optimal_objective(d.id)
            g.append(run_episode(GRDPolicy(), d).metrics["objective"] / opt)
            e.append(run_episode(GRDEDPolicy(), d).metrics["objective"] / opt)
        print(f"{s:<9}{np.mean(g):>9.4f}{np.mean(e):>12.4f}{sum(x == 0 for x in g):>11d}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="10 deployments per scenario, 2 per size")
    parser.add_argument("--no-ratios", action="store_true", help="skip GRD / GRD-ED against OPT")
    args = parser.parse_args(argv)
    medians = scenario_times(args.quick)
    worst = scaling(args.quick)
    sa4 = max(medians["SA4"], medians["SR4"])
    print(
        f"\ngoal SA4/SR4 median <= {GOAL_SA4_MEDIAN_S * 1e3:.0f} ms: {sa4 * 1e3:.2f} ms "
        f"{'PASS' if sa4 <= GOAL_SA4_MEDIAN_S else 'FAIL'}"
    )
    print(
        f"goal n = 320 <= {GOAL_N320_S:.0f} s: worst {worst[320]:.3f} s {'PASS' if worst[320] <= GOAL_N320_S else 'FAIL'}"
    )
    if not args.no_ratios:
        ratios()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
