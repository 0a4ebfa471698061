"""Knowledge classes (SPEC v1.1): every competitor declares one, submissions carry it, the
store keeps it, every board shows it, and the harness enforces ``none``."""

from __future__ import annotations

import copy
import csv
import io
import json
import sqlite3
import textwrap

import numpy as np
import pytest

from drone_charger_marl.env import CHARGER, DRONE, DroneChargerParallelEnv
from drone_charger_marl.episodes import (
    VIEW_ATTRIBUTES,
    ObservationOnlyEnv,
    check_plain_infos,
    replay_stages,
    run_episode,
)
from drone_charger_marl.errors import (
    CheckpointError,
    CompetitorPluginError,
    ConfigError,
    DroneChargerError,
    KnowledgeError,
    SubmissionError,
)
from drone_charger_marl.simulator import Simulator
from drone_charger_marl.standard_set import get_deployment
from leaderboard import competitors as reg
from leaderboard.competitors import COMPETITORS, KNOWLEDGE, Competitor
from leaderboard.evaluation import evaluate
from leaderboard.ranking import build_rows
from leaderboard.store import SCHEMA_VERSION, Store
from leaderboard.table import FORMATS, render
from leaderboard.verify import verify_submission

BUILT_INS = {
    "GRD": "rules",
    "GRD-ED": "rules",
    "OPT": "oracle",
    "HaDMC": "none",
    "HaDMC-AAE": "none",
    "HaDMC-ML": "none",
    "DQN": "none",
    "TD3": "none",
    "PPO-Mask": "none",
    "HPPO": "none",
    "HyAR": "none",
}


def _grd(scenario: str, checkpoint: str | None):
    """GRD's policy: its ``reset`` keeps ``env.sim``."""
    from baselines.grd import GRDPolicy

    return GRDPolicy()


def _grd_ed(scenario: str, checkpoint: str | None):
    """GRD-ED's policy: its ``reset`` reads ``env.deployment``."""
    from baselines.grd_ed import GRDEDPolicy

    return GRDEDPolicy()


class MaskPolicy:
    """Acts from the masks only: observe for 5 when allowed, else charge full at the first
    reachable point (what a knowledge-'none' policy may do)."""

    def reset(self, env) -> None:
        self.m = env.m

    def act(self, obs, infos):
        observe = bool(infos[DRONE]["action_mask"][1])
        cp = int(np.argmax(infos[CHARGER]["action_mask"]))
        return {DRONE: (int(observe), np.array([5.0])), CHARGER: (cp, np.array([60.0]))}


def _mask(scenario: str, checkpoint: str | None) -> MaskPolicy:
    return MaskPolicy()


@pytest.fixture(scope="module")
def grd_sub() -> dict:
    return evaluate("GRD", ["SA1"], "test", seed=0, progress=False)


# ----------------------------------------------------------------------------------- registry
def test_knowledge_classes_in_order():
    assert KNOWLEDGE == ("none", "features", "rules", "lookahead", "oracle")


def test_built_ins_declare_their_classes():
    for name, knowledge in BUILT_INS.items():
        assert COMPETITORS[name].knowledge == knowledge, name
    for comp in COMPETITORS.values():
        assert comp.knowledge in KNOWLEDGE
        assert comp.observation_only == (comp.knowledge == "none")


def test_a_competitor_that_declares_no_knowledge_is_refused():
    with pytest.raises(ConfigError) as err:
        Competitor("A", "heuristic", "1", _grd)
    message = str(err.value)
    assert "knowledge" in message and "'A'" in message
    assert all(f"'{k}'" in message for k in KNOWLEDGE)
    with pytest.raises(
        ConfigError, match=r"knowledge \('psychic'\) of competitor 'A' must be one of \['none'"
    ):
        Competitor("A", "heuristic", "1", _grd, knowledge="psychic")
    import dataclasses

    with pytest.raises(ConfigError, match="declares no knowledge"):
        dataclasses.replace(COMPETITORS["GRD"], knowledge=None)
    assert (
        Competitor("A", "heuristic", "1", _grd, "positional description", knowledge="rules").knowledge
        == "rules"
    )


