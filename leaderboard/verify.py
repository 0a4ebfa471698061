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
import pathlib
import re
import sys
from collections.abc import Mapping, Sequence
from typing import Any

from drone_charger_marl.constants import SPEC_VERSION
from drone_charger_marl.episodes import replay_stages
from drone_charger_marl.errors import InvalidActionError, InvalidActionTypeError, SubmissionError
from drone_charger_marl.protocol import (
    BUDGETS,
    KINDS,
    KNOWLEDGE,
    NAME_RULE,
    Competitor,
    _safe_repr,
    lookalike_of,
    name_key,
    name_problem,
)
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
MAX_DEPTH = 64
"""Objects and lists nest at most this deep (an ``evaluate`` file nests 9 deep)."""
SEED_LIMIT = 2**32
"""Seeds are integers in [0, SEED_LIMIT)."""
CHECKPOINT_DIGEST = re.compile(r"[0-9a-f]{64}")
TRAIN_DISTRIBUTIONS = ("split", "generator")
CREATED_MAX = 64
TRAINING_MAX = 80
"""A ``training_label`` longer than this is cut (a free-form ``env`` entry cannot widen the board)."""
"""``created``, when present, is a printable string (a timestamp) of at most this many characters."""
MESSAGE_DETAIL = 300
"""A refusal quotes at most this many characters of an error raised below the referee."""
HOMOGLYPHS = str.maketrans(
    "АВЕЅІЈКМНОРСТХУҮԁԚԜаеорсухѕіјһӏԛԝЗΑΒΕΖΗΙΚΜΝΟΡΤΥΧαικνορυχ",
    "ABESIJKMHOPCTXYYdQWaeopcyxsijhlqw3ABEZHIKMNOPTYXaikvopux",
)
"""Cyrillic and Greek letters that look like Latin letters (or a digit): a name equal to a
registered one once these are mapped is a lookalike of it (``ОРТ`` in Cyrillic for ``OPT``)."""
TOP_LEVEL_KEYS = (
    "format",
    "spec",
    "competitor",
    "version",
    "kind",
    "knowledge",
    "budget",
    "seed",
    "created",
    "results",
    "env",
    "train_distribution",
    "checkpoints",
)
"""The top-level keys a submission may hold (SPEC 8, amendment v1.1): those ``dcmarl evaluate``
writes, plus the optional ``env``, ``train_distribution`` and ``checkpoints``; any other is refused."""
REPLAYED = "replayed"
"""Verification of every stored submission: each trace replayed through the simulator, each
claimed metric recomputed."""
RERUN = "replayed + re-run"
"""Also reproduced action for action by re-running the registered competitor (from the
checkpoint files of the submitted sha256s, for a learned one)."""
VERIFICATIONS = (REPLAYED, RERUN)


def _r(value: Any) -> str:
    return _safe_repr(value)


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
    checkpoints: dict[str, str] = dataclasses.field(default_factory=dict)
    """scenario -> sha256 of its checkpoint file, as submitted (``checkpoints``; empty if absent)."""
    trace_digests: tuple[tuple[str, str, str], ...] = ()
    """(scenario, split, sha256 of that split's traces): equal digests are identical traces."""
    verification: str = REPLAYED
    """How it was verified, one of ``VERIFICATIONS``; ``RERUN`` is set by the caller that re-ran it
    (``leaderboard.evaluation.verify_by_rerun``), never by the referee."""

    @property
    def scenarios(self) -> list[str]:
        return sorted({e.scenario for e in self.episodes})

    @property
    def training(self) -> str | None:
        """``training_label`` of this submission: what it was trained on and with."""
        return training_label(self.kind, self.document)


def training_label(kind: str, document: Mapping[str, Any]) -> str | None:
    """How a learned submission was trained, as the board shows it and keys its rows by: the
    training distribution (SPEC v1.1 ``train_distribution``, ``split`` when absent), then each
    ``env`` option as ``name=value``, sorted (``"split"``, ``"generator, observation=relative"``).
    None for heuristics and oracles (nothing is trained). Unprintable characters become ``?`` and
    the label is cut to ``TRAINING_MAX`` characters."""
    if kind != "learned":
        return None
    env = document.get("env") or {}
    parts = [str(document.get("train_distribution") or "split")]
    parts += [f"{k}={v if isinstance(v, str) else json.dumps(v)}" for k, v in sorted(env.items())]
    label = "".join(ch if ch.isprintable() else "?" for ch in ", ".join(parts))
    return label if len(label) <= TRAINING_MAX else label[: TRAINING_MAX - 3] + "..."


