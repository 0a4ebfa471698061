"""Submission files (SPEC 8): every episode's stage trace plus its metrics.

``write_submission`` / ``read_submission`` move the submission dict to and from disk;
``leaderboard.evaluation.evaluate`` builds it by running a competitor, and ``leaderboard.verify``
checks it. Part of the referee: it imports the env only.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
import stat
from collections.abc import Iterator
from typing import Any

from drone_charger_marl.errors import SubmissionError
from drone_charger_marl.protocol import _safe_repr

SUBMISSION_FORMAT = "drone-charger-marl/submission"
MAX_SUBMISSION_BYTES = 32 * 1024 * 1024
"""A submission file over this size (32 MiB) is refused before it is read or parsed."""


def write_submission(sub: dict[str, Any], path: str | pathlib.Path) -> None:
    """Write ``sub`` as JSON atomically (a crash never leaves half a file)."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(sub, allow_nan=False))
    tmp.replace(path)


def _no_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """An object's dict; a key twice in one object is refused (parsers disagree on which counts)."""
    out = dict(pairs)
    if len(out) != len(pairs):
        seen: set[str] = set()
        for key, _ in pairs:
            if key in seen:
                raise SubmissionError(
                    f"the key {_safe_repr(key)} appears twice in one object; each key at most once (JSON "
                    "parsers disagree on which copy counts)."
                )
            seen.add(key)
    return out


def _path_key(key: str) -> str:
    return key if key.isprintable() and len(key) <= 40 else _safe_repr(key)


def _children(path: str, value: Any) -> Iterator[tuple[str, Any]]:
    if isinstance(value, dict):
        for k, v in value.items():
            yield f"{path}.{_path_key(k)}", v
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield f"{path}[{i}]", v


def _non_finite(doc: Any) -> tuple[str, float] | None:
    """(path, value) of the first NaN or infinite float in ``doc``, in document order; iterative and
    lazy, so any depth or width the parser allowed is fine."""
    stack: list[Iterator[tuple[str, Any]]] = [iter([("submission", doc)])]
    while stack:
        item = next(stack[-1], None)
        if item is None:
            stack.pop()
            continue
        path, value = item
        if isinstance(value, float) and not math.isfinite(value):
            return path, value
        if isinstance(value, (dict, list)):
            stack.append(_children(path, value))
    return None


def parse_submission(text: str, source: str = "<submission>") -> dict[str, Any]:
    """Parse submission JSON; refuses bad JSON, a key twice in one object and NaN/Infinity (naming
    where it is) with a one-line message."""
    if not isinstance(text, str):
        raise SubmissionError(f"{source}: submission text must be a str, got {type(text).__name__}.")
    constants: list[str] = []

    def constant(name: str) -> float:
        constants.append(name)
        return float(name)

    try:
        sub = json.loads(text, parse_constant=constant, object_pairs_hook=_no_duplicate_keys)
    except SubmissionError as e:
        raise SubmissionError(f"{source}: {e}") from None
    except RecursionError:
        raise SubmissionError(f"{source}: not valid JSON (nested too deep).") from None
    except ValueError as e:  # JSONDecodeError, UnicodeDecodeError, an integer of over 4,300 digits
        detail = " ".join(str(e).split())[:200]
        raise SubmissionError(f"{source}: not valid JSON ({detail}).") from None
    if constants:
        found = _non_finite(sub)
        path, value = found if found else ("submission", float(constants[0]))
        name = "NaN" if math.isnan(value) else "Infinity" if value > 0 else "-Infinity"
        raise SubmissionError(
            f"{source}: {path[:200]} is {name}; NaN and infinite numbers are not allowed anywhere."
        )
    if not isinstance(sub, dict):
        raise SubmissionError(f"{source}: a submission must be a JSON object, got {type(sub).__name__}.")
    return sub


def read_submission(path: str | pathlib.Path) -> dict[str, Any]:
    """Read a submission file; a missing or unreadable file, one that is not a regular file (a
    directory, a FIFO, ``/dev/zero``) or one over ``MAX_SUBMISSION_BYTES`` is a ``SubmissionError``.

    Opened without blocking (a FIFO with no writer) and read to at most the limit plus one byte
    (a file that grows while it is read)."""
    path = pathlib.Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as f:
            st = os.fstat(fd)
            if not stat.S_ISREG(st.st_mode):
                raise SubmissionError(
                    f"{path}: not a regular file ({_file_type(st.st_mode)}); a submission is a JSON file."
                )
            if st.st_size > MAX_SUBMISSION_BYTES:
                raise SubmissionError(_too_big(path, str(st.st_size)))
            data = f.read(MAX_SUBMISSION_BYTES + 1)
    except OSError as e:
        raise SubmissionError(f"submission file ({str(path)!r}) cannot be read: {e.strerror or e}.") from None
    if len(data) > MAX_SUBMISSION_BYTES:
        raise SubmissionError(_too_big(path, f"more than {MAX_SUBMISSION_BYTES}"))
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SubmissionError(f"{path}: not UTF-8 text ({e.reason} at byte {e.start}).") from None
    return parse_submission(text, str(path))


def _too_big(path: pathlib.Path, size: str) -> str:
    return f"{path}: the file has {size} bytes; a submission holds at most {MAX_SUBMISSION_BYTES} (32 MiB)."


def _file_type(mode: int) -> str:
    for test, name in (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "not a plain file"
