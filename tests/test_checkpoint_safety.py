"""No checkpoint runs code; SB3 resume state is tensors and repeats the uninterrupted run exactly.

- A real SB3 ``.zip`` whose ``data`` member carries a cloudpickle payload, and ``.pt`` files
  holding a pickle whose ``__reduce__`` runs ``os.system``, given to every learned competitor's
  loader: nothing runs (the marker file is never created) and the refusal is a one-line
  ``CheckpointError``. A control shows each file does run its payload through an unsafe loader.
- ``convert_sb3_zip`` reads such a zip's weights without running its payload.
- SB3 runs (DQN, TD3): train in one go vs. stop at the first checkpoint, build a
  fresh run (global RNGs scrambled), resume and finish: the same final weights, optimiser
  states, replay buffer and RNG states, bit for bit.
- A checkpoint write killed midway leaves a temporary file that the next save removes.
"""

from __future__ import annotations

import base64
import json
import os
import pathlib
import pickle
import random
import shlex
import signal
import subprocess
import sys
import zipfile
from typing import Any

import numpy as np
import pytest
import torch

from baselines import sb3_agents as S
from baselines.common.checkpoint import CHECKPOINT_FORMAT, load_checkpoint, save_checkpoint
from baselines.common.device import set_torch_threads
from baselines.common.joint_policy import JointViewPolicy
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.errors import CheckpointError
from drone_charger_marl.joint import JointEnv
from drone_charger_marl.standard_set import load_deployments
from leaderboard.competitors import competitor_names, get_competitor

set_torch_threads(1)
ROOT = pathlib.Path(__file__).resolve().parents[1]
LEARNED = [
    n
    for n in ("DQN", "TD3", "PPO-Mask", "HPPO", "HyAR", "HaDMC", "HaDMC-AAE", "HaDMC-ML")
    if n in competitor_names()
]


class _Payload:
    """Unpickled, it runs ``touch marker`` through ``os.system`` (a real attack runs anything)."""

    def __init__(self, marker: pathlib.Path) -> None:
        self.command = f"touch {shlex.quote(str(marker))}"

    def __reduce__(self) -> tuple[Any, ...]:
        return (os.system, (self.command,))


