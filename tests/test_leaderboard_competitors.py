"""The competitor interface and registry (every entry is tested for free), entry-point
plugins, and the CLI path: evaluate -> submit -> leaderboard / plot, and benchmark."""

from __future__ import annotations

import json
import pathlib
import re
import textwrap

import pytest
from test_leaderboard_sweep import TOY, toy_policy, toy_train

from drone_charger_marl import constants as C
from drone_charger_marl.episodes import replay_stages, run_episode
from drone_charger_marl.errors import CheckpointError, CompetitorPluginError, ConfigError, UnknownNameError
from drone_charger_marl.standard_set import get_deployment
from leaderboard import competitors as reg
from leaderboard.cli import main
from leaderboard.competitors import (
    BUDGETS,
    COMPETITORS,
    Budget,
    Competitor,
    TrainOptions,
    get_budget,
    get_competitor,
)
from leaderboard.store import Store


@pytest.mark.parametrize("name", list(COMPETITORS))
def test_every_registered_competitor_plays_a_verifiable_episode(name):
    comp = get_competitor(name)
    assert comp.name == name and comp.kind in reg.KINDS
    d = get_deployment("SA1/test/000")
    try:
        policy = comp.policy("SA1")
    except CheckpointError as e:
        assert comp.is_learned and "no reference checkpoint" in str(e) and "--checkpoint" in str(e)
        pytest.skip(f"{name}: no reference checkpoint shipped yet")
    rec = run_episode(policy, d, seed=0)
    assert replay_stages(d, rec.stages) == rec.metrics
    if comp.is_learned:
        assert comp.train is not None


SHIPPED = [
    (name, s)
    for name in COMPETITORS
    if get_competitor(name).reference_checkpoint is not None
    for s in C.SCENARIOS
    if get_competitor(name).reference_checkpoint(s) is not None
]


@pytest.mark.parametrize(("name", "scenario"), SHIPPED)
def test_every_shipped_reference_checkpoint_plays_verifiable_episodes(name, scenario):
    """Each shipped checkpoint loads for its scenario and its episodes replay to the same metrics."""
    policy = get_competitor(name).policy(scenario)
    d = get_deployment(f"{scenario}/test/000")
    rec = run_episode(policy, d, seed=0)
    assert replay_stages(d, rec.stages) == rec.metrics


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(UnknownNameError, match=r"\('NoSuch'\) is not registered; known: \[.*'GRD'"):
        get_competitor("NoSuch")
    with pytest.raises(UnknownNameError, match="budget"):
        get_budget("forever")


def test_budgets():
    assert BUDGETS["paper"].env_steps == 8_000_000
    assert BUDGETS["smoke"].env_steps < BUDGETS["cpu"].env_steps < BUDGETS["paper"].env_steps
    with pytest.raises(ConfigError, match="env_steps"):
        Budget("x", 0)


def test_competitor_validation():
    with pytest.raises(ConfigError, match="kind"):
        Competitor("A", "genius", "1", toy_policy, knowledge="none")
    with pytest.raises(ConfigError, match="name"):
        Competitor("", "heuristic", "1", toy_policy, knowledge="rules")
    with pytest.raises(ConfigError, match="train"):
        Competitor("A", "learned", "1", toy_policy, train="not callable", knowledge="none")  # type: ignore[arg-type]
    assert TOY.resolve_checkpoint("SR2", "runs/{scenario}/m.pt") == "runs/SR2/m.pt"
    assert get_competitor("GRD").resolve_checkpoint("SA1") is None


PLUGIN = textwrap.dedent(
    """
    from leaderboard.competitors import Competitor

    def make(scenario, checkpoint):
        from baselines.grd import GRDPolicy
        return GRDPolicy()

    DEMO = Competitor("PluginGRD", "heuristic", "9.9", make, "GRD from another package", knowledge="rules")
    NOT_A_COMPETITOR = 42
    """
)


def test_entry_point_plugin_is_registered(tmp_path, monkeypatch):
    """A fake installed distribution declaring the entry point, found through sys.path."""
    (tmp_path / "dcm_plugin_demo.py").write_text(PLUGIN)
    info = tmp_path / "dcm_plugin_demo-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: dcm-plugin-demo\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[{reg.ENTRY_POINT_GROUP}]\nPluginGRD = dcm_plugin_demo:DEMO\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(reg, "COMPETITORS", dict(reg.COMPETITORS))
    monkeypatch.setattr(reg, "_plugins_loaded", False)
    assert "PluginGRD" in reg.competitor_names()
    comp = reg.get_competitor("PluginGRD")
    assert (comp.version, comp.kind) == ("9.9", "heuristic")
    assert reg.load_plugins() == []  # loaded once
    (info / "entry_points.txt").write_text(
        f"[{reg.ENTRY_POINT_GROUP}]\nBad = dcm_plugin_demo:NOT_A_COMPETITOR\n"
    )
    with pytest.raises(CompetitorPluginError, match="gives int; it must give"):
        reg.load_plugins(force=True)
    (info / "entry_points.txt").write_text(f"[{reg.ENTRY_POINT_GROUP}]\nGone = no_such_module_xyz:X\n")
    with pytest.raises(CompetitorPluginError, match="failed to load"):
        reg.load_plugins(force=True)


