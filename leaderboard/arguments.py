"""The value types of ``dcmarl``'s arguments (``type=`` of ``add_argument``), shared by the
subcommands of ``leaderboard.cli`` and ``leaderboard.commands``. A bad value is an argparse
error naming the value and what is allowed."""

from __future__ import annotations

import argparse

from drone_charger_marl import constants as C


def scenario_list(value: str) -> list[str]:
    """``all`` or a comma-separated list of scenario names."""
    if value == "all":
        return list(C.SCENARIOS)
    names = [v.strip() for v in value.split(",") if v.strip()]
    bad = [v for v in names if v not in C.SCENARIO_SIZES]
    if bad or not names:
        raise argparse.ArgumentTypeError(
            f"scenario ({value!r}) must be 'all' or names from {list(C.SCENARIOS)}."
        )
    return names


def int_range_list(value: str) -> list[int]:
    """``1-19``, ``2,6,14`` or a mix (``1-4,8``) -> sorted distinct positive integers."""
    out: set[int] = set()
    try:
        for part in (v.strip() for v in value.split(",") if v.strip()):
            lo, _, hi = part.partition("-")
            a, b = int(lo), int(hi) if hi else int(lo)
            out.update(range(a, b + 1))
    except ValueError:
        out = set()
    if not out or min(out) < 1:
        raise argparse.ArgumentTypeError(
            f"value ({value!r}) must list positive integers, e.g. '1-19' or '2,6,14'."
        )
    return sorted(out)


def seed_list(value: str) -> list[int]:
    """Comma-separated integers, e.g. ``0,1,2``."""
    try:
        seeds = [int(v) for v in value.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"seeds ({value!r}) must be comma-separated integers, e.g. 0,1,2."
        ) from None
    if not seeds:
        raise argparse.ArgumentTypeError(f"seeds ({value!r}) must name at least one integer.")
    return seeds


def name_list(value: str) -> list[str]:
    """``all`` or comma-separated competitor names."""
    from leaderboard.competitors import competitor_names

    return competitor_names() if value == "all" else [v.strip() for v in value.split(",") if v.strip()]


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """``--help`` shows every option's default: ``(default: X)`` is appended unless the option is
    required or its help already says what the default is (the word ``default``)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if action.required or "default" in text.lower() or action.default is argparse.SUPPRESS:
            return text
        if not action.option_strings and action.nargs not in (argparse.OPTIONAL, argparse.ZERO_OR_MORE):
            return text  # a positional argument has no default
        return f"{text} (default: %(default)s)"


class DeprecatedAlias(argparse.Action):
    """An old option name kept working: stores into the new option's ``dest`` and says, once on
    stderr, which name to use instead (it is hidden from ``--help``)."""

    def __init__(self, option_strings: list[str], dest: str, new: str = "", **kwargs: object) -> None:
        self.new = new
        super().__init__(option_strings, dest, **kwargs)  # type: ignore[arg-type]

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: object,
        option_string: str | None = None,
    ) -> None:
        import sys

        print(
            f"{parser.prog}: warning: {option_string} is deprecated; use {self.new} (same values).",
            file=sys.stderr,
        )
        setattr(namespace, self.dest, values)


def add_scenario_option(p: argparse.ArgumentParser, dest: str = "scenarios") -> None:
    """``--scenario all|S1,S2`` (default ``all``), with ``--scenarios`` as a deprecated alias: the
    one name of the option on every command that takes scenarios."""
    p.add_argument(
        "--scenario",
        dest=dest,
        type=scenario_list,
        default="all",
        metavar="all|S1,S2,...",
        help=f"'all' or comma-separated scenario names from {', '.join(C.SCENARIOS)}",
    )
    p.add_argument(
        "--scenarios",
        dest=dest,
        type=scenario_list,
        action=DeprecatedAlias,
        new="--scenario",
        help=argparse.SUPPRESS,
    )
