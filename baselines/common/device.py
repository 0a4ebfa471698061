"""Device selection: ``cpu``, ``cuda`` or ``auto`` (cuda when available)."""

from __future__ import annotations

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