def _walk_non_finite(value: Any, path: str, depth: int = 0) -> str | None:
    """Why the first bad number or nesting inside ``value`` is bad (NaN/inf, an integer beyond
    the float range, deeper than ``MAX_DEPTH``), naming its path; or None."""
    if depth > MAX_DEPTH:
        return f"{path} nests deeper than {MAX_DEPTH} levels"
    if isinstance(value, float):
        return None if math.isfinite(value) else f"{path} is NaN or infinite"
    if isinstance(value, int) and not isinstance(value, bool):
        return None if abs(value) <= sys.float_info.max else f"{path} is an integer beyond the float range"
    if isinstance(value, dict):
        for k, v in value.items():
            found = _walk_non_finite(v, f"{path}.{_short_key(k)}", depth + 1)
            if found:
                return found
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            found = _walk_non_finite(v, f"{path}[{i}]", depth + 1)
            if found:
                return found
    return None


def _short_key(key: Any) -> str:
    text = key if isinstance(key, str) and key.isprintable() and len(key) <= 40 else _r(key)
    return text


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
            f"{where}: claimed {key} ({_r(claimed)}) is not reproduced by the replay ({_r(actual)}); "
            f"real values must agree to {REL_TOL:g} relative."
        )


def _digest(head: dict[str, Any], traces: list[tuple[str, list[Any]]]) -> str:
    body = {"head": head, "traces": sorted(traces, key=lambda t: t[0])}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def trace_digest(traces: list[tuple[str, Any]]) -> str:
    """sha256 of one (scenario, split)'s (deployment id, stages) pairs, in id order: two
    submissions with equal digests played every deployment of that split identically."""
    text = json.dumps(
        sorted(traces, key=lambda t: t[0]), sort_keys=True, separators=(",", ":"), allow_nan=False
    )
    return hashlib.sha256(text.encode()).hexdigest()