def _sb3_zip(path: pathlib.Path, marker: pathlib.Path) -> pathlib.Path:
    """A real SB3 DQN ``.zip`` (``model.save``) whose ``data`` member's ``policy_class`` is the payload."""
    from stable_baselines3 import DQN

    env = S.make_adapter("DQN", JointEnv(scenario="SA1", split="test"))
    model = DQN("MlpPolicy", env, buffer_size=10, policy_kwargs={"net_arch": [8]}, seed=0, device="cpu")
    clean = path.with_name(path.stem + "_clean.zip")
    model.save(clean)
    with zipfile.ZipFile(clean) as z:
        members = {n: z.read(n) for n in z.namelist()}
    data = json.loads(members["data"])
    assert ":serialized:" in data["policy_class"]
    data["policy_class"][":serialized:"] = base64.b64encode(pickle.dumps(_Payload(marker))).decode()
    members["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(path, "w") as z:
        for name, raw in members.items():
            z.writestr(name, raw)
    return path


def _torch_pickle(path: pathlib.Path, marker: pathlib.Path) -> pathlib.Path:
    """A torch checkpoint with this package's tags whose payload is a pickle that runs code."""
    torch.save({"format": CHECKPOINT_FORMAT, "kind": "sb3-policy", "policy": _Payload(marker)}, path)
    return path


def _raw_pickle(path: pathlib.Path, marker: pathlib.Path) -> pathlib.Path:
    """A plain pickle file (the legacy ``torch.save`` format) that runs code."""
    with open(path, "wb") as f:
        pickle.dump({"policy": _Payload(marker)}, f)
    return path


@pytest.fixture(scope="module")
def malicious(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[pathlib.Path, pathlib.Path]]:
    """name -> (file, the marker its payload would create)."""
    d = tmp_path_factory.mktemp("malicious")
    files = {}
    for name, make, filename in (
        ("sb3-zip", _sb3_zip, "model.zip"),
        ("sb3-zip-as-pt", _sb3_zip, "model_zip.pt"),
        ("torch-pickle", _torch_pickle, "policy.pt"),
        ("raw-pickle", _raw_pickle, "raw.pt"),
    ):
        marker = d / f"RAN-{name}"
        files[name] = (make(d / filename, marker), marker)
    return files


def test_the_malicious_files_do_run_code_through_an_unsafe_loader(tmp_path) -> None:
    """Control: the payloads are live (SB3's own loader and a plain torch.load run them)."""
    from stable_baselines3 import DQN

    zipped, torch_file = tmp_path / "m.zip", tmp_path / "m.pt"
    _sb3_zip(zipped, tmp_path / "ran-zip")
    _torch_pickle(torch_file, tmp_path / "ran-pt")
    try:
        DQN.load(zipped, device="cpu")
    except Exception:  # the payload replaced policy_class: SB3 fails after running it
        pass
    assert (tmp_path / "ran-zip").exists()
    torch.load(torch_file, weights_only=False)
    assert (tmp_path / "ran-pt").exists()


@pytest.mark.parametrize("kind", ["sb3-zip", "sb3-zip-as-pt", "torch-pickle", "raw-pickle"])
@pytest.mark.parametrize("name", LEARNED)
def test_no_loader_runs_a_malicious_checkpoint(name: str, kind: str, malicious) -> None:
    path, marker = malicious[kind]
    with pytest.raises(CheckpointError) as info:
        get_competitor(name).make_policy("SA1", str(path))
    message = str(info.value)
    assert not marker.exists(), f"{name} ran the payload of {kind}"
    assert "\n" not in message and len(message) < 500, message
    if kind.startswith("sb3-zip"):
        assert "Stable-Baselines3 .zip" in message and "not accepted" in message and "convert" in message
    else:
        assert "not unpickled" in message, message


def test_convert_reads_only_the_weights_of_a_malicious_zip(tmp_path, malicious) -> None:
    path, marker = malicious["sb3-zip"]
    out = tmp_path / "DQN-SA1.pt"
    assert S._main(["convert", "DQN", "SA1", str(path), str(out)]) == 0
    assert not marker.exists()
    data = load_checkpoint(out, (S.POLICY_KIND,))
    assert data["config"]["hidden"] == (8,) and set(data["policy"]) == {
        f"q_net.q_net.{i}.{p}" for i in (0, 2) for p in ("weight", "bias")
    }
    policy = get_competitor("DQN").make_policy("SA1", str(out))
    rec = run_episode(policy, load_deployments("SA1", "test")[0], seed=0)
    assert rec.metrics["stages"] > 0


def test_resume_refuses_a_run_of_the_old_pickled_format(tmp_path, malicious) -> None:
    """An out dir with model.zip / replay.pkl (pickles) is never loaded: a one-line refusal."""
    zipped, marker = malicious["sb3-zip"]
    (tmp_path / "model.zip").write_bytes(zipped.read_bytes())
    _raw_pickle(tmp_path / "replay.pkl", tmp_path / "RAN-replay")
    cfg = S.budget_config("DQN", "smoke", 300, hidden=(8,))
    with pytest.raises(CheckpointError) as info:
        S.train("DQN", "SA1", cfg, 0, tmp_path, resume=True)
    assert "old format" in str(info.value) and "\n" not in str(info.value)
    assert not marker.exists() and not (tmp_path / "RAN-replay").exists()


# ---------------------------------------------------------------------------- exact resume
class _Stop(Exception):
    pass


def _run(name: str, out: pathlib.Path, interrupt: bool) -> S.SB3Run:
    cfg = S.budget_config(name, "smoke", 600, hidden=(32, 32))
    run = S.SB3Run(name, "SA1", cfg, 3, out)
    if not interrupt:
        run.train()
        return run
    original = run.checkpoint

    def checkpoint_then_die() -> None:
        original()
        raise _Stop

    run.checkpoint = checkpoint_then_die  # type: ignore[method-assign]
    with pytest.raises(_Stop):
        run.train()
    assert load_checkpoint(out / "checkpoint.pt", (S.RUN_STATE_KIND,))["num_timesteps"] < 600
    np.random.seed(12345)  # a fresh start: nothing of the first process's global RNGs survives
    torch.manual_seed(12345)
    random.seed(12345)
    run = S.SB3Run(name, "SA1", cfg, 3, out)
    run.train(resume=True)
    return run


def _differences(a: Any, b: Any, path: str = "") -> list[str]:
    if isinstance(a, torch.Tensor):
        same = isinstance(b, torch.Tensor) and a.dtype == b.dtype and torch.equal(a, b)
        return [] if same else [path]
    if isinstance(a, dict):
        if not isinstance(b, dict) or a.keys() != b.keys():
            return [f"{path} keys"]
        return [d for k in a for d in _differences(a[k], b[k], f"{path}/{k}")]
    if isinstance(a, (list, tuple)):
        if not isinstance(b, type(a)) or len(a) != len(b):
            return [f"{path} length"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _differences(x, y, f"{path}[{i}]")]
    if path.endswith("/t"):  # SB3's episode wall time (ep_info_buffer), not training state
        return []
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


@pytest.mark.parametrize("name", ["DQN", "TD3"])
def test_sb3_resume_repeats_the_uninterrupted_run_bit_for_bit(name: str, tmp_path) -> None:
    dead = tmp_path / "a" / f".checkpoint.pt.tmp{_dead_pid()}"
    dead.parent.mkdir()
    dead.write_bytes(b"left by a killed write")
    a = _run(name, tmp_path / "a", interrupt=False)
    _run(name, tmp_path / "b", interrupt=True)
    assert not dead.exists(), "a run's start removes its files' stale temporary files"
    for run_dir in ("a", "b"):
        names = sorted(p.name for p in (tmp_path / run_dir).iterdir() if p.is_file())
        assert names == ["checkpoint.pt", "final.pt", "metrics.csv", "policy.pt"], names
    ca, cb = (load_checkpoint(tmp_path / d / "checkpoint.pt", (S.RUN_STATE_KIND,)) for d in "ab")
    assert ca["num_timesteps"] == cb["num_timesteps"] == 600
    for key in ("model", "rng", "env", "run", "episode"):  # weights, optimisers, replay, counters, RNGs
        assert _differences(ca[key], cb[key], key) == []
    for file in ("final.pt", "policy.pt"):
        pa, pb = (load_checkpoint(tmp_path / d / file, (S.POLICY_KIND,)) for d in "ab")
        assert _differences(pa["policy"], pb["policy"], file) == []
    assert ca["model"]["replay"]["pos"] > 500
    # the policy file acts exactly as the trained model does
    deps = load_deployments("SA1", "test")[:3]
    adapter = S.make_adapter(name, JointEnv(deployments=deps))
    trained = JointViewPolicy(S.joint_act(name, a.model, adapter), adapter.unwrapped.m)
    loaded = get_competitor(name).make_policy("SA1", str(tmp_path / "a" / "final.pt"))
    for d in deps:
        assert run_episode(trained, d, seed=0).stages == run_episode(loaded, d, seed=0).stages


# ---------------------------------------------------------------------------- temporary files
def _dead_pid() -> int:
    proc = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    )
    return int(proc.stdout)


