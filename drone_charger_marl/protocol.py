"""The competitor protocol (docs/protocol.md): what a competitor is, how it is trained, and the
named budgets that make two trainings comparable.

It lives in the env package, below every learner and the leaderboard, so that a learner
package (or a plugin) can describe its competitors with nothing but the env installed, and
the referee can check submissions without importing any learner.

Training record (SPEC v1.1 ``env`` and ``train_distribution``): a trained ``Policy`` may carry an
attribute ``training_record``, a dict ``{"env": {option: value}, "train_distribution": "split" |
"generator"}`` naming the env options (``options.ENV_OPTIONS``: ``reward``, ``observation``) it
was trained with and where its training deployments came from; ``training_record(policy)`` reads
it, ``{}`` and ``"split"`` when absent. The evaluation plays the policy on an env with its
``observation`` option, and ``submission_fields`` writes the record into the submission.
"""

from __future__ import annotations

import dataclasses
import inspect
import pathlib
import unicodedata
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from drone_charger_marl.constants import TRAIN_DISTRIBUTIONS as TRAIN_DISTRIBUTIONS
from drone_charger_marl.episodes import Policy
from drone_charger_marl.errors import CheckpointError, ConfigError, UnknownNameError
from drone_charger_marl.options import ENV_DEFAULTS as ENV_DEFAULTS
from drone_charger_marl.options import ENV_OPTIONS as ENV_OPTIONS
from drone_charger_marl.options import env_options as env_options
from drone_charger_marl.options import training_record as training_record

KINDS = ("oracle", "heuristic", "learned")
"""oracle: reads the whole deployment (e.g. OPT); heuristic: hand-written rules that may
read the env state; learned: acts from observations with a trained checkpoint."""

KNOWLEDGE = ("none", "features", "rules", "lookahead", "oracle")
"""The knowledge class a competitor declares (SPEC v1.1, docs/protocol.md), least to most:

- ``none``: acts and learns from the env's observations, its reward options and its action
  masks only (any architecture, normalisation or exploration is fine; an env option that
  exposes only the model's physical quantities is fine);
- ``features``: inputs hand-computed from the model's physics or from a heuristic's or the
  solver's decision or value, inside the learner;
- ``rules``: hand-made rules choose, forbid or correct actions (a shield counts);
- ``lookahead``: reads the simulator or the deployment beyond the observation;
- ``oracle``: solves the deployment exactly / reads everything.

``none`` is enforced: its policies are run with ``run_episode(..., observation_only=True)``.
"""


NAME_MAX_LENGTH = 64
"""Competitor names have at most this many characters."""
NAME_PUNCTUATION = "-_.+ ()"
"""Besides letters and digits, the only characters a competitor name may hold."""
NAME_RULE = (
    f"must be 1 to {NAME_MAX_LENGTH} characters, NFKC-normalised, of letters, digits and "
    f"{NAME_PUNCTUATION!r} only, with no leading or trailing space"
)


def name_problem(name: Any) -> str | None:
    """Why ``name`` is not a valid competitor name (``NAME_RULE``), or None.

    Names are data, never markup: the safe set holds no character that rich, markdown, HTML,
    CSV or matplotlib would interpret (``[``, ``|``, ``<``, ``$``, ``=``, a newline, ...)."""
    if not isinstance(name, str):
        return f"is a {type(name).__name__}, not a string"
    if not name or len(name) > NAME_MAX_LENGTH:
        return f"has {len(name)} characters"
    if not unicodedata.is_normalized("NFKC", name):
        return "is not NFKC-normalised"
    if name != name.strip():
        return "has a leading or trailing space"
    for ch in name:
        cat = unicodedata.category(ch)
        if not (cat.startswith("L") or cat == "Nd" or ch in NAME_PUNCTUATION):
            return f"holds the character {ch!r} (U+{ord(ch):04X})"
    return None


def name_key(name: str) -> str:
    """What two names must differ in to be told apart: NFKC, then casefold (``GRD`` ~ ``grd``)."""
    return unicodedata.normalize("NFKC", unicodedata.normalize("NFKC", name).casefold())


def lookalike_of(name: str, registered: Iterable[str]) -> str | None:
    """The registered name that ``name`` imitates (same ``name_key``, not the same string), or None."""
    key = name_key(name)
    return next((r for r in registered if r != name and name_key(r) == key), None)


def check_name(name: Any, what: str = "competitor name") -> str:
    """``name`` if it is a valid competitor name, else a one-line ``ConfigError`` naming ``what``."""
    problem = name_problem(name)
    if problem:
        raise ConfigError(f"{what} ({_safe_repr(name)}) {problem}; a name {NAME_RULE}.")
    return name


