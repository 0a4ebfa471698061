"""The dcmarl command line (``leaderboard.cli``): scenarios, evaluate (GRD), render, and a
``--help`` that imports no learner."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest

from drone_charger_marl.episodes import replay_stages
from drone_charger_marl.standard_set import get_deployment
from leaderboard.cli import main


def test_scenarios_table(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for s in ("SA1", "SR4"):
        assert s in out
    assert "GRD mean" in out


def test_evaluate_grd_writes_a_submission_that_replays(tmp_path):
    out = tmp_path / "grd.json"
    assert main(["evaluate", "GRD", "--scenario", "SA1,SR1", "--split", "test", "--out", str(out)]) == 0
    sub = json.loads(out.read_text())
    assert sub["format"] == "drone-charger-marl/submission" and sub["spec"] == "v1"
    assert sub["competitor"] == "GRD" and [r["scenario"] for r in sub["results"]] == ["SA1", "SR1"]
    for res in sub["results"]:
        assert len(res["episodes"]) == 50
        for ep in res["episodes"][:10]:
            assert replay_stages(get_deployment(ep["deployment_id"]), ep["stages"]) == ep["metrics"]


def test_unknown_competitor_is_a_clean_error(tmp_path, capsys):
    assert main(["evaluate", "NOPE", "--scenario", "SA1", "--out", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err
    assert "NOPE" in err and "GRD" in err and "Traceback" not in err


def test_bad_scenario_is_an_argparse_error(tmp_path):
    with pytest.raises(SystemExit):
        main(["evaluate", "GRD", "--scenario", "SA9", "--out", str(tmp_path / "x.json")])


def test_render_png(tmp_path):
    out = tmp_path / "map.png"
    assert main(["render", "--deployment", "SA1/test/000", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.skipif(shutil.which("dcmarl") is None, reason="console script not installed")
def test_console_script_runs():
    res = subprocess.run(["dcmarl", "--help"], capture_output=True, text=True, check=False)
    assert res.returncode == 0 and "evaluate" in res.stdout
    res = subprocess.run([sys.executable, "-m", "leaderboard.cli", "--help"], capture_output=True, text=True)
    assert res.returncode == 0 and "evaluate" in res.stdout


HELP_PROBE = """
import contextlib, io, json, sys
from leaderboard.cli import COMMANDS, main
HEAVY = ("torch", "scipy.stats", "matplotlib", "baselines", "hadmc", "stable_baselines3", "leaderboard.competitors")
leaks = {}
for argv in [["--help"]] + [[name, "--help"] for name in COMMANDS]:
    with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):
        main(argv)
    leaks[" ".join(argv)] = [m for m in HEAVY if m in sys.modules]
print(json.dumps(leaks))
"""


def test_help_of_dcmarl_and_of_every_subcommand_imports_no_learner_torch_scipy_or_matplotlib():
    """``--help`` is argparse alone: each command imports what it needs when it runs."""
    res = subprocess.run([sys.executable, "-c", HELP_PROBE], capture_output=True, text=True, check=True)
    leaks = json.loads(res.stdout)
    assert len(leaks) == 13 and "train --help" in leaks
    assert all(not loaded for loaded in leaks.values()), {k: v for k, v in leaks.items() if v}
    res = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "leaderboard.cli", "sweep", "--help"],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0 and "--backend" in res.stdout
    imported = {line.rsplit("|", 1)[-1].strip() for line in res.stderr.splitlines()}
    assert not imported & {"torch", "scipy.stats", "matplotlib", "hadmc", "baselines"}