# ----------------------------------------------------------------------------------- CLI path
@pytest.fixture()
def toy_registered(monkeypatch):
    monkeypatch.setitem(COMPETITORS, "Toy", TOY)


def test_cli_passes_every_train_flag_to_a_plugin_in_one_options_argument(tmp_path, toy_registered, capsys):
    out = tmp_path / "toy"
    argv = ["train", "Toy", "--scenario", "SA1", "--budget", "smoke", "--out", str(out), "--threads", "2"]
    assert main(argv) == 0  # Toy ignores the threads it has no use for
    assert json.loads((out / "toy.json").read_text())["tau"] in (4.0, 6.0, 8.0)
    other = tmp_path / "other"
    assert main(["train", "Toy", "--scenario", "SA1", "--out", str(other), "--set", "lr=0.1"]) == 2
    assert "overrides ['lr']: Toy has no config field to override" in capsys.readouterr().err
    assert not other.exists()  # a refused run leaves no folder behind


def test_a_train_without_the_options_argument_is_refused_when_registered(tmp_path):
    def four_argument_train(scenario, budget, seed, out_dir):  # the protocol before TrainOptions
        return out_dir / "x.json"

    with pytest.raises(ConfigError) as err:
        Competitor("Old", "learned", "1", toy_policy, train=four_argument_train, knowledge="none")
    message = str(err.value)
    assert "train of competitor 'Old' takes (scenario, budget, seed, out_dir)" in message
    assert "train(scenario, budget, seed, out_dir, options)" in message


def test_train_options_are_checked_and_copied():
    assert TrainOptions() == TrainOptions("auto", 1, False, True, {})
    overrides = {"lr": 0.1}
    options = TrainOptions(overrides=overrides)
    overrides["lr"] = 1.0
    assert options.overrides == {"lr": 0.1}
    for bad, field in (
        ({"threads": 0}, "threads (0)"),
        ({"threads": True}, "threads (True)"),
        ({"device": ""}, "device ('')"),
        ({"resume": "yes"}, "resume ('yes')"),
        ({"overrides": [("lr", 1)]}, "overrides ("),
    ):
        with pytest.raises(ConfigError, match=re.escape(field)):
            TrainOptions(**bad)


