"""``dcmarl``'s options: help text and a shown default for every option of every subcommand, one
name per option across commands (old names kept as deprecated aliases), ``benchmark``'s paths and
progress bar, and ``python -m drone_charger_marl.standard_set`` without runpy's RuntimeWarning."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import pytest

from leaderboard.cli import COMMANDS, build_parser, main


def subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


@pytest.mark.parametrize("command", list(COMMANDS))
def test_every_option_has_help_and_a_shown_default(command: str) -> None:
    p = subparsers()[command]
    text = p.format_help()
    for action in p._actions:
        if isinstance(action, argparse._HelpAction) or action.help == argparse.SUPPRESS:
            continue
        name = action.option_strings[0] if action.option_strings else action.dest
        assert action.help, f"dcmarl {command} {name} has no help text"
        shown = p._get_formatter()._get_help_string(action) or ""
        if action.option_strings and not action.required:
            assert "default" in shown.lower(), f"dcmarl {command} {name} shows no default"
    assert "--scenarios" not in text  # the deprecated alias is hidden


def test_one_name_per_option_across_commands(capsys) -> None:
    parsers = subparsers()
    takes_scenarios = [
        c for c, p in parsers.items() if any("--scenario" in a.option_strings for a in p._actions)
    ]
    assert {"evaluate", "benchmark", "sweep", "reproduce", "train", "latent-study"} <= set(takes_scenarios)
    for command, p in parsers.items():
        visible = {o for a in p._actions if a.help != argparse.SUPPRESS for o in a.option_strings}
        assert "--scenarios" not in visible, command
    train_budget = next(a for a in parsers["train"]._actions if "--budget" in a.option_strings)
    sweep_budget = next(a for a in parsers["sweep"]._actions if "--budget" in a.option_strings)
    assert list(train_budget.choices) == list(sweep_budget.choices)
    args = parsers["sweep"].parse_args(["--competitors", "GRD", "--scenarios", "SA1,SR2"])
    assert args.scenarios == ["SA1", "SR2"]
    assert "--scenarios is deprecated; use --scenario" in capsys.readouterr().err
    assert parsers["sweep"].parse_args(["--competitors", "GRD"]).scenarios[0] == "SA1"  # 'all'
    assert parsers["sweep"].parse_args(["--competitors", "GRD"]).seeds == [0, 1, 2]
    with pytest.raises(SystemExit):
        parsers["train"].parse_args(["DQN", "--scenario", "SA1", "--out", "x", "--budget", "forever"])


def test_benchmark_prints_its_paths_and_writes_beside_the_store(tmp_path, monkeypatch, capsys) -> None:
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    db = tmp_path / "store" / "lb.sqlite"
    argv = ["benchmark", "--competitors", "GRD", "--scenario", "SA1", "--db", str(db), "--format", "json"]
    assert main([*argv, "--bootstrap", "50"]) == 0
    captured = capsys.readouterr()
    assert f"store: {db}" in captured.out
    results = db.parent / "results"
    assert f"submission files: {results}" in captured.out and f"wrote {results / 'GRD.json'}" in captured.out
    assert json.loads((results / "GRD.json").read_text())["competitor"] == "GRD"
    assert list(cwd.iterdir()) == []  # nothing in the current directory
    assert "benchmark" in captured.err and "1/1" in captured.err  # one bar over the cells
    assert "GRD SA1/test" not in captured.err  # the per-scenario bars are off


def test_standard_set_module_runs_without_runpy_warning() -> None:
    res = subprocess.run(
        [sys.executable, "-W", "error::RuntimeWarning", "-m", "drone_charger_marl.standard_set", "--help"],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0 and "--check" in res.stdout, res.stderr
    assert "RuntimeWarning" not in res.stderr
    probe = "import sys, drone_charger_marl as d; d.get_deployment; print('drone_charger_marl.standard_set' in sys.modules)"
    lazy = "import sys, drone_charger_marl; print('drone_charger_marl.standard_set' in sys.modules)"
    assert (
        subprocess.run([sys.executable, "-c", lazy], capture_output=True, text=True).stdout.strip() == "False"
    )
    assert (
        subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True).stdout.strip() == "True"
    )
