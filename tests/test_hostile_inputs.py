"""Hostile inputs: names are data, never markup; every refusal is one line naming the field, of
the package's own error type; the CLI returns 2 and leaves the store byte-identical."""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import pathlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drone_charger_marl.deployment import Deployment
from drone_charger_marl.env import DroneChargerParallelEnv
from drone_charger_marl.errors import (
    ConfigError,
    DeploymentError,
    InvalidActionError,
    SubmissionError,
)
from drone_charger_marl.params import PhysicalParams
from drone_charger_marl.protocol import Competitor, check_name
from drone_charger_marl.standard_set import load_deployments
from leaderboard.cli import main
from leaderboard.evaluation import evaluate
from leaderboard.ranking import LeaderboardRow, build_rows
from leaderboard.store import Store
from leaderboard.submission import MAX_SUBMISSION_BYTES, parse_submission, read_submission, write_submission
from leaderboard.verify import TOP_LEVEL_KEYS, verify_submission

HOSTILE = [
    "[/x]",
    "[bold red]x[/]",
    "$\\frac{$",
    "$x$",
    "a|b",
    "`code`",
    "# heading",
    "line\nbreak",
    "=cmd|' /C calc'!A0",
    "+1",
    "-1",
    "@SUM(A1)",
    "\tTab",
    "\rCR",
    "<script>alert(1)</script>",
    "*bold* _it_ [link](http://x)",
    "\\",
    "",
]


def one_line(e: BaseException) -> str:
    text = str(e)
    assert "\n" not in text and "\r" not in text, text
    return text


def toy_policy(scenario, checkpoint):  # pragma: no cover - never called
    raise AssertionError


# ----------------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def honest() -> dict:
    return evaluate("GRD", ["SA1"], "test", seed=0, progress=False)


@pytest.fixture(scope="module")
def rows(honest, tmp_path_factory) -> list[LeaderboardRow]:
    st_ = Store(tmp_path_factory.mktemp("rows") / "lb.sqlite")
    st_.add(verify_submission(honest))
    return build_rows(st_.episodes("test"), None, n_boot=50, seed=0)


def hostile_rows(rows: list[LeaderboardRow], name: str) -> list[LeaderboardRow]:
    return [dataclasses.replace(r, competitor=name, version=name, budget=name or None) for r in rows]


# ----------------------------------------------------------------------------------- item 3: names
@pytest.mark.parametrize(
    "name", ["[/x]", "$\\frac{$", "a|b", "x\ny", "=1", "ＧＲＤ", " GRD", "x" * 65, "", "<b>"]
)
def test_unsafe_competitor_names_are_refused(name):
    with pytest.raises(ConfigError, match="competitor name") as e:
        Competitor(name, "heuristic", "1", toy_policy, knowledge="rules")
    one_line(e.value)


@pytest.mark.parametrize("name", ["GRD", "HaDMC-AAE", "my_agent v1.2 (beta)+", "Ödön", "x" * 64])
def test_safe_competitor_names_are_accepted(name):
    assert check_name(name) == name
    Competitor(name, "heuristic", "1", toy_policy, knowledge="rules")


@pytest.mark.parametrize("name", ["[/x]", "$\\frac{$", "a|b", "x\ny", "ＧＲＤ", "x" * 65])
def test_verify_refuses_unsafe_names(honest, name):
    sub = copy.deepcopy(honest)
    sub["competitor"] = name
    with pytest.raises(SubmissionError, match="'competitor'") as e:
        verify_submission(sub)
    one_line(e.value)


@pytest.mark.parametrize("name", ["grd", "Grd", "GRD-ed"])
def test_verify_refuses_lookalikes_of_registered_names(honest, name):
    from leaderboard.competitors import registry

    sub = copy.deepcopy(honest)
    sub["competitor"] = name
    with pytest.raises(SubmissionError, match="imitates the registered competitor") as e:
        verify_submission(sub, registered=registry())
    assert "'competitor'" in one_line(e.value)


@pytest.mark.parametrize("name", HOSTILE)
def test_every_writer_escapes_hostile_names(rows, name, tmp_path):
    from rich.console import Console

    from leaderboard.table import render

    bad = hostile_rows(rows, name)
    console = Console(record=True, width=300, file=open(tmp_path / "out.txt", "w"))  # noqa: SIM115
    console.print(render(bad, "rich"))  # no MarkupError
    text = console.export_text()
    if name.strip() and "\n" not in name and "\r" not in name and "\t" not in name:
        assert name in text
    md = render(bad, "markdown")
    table_lines = [line for line in md.splitlines() if line.startswith("|")]
    assert len(table_lines) == 2 + len(bad)  # a newline or pipe in a name cannot add rows or columns
    n_cols = table_lines[0].count(" | ")
    for line in table_lines[2:]:
        assert line.replace("\\|", "").count(" | ") == n_cols
        assert "`" not in line.replace("\\`", "")
    import csv
    import io

    recs = list(csv.DictReader(io.StringIO(render(bad, "csv"))))
    for rec in recs:
        for key in ("competitor", "version", "budget"):
            assert not rec[key].startswith(("=", "+", "-", "@", "\t", "\r")), rec[key]
    page = render(bad, "html")
    assert "<script>" not in page
    json.loads(render(bad, "json"))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.text(max_size=30))
