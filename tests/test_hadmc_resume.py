"""kill -9 mid-run loses at most the work since the last checkpoint, then --resume continues.

A real ``dcmarl train`` subprocess is killed with SIGKILL once a checkpoint past step 0 exists;
the resumed run must start from that checkpoint's step, finish, and end with exactly the
weights of an uninterrupted run (checkpoints hold every RNG; with one env they fall between
episodes, with the vector env (``--set num_envs=4``) they hold its whole state, episodes in
progress included).
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time

import pytest
import torch

from baselines.common.checkpoint import load_checkpoint
from hadmc.config import budget_config
from hadmc.policy import HaDMCPolicy
from hadmc.trainer import RUN_KIND, train_hadmc
from leaderboard.competitors import get_budget

torch.set_num_threads(1)


def _train_cmd(out: str, *extra: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "leaderboard.cli",
        "train",
        "HaDMC",
        "--scenario",
        "SA1",
        "--budget",
        "smoke",
        "--seed",
        "0",
        "--out",
        out,
        "--device",
        "cpu",
        "--no-progress",
        *extra,
    ]


def _checkpoint_step(path) -> int:  # noqa: ANN001
    return int(load_checkpoint(path, (RUN_KIND,))["loop"]["counters"]["steps"])


@pytest.mark.parametrize(
    "num_envs", [1, pytest.param(4, marks=pytest.mark.slow)], ids=["one-env", "vector-env"]
)
@pytest.mark.parametrize("past_first", [False, True], ids=["first-checkpoint", "later-checkpoint"])
def test_kill_minus_nine_then_resume_matches_an_uninterrupted_run(
    tmp_path, past_first: bool, num_envs: int
) -> None:
    out = tmp_path / "run"
    ckpt = out / "checkpoint.pt"
    first = budget_config("smoke", get_budget("smoke").env_steps).pretrain_buffer_size
    sets = ("--set", f"num_envs={num_envs}", "--set", "gradient_steps=2") if num_envs > 1 else ()
    proc = subprocess.Popen(_train_cmd(str(out), *sets), stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 90
        # the first checkpoint is written right after pre-training, at step R_pi's size
        while not (ckpt.exists() and _checkpoint_step(ckpt) > (first if past_first else 0)):
            if proc.poll() is not None:
                raise AssertionError(
                    f"training ended before it could be killed:\n{proc.stdout.read().decode()}"
                )
            if time.monotonic() > deadline:
                raise AssertionError("no checkpoint past step 0 within 90 s")
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    killed_at = _checkpoint_step(ckpt)
    total = get_budget("smoke").env_steps
    assert 0 < killed_at < total, "the kill must land mid-run"

    done = subprocess.run(
        _train_cmd(str(out), *sets, "--resume"), capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert _checkpoint_step(ckpt) == total
    rows = list(csv.reader(open(out / "metrics.csv")))[1:]
    steps = [int(r[0]) for r in rows if r[1] == "charts/episodic_return"]
    assert steps == sorted(steps) and len(steps) == len(set(steps)), "no episode is logged twice after resume"
    assert steps[-1] == total or steps[-1] > killed_at

    overrides = {"num_envs": num_envs, "gradient_steps": 2} if num_envs > 1 else {}
    reference = train_hadmc(
        "SA1", budget_config("smoke", total, **overrides), 0, tmp_path / "ref", device="cpu", progress=False
    )
    ours = HaDMCPolicy(out / "policy_last.pt").actor.state_dict()
    theirs = HaDMCPolicy(reference.policy_path.with_name("policy_last.pt")).actor.state_dict()
    assert all(torch.equal(ours[k], theirs[k]) for k in ours), (
        "resumed run differs from the uninterrupted one"
    )
