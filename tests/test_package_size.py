"""The shipped reference checkpoints stay small and weights-only.

Package data holds acting weights only (SB3: the acting part of the policy's state_dict; HPPO and
PPO-Mask: the actor and its observation normaliser; HyAR: actor + table + decoder; HaDMC: actor + decoder): <= 40 MB in all, so that the
wheel stays <= 45 MB. Every file is a policy checkpoint of this package that loads with
``weights_only=True`` and acts on its scenario; no SB3 ``.zip`` and no training state ships.
"""

from __future__ import annotations

import pathlib

import pytest

from baselines.common.checkpoint import load_checkpoint
from leaderboard.competitors import get_competitor

ROOT = pathlib.Path(__file__).resolve().parents[1]
CHECKPOINT_DIRS = (ROOT / "baselines" / "checkpoints", ROOT / "hadmc" / "checkpoints")
LIMIT_BYTES = 40_000_000
POLICY_KINDS = ("sb3-policy", "ppo-policy", "hyar-policy", "hadmc-policy")
TRAINING_ONLY_KEYS = ("optim", "replay", "rng", "generators", "buffer")


def shipped() -> list[pathlib.Path]:
    return sorted(p for d in CHECKPOINT_DIRS if d.is_dir() for p in d.rglob("*") if p.is_file())


def test_package_checkpoints_fit_in_40_mb() -> None:
    files = shipped()
    total = sum(p.stat().st_size for p in files)
    largest = sorted(files, key=lambda p: -p.stat().st_size)[:3]
    assert total <= LIMIT_BYTES, (
        f"package checkpoints hold {total / 1e6:.1f} MB (limit {LIMIT_BYTES / 1e6:.0f} MB); largest: "
        + ", ".join(f"{p.relative_to(ROOT)} {p.stat().st_size / 1e6:.2f} MB" for p in largest)
    )


@pytest.mark.parametrize("path", shipped(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_shipped_checkpoint_is_a_weights_only_policy_file(path: pathlib.Path) -> None:
    assert path.suffix == ".pt", f"{path.name}: only .pt policy files ship (no SB3 .zip)"
    data = load_checkpoint(path, POLICY_KINDS)  # torch.load(..., weights_only=True)
    assert not [k for k in data if any(t in k.lower() for t in TRAINING_ONLY_KEYS)], sorted(data)
    name, scenario = path.parent.name, path.stem
    policy = get_competitor(name).make_policy(scenario, str(path))
    assert policy is not None
