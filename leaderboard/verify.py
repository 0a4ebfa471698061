"""Verifying a submission: replay every trace on its standard deployment, recompute every
metric, refuse anything that is off with one clear line.

Nothing a submitter claims is trusted: the store keeps the recomputed metrics, and the
claimed ones must match them to ``REL_TOL`` relative. Part of the referee: it imports the env
only, never the competitor registry or a learner; a caller that knows the registered
competitors passes them (``registered=``) so that a registered name cannot claim another kind
or knowledge class.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping
from typing import Any

from drone_charger_marl.constants import SPEC_VERSION
from drone_charger_marl.episodes import replay_stages
from drone_charger_marl.errors import InvalidActionError, InvalidActionTypeError, SubmissionError
from drone_charger_marl.protocol import BUDGETS, KINDS, KNOWLEDGE, Competitor
from drone_charger_marl.simulator import METRIC_KEYS
from drone_charger_marl.standard_set import load_deployments
from leaderboard.submission import SUBMISSION_FORMAT

REL_TOL = 1e-9
"""Claimed real-valued metrics must equal the replayed ones to this relative tolerance."""
ABS_TOL = 1e-12
"""Absolute floor of the comparison, so a claimed 0.0 may differ from a recomputed 1e-17."""

REQUIRED_METRICS = tuple(k for k in METRIC_KEYS if k not in ("failed", "truncated", "stages"))
"""SPEC 4 metrics every episode must claim (the ones the leaderboard shows)."""
BOOL_METRICS = ("success", "failed", "truncated")
INT_METRICS = ("charging_stops", "stages")
MAX_DETAIL = 5
"""At most this many missing ids are listed in a message."""


@dataclasses.dataclass(frozen=True)
class VerifiedEpisode:
    scenario: str
    split: str
    deployment_id: str
    metrics: dict[str, Any]
    """Recomputed by the replay (never the claimed values)."""


@dataclasses.dataclass(frozen=True)
class VerifiedSubmission:
    """A submission that replayed to its claims; what the store keeps."""

    competitor: str
    version: str
    kind: str
    knowledge: str
    """The declared knowledge class (one of ``KNOWLEDGE``; the registered one for a registered name)."""
    budget: str | None
    seed: int
    spec: str
    digest: str
    """sha256 of the scored content (who, budget, seed, every trace): equal digests are duplicates."""
    episodes: tuple[VerifiedEpisode, ...]
    document: dict[str, Any]
    """The submission as received, extra fields included."""

    @property
    def scenarios(self) -> list[str]:
        return sorted({e.scenario for e in self.episodes})


def _walk_non_finite(value: Any, path: str) -> str | None:
    """Path of the first NaN/inf number inside ``value``, or None."""
    if isinstance(value, float):
        return None if math.isfinite(value) else path
    if isinstance(value, dict):
        for k, v in value.items():
            found = _walk_non_finite(v, f"{path}.{k}")
            if found:
                return found
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            found = _walk_non_finite(v, f"{path}[{i}]")
            if found:
                return found
    return None


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _check_metric(where: str, key: str, claimed: Any, actual: Any) -> None:
    if key in BOOL_METRICS:
        ok = isinstance(claimed, bool) and claimed == actual
    elif key in INT_METRICS:
        ok = _is_number(claimed) and claimed == actual
    elif key == "failure":
        ok = claimed == actual
    else:
        ok = _is_number(claimed) and math.isclose(claimed, actual, rel_tol=REL_TOL, abs_tol=ABS_TOL)
    if not ok:
        raise SubmissionError(
            f"{where}: claimed {key} ({claimed!r}) is not reproduced by the replay ({actual!r}); "
            f"real values must agree to {REL_TOL:g} relative."
        )


def _digest(head: dict[str, Any], traces: list[tuple[str, list[Any]]]) -> str:
    body = {"head": head, "traces": sorted(traces, key=lambda t: t[0])}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def _field(sub: dict[str, Any], key: str, rule: str, ok: Any) -> Any:
    if key not in sub:
        raise SubmissionError(f"submission field {key!r} is missing; it {rule}.")
    value = sub[key]
    if not ok(value):
        raise SubmissionError(f"submission field {key!r} ({value!r}) {rule}.")
    return value


def verify_submission(sub: Any, *, registered: Mapping[str, Competitor] | None = None) -> VerifiedSubmission:
    """Replay and check ``sub`` (a parsed SPEC 8 submission); refuse with ``SubmissionError``.

    Refused: wrong format tag or spec version, bad header fields (``knowledge`` missing or not
    one of ``KNOWLEDGE``; ``kind`` or ``knowledge`` other than those of the competitor of that
    name in ``registered``), unknown (scenario, split), a (scenario, split) named twice,
    unknown/duplicated/missing deployments, malformed stages, NaN/inf anywhere, missing or
    unreproduced metrics. A trace that stops before the episode ends replays as an abandoned
    failure (objective 0).

    ``registered``: the registered competitors by name (``leaderboard.competitors.registry()``,
    what ``dcmarl submit`` and the sweeps pass); None checks every name as unregistered.
    """
    if not isinstance(sub, dict):
        raise SubmissionError(f"a submission must be a JSON object, got {type(sub).__name__}.")
    bad = _walk_non_finite(sub, "submission")
    if bad:
        raise SubmissionError(f"{bad} is NaN or infinite; non-finite numbers are not allowed anywhere.")
    fmt = _field(sub, "format", f"must be {SUBMISSION_FORMAT!r}", lambda v: v == SUBMISSION_FORMAT)
    spec = _field(
        sub, "spec", f"must be {SPEC_VERSION!r} (this package's spec version)", lambda v: v == SPEC_VERSION
    )
    del fmt
    name = _field(
        sub, "competitor", "must be a non-empty string", lambda v: isinstance(v, str) and v.strip() != ""
    )
    version = _field(sub, "version", "must be a non-empty string", lambda v: isinstance(v, str) and v != "")
    seed = _field(sub, "seed", "must be an integer", lambda v: isinstance(v, int) and not isinstance(v, bool))
    budget = sub.get("budget")
    if budget is not None and budget not in BUDGETS:
        raise SubmissionError(
            f"submission field 'budget' ({budget!r}) must be null or one of {list(BUDGETS)}."
        )
    entry = (registered or {}).get(name)
    kind = sub.get("kind", entry.kind if entry else None)
    if kind not in KINDS:
        raise SubmissionError(f"submission field 'kind' ({kind!r}) must be one of {list(KINDS)}.")
    if entry is not None and kind != entry.kind:
        raise SubmissionError(
            f"submission field 'kind' ({kind!r}) contradicts the registered competitor {name!r} "
            f"(kind {entry.kind!r})."
        )
    knowledge = _knowledge(sub, name, entry)
    results = _field(
        sub,
        "results",
        "must be a non-empty list of {scenario, split, episodes}",
        lambda v: isinstance(v, list) and len(v) > 0,
    )
    episodes: list[VerifiedEpisode] = []
    traces: list[tuple[str, list[Any]]] = []
    seen_splits: set[tuple[str, str]] = set()
    for r, res in enumerate(results):
        episodes.extend(_verify_result(r, res, seen_splits, traces))
    head = {"spec": spec, "competitor": name, "version": version, "budget": budget, "seed": seed}
    return VerifiedSubmission(
        name, version, kind, knowledge, budget, seed, spec, _digest(head, traces), tuple(episodes), sub
    )


def _knowledge(sub: dict[str, Any], name: str, registered: Competitor | None) -> str:
    """The submission's declared knowledge class: present (SPEC v1.1), one of ``KNOWLEDGE``, and
    the registered competitor's own class for a registered name."""
    allowed = list(KNOWLEDGE)
    if "knowledge" not in sub:
        what = (
            f'"knowledge": "{registered.knowledge}" ({name}\'s registered class)'
            if registered is not None
            else f'"knowledge": one of {allowed} (the competitor\'s declared class, docs/protocol.md)'
        )
        raise SubmissionError(
            f"submission field 'knowledge' is missing (SPEC v1.1 requires it); add {what} to the file's "
            "top level, or re-run `dcmarl evaluate`."
        )
    knowledge = sub["knowledge"]
    if not isinstance(knowledge, str) or knowledge not in KNOWLEDGE:
        raise SubmissionError(f"submission field 'knowledge' ({knowledge!r}) must be one of {allowed}.")
    if registered is not None and knowledge != registered.knowledge:
        raise SubmissionError(
            f"submission field 'knowledge' ({knowledge!r}) contradicts the registered competitor {name!r} "
            f"(knowledge {registered.knowledge!r})."
        )
    return knowledge