def test_a_killed_write_leaves_a_temporary_file_that_the_next_save_removes(tmp_path) -> None:
    target = tmp_path / "checkpoint.pt"
    code = (
        "import os, signal, sys, torch\n"
        "from baselines.common import checkpoint\n"
        "checkpoint.os.replace = lambda src, dst: os.kill(os.getpid(), signal.SIGKILL)\n"
        "checkpoint.save_checkpoint(sys.argv[1], 'k', {'w': torch.zeros(1000)})\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-c", code, str(target)], env=env, capture_output=True)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()[-2000:]
    (stale,) = tmp_path.glob(".checkpoint.pt.tmp*")
    assert not target.exists() and stale.stat().st_size > 0
    other_target = tmp_path / f".other.pt.tmp{_dead_pid()}"
    other_target.write_bytes(b"x")
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        live_writer = tmp_path / f".checkpoint.pt.tmp{live.pid}"
        live_writer.write_bytes(b"being written")
        save_checkpoint(target, "k", {"w": torch.ones(3)})
        assert not stale.exists(), "the killed write's temporary file is removed by the next save"
        assert live_writer.exists(), "a live writer's temporary file is kept"
        assert other_target.exists(), "another target's temporary file is kept"
    finally:
        live.kill()
        live.wait()
    assert torch.equal(load_checkpoint(target, ("k",))["w"], torch.ones(3))
