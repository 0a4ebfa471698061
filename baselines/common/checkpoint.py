"""Checkpoints: written atomically, read back with ``torch.load(..., weights_only=True)``.

A checkpoint is a dict of tensors and plain values tagged with ``format`` and ``kind``, so
that a file from another program, another algorithm or a truncated write is refused with a
message saying what it is, instead of a pickle traceback.
"""

from __future__ import annotations

import os
import pathlib
import pickle
import zipfile
from typing import Any

import torch

from drone_charger_marl.errors import CheckpointError

CHECKPOINT_FORMAT = "drone-charger-marl/checkpoint"


def save_checkpoint(path: str | os.PathLike[str], kind: str, payload: dict[str, Any]) -> pathlib.Path:
    """Write ``payload`` tagged as ``kind``: to a temporary file, fsync, then ``os.replace``.

    A kill at any moment leaves either the previous checkpoint or the new one, never half a file.
    The tags win over any ``format``/``kind`` in ``payload``, so a loaded checkpoint can be saved back.
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        torch.save({**payload, "format": CHECKPOINT_FORMAT, "kind": kind}, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def load_checkpoint(
    path: str | os.PathLike[str], kinds: tuple[str, ...], map_location: str | torch.device = "cpu"
) -> dict[str, Any]:
    """Load a checkpoint of one of ``kinds``; ``CheckpointError`` for anything else."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint ({str(path)!r}) does not exist or is not a file.")
    try:
        data = torch.load(path, map_location=map_location, weights_only=True)
    except (pickle.UnpicklingError, zipfile.BadZipFile, RuntimeError, EOFError, ValueError, OSError) as e:
        raise CheckpointError(
            f"checkpoint ({str(path)!r}) is corrupt or not a torch checkpoint of this package: {e}"
        ) from e
    if not isinstance(data, dict) or data.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(
            f"checkpoint ({str(path)!r}) was not written by drone-charger-marl (no format tag "
            f"{CHECKPOINT_FORMAT!r}); it may be a foreign file."
        )
    if data.get("kind") not in kinds:
        raise CheckpointError(
            f"checkpoint ({str(path)!r}) is a {data.get('kind')!r} checkpoint; expected one of {kinds}."
        )
    return data