def _safe_repr(value: Any, limit: int = 80) -> str:
    """``repr`` cut to ``limit`` characters (a name may be huge or hostile; messages stay one line)."""
    try:
        text = repr(value)
    except (ValueError, RecursionError):  # e.g. an int of over 4,300 digits
        return f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


@dataclasses.dataclass(frozen=True)
class Budget:
    """A named training budget, so that learned competitors are compared at equal cost."""

    name: str
    env_steps: int
    """Environment steps (stages) of training, summed over every parallel env."""
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"budget name ({self.name!r}) must be a non-empty string.")
        if isinstance(self.env_steps, bool) or not isinstance(self.env_steps, int) or self.env_steps <= 0:
            raise ConfigError(f"budget env_steps ({self.env_steps!r}) must be a positive integer.")


BUDGETS: dict[str, Budget] = {
    "smoke": Budget("smoke", 2_000, "seconds on a laptop; checks that training runs end to end"),
    "cpu": Budget(
        "cpu",
        40_000,
        "40,000 env steps in all (pre-training collection included), 1/200 of the paper's; "
        "a HaDMC run takes minutes on one core (docs/hadmc.md, 'Budgets')",
    ),
    "1M": Budget(
        "1M",
        1_000_000,
        "1,000,000 env steps, 1/8 of the paper's; off-policy learners collect from 16 envs at 1/8 of "
        "the paper's update-to-data ratio, about an hour a HaDMC run on one core (docs/hadmc.md, 'Budgets')",
    ),
    "paper": Budget("paper", 8_000_000, "the paper's training length (8e6 env steps)"),
}

REFERENCE_BUDGET = "cpu"
"""The budget every shipped reference checkpoint of a learned competitor is trained at."""


def get_budget(name: str) -> Budget:
    """The named budget; an unknown name lists the known ones."""
    try:
        return BUDGETS[name]
    except KeyError:
        raise UnknownNameError(f"budget ({name!r}) is not one of {list(BUDGETS)}.") from None


@dataclasses.dataclass(frozen=True)
class TrainOptions:
    """How to run a training, beside what to train: one typed argument for every learner, so a
    caller never inspects a ``train``'s signature to know what it may pass. A learner reads the
    options it supports and refuses a value it cannot honour (e.g. ``device="cuda"`` on a CPU-only
    learner, an unknown override) with a ``ConfigError``."""

    device: str = "auto"
    """torch device: ``auto``, ``cpu``, ``cuda``, ...; what ``auto`` picks is the learner's choice."""
    threads: int | None = 1
    """torch CPU threads; None: the learner's own choice (HaDMC: every core, the baselines: 1)."""
    resume: bool = False
    """Continue from the checkpoint in ``out_dir`` (a finished run returns at once)."""
    progress: bool = True
    """Show a progress bar."""
    overrides: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    """Config fields to override (``dcmarl train --set FIELD=VALUE``); unknown ones are refused."""

    def __post_init__(self) -> None:
        if not isinstance(self.device, str) or not self.device:
            raise ConfigError(
                f"device ({self.device!r}) must be a non-empty string, e.g. 'auto', 'cpu', 'cuda'."
            )
        if self.threads is not None and (
            isinstance(self.threads, bool) or not isinstance(self.threads, int) or self.threads < 1
        ):
            raise ConfigError(f"threads ({self.threads!r}) must be None or a positive integer.")
        for name in ("resume", "progress"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} ({getattr(self, name)!r}) must be True or False.")
        if not isinstance(self.overrides, Mapping) or not all(isinstance(k, str) for k in self.overrides):
            raise ConfigError(f"overrides ({self.overrides!r}) must map config field names to values.")
        object.__setattr__(self, "overrides", dict(self.overrides))  # a caller's later edit cannot leak in


TrainFn = Callable[[str, Budget, int, pathlib.Path, TrainOptions], "str | pathlib.Path"]
"""``train(scenario, budget, seed, out_dir, options) -> checkpoint path`` (train split only)."""

TRAIN_SIGNATURE = "train(scenario, budget, seed, out_dir, options)"


def _train_signature_error(train: Callable[..., Any]) -> str | None:
    """Why ``train`` cannot be called as ``TrainFn``, or None (also when it has no signature to read):
    a four-argument ``train`` of the older protocol is refused at registration, not mid-sweep."""
    try:
        signature = inspect.signature(train)
    except (TypeError, ValueError):
        return None
    try:
        signature.bind("SA1", BUDGETS["smoke"], 0, pathlib.Path("."), TrainOptions())
    except TypeError:
        return f"takes {signature}; it must take {TRAIN_SIGNATURE}"
    return None


