"""Checkpoints: written atomically, read back with ``torch.load(..., weights_only=True)``.

A checkpoint is a dict of tensors and plain values tagged with ``format`` and ``kind``, so
that a file from another program, another algorithm or a truncated write is refused with a
one-line message saying what it is, instead of a pickle traceback. Nothing a checkpoint holds
is ever unpickled into code: ``weights_only=True`` allows tensors, numbers, strings, lists,
tuples and dicts only, and a Stable-Baselines3 ``.zip`` (whose ``data`` member is cloudpickle)
is refused before anything of it is read.

A write goes to ``.<name>.tmp<pid>`` beside the target and is renamed over it; a kill during
the write leaves that temporary file behind, which the next save of the same target removes
(``remove_stale_temporaries``).
"""

from __future__ import annotations

import os
import pathlib
import pickle
import re
import zipfile
from typing import Any

import torch

from drone_charger_marl.errors import CheckpointError

CHECKPOINT_FORMAT = "drone-charger-marl/checkpoint"

SB3_ZIP_ADVICE = (
    "convert an SB3 DQN/TD3/PPO-Mask .zip once with `python -m baselines.sb3_agents convert NAME "
    "SCENARIO IN.zip OUT.pt` (it reads only the zip's weights and its plain-JSON settings)"
)


def _temporary(path: pathlib.Path, pid: int) -> pathlib.Path:
    return path.with_name(f".{path.name}.tmp{pid}")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    except OSError:
        return False
    return True


def remove_stale_temporaries(path: str | os.PathLike[str]) -> list[pathlib.Path]:
    """Remove the temporary files that killed writes of ``path`` left (``.<name>.tmp<pid>`` of
    a process that no longer runs, or of this process); the ones removed. Those of another live
    process, which may be writing right now, are kept."""
    path = pathlib.Path(path)
    removed = []
    pattern = re.compile(re.escape(f".{path.name}.tmp") + r"(\d+)")
    try:
        candidates = list(path.parent.iterdir()) if path.parent.is_dir() else []
    except OSError:
        return removed
    for tmp in candidates:
        match = pattern.fullmatch(tmp.name)
        if match is None:
            continue
        pid = int(match.group(1))
        if pid != os.getpid() and _alive(pid):
            continue
        try:
            tmp.unlink()
            removed.append(tmp)
        except OSError:
            pass
    return removed


def save_checkpoint(path: str | os.PathLike[str], kind: str, payload: dict[str, Any]) -> pathlib.Path:
    """Write ``payload`` tagged as ``kind``: to a temporary file, fsync, then ``os.replace``.

    A kill at any moment leaves either the previous checkpoint or the new one, never half a file
    (and at most a temporary file, removed by the next save of ``path``).
    The tags win over any ``format``/``kind`` in ``payload``, so a loaded checkpoint can be saved back.
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
    tmp = _temporary(path, os.getpid())
    try:
        with open(tmp, "wb") as f:
            torch.save({**payload, "format": CHECKPOINT_FORMAT, "kind": kind}, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


_BOILERPLATE = (
    "weights only load failed",
    "in pytorch 2.6",
    "re-running `torch.load`",
    "check the documentation of torch.load",
    "please file an issue",
)


def one_line(error: BaseException | str, limit: int = 300) -> str:
    """The first informative line of an error message (torch's weights-only refusals are a page)."""
    text = str(error)
    lines = []
    for line in text.splitlines():
        line = line.strip()
        if "WeightsUnpickler error:" in line:
            line = line.split("WeightsUnpickler error:", 1)[1].strip()
        if line and not line.lower().startswith(_BOILERPLATE):
            lines.append(line)
    if not lines:
        return " ".join(text.split())[:limit]
    out = lines[0]
    if out.endswith(":") and len(lines) > 1:  # "Error(s) in loading state_dict for X:" + the first error
        out = f"{out} {lines[1]}"
    return out if len(out) <= limit else out[: limit - 3] + "..."


def _refuse_zip_archives(path: pathlib.Path) -> None:
    """A zip that is not a torch archive (``torch.save`` writes zips holding ``*/data.pkl``) is
    refused by its member names alone: an SB3 ``.zip`` holds a cloudpickled ``data`` member."""
    try:
        if not zipfile.is_zipfile(path):
            return
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
    except (OSError, zipfile.BadZipFile):
        return  # torch.load below names the problem
    if any(n == "data.pkl" or n.endswith("/data.pkl") for n in names):
        return
    if "data" in names or "policy.pth" in names:
        raise CheckpointError(
            f"checkpoint ({str(path)!r}) is a Stable-Baselines3 .zip, a format not accepted (its 'data' "
            f"member is cloudpickle, which can run code when loaded); {SB3_ZIP_ADVICE}, or retrain."
        )
    raise CheckpointError(
        f"checkpoint ({str(path)!r}) is a zip archive but not a torch checkpoint of this package "
        f"(members {sorted(names)[:5]})."
    )


def load_checkpoint(
    path: str | os.PathLike[str], kinds: tuple[str, ...], map_location: str | torch.device = "cpu"
) -> dict[str, Any]:
    """Load a checkpoint of one of ``kinds``; ``CheckpointError`` (one line) for anything else."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint ({str(path)!r}) does not exist or is not a file.")
    _refuse_zip_archives(path)
    try:
        data = torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as e:
        raise CheckpointError(
            f"checkpoint ({str(path)!r}) is corrupt or not a torch checkpoint of this package (it holds "
            f"something other than tensors and plain values, and is not unpickled): {one_line(e)}"
        ) from e
    except (zipfile.BadZipFile, RuntimeError, EOFError, ValueError, OSError, AttributeError, TypeError) as e:
        raise CheckpointError(
            f"checkpoint ({str(path)!r}) is corrupt or not a torch checkpoint of this package: {one_line(e)}"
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