# ----------------------------------------------------------------------------------- submissions
def test_submission_carries_knowledge_into_the_store(tmp_path, grd_sub):
    assert grd_sub["knowledge"] == "rules"
    v = verify_submission(grd_sub)
    assert v.knowledge == "rules"
    st = Store(tmp_path / "lb.sqlite")
    sub_id = st.add(v)
    (s,) = st.submissions()
    assert (s.competitor, s.kind, s.knowledge) == ("GRD", "heuristic", "rules")
    assert {e["knowledge"] for e in st.episodes()} == {"rules"}
    assert st.document(sub_id)["knowledge"] == "rules"
    (row,) = build_rows(st.episodes(), None, n_boot=50)
    assert row.knowledge == "rules" and row.to_dict()["knowledge"] == "rules"


def _set(value):
    def tamper(s):
        s["knowledge"] = value

    return tamper


def _drop(s):
    del s["knowledge"]


REFUSED = {
    "wrong class for a registered name": (
        _set("none"),
        ["'knowledge' ('none')", "'GRD'", "(knowledge 'rules')"],
    ),
    "unknown class": (
        _set("psychic"),
        ["'knowledge' ('psychic') must be one of", *(f"'{k}'" for k in KNOWLEDGE)],
    ),
    "not a string": (_set(["none"]), ["'knowledge' (['none']) must be one of"]),
    "null": (_set(None), ["'knowledge' (None) must be one of"]),
    "missing (pre-v1.1 file)": (
        _drop,
        ["'knowledge' is missing", 'add "knowledge": "rules"', "dcmarl evaluate"],
    ),
}


@pytest.mark.parametrize("case", list(REFUSED))
def test_bad_knowledge_is_refused_and_the_store_is_byte_identical(case, tmp_path, grd_sub):
    st = Store(tmp_path / "lb.sqlite")
    other = copy.deepcopy(grd_sub)
    other["seed"] = 1  # not a duplicate: only the knowledge field can refuse it
    st.add(verify_submission(grd_sub))
    before = st.path.read_bytes()
    tamper, expected = REFUSED[case]
    tamper(other)
    with pytest.raises(SubmissionError) as err:  # checked against the registry, as `dcmarl submit` does
        st.add(verify_submission(other, registered=reg.registry()))
    message = str(err.value)
    assert all(e in message for e in expected), message
    assert "\n" not in message
    assert st.path.read_bytes() == before


def test_an_unregistered_competitor_declares_its_own_class(tmp_path, grd_sub):
    sub = copy.deepcopy(grd_sub)
    sub["competitor"], sub["knowledge"] = "MyPlanner", "lookahead"
    assert verify_submission(sub).knowledge == "lookahead"


