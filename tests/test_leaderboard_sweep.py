"""Sweeps with a tiny learned competitor: the local process pool and Ray (2 local CPUs).

``ToyLearner`` below is also the documented "add your algorithm in 20 lines" example
(docs/plugins.md): a policy that acts from observations and infos only, a ``train`` that
writes a checkpoint, and one ``Competitor`` entry.
"""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

from drone_charger_marl import DroneChargerParallelEnv, load_deployments
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.protocol import Budget, Competitor, TrainOptions
from leaderboard.ranking import build_rows
from leaderboard.store import Store
from leaderboard.sweep import run_sweep


# --- add your algorithm in 20 lines ----------------------------------------------------------
class ToyPolicy:
    """Observe when the mask allows it (for the learned time), else charge full at the first
    reachable charging point. Uses observations and infos only."""

    def __init__(self, tau: float) -> None:
        self.tau = tau

    def reset(self, env: DroneChargerParallelEnv) -> None:
        pass

    def act(self, obs: dict, infos: dict) -> dict:
        can_observe = bool(infos["drone_0"]["action_mask"][1])
        cp = int(np.argmax(infos["charger_0"]["action_mask"]))
        return {"drone_0": (int(can_observe), np.array([self.tau])), "charger_0": (cp, np.array([60.0]))}


def toy_train(
    scenario: str, budget: Budget, seed: int, out_dir: pathlib.Path, options: TrainOptions
) -> pathlib.Path:
    """'Learns' the observation time: the best of a few on train deployments, within budget.
    Of ``options`` it has nothing to resume or override (device, threads, progress are moot)."""
    if options.overrides:
        raise ConfigError(f"overrides {sorted(options.overrides)}: Toy has no config field to override.")
    deployments, steps, best = load_deployments(scenario, "train"), 0, (-1.0, 4.0)
    rng = np.random.default_rng(seed)
    for tau in rng.permutation([4.0, 6.0, 8.0]):
        for d in deployments[:2]:
            rec = run_episode(ToyPolicy(float(tau)), d, seed=seed)
            steps += len(rec.stages)
            best = max(best, (rec.metrics["objective"], float(tau)))
        if steps >= budget.env_steps:
            break
    path = out_dir / "toy.json"  # the seed too: distinct seeds must come from distinct checkpoints
    path.write_text(json.dumps({"tau": best[1], "seed": seed}))
    return path


def toy_policy(scenario: str, checkpoint: str | None) -> ToyPolicy:
    return ToyPolicy(json.loads(pathlib.Path(checkpoint).read_text())["tau"])


TOY = Competitor(
    "Toy", "learned", "0.1", toy_policy, "example learned competitor", train=toy_train, knowledge="none"
)
# ----------------------------------------------------------------------------------------------


def broken_train(
    scenario: str, budget: Budget, seed: int, out_dir: pathlib.Path, options: TrainOptions
) -> pathlib.Path:
    raise RuntimeError(f"no GPU for {scenario} seed {seed}")


BROKEN = Competitor("Broken", "learned", "0.1", toy_policy, train=broken_train, knowledge="none")