def test_random_names_through_every_writer(rows, name):
    from rich.console import Console

    from leaderboard.table import render

    bad = hostile_rows(rows, name)
    Console(file=__import__("io").StringIO(), width=300).print(render(bad, "rich"))
    for fmt in ("markdown", "csv", "html", "json"):
        assert isinstance(render(bad, fmt), str)


@pytest.mark.parametrize("name", ["$\\frac{$", "$x$", "a$b", "\\$", "$$", "[/x]"])
def test_matplotlib_labels_take_hostile_names(honest, name, tmp_path):
    from leaderboard.plots import mpl_text, png_bytes, summary_figures
    from leaderboard.scores import optimum_lookup

    fig_store = Store(tmp_path / "lb.sqlite")
    fig_store.add(verify_submission(honest))
    with __import__("sqlite3").connect(fig_store.path) as con:  # a name stored before the name rule
        con.execute("UPDATE submissions SET competitor = ?, version = ?", (name, name))
    figs = summary_figures(fig_store, optimum_lookup(), "test")
    for fig in figs.values():
        assert png_bytes(fig).startswith(b"\x89PNG")
    assert "$" not in mpl_text(name).replace("\\$", "")


def test_html_board_with_figures_takes_hostile_names(honest, tmp_path, capsys):
    db = tmp_path / "lb.sqlite"
    s = Store(db)
    s.add(verify_submission(honest))
    with __import__("sqlite3").connect(db) as con:
        con.execute("UPDATE submissions SET competitor = ?", ("$\\frac{$ [/x]",))
    out = tmp_path / "board.html"
    assert (
        main(["leaderboard", "--db", str(db), "--format", "html", "--bootstrap", "20", "--out", str(out)])
        == 0
    )
    assert main(["leaderboard", "--db", str(db), "--bootstrap", "20"]) == 0
    assert "[/x]" in capsys.readouterr().out


# ----------------------------------------------------------------------------------- item 4: verify
def _set(path, value):
    def edit(sub):
        target = sub
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value

    return edit


VERIFY_CASES = {
    "401-digit tau": (
        _set(["results", 0, "episodes", 0, "stages", 0, "drone_0", 1], 10**400),
        "stages[0].drone_0[1]",
    ),
    "seed 2**70": (_set(["seed"], 2**70), "'seed'"),
    "seed negative": (_set(["seed"], -1), "'seed'"),
    "seed bool": (_set(["seed"], True), "'seed'"),
    "seed float": (_set(["seed"], 1.0), "'seed'"),
    "unknown key": (_set(["paper_url"], "x"), "'paper_url'"),
    "env not a dict": (_set(["env"], [1]), "'env'"),
    "env nested": (_set(["env"], {"a": {"b": 1}}), "'env'"),
    "train_distribution": (_set(["train_distribution"], "mine"), "'train_distribution'"),
    "checkpoints not hex": (_set(["checkpoints"], {"SA1": "abc"}), "'checkpoints'"),
    "checkpoints not a dict": (_set(["checkpoints"], "abc"), "'checkpoints'"),
    "budget a list": (_set(["budget"], ["cpu"]), "'budget'"),
    "deep nesting": (_set(["env"], json.loads("[" * 100 + "]" * 100)), "nests deeper"),
}


@pytest.mark.parametrize("case", list(VERIFY_CASES))
def test_verify_refusals_are_one_line_naming_the_field(honest, case):
    edit, field = VERIFY_CASES[case]
    sub = copy.deepcopy(honest)
    edit(sub)
    with pytest.raises(SubmissionError) as e:
        verify_submission(sub)
    assert field in one_line(e.value)


def test_known_amendment_fields_are_accepted(honest):
    sub = copy.deepcopy(honest)
    sub.update(
        env={"reward": "paper", "lr": 1e-3, "shield": False, "note": None},
        train_distribution="generator",
        checkpoints={"SA1": "0" * 64},
    )
    verify_submission(sub)
    assert set(sub) == set(TOP_LEVEL_KEYS)