def test_cli_refuses_a_file_without_knowledge_in_one_line(tmp_path, grd_sub, capsys):
    from leaderboard.cli import main

    old = copy.deepcopy(grd_sub)
    del old["knowledge"]
    path = tmp_path / "old.json"
    path.write_text(json.dumps(old))
    assert main(["submit", str(path), "--db", str(tmp_path / "lb.sqlite")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("refused ") and "'knowledge' is missing" in err and "\n" not in err
    assert not (tmp_path / "lb.sqlite").exists()


# ----------------------------------------------------------------------------------- boards
@pytest.fixture()
def board(tmp_path, grd_sub):
    st = Store(tmp_path / "lb.sqlite")
    st.add(verify_submission(grd_sub))
    mine = copy.deepcopy(grd_sub)
    mine["competitor"], mine["version"], mine["knowledge"] = "MyPlanner", "0.1", "lookahead"
    st.add(verify_submission(mine))
    return build_rows(st.episodes(), None, n_boot=50)


def _rich_text(renderable) -> str:
    from rich.console import Console

    console = Console(record=True, width=400, file=io.StringIO())
    console.print(renderable)
    return console.export_text()


@pytest.mark.parametrize("fmt", FORMATS)
def test_every_board_format_shows_the_knowledge_column(board, fmt):
    assert {r.competitor: r.knowledge for r in board} == {"GRD": "rules", "MyPlanner": "lookahead"}
    out = render(board, fmt)
    if fmt == "rich":
        text = _rich_text(out)
        assert "knowledge" in text
        lines = {
            name: next(line for line in text.splitlines() if f"{name} " in line)
            for name in ("GRD", "MyPlanner")
        }
        assert "rules" in lines["GRD"] and "lookahead" in lines["MyPlanner"]
    elif fmt == "markdown":
        head, _, *body = out.splitlines()
        cells = [h.strip() for h in head.strip("|").split("|")]
        k = cells.index("knowledge")
        got = {}
        for line in body:
            if line.startswith("|"):
                row = [c.strip() for c in line.strip("|").split("|")]
                got[row[cells.index("competitor")]] = row[k]
        assert got == {"GRD": "rules", "MyPlanner": "lookahead"}
    elif fmt == "csv":
        rows = list(csv.DictReader(io.StringIO(out)))
        assert {r["competitor"]: r["knowledge"] for r in rows} == {"GRD": "rules", "MyPlanner": "lookahead"}
    elif fmt == "json":
        doc = json.loads(out)
        assert {r["competitor"]: r["knowledge"] for r in doc["rows"]} == {
            "GRD": "rules",
            "MyPlanner": "lookahead",
        }
        assert any("knowledge" in n for n in doc["notes"])
    else:
        assert "<th>knowledge</th>" in out and "<td>rules</td>" in out and "<td>lookahead</td>" in out


def test_a_store_of_schema_1_is_read_as_undeclared_and_migrated_on_write(tmp_path, grd_sub):
    path = tmp_path / "old.sqlite"
    Store(path).add(verify_submission(grd_sub))
    con = sqlite3.connect(path)
    con.execute("ALTER TABLE submissions DROP COLUMN knowledge")
    con.execute("UPDATE meta SET value = '1' WHERE key = 'schema'")
    con.commit()
    con.close()
    st = Store(path)
    before = path.read_bytes()
    assert st.submissions()[0].knowledge is None
    (row,) = build_rows(st.episodes(), None, n_boot=50)
    assert row.knowledge is None
    md = render([row], "markdown")
    assert "| heuristic | - |" in md and "stored before SPEC v1.1" in md
    assert path.read_bytes() == before  # reading never migrates
    again = copy.deepcopy(grd_sub)
    again["seed"] = 1
    st.add(verify_submission(again))
    con = sqlite3.connect(path)
    assert con.execute("SELECT value FROM meta WHERE key = 'schema'").fetchone() == (SCHEMA_VERSION,)
    assert con.execute("SELECT seed, knowledge FROM submissions ORDER BY id").fetchall() == [
        (0, None),
        (1, "rules"),
    ]
    con.close()
    (row,) = build_rows(st.episodes(), None, n_boot=50)
    assert row.knowledge is None  # one counted submission declared nothing


# ----------------------------------------------------------------------------------- enforcement
@pytest.mark.parametrize(("factory", "attribute"), [(_grd, "env.sim"), (_grd_ed, "env.deployment")])
def test_a_none_competitor_cannot_read_the_simulator_or_the_deployment(factory, attribute):
    peek = Competitor("Peek", "heuristic", "0", factory, knowledge="none")
    with pytest.raises(KnowledgeError) as err:
        evaluate(peek, ["SA1"], progress=False)
    message = str(err.value)
    assert message.startswith("competitor declared knowledge 'none'")
    assert f"not {attribute} " in message and "observations, infos and action masks only" in message
    assert isinstance(err.value, DroneChargerError)
    honest = Competitor("Peek", "heuristic", "0", factory, knowledge="rules")
    sub = evaluate(honest, ["SA1"], progress=False)
    assert sub["knowledge"] == "rules" and len(sub["results"][0]["episodes"]) == 50


def test_a_none_competitor_acting_from_the_masks_runs_and_verifies():
    comp = Competitor("Masks", "learned", "0", _mask, knowledge="none")
    sub = evaluate(comp, ["SA1"], checkpoint="unused", progress=False)
    assert sub["knowledge"] == "none"
    assert verify_submission(sub).knowledge == "none"


def test_the_view_holds_sizes_agents_and_spaces_only():
    d = get_deployment("SA1/test/000")
    env = DroneChargerParallelEnv(deployment=d)
    env.reset(seed=0)
    view = ObservationOnlyEnv(env)
    assert (view.m, view.n, view.scenario) == (env.m, env.n, "SA1")
    assert view.agents == env.agents and view.possible_agents == env.possible_agents
    for agent in env.possible_agents:
        assert view.observation_space(agent) is env.observation_space(agent)
        assert view.action_space(agent) is env.action_space(agent)
    assert set(VIEW_ATTRIBUTES) == {
        "m",
        "n",
        "scenario",
        "agents",
        "possible_agents",
        "observation_space",
        "action_space",
    }
    for name in (
        "sim",
        "deployment",
        "deployments",
        "unwrapped",
        "parallel",
        "np_random",
        "state",
        "_encoder",
        "step",
    ):
        with pytest.raises(KnowledgeError, match=f"not env.{name} "):
            getattr(view, name)
        assert not hasattr(view, name)
    with pytest.raises(KnowledgeError, match="not setting env.sim"):
        view.sim = env.sim
    view.agents.clear()  # a copy: the env's agents are untouched
    assert env.agents == [DRONE, CHARGER]
    assert "SA1" in repr(view)


def test_infos_handed_to_act_hold_plain_data_only():
    d = get_deployment("SR1/test/003")
    seen = []

    class Recorder(MaskPolicy):
        def act(self, obs, infos):
            seen.append(infos)
            return super().act(obs, infos)

    rec = run_episode(Recorder(), d, seed=0, observation_only=True)
    assert replay_stages(d, rec.stages) == rec.metrics
    assert seen and all(set(i) == {DRONE, CHARGER} for i in seen)
    env = DroneChargerParallelEnv(deployment=d)
    _, infos = env.reset(seed=0)
    while env.agents:
        check_plain_infos(infos)
        actions = MaskPolicy().act(None, infos)
        _, _, _, _, infos = env.step(actions)
    assert "metrics" in infos[DRONE]
    check_plain_infos(infos)  # the final metrics are plain data too
    with pytest.raises(KnowledgeError, match=r"infos\['drone_0'\]\['x'\] holds a Simulator"):
        check_plain_infos({DRONE: {"x": Simulator(d)}})


LEARNED = [name for name, k in BUILT_INS.items() if k == "none"]


@pytest.mark.parametrize("name", LEARNED)
def test_built_in_learned_policies_run_observation_only(name):
    """Each shipped learned policy plays the same episode through the view as with the env."""
    comp = COMPETITORS[name]
    try:
        make = lambda: comp.policy("SA1")  # noqa: E731
        make()
    except CheckpointError:
        pytest.skip(f"{name}: no reference checkpoint shipped for SA1")
    d = get_deployment("SA1/test/000")
    viewed = run_episode(make(), d, seed=0, observation_only=True)
    plain = run_episode(make(), d, seed=0)
    assert viewed.stages == plain.stages and viewed.metrics == plain.metrics


# ----------------------------------------------------------------------------------- plugins
PLUGIN = textwrap.dedent(
    """
    from leaderboard.competitors import Competitor

    def make(scenario, checkpoint):
        from baselines.grd import GRDPolicy
        return GRDPolicy()

    def undeclared():
        return Competitor("LaterUndeclared", "heuristic", "1", make)

    DECLARED = Competitor("Declared", "heuristic", "1", make, knowledge="rules")
    """
)


@pytest.fixture()
def plugin_dist(tmp_path, monkeypatch):
    """A fake installed distribution, found through sys.path (as in test_leaderboard_competitors)."""
    (tmp_path / "dcm_knowledge_plugin.py").write_text(PLUGIN)
    (tmp_path / "dcm_undeclared_plugin.py").write_text(
        PLUGIN + '\nUNDECLARED = Competitor("Undeclared", "heuristic", "1", make)\n'
    )
    info = tmp_path / "dcm_knowledge_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: dcm-knowledge-plugin\nVersion: 0.1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(reg, "COMPETITORS", dict(reg.COMPETITORS))
    monkeypatch.setattr(reg, "_plugins_loaded", False)

    def declare(line: str) -> None:
        (info / "entry_points.txt").write_text(f"[{reg.ENTRY_POINT_GROUP}]\n{line}\n")

    return declare


def test_a_plugin_that_declares_no_knowledge_is_refused(plugin_dist):
    plugin_dist("Declared = dcm_knowledge_plugin:DECLARED")
    assert "Declared" in reg.competitor_names()
    assert reg.get_competitor("Declared").knowledge == "rules"
    plugin_dist("Undeclared = dcm_undeclared_plugin:UNDECLARED")
    with pytest.raises(CompetitorPluginError) as err:
        reg.load_plugins(force=True)
    message = str(err.value)
    assert "entry point 'Undeclared' = 'dcm_undeclared_plugin:UNDECLARED'" in message
    assert "is refused" in message and "knowledge" in message and "'none'" in message
    plugin_dist("Later = dcm_knowledge_plugin:undeclared")
    with pytest.raises(
        CompetitorPluginError, match=r"entry point 'Later' .* is refused: .*declares no knowledge"
    ):
        reg.load_plugins(force=True)
    assert "Undeclared" not in reg.COMPETITORS and "LaterUndeclared" not in reg.COMPETITORS
