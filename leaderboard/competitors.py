"""The competitor registry: a plain dict from name to a ``Competitor``, plus plugins.

Every competitor shares one small interface (``Competitor``); the leaderboard depends on
nothing else. Another package adds a competitor without forking by declaring an entry point
in the group ``drone_charger_marl.competitors`` whose object is a ``Competitor`` (or a
zero-argument callable returning one); see docs/protocol.md.

Every competitor declares the knowledge it uses (``KNOWLEDGE``); the submission carries it,
every board shows it, and the harness enforces ``"none"`` (its policy never sees the env's
simulator or deployment: ``drone_charger_marl.episodes.ObservationOnlyEnv``).
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import inspect
import pathlib
import warnings
from collections.abc import Callable
from typing import Any

from drone_charger_marl.episodes import Policy
from drone_charger_marl.errors import CheckpointError, CompetitorPluginError, ConfigError, UnknownNameError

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

ENTRY_POINT_GROUP = "drone_charger_marl.competitors"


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


TrainFn = Callable[[str, Budget, int, pathlib.Path], "str | pathlib.Path"]
"""``train(scenario, budget, seed, out_dir) -> checkpoint path`` (train split only)."""


def train_accepts(train: Callable[..., Any], name: str) -> bool:
    """Whether ``train`` takes the keyword ``name``: the built-in learners take ``device``,
    ``resume``, ``progress`` and ``threads`` beside ``TrainFn``'s four, a plugin may take none."""
    try:
        params = inspect.signature(train).parameters.values()
    except (TypeError, ValueError):
        return False
    return any(p.name == name or p.kind is inspect.Parameter.VAR_KEYWORD for p in params)


@dataclasses.dataclass(frozen=True)
class Competitor:
    """A named way to act on the two-agent env.

    ``make_policy(scenario, checkpoint)`` returns a fresh ``Policy``. Learned competitors
    also give ``train`` and, for the scenarios where a reference checkpoint ships with
    their package, ``reference_checkpoint(scenario) -> path or None``. ``knowledge`` (one of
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

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ConfigError(f"competitor name ({self.name!r}) must be a non-empty string.")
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
        for field in ("make_policy", "train", "reference_checkpoint"):
            value = getattr(self, field)
            if value is not None and not callable(value):
                raise ConfigError(f"{field} ({value!r}) of competitor {self.name!r} must be callable.")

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


def _grd(scenario: str, checkpoint: str | None) -> Policy:
    from baselines.grd import GRDPolicy

    return GRDPolicy()


def _opt(scenario: str, checkpoint: str | None) -> Policy:
    from baselines.optimal import OPTPolicy

    return OPTPolicy()


def _grd_ed(scenario: str, checkpoint: str | None) -> Policy:
    from baselines.grd_ed import GRDEDPolicy

    return GRDEDPolicy()


COMPETITORS: dict[str, Competitor] = {
    "GRD": Competitor(
        "GRD", "heuristic", "1.0", _grd, "Greedy scheduler of the paper (SPEC 6).", knowledge="rules"
    ),
    "OPT": Competitor(
        "OPT",
        "oracle",
        "1.0",
        _opt,
        "Certified optimum: Dinkelbach on an exact leg DP (docs/optimal.md).",
        knowledge="oracle",
    ),
    "GRD-ED": Competitor(
        "GRD-ED",
        "heuristic",
        "1.0",
        _grd_ed,
        "GRD's route, charger dispatched right after each charge.",
        knowledge="rules",
    ),
}


def _register_hadmc() -> None:
    """HaDMC and its two ablations (docs/hadmc.md); one entry per variant."""
    from hadmc.competitor import policy_factory, reference_factory, train_factory
    from hadmc.config import VARIANT_NAMES, VERSION

    descriptions = {
        "full": "HaDMC: TD3 latent policy + embedding table + AAE decoder with mutual learning (paper).",
        "no_aae": "HaDMC-AAE ablation: no AAE, the latent x is the time itself.",
        "no_ml": "HaDMC-ML ablation: table and AAE trained apart, unconditioned discriminator.",
    }
    for variant, name in VARIANT_NAMES.items():
        COMPETITORS[name] = Competitor(
            name,
            "learned",
            VERSION,
            policy_factory(variant),
            descriptions[variant],
            train=train_factory(variant),
            reference_checkpoint=reference_factory(variant),
            knowledge="none",
        )


_register_hadmc()


def _register_baselines() -> None:
    """The hybrid-action baselines DQN, TD3, PPO-Mask, HPPO and HyAR (docs/baselines.md)."""
    from baselines.registry import (
        COMPETITOR_NAMES,
        DESCRIPTIONS,
        policy_factory,
        reference_factory,
        train_factory,
    )

    for name in COMPETITOR_NAMES:
        COMPETITORS[name] = Competitor(
            name,
            "learned",
            "1.0",
            policy_factory(name),
            DESCRIPTIONS[name],
            train=train_factory(name),
            reference_checkpoint=reference_factory(name),
            knowledge="none",
        )


_register_baselines()


def _plugin_competitor(ep: importlib.metadata.EntryPoint) -> Competitor:
    where = f"entry point {ep.name!r} = {ep.value!r} of group {ENTRY_POINT_GROUP!r}"
    try:
        obj: Any = ep.load()
    except ConfigError as e:  # the plugin's module builds a refused Competitor, e.g. without knowledge
        raise CompetitorPluginError(f"{where} is refused: {e}") from e
    except Exception as e:  # a broken plugin must be named, not crash with its own traceback
        raise CompetitorPluginError(f"{where} failed to load: {e}") from e
    try:
        if not isinstance(obj, Competitor) and callable(obj):
            obj = obj()
    except ConfigError as e:  # e.g. a Competitor built without knowledge: name the plugin
        raise CompetitorPluginError(f"{where} is refused: {e}") from e
    if not isinstance(obj, Competitor):
        raise CompetitorPluginError(
            f"{where} gives {type(obj).__name__}; it must give a leaderboard.competitors.Competitor or a "
            "callable returning one."
        )
    if obj.knowledge not in KNOWLEDGE:  # built around __post_init__ (e.g. object.__setattr__)
        raise CompetitorPluginError(
            f"{where} is refused: competitor {obj.name!r} declares knowledge {obj.knowledge!r}; "
            f"knowledge must be one of {list(KNOWLEDGE)}."
        )
    return obj


_plugins_loaded = False


def load_plugins(force: bool = False) -> list[str]:
    """Add the competitors of installed entry points to ``COMPETITORS``; the names added.

    Built-in and already registered names win: a plugin that reuses one is skipped with a
    warning, so no package can silently replace a competitor.
    """
    global _plugins_loaded
    if _plugins_loaded and not force:
        return []
    _plugins_loaded = True
    added = []
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        comp = _plugin_competitor(ep)
        if comp.name in COMPETITORS:
            if COMPETITORS[comp.name] is not comp:
                warnings.warn(
                    f"entry point {ep.value!r} registers competitor {comp.name!r}, which exists; skipped.",
                    stacklevel=2,
                )
            continue
        COMPETITORS[comp.name] = comp
        added.append(comp.name)
    return added


def competitor_names() -> list[str]:
    """Every registered competitor name, plugins included, in registration order."""
    load_plugins()
    return list(COMPETITORS)


def get_competitor(name: str) -> Competitor:
    """The registered competitor ``name``; an unknown name lists the known ones."""
    load_plugins()
    try:
        return COMPETITORS[name]
    except KeyError:
        raise UnknownNameError(
            f"competitor ({name!r}) is not registered; known: {sorted(COMPETITORS)}."
        ) from None
