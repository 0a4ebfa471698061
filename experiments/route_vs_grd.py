"""Where a schedule's time goes, against GRD on the same deployments: the route's diagnosis.

For each ``submission.json`` (what ``dcmarl evaluate ... --out`` wrote), per episode means of the
utility, total, flight and waiting time and charging stops, the same for GRD, and two counts that
say whether the drone's route or its observation times differ from GRD's: the share of the
drone's charges made where GRD's test passed (GRD would have observed on: an early charge), and
the mean tau / tau_max of its observations; and where it charges: the share of its charges (before
the last PoI) at c*(p_{i+1}), the charging point nearest the next PoI that GRD charges at, and the
flight time per episode that its other choices add (t(x, c_k) + t(c_k, p_{i+1}) against the same
through c*). What ``defer_charging``, ``full_observation`` and ``full_charge`` in docs/hadmc.md were
chosen from.

    python experiments/route_vs_grd.py runs/circle/HaDMC/SA3/seed0/submission.json
"""

from __future__ import annotations

import argparse

import numpy as np

from baselines.grd import GRDPolicy, grd_decision, nearest_cp
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.simulator import Simulator
from drone_charger_marl.standard_set import get_deployment
from leaderboard.submission import read_submission

METRICS = ("utility", "total_time", "flight_time", "waiting_time", "charging_stops")


def diagnose(episodes: list) -> dict[str, float]:
    """Early-charge share, mean tau / tau_max, share of charges at c*(p_{i+1}) and the detour they
    add per episode, over the episodes' stages (replayed)."""
    charges = early = at_nearest = before_last = 0
    fractions, detour = [], 0.0
    for episode in episodes:
        sim = Simulator(get_deployment(episode["deployment_id"]))
        sim.reset()
        for stage in episode["stages"]:
            (a, tau), (ck, tau_c) = stage["drone_0"], stage["charger_0"]
            if a == 0:
                decision = grd_decision(sim)
                charges += 1
                early += int(decision is not None and decision[0] == 1)
                if sim.done < sim.n:
                    nxt, t = sim.m + sim.done, sim.t_drone
                    best = nearest_cp(sim, nxt)
                    before_last += 1
                    at_nearest += int(ck == best)
                    detour += t[sim.pos][ck] + t[ck][nxt] - t[sim.pos][best] - t[best][nxt]
            elif sim.done < sim.n:
                fractions.append(tau / sim.tau_max[sim.done])
            sim.step(int(a), float(tau), int(ck), float(tau_c))
            if sim.finished:
                break
    return {
        "early_charges": early / max(charges, 1),
        "tau_over_tau_max": float(np.mean(fractions)) if fractions else float("nan"),
        "charges_at_nearest_to_next": at_nearest / max(before_last, 1),
        "detour_per_episode": float(detour) / len(episodes),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("submissions", nargs="+")
    args = parser.parse_args(argv)
    for path in args.submissions:
        for result in read_submission(path)["results"]:
            episodes = result["episodes"]
            grd = [run_episode(GRDPolicy(), get_deployment(e["deployment_id"])) for e in episodes]
            line = []
            for key in METRICS:
                ours = np.mean([e["metrics"][key] for e in episodes])
                theirs = np.mean([g.metrics[key] for g in grd])
                line.append(f"{key} {ours:.3f} (GRD {theirs:.3f})")
            line.extend(f"{k} {v:.3f}" for k, v in diagnose(episodes).items())
            print(f"{path} {result['scenario']}: " + ", ".join(line))


if __name__ == "__main__":
    main()