def file_sha256(path: str | pathlib.Path) -> str:
    """sha256 hex of a file's bytes, read in blocks (what ``checkpoints`` holds per scenario)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _field(sub: dict[str, Any], key: str, rule: str, ok: Any) -> Any:
    if key not in sub:
        raise SubmissionError(f"submission field {_r(key)} is missing; it {rule}.")
    value = sub[key]
    if not ok(value):
        raise SubmissionError(f"submission field {_r(key)} ({_r(value)}) {rule}.")
    return value


def verify_submission(sub: Any, *, registered: Mapping[str, Competitor] | None = None) -> VerifiedSubmission:
    """Replay and check ``sub`` (a parsed SPEC 8 submission); refuse with ``SubmissionError``.

    Refused: wrong format tag or spec version, bad header fields (``knowledge`` missing or not
    one of ``KNOWLEDGE``; ``kind`` or ``knowledge`` other than those of the competitor of that
    name in ``registered``), unknown (scenario, split), a (scenario, split) named twice,
    unknown/duplicated/missing deployments, malformed stages, NaN/inf anywhere, missing or
    unreproduced metrics; ``checkpoints`` naming a scenario without results, or missing (or
    lacking a scenario) under a registered learned name. A trace that stops before the episode
    ends replays as an abandoned failure (objective 0).

    This is the replay only (``REPLAYED``); re-running a registered competitor is
    ``leaderboard.evaluation.verify_by_rerun``, which calls this first.

    ``registered``: the registered competitors by name (``leaderboard.competitors.registry()``,
    what ``dcmarl submit`` and the sweeps pass); None checks every name as unregistered.
    """
    if not isinstance(sub, dict):
        raise SubmissionError(f"a submission must be a JSON object, got {type(sub).__name__}.")
    bad = _walk_non_finite(sub, "submission")
    if bad:
        raise SubmissionError(
            f"{bad}; numbers must be finite floats or integers within the float range, nesting at most "
            f"{MAX_DEPTH} deep."
        )
    unknown = [k for k in sub if k not in TOP_LEVEL_KEYS]
    if unknown:
        raise SubmissionError(
            f"submission field {_r(unknown[0])} is not a known top-level key (SPEC 8 amendment v1.1); "
            f"allowed: {list(TOP_LEVEL_KEYS)}."
        )
    _check_amendment_fields(sub)
    fmt = _field(sub, "format", f"must be {_r(SUBMISSION_FORMAT)}", lambda v: v == SUBMISSION_FORMAT)
    spec = _field(
        sub, "spec", f"must be {_r(SPEC_VERSION)} (this package's spec version)", lambda v: v == SPEC_VERSION
    )
    del fmt
    name = _field(sub, "competitor", NAME_RULE, lambda v: name_problem(v) is None)
    imitated = _imitated(name, registered or {})
    if imitated is not None:
        raise SubmissionError(
            f"submission field 'competitor' ({_r(name)}) imitates the registered competitor {_r(imitated)} "
            "(equal after NFKC and casefold, Cyrillic and Greek lookalike letters read as Latin); use that "
            "exact name or another one."
        )
    version = _field(sub, "version", NAME_RULE, lambda v: name_problem(v) is None)
    seed = _field(
        sub,
        "seed",
        "must be an integer in [0, 2**32) (not a bool)",
        lambda v: isinstance(v, int) and not isinstance(v, bool) and 0 <= v < SEED_LIMIT,
    )
    budget = sub.get("budget")
    if budget is not None and (not isinstance(budget, str) or budget not in BUDGETS):
        raise SubmissionError(
            f"submission field 'budget' ({_r(budget)}) must be null or one of {list(BUDGETS)}."
        )
    entry = (registered or {}).get(name)
    kind = sub.get("kind", entry.kind if entry else None)
    if kind not in KINDS:
        raise SubmissionError(f"submission field 'kind' ({_r(kind)}) must be one of {list(KINDS)}.")
    if entry is not None and kind != entry.kind:
        raise SubmissionError(
            f"submission field 'kind' ({_r(kind)}) contradicts the registered competitor {_r(name)} "
            f"(kind {_r(entry.kind)})."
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
    digests: list[tuple[str, str, str]] = []
    for r, res in enumerate(results):
        start = len(traces)
        episodes.extend(_verify_result(r, res, seen_splits, traces))
        digests.append((res["scenario"], res["split"], trace_digest(traces[start:])))
    checkpoints = _checkpoints(sub, name, kind, entry, sorted({s for s, _, _ in digests}))
    head = {"spec": spec, "competitor": name, "version": version, "budget": budget, "seed": seed}
    return VerifiedSubmission(
        name,
        version,
        kind,
        knowledge,
        budget,
        seed,
        spec,
        _digest(head, traces),
        tuple(episodes),
        sub,
        checkpoints,
        tuple(digests),
    )


def _checkpoints(
    sub: dict[str, Any], name: str, kind: str, registered: Competitor | None, scenarios: list[str]
) -> dict[str, str]:
    """The submitted ``checkpoints`` (scenario -> sha256): only of scenarios the submission has
    results for, and, under a registered learned name, required for every one of them."""
    ckpts: dict[str, str] = dict(sub.get("checkpoints", {}))
    extra = [s for s in ckpts if s not in scenarios]
    if extra:
        raise SubmissionError(
            f"submission field 'checkpoints' names scenario {_r(extra[0])}, which has no results here; "
            f"it maps the submitted scenarios ({', '.join(scenarios)}) to the sha256 of their checkpoints."
        )
    if registered is not None and registered.is_learned and kind == "learned":
        missing = [s for s in scenarios if s not in ckpts]
        if missing:
            what = "is missing" if "checkpoints" not in sub else f"has no sha256 for {', '.join(missing)}"
            raise SubmissionError(
                f"submission field 'checkpoints' {what}; a submission under the registered learned "
                f"competitor {_r(name)} must carry {{scenario: sha256 of its checkpoint file}} for every "
                f"scenario (SPEC 8 amendment v1.1): re-run `dcmarl evaluate {name} --checkpoint ... "
                "--out FILE`, which writes it."
            )
    return ckpts


def _imitated(name: str, registered: Mapping[str, Competitor]) -> str | None:
    """The registered name ``name`` imitates: equal after NFKC and casefold (``lookalike_of``), or
    after reading the ``HOMOGLYPHS`` as the Latin letters they look like; None if none."""
    found = lookalike_of(name, registered)
    if found is not None:
        return found
    key = name_key(name.translate(HOMOGLYPHS))
    return next((r for r in registered if r != name and name_key(r.translate(HOMOGLYPHS)) == key), None)


def _clip(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return text if len(text) <= MESSAGE_DETAIL else text[: MESSAGE_DETAIL - 3] + "..."


def _is_timestamp(value: Any) -> bool:
    return isinstance(value, str) and 0 < len(value) <= CREATED_MAX and value.isprintable()


def _check_amendment_fields(sub: dict[str, Any]) -> None:
    """The optional fields, when present: ``created`` a short printable string; (v1.1) ``env`` a
    dict of str -> JSON scalar, ``train_distribution`` one of ``TRAIN_DISTRIBUTIONS``,
    ``checkpoints`` scenario -> sha256 hex."""
    if "created" in sub and not _is_timestamp(sub["created"]):
        raise SubmissionError(
            f"submission field 'created' ({_r(sub['created'])}) must be a printable string of 1 to "
            f"{CREATED_MAX} characters, a timestamp such as `dcmarl evaluate` writes ('2026-12-21T18:56:24+00:00')."
        )
    if "env" in sub:
        env = sub["env"]
        if not isinstance(env, dict):
            raise SubmissionError(f"submission field 'env' ({_r(env)}) must be an object of name -> scalar.")
        for k, v in env.items():
            if not isinstance(k, str) or not (v is None or isinstance(v, (str, int, float, bool))):
                raise SubmissionError(
                    f"submission field 'env' entry {_r(k)} ({_r(v)}) must map a string to a JSON scalar "
                    "(string, number, boolean or null)."
                )
    if "train_distribution" in sub and sub["train_distribution"] not in TRAIN_DISTRIBUTIONS:
        raise SubmissionError(
            f"submission field 'train_distribution' ({_r(sub['train_distribution'])}) must be one of "
            f"{list(TRAIN_DISTRIBUTIONS)}."
        )
    if "checkpoints" in sub:
        ckpts = sub["checkpoints"]
        if not isinstance(ckpts, dict):
            raise SubmissionError(
                f"submission field 'checkpoints' ({_r(ckpts)}) must be an object of scenario -> sha256 hex."
            )
        for k, v in ckpts.items():
            if not isinstance(k, str) or not isinstance(v, str) or CHECKPOINT_DIGEST.fullmatch(v) is None:
                raise SubmissionError(
                    f"submission field 'checkpoints' entry {_r(k)} ({_r(v)}) must map a scenario to a "
                    "64-character lowercase hex sha256."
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
        raise SubmissionError(f"submission field 'knowledge' ({_r(knowledge)}) must be one of {allowed}.")
    if registered is not None and knowledge != registered.knowledge:
        raise SubmissionError(
            f"submission field 'knowledge' ({_r(knowledge)}) contradicts the registered competitor {_r(name)} "
            f"(knowledge {_r(registered.knowledge)})."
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
        raise SubmissionError(f"{where}: {_clip(e)}") from None
    if deployments is None:
        raise SubmissionError(
            f"{where}: 'scenario' ({_r(scenario)}) and 'split' ({_r(split)}) must be strings."
        )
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
                f"{here}: unknown deployment ({_r(did)}); {scenario}/{split} has ids {deployments[0].id} .. "
                f"{deployments[-1].id}."
            )
        if did in done:
            raise SubmissionError(f"{here}: deployment {did} appears twice; each deployment exactly once.")
        done.add(did)
        stages, claimed = ep.get("stages"), ep.get("metrics")
        try:
            actual = replay_stages(by_id[did], stages)
        except (InvalidActionError, InvalidActionTypeError) as e:
            raise SubmissionError(f"{did}: malformed stages: {_clip(e)}") from None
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


def check_rerun(
    verified: VerifiedSubmission, rerun: Mapping[tuple[str, str], Sequence[Mapping[str, Any]]], who: str
) -> None:
    """Refuse ``verified`` unless every submitted trace equals the re-run's, stage for stage.

    ``rerun``: (scenario, split) -> the re-run's episodes (``EpisodeRecord.to_dict()``: at least
    ``deployment_id`` and ``stages``); ``who`` names what was re-run, for the message. The re-run's
    stages go through JSON first, so values compare exactly as a submission file writes them.
    """
    for res in verified.document["results"]:
        key = (res["scenario"], res["split"])
        submitted = {ep["deployment_id"]: ep["stages"] for ep in res["episodes"]}
        played = {ep["deployment_id"]: ep["stages"] for ep in rerun.get(key, ())}
        for did, stages in submitted.items():
            if did not in played:
                raise SubmissionError(f"{did}: re-running {who} gave no episode of this deployment.")
            again = json.loads(json.dumps(played[did], allow_nan=False))
            if stages == again:
                continue
            k = next(
                (i for i, (a, b) in enumerate(zip(stages, again)) if a != b), min(len(stages), len(again))
            )
            if k < len(stages) and k < len(again):
                detail = f"stage {k} is {_r(stages[k])} in the submission, {_r(again[k])} re-run"
            else:
                detail = f"the submission has {len(stages)} stages, the re-run {len(again)}"
            raise SubmissionError(
                f"{did}: the trace is not what re-running {who} gives ({detail}); a submission under a "
                "registered name is accepted only if re-running it reproduces every trace."
            )
