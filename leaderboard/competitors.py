"""The competitor registry: a dict from name to ``Competitor``, built on first use, plus plugins.

Importing this module registers nothing and imports no learner: the first lookup builds the
dict from each package's own list (``baselines.heuristics.competitors()``,
``hadmc.competitor.competitors()``, ``baselines.registry.competitors()``), then adds the
entry-point plugins. Only the commands, the sweep and evaluation import it; the referee
(submission, verify, store, scores, table) does not, so checking a submission needs no learner.

Another package adds a competitor without forking by declaring an entry point in the group
``drone_charger_marl.competitors`` whose object is a ``Competitor`` (or a zero-argument callable
returning one); see docs/protocol.md. The protocol's types (``Competitor``, ``TrainOptions``,
``Budget``, ``KNOWLEDGE``, ...) live in ``drone_charger_marl.protocol`` and are re-exported here.
"""

from __future__ import annotations

import importlib.metadata
import warnings
from typing import Any

from drone_charger_marl.errors import CompetitorPluginError, ConfigError, UnknownNameError
from drone_charger_marl.protocol import (
    BUDGETS,
    KINDS,
    KNOWLEDGE,
    REFERENCE_BUDGET,
    Budget,
    Competitor,
    TrainFn,
    TrainOptions,
    get_budget,
)

__all__ = [
    "BUDGETS",
    "ENTRY_POINT_GROUP",
    "KINDS",
    "KNOWLEDGE",
    "REFERENCE_BUDGET",
    "Budget",
    "Competitor",
    "TrainFn",
    "TrainOptions",
    "competitor_names",
    "get_budget",
    "get_competitor",
    "load_plugins",
    "registry",
]

ENTRY_POINT_GROUP = "drone_charger_marl.competitors"


def _built_ins() -> dict[str, Competitor]:
    """Every package's own competitors, in the leaderboard's order: heuristics and the oracle,
    HaDMC and its ablations, the baselines."""
    from baselines.heuristics import competitors as heuristics
    from baselines.registry import competitors as baselines
    from hadmc.competitor import competitors as hadmc

    table: dict[str, Competitor] = {}
    for comp in (*heuristics(), *hadmc(), *baselines()):
        if comp.name in table:
            raise ConfigError(f"competitor name {comp.name!r} is listed twice by the built-in packages.")
        table[comp.name] = comp
    return table


def _table() -> dict[str, Competitor]:
    """The dict of registered competitors, built-ins made on the first call (no plugins).

    It is the module attribute ``COMPETITORS`` once built, so a test may replace or patch it
    (``monkeypatch.setattr(competitors, "COMPETITORS", ...)``) and every lookup sees the patch.
    """
    table = globals().get("COMPETITORS")
    if table is None:
        table = globals()["COMPETITORS"] = _built_ins()
    return table


def __getattr__(name: str) -> Any:
    """``COMPETITORS``, built on first access (PEP 562), so importing the module stays cheap."""
    if name == "COMPETITORS":
        return _table()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
            f"{where} gives {type(obj).__name__}; it must give a drone_charger_marl.protocol.Competitor "
            "(also leaderboard.competitors.Competitor) or a callable returning one."
        )
    if obj.knowledge not in KNOWLEDGE:  # built around __post_init__ (e.g. object.__setattr__)
        raise CompetitorPluginError(
            f"{where} is refused: competitor {obj.name!r} declares knowledge {obj.knowledge!r}; "
            f"knowledge must be one of {list(KNOWLEDGE)}."
        )
    return obj


_plugins_loaded = False


def load_plugins(force: bool = False) -> list[str]:
    """Add the competitors of installed entry points to the registry; the names added.

    Built-in and already registered names win: a plugin that reuses one is skipped with a
    warning, so no package can silently replace a competitor.
    """
    global _plugins_loaded
    if _plugins_loaded and not force:
        return []
    _plugins_loaded = True
    table = _table()
    added = []
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        comp = _plugin_competitor(ep)
        if comp.name in table:
            if table[comp.name] is not comp:
                warnings.warn(
                    f"entry point {ep.value!r} registers competitor {comp.name!r}, which exists; skipped.",
                    stacklevel=2,
                )
            continue
        table[comp.name] = comp
        added.append(comp.name)
    return added


def registry() -> dict[str, Competitor]:
    """Every registered competitor by name, plugins included; what ``verify_submission`` checks
    a registered name's kind and knowledge against."""
    load_plugins()
    return _table()


def competitor_names() -> list[str]:
    """Every registered competitor name, plugins included, in registration order."""
    return list(registry())


def get_competitor(name: str) -> Competitor:
    """The registered competitor ``name``; an unknown name lists the known ones."""
    table = registry()
    try:
        return table[name]
    except KeyError:
        raise UnknownNameError(f"competitor ({name!r}) is not registered; known: {sorted(table)}.") from None