def _verify_result(
    r: int, res: Any, seen: set[tuple[str, str]], traces: list[tuple[str, list[Any]]]
) -> list[VerifiedEpisode]:
    where = f"results[{r}]"
    if not isinstance(res, dict):
        raise SubmissionError(
            f"{where} must be an object {{scenario, split, episodes}}, got {type(res).__name__}."
        )
    scenario, split, eps = res.get("scenario"), res.get("split"), res.get("episodes")
    try:
        deployments = (
            load_deployments(scenario, split)
            if isinstance(scenario, str) and isinstance(split, str)
            else None
        )
    except (KeyError, ValueError) as e:
        raise SubmissionError(f"{where}: {e}") from None
    if deployments is None:
        raise SubmissionError(f"{where}: 'scenario' ({scenario!r}) and 'split' ({split!r}) must be strings.")
    if (scenario, split) in seen:
        raise SubmissionError(
            f"{where}: {scenario}/{split} is named twice; each (scenario, split) at most once."
        )
    seen.add((scenario, split))
    if not isinstance(eps, list):
        raise SubmissionError(
            f"{where} ({scenario}/{split}): 'episodes' must be a list, got {type(eps).__name__}."
        )
    by_id = {d.id: d for d in deployments}
    done: set[str] = set()
    out = []
    for k, ep in enumerate(eps):
        here = f"{where}.episodes[{k}]"
        if not isinstance(ep, dict):
            raise SubmissionError(f"{here} must be an object {{deployment_id, stages, metrics}}.")
        did = ep.get("deployment_id")
        if not isinstance(did, str) or did not in by_id:
            raise SubmissionError(
                f"{here}: unknown deployment ({did!r}); {scenario}/{split} has ids {deployments[0].id} .. "
                f"{deployments[-1].id}."
            )
        if did in done:
            raise SubmissionError(f"{here}: deployment {did} appears twice; each deployment exactly once.")
        done.add(did)
        stages, claimed = ep.get("stages"), ep.get("metrics")
        try:
            actual = replay_stages(by_id[did], stages)
        except (InvalidActionError, InvalidActionTypeError) as e:
            raise SubmissionError(f"{did}: malformed stages: {e}") from None
        if not isinstance(claimed, dict):
            raise SubmissionError(f"{did}: 'metrics' must be an object with {list(REQUIRED_METRICS)}.")
        missing = [key for key in REQUIRED_METRICS if key not in claimed]
        if missing:
            raise SubmissionError(
                f"{did}: metrics {missing} are missing; required: {list(REQUIRED_METRICS)}."
            )
        for key, value in claimed.items():
            if key in actual:
                _check_metric(did, key, value, actual[key])
        traces.append((did, stages))
        out.append(VerifiedEpisode(scenario, split, did, actual))
    missing_ids = [d.id for d in deployments if d.id not in done]
    if missing_ids:
        more = f" and {len(missing_ids) - MAX_DETAIL} more" if len(missing_ids) > MAX_DETAIL else ""
        raise SubmissionError(
            f"{where} ({scenario}/{split}): {len(missing_ids)} deployment(s) missing: "
            f"{', '.join(missing_ids[:MAX_DETAIL])}{more}; every deployment of a split must be present."
        )
    return out
