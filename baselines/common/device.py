"""Device selection: ``cpu``, ``cuda`` or ``auto`` (cuda when available), and torch's CPU threads."""

from __future__ import annotations

import os

import torch

from drone_charger_marl.errors import ConfigError

DEVICES = ("cpu", "cuda", "auto")


def select_device(name: str) -> torch.device:
    """The torch device for ``name``; ``cuda`` without a GPU is an error, not a silent fallback."""
    if name not in DEVICES:
        raise ConfigError(f"device ({name!r}) must be one of {DEVICES}.")
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError(
            "device ('cuda') was asked for but torch sees no CUDA GPU; use --device cpu or auto."
        )
    return torch.device(name)


def set_torch_threads(threads: int) -> None:
    """Let torch use ``threads`` CPU threads: 1 when several runs share the cores (one each), the
    machine's cores for one run alone (``benchmarks/update_threads.py`` times HaDMC's update)."""
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ConfigError(f"threads ({threads!r}) must be a positive integer.")
    torch.set_num_threads(threads)


def machine_cores() -> int:
    """The CPU cores this process may run on (its affinity mask where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1
