"""Running a competitor on whole splits of the standard set: the submission dict (SPEC 8), and
re-running a registered competitor to verify a submission under its name (``verify_by_rerun``).

Evaluation looks competitors up in the registry; the referee that checks its output
(``leaderboard.submission``, ``leaderboard.verify``) does not.
"""

from __future__ import annotations

import dataclasses
import datetime
import os
import pathlib
from collections.abc import Iterable, Mapping
from typing import Any

from tqdm.auto import tqdm

from drone_charger_marl.constants import SPEC_VERSION
from drone_charger_marl.episodes import run_episode
from drone_charger_marl.errors import ConfigError, SubmissionError
from drone_charger_marl.protocol import (
    REFERENCE_BUDGET,
    Competitor,
    _safe_repr,
    get_budget,
    submission_fields,
    training_record,
)
from drone_charger_marl.standard_set import check_scenario, check_split, load_deployments
from leaderboard.competitors import get_competitor
from leaderboard.submission import SUBMISSION_FORMAT
from leaderboard.verify import RERUN, VerifiedSubmission, check_rerun, file_sha256, verify_submission


def evaluate(
    name: str | Competitor,
    scenarios: Iterable[str],
    split: str = "test",
    *,
    seed: int = 0,
    checkpoint: str | None = None,
    budget: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run competitor ``name`` on every deployment of each (scenario, split).

    Args:
        name: a registered competitor's name, or a ``Competitor`` (e.g. in a sweep worker,
            where a plugin or test competitor may not be registered).
        scenarios: scenario names; each is played on its whole ``split``.
        split: ``"test"`` for the leaderboard (``"train"`` is for development).
        seed: seed of every episode's ``env.reset`` (and recorded as the training seed).
        checkpoint: learned competitors: checkpoint path, ``{scenario}`` is filled in;
            ``None`` uses the reference checkpoint shipped with the competitor.
        budget: name of the training budget the checkpoint was trained with; for a learned
            competitor run from its shipped reference checkpoints (``checkpoint=None``) it
            defaults to ``REFERENCE_BUDGET``, the budget those are trained at.
        progress: show a tqdm bar per scenario.

    A competitor of knowledge ``"none"`` is run observation-only: its policy's ``reset`` gets an
    ``ObservationOnlyEnv``, and reading the simulator or the deployment raises ``KnowledgeError``.

    Returns:
        The SPEC 8 submission dict (with the v1.1 fields ``knowledge`` and, for a learned
        competitor, ``checkpoints``: the sha256 of each scenario's checkpoint file).
    """
    competitor = name if isinstance(name, Competitor) else get_competitor(name)
    name = competitor.name
    check_split(split)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ConfigError(f"seed ({seed!r}) must be an integer.")
    if budget is None and checkpoint is None and competitor.is_learned:
        budget = REFERENCE_BUDGET
    if budget is not None:
        get_budget(budget)
    scenarios = [check_scenario(s) for s in scenarios]
    if not scenarios:
        raise ConfigError("scenarios (empty) must name at least one scenario.")
    checkpoints = {s: competitor.resolve_checkpoint(s, checkpoint) for s in scenarios}
    problem = registered_config_problem(competitor, checkpoints, budget)
    if problem:
        raise ConfigError(problem)
    policies = {s: competitor.make_policy(s, checkpoints[s]) for s in scenarios}
    results = [
        {
            "scenario": scenario,
            "split": split,
            "checkpoint": checkpoints[scenario],
            "episodes": play_policy(policies[scenario], competitor, scenario, split, seed, progress),
        }
        for scenario in scenarios
    ]
    sub: dict[str, Any] = {
        "format": SUBMISSION_FORMAT,
        "spec": SPEC_VERSION,
        "competitor": competitor.name,
        "version": competitor.version,
        "kind": competitor.kind,
        "knowledge": competitor.knowledge,
        "budget": budget,
        "seed": seed,
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "results": results,
    }
    if competitor.is_learned:
        sub["checkpoints"] = checkpoint_digests(checkpoints)
        # SPEC v1.1 env / train_distribution: what each policy says it was trained with (protocol.py)
        sub.update(submission_fields(competitor, [training_record(policies[s]) for s in scenarios]))
    return sub


def registered_config_problem(
    competitor: Competitor, checkpoints: Mapping[str, str | None], budget: str | None
) -> str | None:
    """Why the ``checkpoints`` of a learned ``competitor`` are not its registered config at ``budget``
    (``Competitor.config_changes``: a ``--set`` of a learner setting, another budget's run), or None.
    Nothing is compared without a budget (the row's budget is then ``-``, never a named one's) or for
    a competitor that gives no ``config_changes``."""
    if not competitor.is_learned or budget is None or competitor.config_changes is None:
        return None
    for scenario, path in checkpoints.items():
        if path is None:
            continue
        changes = competitor.config_changes(path, budget)
        if changes:  # the step count first: a run of another budget says so at once
            ordered = sorted(changes.items(), key=lambda item: item[0] != "total_steps")
            listed = ", ".join(
                f"{k}={_safe_repr(got, 40)} (registered: {_safe_repr(want, 40)})"
                for k, (got, want) in ordered[:3]
            )
            more = f" and {len(changes) - 3} more" if len(changes) > 3 else ""
            return (
                f"the {scenario} checkpoint ({path}) was not trained with {competitor.name} "
                f"{competitor.version}'s config at budget {budget!r}: {listed}{more}; a registered name "
                "stands for its registered config (docs/protocol.md, 'Registered configs'): evaluate it "
                "at the budget it was trained at, or register the changed learner under its own name."
            )
    return None


def checkpoint_digests(checkpoints: Mapping[str, str | None]) -> dict[str, str]:
    """scenario -> sha256 of its checkpoint file (SPEC 8 amendment v1.1 ``checkpoints``): what
    ``dcmarl submit --checkpoints DIR`` finds the files by. A checkpoint that is not one regular
    file (a folder, a name) has no entry; a registered learned name is then refused at submit."""
    return {
        s: file_sha256(path)
        for s, path in checkpoints.items()
        if path is not None and pathlib.Path(path).is_file()
    }


def play_policy(
    policy: Any, competitor: Competitor, scenario: str, split: str, seed: int, progress: bool = False
) -> list[dict[str, Any]]:
    """``policy`` played on every deployment of (scenario, split), in the standard order."""
    deployments = load_deployments(scenario, split)
    return [
        run_episode(policy, d, seed=seed, observation_only=competitor.observation_only).to_dict()
        for d in tqdm(
            deployments, desc=f"{competitor.name} {scenario}/{split}", disable=not progress, leave=False
        )
    ]


def checkpoint_index(directory: str | pathlib.Path) -> dict[str, pathlib.Path]:
    """sha256 -> file for every regular file under ``directory`` (recursively; symlinked folders
    are not followed): how ``dcmarl submit --checkpoints DIR`` finds each scenario's checkpoint,
    whatever the files are called."""
    root = pathlib.Path(directory)
    if not root.is_dir():
        raise SubmissionError(f"checkpoints folder ({str(root)!r}) is not a directory.")
    index: dict[str, pathlib.Path] = {}
    for folder, _, names in os.walk(root):
        for name in sorted(names):
            path = pathlib.Path(folder) / name
            if not path.is_file():
                continue
            try:
                index.setdefault(file_sha256(path), path)
            except OSError as e:
                raise SubmissionError(
                    f"checkpoint file ({str(path)!r}) cannot be read: {e.strerror or e}."
                ) from None
    return index


def own_checkpoint_files(sub: Mapping[str, Any]) -> dict[str, pathlib.Path] | None:
    """sha256 -> file of the checkpoints an ``evaluate`` run on this machine named in ``sub``'s
    results (their ``checkpoint`` paths): what a sweep or ``benchmark``, which evaluated it
    themselves, re-run it from. None unless every sha256 of ``sub["checkpoints"]`` is among them
    (a file moved or rewritten since): a registered learned submission is then refused."""
    wanted = sub.get("checkpoints")
    if not isinstance(wanted, dict) or not wanted:
        return None
    files: dict[str, pathlib.Path] = {}
    for res in sub.get("results", ()):
        path = res.get("checkpoint") if isinstance(res, dict) else None
        if isinstance(path, str) and pathlib.Path(path).is_file():
            files.setdefault(file_sha256(path), pathlib.Path(path))
    return files if all(sha in files for sha in wanted.values()) else None


def verify_by_rerun(
    sub: Any,
    *,
    registered: Mapping[str, Competitor],
    checkpoint_files: Mapping[str, str | pathlib.Path] | None = None,
) -> VerifiedSubmission:
    """Replay ``sub`` (``verify_submission``), then, under a registered name, re-run it
    (``rerun_registered``). Refusals are one-line ``SubmissionError``s."""
    verified = verify_submission(sub, registered=registered)
    return rerun_registered(verified, registered=registered, checkpoint_files=checkpoint_files)


def rerun_registered(
    verified: VerifiedSubmission,
    *,
    registered: Mapping[str, Competitor],
    checkpoint_files: Mapping[str, str | pathlib.Path] | None = None,
) -> VerifiedSubmission:
    """Re-run the registered competitor a replayed submission names; the submission marked ``RERUN``.

    A heuristic or oracle is re-run on the submission's deployments with its seed (at its
    registered version); a learned competitor is re-run from the files of ``checkpoint_files``
    (sha256 -> path, e.g. ``checkpoint_index(DIR)``) whose sha256 the submission's ``checkpoints``
    gives per scenario, and is refused without ``checkpoint_files``.
    Every trace must equal the re-run's (``verify.check_rerun``). An unregistered name is returned
    unchanged: there is nothing to re-run.
    """
    competitor = registered.get(verified.competitor)
    if competitor is None:
        return verified
    if competitor.is_learned and checkpoint_files is None:
        raise SubmissionError(
            f"competitor {verified.competitor!r} is a registered learned competitor: its submissions are "
            "accepted only if re-running it from their checkpoints reproduces every trace (SPEC 8, "
            "amendment v1.1); pass the checkpoint files: `dcmarl submit FILE --checkpoints DIR`."
        )
    if verified.version != competitor.version:
        raise SubmissionError(
            f"submission field 'version' ({_safe_repr(verified.version)}) is not that of the registered "
            f"competitor {verified.competitor!r} ({competitor.version!r}); a registered name is verified by "
            "re-running it, so it is submitted at its registered version."
        )
    files = checkpoint_files or {}
    paths: dict[str, str | None] = {s: None for s in verified.scenarios}
    if competitor.is_learned:
        for scenario, sha in sorted(verified.checkpoints.items()):
            if sha not in files:
                raise SubmissionError(
                    f"no checkpoint file has the sha256 that 'checkpoints' gives for {scenario} ({sha}); "
                    "pass the files the submission was evaluated with (`dcmarl submit --checkpoints DIR`, "
                    "matched by the sha256 of their bytes)."
                )
            paths[scenario] = str(files[sha])
    who = f"{competitor.name} {competitor.version}"
    rerun: dict[tuple[str, str], list[dict[str, Any]]] = {}
    records: list[dict[str, Any]] = []
    for res in verified.document["results"]:
        scenario, split = res["scenario"], res["split"]
        ckpt = paths[scenario]
        try:
            problem = registered_config_problem(competitor, {scenario: ckpt}, verified.budget)
            if problem is None:
                policy = competitor.make_policy(scenario, ckpt)
                records.append(training_record(policy))
                rerun[(scenario, split)] = play_policy(policy, competitor, scenario, split, verified.seed)
        except Exception as e:  # a checkpoint of another competitor, a policy that crashes: one line
            detail = " ".join(str(e).split())[:300]
            source = f" from {ckpt}" if ckpt else ""
            raise SubmissionError(
                f"re-running {who}{source} on {scenario}/{split} failed: {type(e).__name__}: {detail}"
            ) from None
        if problem:
            raise SubmissionError(problem)
    check_rerun(verified, rerun, who + (" from the submitted checkpoints" if competitor.is_learned else ""))
    if competitor.is_learned:
        try:
            recorded = submission_fields(competitor, records)
        except ConfigError as e:  # checkpoints of one submission trained differently
            raise SubmissionError(str(e)) from None
        _check_training_fields(verified.document, recorded, who)
    return dataclasses.replace(verified, verification=RERUN)


def _check_training_fields(document: Mapping[str, Any], recorded: Mapping[str, Any], who: str) -> None:
    """Refuse a learned submission whose ``env`` / ``train_distribution`` are not what its checkpoints
    say they were trained with: the board keys its rows by them (``verify.training_label``), and the
    traces alone cannot tell (the re-run takes the env options from the checkpoint)."""
    for field in ("env", "train_distribution"):
        claimed = document.get(field, {} if field == "env" else "split")
        if claimed != recorded[field]:
            raise SubmissionError(
                f"submission field {field!r} ({_safe_repr(claimed)}) is not what the checkpoints of {who} "
                f"were trained with ({_safe_repr(recorded[field])}); the board shows how a submission "
                "was trained from these fields, so they must be the ones `dcmarl evaluate` wrote."
            )