def test_evaluate_learned_from_checkpoint_then_submit(tmp_path, toy_registered, capsys):
    for s in ("SA1", "SR1"):
        (tmp_path / s).mkdir()
        toy_train(s, BUDGETS["smoke"], 0, tmp_path / s, TrainOptions())
    out, db = tmp_path / "toy.json", str(tmp_path / "lb.sqlite")
    ckpt = str(tmp_path / "{scenario}" / "toy.json")
    args = [
        "evaluate",
        "Toy",
        "--scenario",
        "SA1,SR1",
        "--checkpoint",
        ckpt,
        "--budget",
        "smoke",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    sub = json.loads(out.read_text())
    assert sub["kind"] == "learned" and sub["budget"] == "smoke"
    assert sub["results"][1]["checkpoint"] == str(tmp_path / "SR1" / "toy.json")
    assert main(["submit", str(out), "--db", db]) == 2  # a registered learned name must be re-run
    assert "--checkpoints DIR" in capsys.readouterr().err
    assert main(["submit", str(out), "--db", db, "--checkpoints", str(tmp_path)]) == 0
    assert main(["evaluate", "Toy", "--scenario", "SA1", "--out", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err
    assert "no reference checkpoint shipped for scenario 'SA1'" in err and "Traceback" not in err


def test_benchmark_leaderboard_and_plot(tmp_path, toy_registered, capsys):
    db, results = str(tmp_path / "lb.sqlite"), str(tmp_path / "results")
    args = [
        "benchmark",
        "--competitors",
        "GRD,Toy",
        "--scenario",
        "SA1,SR1",
        "--db",
        db,
        "--out-dir",
        results,
        "--format",
        "markdown",
        "--bootstrap",
        "200",
    ]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "note: skipping Toy on SA1, SR1: its reference checkpoints are not shipped yet" in out
    assert "accepted" in out and "| 1 | GRD |" in out
    assert main(args) == 0  # run twice: already stored, not an error
    assert "GRD: already in the store" in capsys.readouterr().out
    assert len(Store(db).submissions()) == 1
    for fmt in ("html", "json", "csv", "markdown", "rich"):
        target = tmp_path / f"board.{fmt}"
        assert (
            main(["leaderboard", "--db", db, "--format", fmt, "--out", str(target), "--bootstrap", "100"])
            == 0
        )
        assert "GRD" in target.read_text()
    assert json.loads((tmp_path / "board.json").read_text())["rows"][0]["competitor"] == "GRD"
    figs = tmp_path / "figs"
    assert main(["plot", "--db", db, "--out-dir", str(figs), "--deployment", "SR1/test/002"]) == 0
    assert sorted(p.name for p in figs.iterdir()) == sorted(f"{f}.png" for f in reg_figures())
    assert main(["plot", "--db", db, "--figures", "pie"]) == 2


def test_benchmark_submits_a_learned_competitor_over_several_scenarios(tmp_path, capsys):
    """The README's main job evaluates a scenario at a time: the merged submission must carry every
    scenario's checkpoint sha256, or the store refuses the registered learned name (it did, for
    every learned competitor, before ``merge_scenarios``)."""
    db = str(tmp_path / "lb.sqlite")
    argv = ["benchmark", "--competitors", "HPPO", "--scenario", "SA1,SR1", "--db", db]
    assert main([*argv, "--out-dir", str(tmp_path / "results"), "--format", "json", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "accepted" in out and "100 episodes replayed + re-run" in out, out
    sub = json.loads((tmp_path / "results" / "HPPO.json").read_text())
    assert sorted(sub["checkpoints"]) == ["SA1", "SR1"]
    assert [r["scenario"] for r in sub["results"]] == ["SA1", "SR1"]


def test_merge_scenarios_refuses_parts_trained_differently():
    from leaderboard.commands import merge_scenarios

    part = {
        "competitor": "HPPO",
        "results": [],
        "checkpoints": {"SA1": "0" * 64},
        "env": {},
        "train_distribution": "split",
    }
    other = {**part, "checkpoints": {"SR1": "1" * 64}, "train_distribution": "generator"}
    hppo = get_competitor("HPPO")
    differently = r"were trained differently \(\[\{'env': \{\}, 'train_distribution': 'split'\}, \{'env': \{\}, 'train_distribution': 'generator'\}\]\)"
    with pytest.raises(ConfigError, match=differently):
        merge_scenarios(hppo, [part, other])
    same = merge_scenarios(hppo, [part, {**other, "train_distribution": "split"}])
    assert same["checkpoints"] == {"SA1": "0" * 64, "SR1": "1" * 64}


def reg_figures() -> tuple[str, ...]:
    from leaderboard.plots import FIGURES

    return FIGURES


def test_leaderboard_of_an_empty_store(tmp_path, capsys):
    assert main(["leaderboard", "--db", str(tmp_path / "none.sqlite")]) == 0
    assert "holds no test submissions yet" in capsys.readouterr().out


def test_sweep_command_local(tmp_path, capsys):
    db = str(tmp_path / "lb.sqlite")
    args = [
        "sweep",
        "--competitors",
        "GRD",
        "--scenarios",
        "SA1",
        "--seeds",
        "0,1",
        "--budget",
        "smoke",
        "--out-dir",
        str(tmp_path / "runs"),
        "--db",
        db,
        "--workers",
        "1",
    ]
    assert main(args) == 0
    assert "2 stored, 0 skipped" in capsys.readouterr().out
    assert main(args) == 0
    assert "0 stored, 2 skipped" in capsys.readouterr().out
    assert pathlib.Path(db).exists()


def test_a_file_that_is_not_a_store_is_a_one_line_error(tmp_path, capsys):
    bad = tmp_path / "notes.sqlite"
    bad.write_text("not a database")
    assert main(["leaderboard", "--db", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "file is not a database" in err and "Traceback" not in err
    assert bad.read_text() == "not a database"


def test_reference_checkpoint_submissions_record_the_cpu_budget():
    from leaderboard.competitors import COMPETITORS, REFERENCE_BUDGET
    from leaderboard.evaluation import evaluate

    shipped = [
        c
        for c in COMPETITORS.values()
        if c.is_learned and c.reference_checkpoint and c.reference_checkpoint("SA1")
    ]
    if not shipped:
        pytest.skip("no learned competitor ships a reference checkpoint for SA1")
    sub = evaluate(shipped[0].name, ["SA1"], progress=False)
    assert sub["budget"] == REFERENCE_BUDGET == "cpu"
    assert evaluate("GRD", ["SA1"], progress=False)["budget"] is None