@dataclasses.dataclass(frozen=True)
class Competitor:
    """A named way to act on the two-agent env.

    ``make_policy(scenario, checkpoint)`` returns a fresh ``Policy``. Learned competitors
    also give ``train`` (``TrainFn``) and, for the scenarios where a reference checkpoint ships
    with their package, ``reference_checkpoint(scenario) -> path or None``. ``knowledge`` (one of
    ``KNOWLEDGE``) must be declared: a keyword field whose default ``None`` is refused.
    """

    name: str
    kind: str
    version: str
    make_policy: Callable[[str, str | None], Policy]
    description: str = ""
    train: TrainFn | None = None
    reference_checkpoint: Callable[[str], str | None] | None = None
    knowledge: str | None = None
    """What it uses beyond the observations: one of ``KNOWLEDGE``; required."""
    config_changes: Callable[[str, str], Mapping[str, tuple[Any, Any]]] | None = None
    """Learned, optional: ``config_changes(checkpoint, budget)`` -> field -> (trained, registered)
    for each config field where the checkpoint's run is not this competitor's registered config at
    ``budget`` (what ``dcmarl train --set`` changed, another budget's lengths), run settings and the
    env options a submission records apart excepted. ``evaluate`` and the re-run of a submission
    refuse a checkpoint with any: a registered name is its registered config."""

    def __post_init__(self) -> None:
        check_name(self.name)
        if self.kind not in KINDS:
            raise ConfigError(f"kind ({self.kind!r}) of competitor {self.name!r} must be one of {KINDS}.")
        if not isinstance(self.version, str) or not self.version:
            raise ConfigError(
                f"version ({self.version!r}) of competitor {self.name!r} must be a non-empty string."
            )
        if self.knowledge is None:
            raise ConfigError(
                f"competitor {self.name!r} declares no knowledge; set knowledge= to one of {list(KNOWLEDGE)} "
                "(docs/protocol.md, 'Knowledge classes')."
            )
        if self.knowledge not in KNOWLEDGE:
            raise ConfigError(
                f"knowledge ({self.knowledge!r}) of competitor {self.name!r} must be one of {list(KNOWLEDGE)}."
            )
        for field in ("make_policy", "train", "reference_checkpoint", "config_changes"):
            value = getattr(self, field)
            if value is not None and not callable(value):
                raise ConfigError(f"{field} ({value!r}) of competitor {self.name!r} must be callable.")
        problem = _train_signature_error(self.train) if self.train is not None else None
        if problem:
            raise ConfigError(
                f"train of competitor {self.name!r} {problem} (docs/protocol.md, 'Competitors')."
            )

    @property
    def is_oracle(self) -> bool:
        """Reads the whole deployment: its scores bound the others, they are not comparable."""
        return self.kind == "oracle"

    @property
    def is_learned(self) -> bool:
        return self.kind == "learned"

    @property
    def observation_only(self) -> bool:
        """Knowledge ``"none"``: its policy is run on observations, infos and masks only."""
        return self.knowledge == "none"

    def resolve_checkpoint(self, scenario: str, checkpoint: str | None = None) -> str | None:
        """The checkpoint to act from: ``checkpoint`` (``{scenario}`` is filled in), else the
        shipped reference one; ``None`` for competitors that need none."""
        if checkpoint is not None:
            return checkpoint.replace("{scenario}", scenario)
        if not self.is_learned:
            return None
        ref = self.reference_checkpoint(scenario) if self.reference_checkpoint is not None else None
        if ref is None:
            raise CheckpointError(
                f"competitor {self.name!r} has no reference checkpoint shipped for scenario {scenario!r}; "
                "pass --checkpoint PATH (or train one with `dcmarl sweep`)."
            )
        return str(ref)

    def policy(self, scenario: str, checkpoint: str | None = None) -> Policy:
        """A fresh policy for ``scenario`` from ``checkpoint`` or the reference checkpoint."""
        return self.make_policy(scenario, self.resolve_checkpoint(scenario, checkpoint))


def submission_fields(competitor: Competitor, records: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """The submission's top-level ``env`` and ``train_distribution`` (SPEC v1.1) from the
    ``training_record`` of each scenario's policy.

    A learned competitor always gets both (``{}`` and ``"split"`` for the defaults, so a declared
    default differs from an old submission that says nothing); a heuristic or an oracle is not
    trained: neither, unless a policy declares env options (then ``env`` alone). The records of
    one submission must agree (it has one ``env``): different ones are a ``ConfigError``."""
    distinct: list[dict[str, Any]] = []
    for record in records:
        if record not in distinct:
            distinct.append(record)
    if len(distinct) > 1:
        raise ConfigError(
            f"the policies of competitor {competitor.name!r} were trained differently ({distinct}); a "
            "submission has one env and one train_distribution: evaluate them in separate submissions."
        )
    record = distinct[0] if distinct else {"env": {}, "train_distribution": "split"}
    if competitor.is_learned:
        return {"env": dict(record["env"]), "train_distribution": record["train_distribution"]}
    return {"env": dict(record["env"])} if record["env"] else {}
