"""The benchmark's exceptions: one place, each a ValueError/TypeError/AttributeError subclass.

Messages name the argument, the value and what is allowed.
"""

from __future__ import annotations


class DroneChargerError(Exception):
    """Base class of every error this package raises on purpose."""


class ConfigError(DroneChargerError, ValueError):
    """A configuration value is outside what is allowed."""


class DeploymentError(DroneChargerError, ValueError):
    """A deployment (or a deployment file) breaks the format or a rule of SPEC 2."""


class InvalidActionError(DroneChargerError, ValueError):
    """An action is malformed: NaN/inf, out of the discrete range, wrong shape."""


class InvalidActionTypeError(DroneChargerError, TypeError):
    """An action has the wrong Python type."""


class UnknownNameError(DroneChargerError, KeyError, ValueError):
    """A name (scenario, split, competitor, ...) is not one of the known ones."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class SubmissionError(DroneChargerError, ValueError):
    """A submission is refused: malformed, not reproduced by the replay, or a duplicate."""


class CheckpointError(DroneChargerError, ValueError):
    """A learned competitor has no checkpoint to act from (none given, none shipped)."""


class CompetitorPluginError(DroneChargerError, TypeError):
    """An entry point of the ``drone_charger_marl.competitors`` group does not give a Competitor."""


class KnowledgeError(DroneChargerError, AttributeError):
    """A policy read what its competitor's declared knowledge class does not allow (e.g. the
    simulator under knowledge ``"none"``). An ``AttributeError``, so that ``hasattr`` and
    ``getattr(obj, name, default)`` treat the withheld attribute as absent."""