@pytest.mark.parametrize(
    "text, field",
    [
        ('{"seed": ' + "1" * 5001 + "}", "not valid JSON"),
        ("[" * 5000 + "]" * 5000, "not valid JSON"),
        ("{" * 5000, "not valid JSON"),
        ("not json", "not valid JSON"),
    ],
)
def test_parse_refusals(text, field):
    with pytest.raises(SubmissionError, match=field) as e:
        parse_submission(text)
    one_line(e.value)


def test_not_utf8_and_oversized_files(tmp_path):
    bad = tmp_path / "latin1.json"
    bad.write_bytes(b'{"competitor": "\xe9"}')
    with pytest.raises(SubmissionError, match="not UTF-8") as e:
        read_submission(bad)
    one_line(e.value)
    big = tmp_path / "big.json"
    with open(big, "wb") as f:
        f.truncate(MAX_SUBMISSION_BYTES + 1)  # sparse: refused on its size, never read
    with pytest.raises(SubmissionError, match="at most") as e:
        read_submission(big)
    one_line(e.value)


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=8), kids, max_size=4),
    max_leaves=20,
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(doc=json_values)
def test_random_json_raises_only_submission_error(doc):
    try:
        verify_submission(doc)
    except SubmissionError as e:
        one_line(e)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(TOP_LEVEL_KEYS), value=json_values)
def test_random_field_values_raise_only_submission_error(honest, key, value):
    sub = dict(honest)  # shallow: only a top-level value is replaced
    sub[key] = value
    try:
        verify_submission(sub)
    except SubmissionError as e:
        one_line(e)


