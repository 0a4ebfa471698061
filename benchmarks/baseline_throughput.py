"""Training throughput and a short-run result of each hybrid-action baseline on one scenario.

    python benchmarks/baseline_throughput.py --scenario SA1 --steps DQN=20000,TD3=6000 --out /tmp/bt

For each baseline: train ``steps`` env steps with the ``cpu`` budget's settings (seed 0, one torch
thread), report env-steps/s of the whole run (evaluations and representation training included),
then play the returned policy on the scenario's 50 test deployments; GRD on the same deployments.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shutil
import time

import numpy as np
import torch

from baselines.grd import GRDPolicy
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.standard_set import load_deployments
from leaderboard.competitors import Budget, TrainOptions, get_competitor


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--scenario", default="SA1")
    p.add_argument("--steps", default="DQN=20000,TD3=6000,PPO-Mask=20000,HPPO=20000,HyAR=12000")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="/tmp/baseline_throughput")
    args = p.parse_args()
    torch.set_num_threads(1)
    tests = load_deployments(args.scenario, "test")
    grd = [run_episode(GRDPolicy(), d).metrics for d in tests]
    print(
        f"GRD {args.scenario} test: mean objective {np.mean([m['objective'] for m in grd]):.6f}, "
        f"success {sum(m['success'] for m in grd)}/{len(grd)}",
        flush=True,
    )
    rows = []
    for item in args.steps.split(","):
        name, steps = item.split("=")
        out = pathlib.Path(args.out) / name
        shutil.rmtree(out, ignore_errors=True)
        comp = get_competitor(name)
        t0 = time.perf_counter()
        options = TrainOptions(device="cpu", progress=False)
        ckpt = comp.train(args.scenario, Budget("cpu", int(steps)), args.seed, out, options)
        dt = time.perf_counter() - t0
        policy = comp.make_policy(args.scenario, str(ckpt))
        ms = [run_episode(policy, d, observation_only=comp.observation_only).metrics for d in tests]
        row = {
            "name": name,
            "steps": int(steps),
            "seconds": round(dt, 1),
            "steps_per_s": round(int(steps) / dt, 1),
            "test_mean_objective": float(np.mean([m["objective"] for m in ms])),
            "test_success": int(sum(m["success"] for m in ms)),
            "tests": len(ms),
        }
        rows.append(row)
        print(json.dumps(row), flush=True)
    (pathlib.Path(args.out) / "results.json").write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
