"""Submission files (SPEC 8): every episode's stage trace plus its metrics.

``write_submission`` / ``read_submission`` move the submission dict to and from disk;
``leaderboard.evaluation.evaluate`` builds it by running a competitor, and ``leaderboard.verify``
checks it. Part of the referee: it imports the env only.
"""

from __future__ import annotations

import json
import pathlib
from typing import Any

from drone_charger_marl.errors import SubmissionError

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


def _refuse_constant(name: str) -> Any:
    raise SubmissionError(f"submission holds {name}; NaN and infinite numbers are not allowed anywhere.")


def parse_submission(text: str, source: str = "<submission>") -> dict[str, Any]:
    """Parse submission JSON; refuses bad JSON and NaN/Infinity with a one-line message."""
    if not isinstance(text, str):
        raise SubmissionError(f"{source}: submission text must be a str, got {type(text).__name__}.")
    try:
        sub = json.loads(text, parse_constant=_refuse_constant)
    except SubmissionError as e:
        raise SubmissionError(f"{source}: {e}") from None
    except RecursionError:
        raise SubmissionError(f"{source}: not valid JSON (nested too deep).") from None
    except ValueError as e:  # JSONDecodeError, UnicodeDecodeError, an integer of over 4,300 digits
        detail = " ".join(str(e).split())[:200]
        raise SubmissionError(f"{source}: not valid JSON ({detail}).") from None
    if not isinstance(sub, dict):
        raise SubmissionError(f"{source}: a submission must be a JSON object, got {type(sub).__name__}.")
    return sub


def read_submission(path: str | pathlib.Path) -> dict[str, Any]:
    """Read a submission file; a missing or unreadable file is a ``SubmissionError``."""
    path = pathlib.Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_SUBMISSION_BYTES:
            raise SubmissionError(
                f"{path}: the file has {size} bytes; a submission holds at most {MAX_SUBMISSION_BYTES} "
                "(32 MiB)."
            )
        data = path.read_bytes()
    except OSError as e:
        raise SubmissionError(f"submission file ({str(path)!r}) cannot be read: {e.strerror or e}.") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SubmissionError(f"{path}: not UTF-8 text ({e.reason} at byte {e.start}).") from None
    return parse_submission(text, str(path))