def test_local_sweep_trains_evaluates_submits_and_resumes(tmp_path):
    store = Store(tmp_path / "lb.sqlite")
    kw = dict(out_dir=tmp_path / "runs", store=store, backend="local", workers=2, progress=False)
    out = run_sweep([TOY, "GRD", BROKEN], ["SA1"], [0, 1], "smoke", **kw)
    status = {o.cell.label(): o.status for o in out}
    assert status == {
        "Toy/smoke/SA1/seed0": "stored",
        "Toy/smoke/SA1/seed1": "stored",
        "GRD/-/SA1/seed0": "stored",
        "GRD/-/SA1/seed1": "stored",
        "Broken/smoke/SA1/seed0": "failed",
        "Broken/smoke/SA1/seed1": "failed",
    }
    assert "no GPU for SA1 seed 0" in out[-2].detail
    assert (tmp_path / "runs" / "Toy" / "smoke" / "SA1" / "seed1" / "toy.json").exists()
    rows = {r.competitor: r for r in build_rows(store.episodes(), None, n_boot=200)}
    assert rows["Toy"].seeds == (0, 1) and rows["Toy"].budget == "smoke" and rows["Toy"].episodes == 100
    assert rows["Toy"].improvement_over_grd is not None
    # the driver re-ran every cell (Toy from its cell's checkpoint), as `dcmarl submit --checkpoints` does
    assert rows["Toy"].verification == rows["GRD"].verification == "replayed + re-run"
    snapshot = store.snapshot()
    again = run_sweep([TOY, "GRD"], ["SA1"], [0, 1], "smoke", **kw)  # resumable: nothing reruns
    assert {o.status for o in again} == {"skipped"}
    assert store.snapshot() == snapshot
    fresh = Store(tmp_path / "other.sqlite")  # files exist, store lacks them: submitted, not rerun
    kw["store"] = fresh
    moved = run_sweep([TOY], ["SA1"], [0, 1], "smoke", **kw)
    assert [o.status for o in moved] == ["stored", "stored"]
    assert len(fresh.episodes()) == 100


def test_sweep_without_training_reports_unfinished_learned_cells_as_missing(tmp_path):
    store = Store(tmp_path / "lb.sqlite")
    kw = dict(out_dir=tmp_path / "runs", store=store, workers=1, progress=False)
    assert [o.status for o in run_sweep([TOY], ["SA1"], [0], "smoke", **kw)] == ["stored"]
    out = run_sweep([TOY, "GRD"], ["SA1"], [0, 1], "smoke", train=False, **kw)
    status = {o.cell.label(): o.status for o in out}
    assert status == {
        "Toy/smoke/SA1/seed0": "skipped",
        "Toy/smoke/SA1/seed1": "missing",
        "GRD/-/SA1/seed0": "stored",  # non-learned cells still run: they train nothing
        "GRD/-/SA1/seed1": "stored",
    }
    assert not (tmp_path / "runs" / "Toy" / "smoke" / "SA1" / "seed1").exists()


def test_sweep_rejects_bad_arguments(tmp_path):
    store = Store(tmp_path / "lb.sqlite")
    with pytest.raises(ValueError, match="backend"):
        run_sweep(["GRD"], ["SA1"], [0], "smoke", out_dir=tmp_path, store=store, backend="slurm")
    with pytest.raises(ValueError, match="budget"):
        run_sweep(["GRD"], ["SA1"], [0], "huge", out_dir=tmp_path, store=store)
    with pytest.raises(ValueError, match="not registered"):
        run_sweep(["NoSuchAlgo"], ["SA1"], [0], "smoke", out_dir=tmp_path, store=store)
    with pytest.raises(ValueError, match="gives no train"):
        run_sweep(
            [Competitor("X", "learned", "1", toy_policy, knowledge="none")],
            ["SA1"],
            [0],
            "smoke",
            out_dir=tmp_path,
            store=store,
        )


def test_ray_sweep_on_a_local_two_cpu_ray(tmp_path):
    """The same cells as Ray tasks; workers import this file through PYTHONPATH."""
    ray = pytest.importorskip("ray")
    tests_dir = str(pathlib.Path(__file__).parent)
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        runtime_env={"env_vars": {"PYTHONPATH": tests_dir}},
    )
    try:
        store = Store(tmp_path / "lb.sqlite")
        out = run_sweep(
            [TOY, "GRD"],
            ["SR1"],
            [0, 1],
            "smoke",
            out_dir=tmp_path / "runs",
            store=store,
            backend="ray",
            progress=False,
        )
    finally:
        ray.shutdown()
    assert [o.status for o in out] == ["stored"] * 4
    assert sorted((s.competitor, s.seed) for s in store.submissions()) == [
        ("GRD", 0),
        ("GRD", 1),
        ("Toy", 0),
        ("Toy", 1),
    ]