# ----------------------------------------------------------------------------------- item 4: CLI
def sha(path: pathlib.Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture()
def db(tmp_path, honest) -> pathlib.Path:
    path = tmp_path / "lb.sqlite"
    Store(path).add(verify_submission(honest))
    return path


def _cli_refuses(argv, capsys, db):
    before = sha(db)
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.endswith("\n") and len(err.splitlines()) == 1, err
    assert err.startswith(("dcmarl ", "refused ")), err
    assert sha(db) == before
    return err


@pytest.mark.parametrize(
    "content, field",
    [
        ("seed 2**70", "'seed'"),
        ("tau 401 digits", "drone_0[1]"),
        ("tau 5001 digits", "not valid JSON"),
        ("nested 5000", "not valid JSON"),
        ("not utf-8", "not UTF-8"),
        ("not json", "not valid JSON"),
        ("unknown key", "'extra'"),
        ("lookalike", "imitates"),
    ],
)
def test_cli_submit_refusals(content, field, honest, db, tmp_path, capsys):
    path = tmp_path / "sub.json"
    sub = copy.deepcopy(honest)
    sub["seed"] = 7  # not a duplicate: a refusal must come from the hostile part
    if content == "seed 2**70":
        sub["seed"] = 2**70
    elif content == "unknown key":
        sub["extra"] = 1
    elif content == "lookalike":
        sub["competitor"] = "grd"
    if content == "tau 401 digits":
        sub["results"][0]["episodes"][0]["stages"][0]["drone_0"][1] = 10**400
    if content == "tau 5001 digits":
        text = json.dumps(sub).replace('"seed": 7', '"seed": ' + "1" * 5001)
        path.write_text(text)
    elif content == "nested 5000":
        path.write_text('{"env": ' + "[" * 5000 + "]" * 5000 + "}")
    elif content == "not utf-8":
        path.write_bytes(b"\xff\xfe{}")
    elif content == "not json":
        path.write_text("{'a': 1}")
    else:
        write_submission(sub, path)
    err = _cli_refuses(["submit", str(path), "--db", str(db)], capsys, db)
    assert field in err


@pytest.mark.parametrize("command", [["leaderboard"], ["plot", "--out-dir", "figs"], ["submit", "SUB"]])
def test_cli_store_not_a_database(command, tmp_path, capsys, honest):
    db = tmp_path / "garbage.sqlite"
    db.write_bytes(b"this is not an sqlite database, just some bytes" * 100)
    sub = tmp_path / "sub.json"
    write_submission(honest, sub)
    argv = [str(sub) if a == "SUB" else str(tmp_path / a) if a == "figs" else a for a in command]
    err = _cli_refuses([*argv, "--db", str(db)], capsys, db)
    assert "leaderboard store" in err


def test_store_not_a_database_raises_submission_error(tmp_path, honest):
    db = tmp_path / "garbage.sqlite"
    db.write_bytes(b"x" * 4096)
    before = sha(db)
    for call in (
        lambda s: s.submissions(),
        lambda s: s.episodes(),
        lambda s: s.add(verify_submission(honest)),
    ):
        with pytest.raises(SubmissionError, match="leaderboard store") as e:
            call(Store(db))
        one_line(e.value)
    assert sha(db) == before


# ----------------------------------------------------------------------------------- item 6: env
@pytest.fixture()
def env() -> DroneChargerParallelEnv:
    e = DroneChargerParallelEnv(deployment="SA1/test/000")
    e.reset(seed=0)
    return e


@pytest.mark.parametrize("tau", [10**400, 10**5000, -(10**400)], ids=["1e400", "1e5000", "-1e400"])
def test_env_huge_int_tau(env, tau):
    with pytest.raises(InvalidActionError, match="continuous action of drone_0") as e:
        env.step({"drone_0": (1, tau), "charger_0": (0, 0.0)})
    one_line(e.value)


def test_env_huge_int_charger_time(env):
    with pytest.raises(InvalidActionError, match="continuous action of charger_0") as e:
        env.step({"drone_0": (1, 5.0), "charger_0": (0, 10**400)})
    one_line(e.value)


def test_env_extra_agent_key(env):
    with pytest.raises(InvalidActionError, match="'drone_1'") as e:
        env.step({"drone_0": (1, 5.0), "charger_0": (0, 0.0), "drone_1": (1, 5.0)})
    one_line(e.value)


def test_env_missing_agent_key(env):
    with pytest.raises(InvalidActionError, match="'charger_0'"):
        env.step({"drone_0": (1, 5.0), "drone_1": (0, 0.0)})


@pytest.mark.parametrize("seed", [np.int64(3), np.uint32(3), 3, 0, 2**32 - 1])
def test_env_accepts_integer_seeds(seed):
    e = DroneChargerParallelEnv(scenario="SA1", split="train")
    obs, _ = e.reset(seed=seed)
    e2 = DroneChargerParallelEnv(scenario="SA1", split="train")
    obs2, _ = e2.reset(seed=int(seed))
    assert e.deployment.id == e2.deployment.id and np.array_equal(obs["drone_0"], obs2["drone_0"])


@pytest.mark.parametrize("seed", [True, False, np.bool_(True), -1, 2**32, 2**70, 1.0, "3"])
def test_env_refuses_bad_seeds(env, seed):
    with pytest.raises(ConfigError, match="seed") as e:
        env.reset(seed=seed)
    one_line(e.value)


@pytest.mark.parametrize("options", ["x", ["deployment"], 3])
def test_env_refuses_non_dict_options(env, options):
    with pytest.raises(ConfigError, match="options") as e:
        env.reset(options=options)
    one_line(e.value)


@pytest.mark.parametrize(
    "field, value",
    [
        ("capacity", True),
        ("capacity", "60"),
        ("capacity", 10**400),
        ("gamma_f", None),
        ("depot_x", "500"),
        ("depot_x", False),
        ("tau_max_choices", "678"),
        ("tau_max_choices", (6, True)),
        ("tau_max_choices", 7.0),
        ("tau_max_choices", ("6", "7")),
    ],
)
def test_params_fields_are_type_checked(field, value):
    with pytest.raises(ConfigError, match=field) as e:
        PhysicalParams(**{field: value})
    one_line(e.value)
    d = load_deployments("SA1", "test")[0].to_dict()
    d["params"][field] = value
    with pytest.raises(DeploymentError, match=field):
        Deployment.from_dict(d)


def _infeasible_dict() -> dict:
    d = load_deployments("SA1", "test")[0].to_dict()
    d["id"] = "custom/infeasible"
    d["params"]["capacity"] = 1.0  # a 1-energy battery cannot reach any PoI
    return d


def test_infeasible_deployment_is_refused_by_from_dict():
    with pytest.raises(DeploymentError, match="infeasible") as e:
        Deployment.from_dict(_infeasible_dict(), source="mine.json")
    assert "custom/infeasible" in one_line(e.value)


def test_infeasible_deployment_is_refused_by_the_env():
    d = Deployment.from_dict(_infeasible_dict(), feasible=False)
    fresh = Deployment(**{f.name: getattr(d, f.name) for f in dataclasses.fields(d)})  # not marked
    for build in (
        lambda: DroneChargerParallelEnv(deployment=fresh),
        lambda: DroneChargerParallelEnv(deployments=[fresh]),
    ):
        with pytest.raises(DeploymentError, match="infeasible") as e:
            build()
        assert "deployment" in one_line(e.value)
    env = DroneChargerParallelEnv(deployment="SA1/test/000")
    with pytest.raises(DeploymentError, match=r"options\['deployment'\]"):
        env.reset(options={"deployment": fresh})


def test_feasible_custom_deployment_still_loads():
    d = load_deployments("SA1", "test")[0].to_dict()
    d["id"] = "custom/ok"
    env = DroneChargerParallelEnv(deployment=Deployment.from_dict(d))
    env.reset(seed=0)
