"""Hostile submission files (issue 33, item 7): each kind is a file made by mutating a valid GRD
submission (or written from scratch), given to ``dcmarl submit FILE --db DB``. Every one must be
refused with exit code 2 and one short line on stderr naming the offending field, and leave the
store (which holds one accepted submission) byte-identical.

Kinds tested elsewhere are not repeated: tests/test_hostile_inputs.py (names, writers, verify and
parse refusals), tests/test_verified_names.py (impersonation, re-runs, seeds, ``--replace``),
tests/test_leaderboard_verify.py (tampered traces and metrics).

The mutated file carries seed 7, the stored one seed 0: GRD is deterministic, so the unmutated
file is accepted (``test_the_unmutated_file_is_accepted``) and a refusal can only come from the
mutation, never from the duplicate check.
"""

from __future__ import annotations

import copy
import gzip
import hashlib
import json
import os
import pathlib
import shutil
import subprocess
import sys
from collections.abc import Callable
from typing import Any

import pytest

from drone_charger_marl.episodes import replay_stages
from drone_charger_marl.standard_set import get_deployment
from leaderboard.cli import main
from leaderboard.competitors import get_competitor
from leaderboard.evaluation import evaluate
from leaderboard.submission import MAX_SUBMISSION_BYTES, write_submission

SEED = 7
"""The mutated files' seed (the store holds seed 0)."""
MAX_LINE = 600
"""A refusal is one line of at most this many characters, however large the hostile value."""
HOLE = "__HOSTILE_TOKEN__"

Maker = Callable[[str, pathlib.Path], pathlib.Path]
"""(the valid submission as JSON text, a scratch folder) -> the path to submit."""


# ----------------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def valid() -> dict:
    return evaluate("GRD", ["SA1"], "test", seed=0, progress=False)


@pytest.fixture(scope="module")
def base_text(valid) -> str:
    return json.dumps(dict(copy.deepcopy(valid), seed=SEED))


@pytest.fixture(scope="module")
def store_template(valid, tmp_path_factory) -> pathlib.Path:
    """A store holding GRD's accepted SA1 submission (seed 0)."""
    folder = tmp_path_factory.mktemp("store")
    sub = folder / "grd.json"
    write_submission(valid, sub)
    db = folder / "lb.sqlite"
    assert main(["submit", str(sub), "--db", str(db)]) == 0
    return db


@pytest.fixture()
def db(store_template, tmp_path) -> pathlib.Path:
    path = tmp_path / "lb.sqlite"
    shutil.copy(store_template, path)
    return path


def sha(path: pathlib.Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def refused(argv: list[str], db: pathlib.Path, capsys) -> str:
    """``dcmarl`` run expecting a refusal: rc 2, one short line on stderr, the store unchanged."""
    before = sha(db)
    capsys.readouterr()
    rc = main([*argv, "--db", str(db)])
    out, err = capsys.readouterr()
    assert rc == 2, (rc, out, err)
    assert err.endswith("\n") and len(err.splitlines()) == 1, err
    assert err.startswith(("refused ", "dcmarl submit: error: ")) and "Traceback" not in err, err
    assert len(err) <= MAX_LINE, f"{len(err)} characters: {err[:300]}"
    assert out == "", out
    assert sha(db) == before
    return err


# ----------------------------------------------------------------------------------- makers
def _write(tmp: pathlib.Path, data: str | bytes) -> pathlib.Path:
    path = tmp / "hostile.json"
    path.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
    return path


def _at(sub: Any, keys: list[Any]) -> tuple[Any, Any]:
    target = sub
    for key in keys[:-1]:
        target = target[key]
    return target, keys[-1]


def set_at(sub: Any, keys: list[Any], value: Any) -> None:
    target, key = _at(sub, keys)
    target[key] = value


def doc(edit: Callable[[dict], Any]) -> Maker:
    """The valid submission with ``edit(sub)`` applied."""

    def make(text: str, tmp: pathlib.Path) -> pathlib.Path:
        sub = json.loads(text)
        edit(sub)
        return _write(tmp, json.dumps(sub))

    return make


def put(keys: list[Any], value: Any) -> Maker:
    """The value at ``keys`` (a path of keys and indices) replaced by ``value``."""
    return doc(lambda sub: set_at(sub, keys, value))


def drop(keys: list[Any]) -> Maker:
    def edit(sub):
        target, key = _at(sub, keys)
        del target[key]

    return doc(edit)


def token(keys: list[Any], tok: str) -> Maker:
    """The value at ``keys`` replaced by the raw JSON text ``tok`` (NaN, 1e999, 400 digits, ...)."""

    def make(text: str, tmp: pathlib.Path) -> pathlib.Path:
        sub = json.loads(text)
        target, key = _at(sub, keys)
        target[key] = HOLE
        return _write(tmp, json.dumps(sub).replace(f'"{HOLE}"', tok, 1))

    return make


def raw(fn: Callable[[str], str | bytes]) -> Maker:
    """A file of ``fn(valid JSON text)``."""
    return lambda text, tmp: _write(tmp, fn(text))


def replayed(edit: Callable[[dict], Any]) -> Maker:
    """``edit`` applied, then episode 0's claimed metrics recomputed: the file replays to its
    claims, and only re-running GRD can tell."""

    def full(sub):
        edit(sub)
        ep = sub["results"][0]["episodes"][0]
        ep["metrics"] = replay_stages(get_deployment(ep["deployment_id"]), ep["stages"])

    return doc(full)


EP = ["results", 0, "episodes", 0]
STAGE = [*EP, "stages", 0]
DRONE = [*STAGE, "drone_0"]
CHARGER_STAGE = [*EP, "stages", 3]  # GRD's first charging stage on SA1/test/000
METRICS = [*EP, "metrics"]


def _scale(keys: list[Any], factor: float) -> Maker:
    def edit(sub):
        target, key = _at(sub, keys)
        target[key] *= factor

    return doc(edit)


def _add(keys: list[Any], delta: Any) -> Maker:
    def edit(sub):
        target, key = _at(sub, keys)
        target[key] += delta

    return doc(edit)


def _not(keys: list[Any]) -> Maker:
    def edit(sub):
        target, key = _at(sub, keys)
        target[key] = not target[key]

    return doc(edit)


def env_token(tok: str) -> Maker:
    """``env`` of one entry whose value is the raw JSON text ``tok``."""

    def make(text: str, tmp: pathlib.Path) -> pathlib.Path:
        sub = json.loads(text)
        sub["env"] = {"lr": HOLE}
        return _write(tmp, json.dumps(sub).replace(f'"{HOLE}"', tok, 1))

    return make


def _nest(depth: int) -> Any:
    value: Any = 0
    for _ in range(depth):
        value = [value]
    return value


# ----------------------------------------------------------------------------------- the kinds
TOP_LEVEL = (
    "format",
    "spec",
    "competitor",
    "version",
    "kind",
    "knowledge",
    "budget",
    "seed",
    "created",
    "results",
    "env",
    "train_distribution",
    "checkpoints",
)
WRONG = {
    "null": "null",
    "true": "true",
    "float": "0.5",
    "list": "[]",
    "object": "{}",
    "NaN": "NaN",
    "Infinity": "Infinity",
    "400-digit int": "9" * 400,
    "empty string": '""',
    "10kB string": json.dumps("x" * 10_240),
    "control characters": json.dumps("\x1b[2J\x00\x07\u2028\x85\r\nrow"),
}
COVERED_ELSEWHERE = {
    ("seed", "true"),  # test_hostile_inputs: seed bool
    ("seed", "float"),  # test_hostile_inputs: seed 1.0
    ("budget", "list"),  # test_hostile_inputs: budget a list
    ("budget", "null"),  # null is a valid budget (none)
    ("env", "list"),  # test_hostile_inputs: env not a dict
    ("results", "list"),  # test_leaderboard_verify: no results
    ("checkpoints", "empty string"),  # test_hostile_inputs: checkpoints not a dict ("abc")
    ("env", "object"),  # {} is a valid env (the defaults)
    ("checkpoints", "object"),  # {} is valid for a heuristic (nothing to checkpoint)
}

CASES: dict[str, tuple[Maker, str | tuple[str, ...]]] = {}
"""id -> (how to make the file, a substring of the refusal that names the offending field, or a
tuple of such substrings of which one must be there)."""

for _field in TOP_LEVEL:
    for _label, _tok in WRONG.items():
        if (_field, _label) not in COVERED_ELSEWHERE:
            CASES[f"{_field}={_label}"] = (token([_field], _tok), (f"'{_field}'", f"submission.{_field}"))
for _field in ("format", "spec", "competitor", "version", "knowledge", "seed", "results"):
    CASES[f"{_field} missing"] = (drop([_field]), f"'{_field}' is missing")

CASES.update(
    {
        # ------------------------------------------------------------- top-level wrong values
        "format with a trailing space": (put(["format"], "drone-charger-marl/submission "), "'format'"),
        "format upper case": (put(["format"], "DRONE-CHARGER-MARL/SUBMISSION"), "'format'"),
        "spec v1.1 (the amendment, not a spec version)": (put(["spec"], "v1.1"), "'spec'"),
        "spec V1": (put(["spec"], "V1"), "'spec'"),
        "competitor with a zero-width space": (put(["competitor"], "GRD\u200b"), "'competitor'"),
        "competitor with a right-to-left override": (put(["competitor"], "\u202eDRG"), "'competitor'"),
        "competitor NUL-terminated": (put(["competitor"], "GRD\x00"), "'competitor'"),
        "competitor trailing space": (put(["competitor"], "GRD "), "'competitor'"),
        "competitor OPT in Cyrillic letters": (
            put(["competitor"], "\u041e\u0420\u0422"),
            "imitates the registered",
        ),
        "competitor OPT in Greek letters": (
            put(["competitor"], "\u039f\u03a1\u03a4"),
            "imitates the registered",
        ),
        "competitor HaDMC with a Cyrillic a": (put(["competitor"], "H\u0430DMC"), "imitates the registered"),
        "competitor TD3 with a Cyrillic Ze for the 3": (
            put(["competitor"], "TD\u0417"),
            "imitates the registered",
        ),
        "version of another competitor (HaDMC 2.0)": (put(["version"], "2.0"), "'version'"),
        "version with a leading space": (put(["version"], " 1.0"), "'version'"),
        "version with a zero-width space": (put(["version"], "1.0\u200b"), "'version'"),
        "version with a newline under an unregistered name": (
            doc(lambda s: s.update(competitor="MyHeuristic", version="1\n0")),
            "'version'",
        ),
        "version with terminal escapes under an unregistered name": (
            doc(lambda s: s.update(competitor="MyHeuristic", version="\x1b[31m1")),
            "'version'",
        ),
        "version of 65 characters under an unregistered name": (
            doc(lambda s: s.update(competitor="MyHeuristic", version="1" * 65)),
            "'version'",
        ),
        "kind unknown (human)": (put(["kind"], "human"), "'kind'"),
        "kind in capitals": (put(["kind"], "Heuristic"), "'kind'"),
        "kind oracle for the heuristic GRD": (put(["kind"], "oracle"), "'kind'"),
        "kind missing under an unregistered name": (
            doc(lambda s: (s.update(competitor="MyHeuristic"), s.pop("kind"))),
            "'kind'",
        ),
        "knowledge lower than registered (none for GRD)": (put(["knowledge"], "none"), "'knowledge'"),
        "knowledge higher than registered (oracle for GRD)": (put(["knowledge"], "oracle"), "'knowledge'"),
        "knowledge in capitals": (put(["knowledge"], "Rules"), "'knowledge'"),
        "knowledge unknown": (put(["knowledge"], "omniscient"), "'knowledge'"),
        "budget in capitals": (put(["budget"], "CPU"), "'budget'"),
        "budget with a trailing space": (put(["budget"], "cpu "), "'budget'"),
        "seed 2**32": (put(["seed"], 2**32), "'seed'"),
        "seed 1.5": (put(["seed"], 1.5), "'seed'"),
        "seed 1e2 (a float in exponent form)": (token(["seed"], "1e2"), "'seed'"),
        "seed -0": (token(["seed"], "-0.0"), "'seed'"),
        "created a number": (put(["created"], 1766340000), "'created'"),
        "created nested 65 deep": (put(["created"], _nest(65)), "submission.created"),
        "env entry a list": (put(["env"], {"lr": [1e-3]}), "'env'"),
        "env entry 1e999": (env_token("1e999"), "submission.env.lr"),
        "train_distribution in capitals": (put(["train_distribution"], "Split"), "'train_distribution'"),
        "train_distribution with a trailing space": (
            put(["train_distribution"], "generator "),
            "'train_distribution'",
        ),
        "checkpoints upper-case hex": (put(["checkpoints"], {"SA1": "A" * 64}), "'checkpoints'"),
        "checkpoints 63 hex digits": (put(["checkpoints"], {"SA1": "0" * 63}), "'checkpoints'"),
        "checkpoints 65 hex digits": (put(["checkpoints"], {"SA1": "0" * 65}), "'checkpoints'"),
        "checkpoints sha with a trailing newline": (
            put(["checkpoints"], {"SA1": "0" * 64 + "\n"}),
            "'checkpoints'",
        ),
        "checkpoints sha null": (put(["checkpoints"], {"SA1": None}), "'checkpoints'"),
        "checkpoints sha in a list": (put(["checkpoints"], {"SA1": ["0" * 64]}), "'checkpoints'"),
        "checkpoints of a scenario without results": (
            put(["checkpoints"], {"SR1": "0" * 64}),
            "'checkpoints'",
        ),
        "checkpoints of an unknown scenario": (put(["checkpoints"], {"../SA1": "0" * 64}), "'checkpoints'"),
        "unknown key: a case variant of seed": (put(["Seed"], 3), "'Seed'"),
        "unknown key: competitor with a trailing space": (put(["competitor "], "OPT"), "'competitor '"),
        "unknown key: empty": (put([""], 1), "''"),
        "unknown key: a NUL": (put(["\x00"], 1), "'\\x00'"),
        # ------------------------------------------------------------- results entries
        "results an object keyed by scenario": (
            doc(lambda s: s.update(results={"SA1": s["results"][0]})),
            "'results'",
        ),
        "results[0] null": (put(["results", 0], None), "results[0]"),
        "results[0] a string": (put(["results", 0], "SA1"), "results[0]"),
        "results[0] a list": (doc(lambda s: s["results"].__setitem__(0, [s["results"][0]])), "results[0]"),
        "results[1] null after a valid one": (doc(lambda s: s["results"].append(None)), "results[1]"),
        "scenario missing": (drop(["results", 0, "scenario"]), "'scenario'"),
        "scenario null": (put(["results", 0, "scenario"], None), "'scenario'"),
        "scenario a number": (put(["results", 0, "scenario"], 1), "'scenario'"),
        "scenario lower case": (put(["results", 0, "scenario"], "sa1"), "scenario ('sa1')"),
        "scenario with a trailing space": (put(["results", 0, "scenario"], "SA1 "), "scenario ('SA1 ')"),
        "scenario a path escape": (put(["results", 0, "scenario"], "../../etc/passwd"), "scenario ("),
        "scenario of 10 kB": (put(["results", 0, "scenario"], "S" * 10_240), "scenario ("),
        "split missing": (drop(["results", 0, "split"]), "'split'"),
        "split a list": (put(["results", 0, "split"], ["test"]), "'split'"),
        "split unknown (val)": (put(["results", 0, "split"], "val"), "split ('val')"),
        "split in capitals": (put(["results", 0, "split"], "TEST"), "split ('TEST')"),
        "split train holding test deployments": (
            put(["results", 0, "split"], "train"),
            "unknown deployment ('SA1/test/000')",
        ),
        "a second split with no episodes": (
            doc(lambda s: s["results"].append({"scenario": "SA1", "split": "train", "episodes": []})),
            "results[1] (SA1/train)",
        ),
        "a second scenario with no episodes": (
            doc(lambda s: s["results"].append({"scenario": "SR1", "split": "test", "episodes": []})),
            "results[1] (SR1/test)",
        ),
        "episodes missing": (drop(["results", 0, "episodes"]), "'episodes'"),
        "episodes null": (put(["results", 0, "episodes"], None), "'episodes'"),
        "episodes an object": (put(["results", 0, "episodes"], {}), "'episodes'"),
        "episodes empty": (put(["results", 0, "episodes"], []), "50 deployment(s) missing"),
        "episode null": (put(EP, None), "episodes[0]"),
        "episode a list": (put(EP, []), "episodes[0]"),
        "episode a deployment id only": (put(EP, "SA1/test/000"), "episodes[0]"),
        "deployment_id missing": (drop([*EP, "deployment_id"]), "unknown deployment (None)"),
        "deployment_id a number": (put([*EP, "deployment_id"], 0), "unknown deployment (0)"),
        "deployment_id a list": (put([*EP, "deployment_id"], ["SA1/test/000"]), "unknown deployment (["),
        "deployment_id of another scenario": (
            put([*EP, "deployment_id"], "SR1/test/000"),
            "unknown deployment ('SR1/test/000')",
        ),
        "deployment_id a path escape": (
            put([*EP, "deployment_id"], "SA1/test/001/../000"),
            "unknown deployment ('SA1/test/001/../000')",
        ),
        "deployment_id an absolute path": (put([*EP, "deployment_id"], "/etc/passwd"), "unknown deployment"),
        "deployment_id unpadded": (
            put([*EP, "deployment_id"], "SA1/test/0"),
            "unknown deployment ('SA1/test/0')",
        ),
        "deployment_id lower case": (put([*EP, "deployment_id"], "sa1/test/000"), "unknown deployment"),
        "deployment_id with a trailing NUL": (
            put([*EP, "deployment_id"], "SA1/test/000\x00"),
            "unknown deployment",
        ),
        "deployment_id negative index": (put([*EP, "deployment_id"], "SA1/test/-01"), "unknown deployment"),
        "deployment_id of 10 kB": (
            put([*EP, "deployment_id"], "SA1/test/" + "0" * 10_240),
            "unknown deployment",
        ),
        "an episode missing and another doubled": (
            doc(lambda s: s["results"][0]["episodes"].__setitem__(0, s["results"][0]["episodes"][1])),
            "SA1/test/001 appears twice",
        ),
        # ------------------------------------------------------------- stages
        "stages missing": (drop([*EP, "stages"]), "stages (NoneType)"),
        "stages null": (put([*EP, "stages"], None), "stages (NoneType)"),
        "stages an object": (
            put([*EP, "stages"], {"0": {"drone_0": [1, 8.0], "charger_0": [0, 0.0]}}),
            "stages (dict)",
        ),
        "stages a string": (put([*EP, "stages"], "[]"), "stages (str)"),
        "stages a number": (put([*EP, "stages"], 14), "stages (int)"),
        "stage null": (put(STAGE, None), "stage 0"),
        "stage a list": (put(STAGE, [[1, 8.0], [0, 0.0]]), "stage 0"),
        "stage empty": (put(STAGE, {}), "stage 0"),
        "stage with an extra agent": (
            put(STAGE, {"drone_0": [1, 8.0], "charger_0": [0, 0.0], "drone_1": [1, 8.0]}),
            "stage 0",
        ),
        "stage with an extra key": (put([*STAGE, "note"], "hi"), "stage 0"),
        "stage of 10 kB": (put([*STAGE, "note"], "x" * 10_240), "stage 0"),
        "action null": (put(DRONE, None), "action of drone_0"),
        "action an object": (put(DRONE, {"a": 1, "tau": 8.0}), "action of drone_0"),
        "action a string": (put(DRONE, "1,8.0"), "action of drone_0"),
        "action a number": (put(DRONE, 1), "action of drone_0"),
        "action of one part": (put(DRONE, [1]), "action of drone_0"),
        "action of three parts": (put(DRONE, [1, 8.0, 0]), "action of drone_0"),
        "action empty": (put(DRONE, []), "action of drone_0"),
        "discrete a float": (put([*DRONE, 0], 1.0), "discrete action of drone_0"),
        "discrete a bool": (put([*DRONE, 0], True), "discrete action of drone_0"),
        "discrete a string": (put([*DRONE, 0], "1"), "discrete action of drone_0"),
        "discrete null": (put([*DRONE, 0], None), "discrete action of drone_0"),
        "discrete negative": (put([*DRONE, 0], -1), "discrete action of drone_0"),
        "discrete of the drone 2 (of 2)": (put([*DRONE, 0], 2), "discrete action of drone_0"),
        "discrete of the charger 4 (of 4)": (
            put([*STAGE, "charger_0", 0], 4),
            "discrete action of charger_0",
        ),
        "discrete of the charger negative": (
            put([*STAGE, "charger_0", 0], -1),
            "discrete action of charger_0",
        ),
        "discrete 2**64": (put([*DRONE, 0], 2**64), "discrete action of drone_0"),
        "time a string": (put([*DRONE, 1], "8.0"), "continuous action of drone_0"),
        "time null": (put([*DRONE, 1], None), "continuous action of drone_0"),
        "time a bool": (put([*DRONE, 1], True), "continuous action of drone_0"),
        "time an object": (put([*DRONE, 1], {"tau": 8.0}), "continuous action of drone_0"),
        "time a list of two": (put([*DRONE, 1], [8.0, 8.0]), "continuous action of drone_0"),
        "time a list of strings": (put([*DRONE, 1], ["8"]), "continuous action of drone_0"),
        "time NaN token": (token([*DRONE, 1], "NaN"), "drone_0[1]"),
        "time Infinity token": (token([*DRONE, 1], "Infinity"), "drone_0[1]"),
        "time 1e999": (token([*DRONE, 1], "1e999"), "drone_0[1]"),
        "time -1e999": (token([*DRONE, 1], "-1e999"), "drone_0[1]"),
        "charger time -Infinity token": (
            token([*CHARGER_STAGE, "charger_0", 1], "-Infinity"),
            "charger_0[1]",
        ),
        "charger time 1e999": (token([*CHARGER_STAGE, "charger_0", 1], "1e999"), "charger_0[1]"),
        "time negative (claims not recomputed)": (put([*DRONE, 1], -1.0), "SA1/test/000: claimed"),
        "time 1e308 (clipped to tau_max: only the re-run differs)": (put([*DRONE, 1], 1e308), "(stage 0 is"),
        "charger time -1e308 (clipped to 0: the trace then ends early)": (
            put([*CHARGER_STAGE, "charger_0", 1], -1e308),
            "SA1/test/000: malformed stages: stage 5: the episode already ended",
        ),
        "time negative, claims recomputed (the re-run differs)": (
            replayed(lambda s: set_at(s, [*DRONE, 1], -1.0)),
            "SA1/test/000: the trace is not what re-running GRD 1.0 gives (stage 0",
        ),
        "time 1e308, claims recomputed (the re-run differs)": (
            replayed(lambda s: set_at(s, [*DRONE, 1], 1e308)),
            "(stage 0",
        ),
        "time subnormal, claims recomputed (the re-run differs)": (
            replayed(lambda s: set_at(s, [*DRONE, 1], 5e-324)),
            "(stage 0",
        ),
        "time a one-element list (the re-run differs)": (
            replayed(lambda s: set_at(s, [*DRONE, 1], [8.0])),
            "(stage 0",
        ),
        "trace cut in half, claims recomputed (the re-run differs)": (
            replayed(
                lambda s: s["results"][0]["episodes"][0].update(
                    stages=s["results"][0]["episodes"][0]["stages"][:7]
                )
            ),
            "the submission has 7 stages, the re-run 14",
        ),
        "trace cut in half, claims kept": (
            doc(
                lambda s: s["results"][0]["episodes"][0].update(
                    stages=s["results"][0]["episodes"][0]["stages"][:7]
                )
            ),
            "SA1/test/000: claimed",
        ),
        "trace of another deployment": (
            doc(
                lambda s: s["results"][0]["episodes"][0].update(
                    stages=s["results"][0]["episodes"][1]["stages"]
                )
            ),
            "SA1/test/000",
        ),
        "trace reversed": (
            doc(lambda s: s["results"][0]["episodes"][0]["stages"].reverse()),
            "SA1/test/000",
        ),
        "a stage doubled": (
            doc(
                lambda s: s["results"][0]["episodes"][0]["stages"].insert(
                    0, s["results"][0]["episodes"][0]["stages"][0]
                )
            ),
            "SA1/test/000",
        ),
        "a stage nested 65 deep": (put([*DRONE, 1], _nest(60)), "nests deeper"),
        # ------------------------------------------------------------- metrics
        **{
            f"{m} off by 1e-6 relative": (_scale([*METRICS, m], 1 + 1e-6), f"claimed {m}")
            for m in (
                "utility",
                "total_time",
                "flight_time",
                "observing_time",
                "charging_time",
                "waiting_time",
            )
        },
        "objective off by 1e-8 relative (tolerance 1e-9)": (
            _scale([*METRICS, "objective"], 1 + 1e-8),
            "claimed objective",
        ),
        "objective negated": (_scale([*METRICS, "objective"], -1), "claimed objective"),
        "objective zero on a success": (put([*METRICS, "objective"], 0.0), "claimed objective"),
        "objective a string": (put([*METRICS, "objective"], "0.0028511644233892015"), "claimed objective"),
        "objective null": (put([*METRICS, "objective"], None), "claimed objective"),
        "objective in a list": (put([*METRICS, "objective"], [0.0028511644233892015]), "claimed objective"),
        "objective 1e999": (token([*METRICS, "objective"], "1e999"), "metrics.objective"),
        "charging_stops one more": (_add([*METRICS, "charging_stops"], 1), "claimed charging_stops"),
        "charging_stops a string": (put([*METRICS, "charging_stops"], "3"), "claimed charging_stops"),
        "charging_stops 3.5": (put([*METRICS, "charging_stops"], 3.5), "claimed charging_stops"),
        "stages count one more": (_add([*METRICS, "stages"], 1), "claimed stages"),
        "success 1 instead of true": (put([*METRICS, "success"], 1), "claimed success"),
        "success the string true": (put([*METRICS, "success"], "true"), "claimed success"),
        "success null": (put([*METRICS, "success"], None), "claimed success"),
        "success denied on a success": (_not([*METRICS, "success"]), "claimed success"),
        "failed claimed on a success": (_not([*METRICS, "failed"]), "claimed failed"),
        "truncated claimed on a success": (_not([*METRICS, "truncated"]), "claimed truncated"),
        "failure claimed on a success": (put([*METRICS, "failure"], "abandoned"), "claimed failure"),
        "metrics missing": (drop(METRICS), "'metrics'"),
        "metrics null": (put(METRICS, None), "'metrics'"),
        "metrics a list": (put(METRICS, [0.0028511644233892015, True]), "'metrics'"),
        "metrics empty": (put(METRICS, {}), "metrics ['objective'"),
        # ------------------------------------------------------------- file level
        "UTF-8 byte-order mark": (raw(lambda t: b"\xef\xbb\xbf" + t.encode()), "not valid JSON"),
        "UTF-16 with a byte-order mark": (raw(lambda t: t.encode("utf-16")), "not UTF-8"),
        "UTF-16-LE without a byte-order mark": (raw(lambda t: t.encode("utf-16-le")), "not valid JSON"),
        "UTF-32": (raw(lambda t: t.encode("utf-32")), "not UTF-8"),
        "gzip-compressed": (raw(lambda t: gzip.compress(t.encode(), mtime=0)), "not UTF-8"),
        "trailing garbage": (raw(lambda t: t + " garbage"), "not valid JSON (Extra data"),
        "two JSON documents": (raw(lambda t: t + "\n" + t), "not valid JSON (Extra data"),
        "a trailing NUL byte": (raw(lambda t: t + "\x00"), "not valid JSON (Extra data"),
        "truncated file": (raw(lambda t: t[: len(t) // 2]), "not valid JSON"),
        "empty file": (raw(lambda t: b""), "not valid JSON"),
        "whitespace only": (raw(lambda t: " \n\t "), "not valid JSON"),
        "the JSON null": (raw(lambda t: "null"), "must be a JSON object, got NoneType"),
        "a JSON string": (raw(lambda t: json.dumps(t)), "must be a JSON object, got str"),
        "a JSON number": (raw(lambda t: "42"), "must be a JSON object, got int"),
        "lower-case nan": (raw(lambda t: t.replace('"seed": 7', '"seed": nan')), "not valid JSON"),
        "JavaScript comment": (raw(lambda t: "// GRD\n" + t), "not valid JSON"),
        "trailing comma": (raw(lambda t: t[:-1] + ",}"), "not valid JSON"),
        "duplicate key: competitor (GRD, then OPT)": (
            raw(lambda t: t[:-1] + ', "competitor": "OPT"}'),
            "'competitor'",
        ),
        "duplicate key: seed": (raw(lambda t: t[:-1] + ', "seed": 0}'), "'seed'"),
        "duplicate key: results (the second empty)": (
            raw(lambda t: t[:-1] + ', "results": []}'),
            "'results'",
        ),
        "duplicate key: objective in a metrics object": (
            raw(lambda t: t.replace('"objective": ', '"objective": 1.0, "objective": ', 1)),
            "'objective'",
        ),
        "duplicate key: drone_0 in a stage": (
            raw(lambda t: t.replace('{"drone_0": ', '{"drone_0": [0, 0.0], "drone_0": ', 1)),
            "'drone_0'",
        ),
        "NaN token in a metric": (token([*METRICS, "total_time"], "NaN"), "metrics.total_time"),
        "-Infinity token in env": (env_token("-Infinity"), "submission.env.lr"),
        "nested 100,000 deep": (raw(lambda t: "[" * 100_000 + "]" * 100_000), "not valid JSON"),
        "competitor with a lone surrogate": (token(["competitor"], '"GRD\\ud800"'), "'competitor'"),
        "version with a lone surrogate": (token(["version"], '"1.0\\udfff"'), "'version'"),
        "deployment_id with a lone surrogate": (
            token([*EP, "deployment_id"], '"SA1/test/000\\ud800"'),
            "unknown deployment ('SA1/test/000\\ud800')",
        ),
        "unknown key: a lone surrogate": (
            raw(lambda t: t[:-1] + ', "\\ud800": 1}'),
            "'\\ud800' is not a known",
        ),
        "surrogate bytes (CESU-8) in a name": (
            raw(lambda t: t.encode().replace(b'"GRD"', b'"GRD\xed\xa0\x80"', 1)),
            "not UTF-8",
        ),
        "overlong UTF-8 for a slash": (
            raw(lambda t: t.encode().replace(b"SA1/test/000", b"SA1\xc0\xaftest/000", 1)),
            "not UTF-8",
        ),
    }
)


def _file_kind(build: Callable[[pathlib.Path], pathlib.Path], expect: str) -> tuple[Maker, str]:
    return (lambda text, tmp: build(tmp)), expect


def _symlink(target: str) -> Callable[[pathlib.Path], pathlib.Path]:
    def build(tmp: pathlib.Path) -> pathlib.Path:
        link = tmp / "link.json"
        link.symlink_to(target)
        return link

    return build


def _loop(tmp: pathlib.Path) -> pathlib.Path:
    (tmp / "a.json").symlink_to(tmp / "b.json")
    (tmp / "b.json").symlink_to(tmp / "a.json")
    return tmp / "a.json"


def _newline_name(text: str, tmp: pathlib.Path) -> pathlib.Path:
    path = tmp / "sub\nmitted.json"
    path.write_text(text.replace('"spec": "v1"', '"spec": "v2"', 1))
    return path


def _oversized_valid(tmp: pathlib.Path) -> pathlib.Path:
    """A file just over the size limit: a small JSON object, then NULs (sparse; refused on its size
    before it is read)."""
    path = tmp / "big.json"
    with open(path, "wb") as f:
        f.write(b'{"format": "drone-charger-marl/submission"}')
        f.truncate(MAX_SUBMISSION_BYTES + 1)
    return path


CASES.update(
    {
        "a directory": _file_kind(lambda tmp: tmp, "Is a directory"),
        "/dev/null": _file_kind(
            lambda tmp: pathlib.Path("/dev/null"), "not a regular file (a character device)"
        ),
        "a dangling symlink": _file_kind(_symlink("/nonexistent/sub.json"), "cannot be read"),
        "a symlink loop": _file_kind(_loop, "cannot be read"),
        "oversized, padded with NULs after valid JSON": _file_kind(_oversized_valid, "at most"),
        "a file name with a newline": (_newline_name, "refused '"),
    }
)


# ----------------------------------------------------------------------------------- learned
Argv = Callable[[str, pathlib.Path, pathlib.Path], list[str]]
"""(HaDMC's valid submission as JSON text, a scratch folder, its reference checkpoint) -> the
arguments after ``submit``."""


def _learned(
    edit: Callable[[dict], Any], ckpt_dir: Callable[[pathlib.Path, pathlib.Path], str] | None = None
) -> Argv:
    def argv(text: str, tmp: pathlib.Path, reference: pathlib.Path) -> list[str]:
        path = doc(edit)(text, tmp)
        return [str(path)] + (["--checkpoints", ckpt_dir(tmp, reference)] if ckpt_dir else [])

    return argv


def _with_reference(tmp: pathlib.Path, reference: pathlib.Path) -> str:
    folder = tmp / "ck"
    folder.mkdir()
    shutil.copy(reference, folder / "SA1.pt")
    return str(folder)


def _claims_empty_file(sub: dict) -> None:
    sub["checkpoints"] = {"SA1": hashlib.sha256(b"").hexdigest()}


def _with_empty_file(tmp: pathlib.Path, reference: pathlib.Path) -> str:
    folder = tmp / "ck"
    folder.mkdir()
    (folder / "SA1.pt").write_bytes(b"")
    return str(folder)


LEARNED: dict[str, tuple[Argv, str]] = {
    "learned: checkpoints empty under the registered HaDMC": (
        _learned(lambda s: s.update(checkpoints={})),
        "'checkpoints' has no sha256 for SA1",
    ),
    "learned: kind oracle for HaDMC": (_learned(lambda s: s.update(kind="oracle")), "'kind'"),
    "learned: knowledge features for HaDMC (registered none)": (
        _learned(lambda s: s.update(knowledge="features")),
        "'knowledge'",
    ),
    "learned: version 1.0 re-run from the checkpoints": (
        _learned(lambda s: s.update(version="1.0"), _with_reference),
        "'version'",
    ),
    "learned: --checkpoints names a file": (
        _learned(lambda s: None, lambda tmp, ref: str(ref)),
        "is not a directory",
    ),
    "learned: the claimed checkpoint is an empty file": (
        _learned(_claims_empty_file, _with_empty_file),
        "re-running HaDMC 2.0 from",
    ),
}


@pytest.fixture(scope="module")
def learned_text() -> str:
    return json.dumps(evaluate("HaDMC", ["SA1"], "test", progress=False))


@pytest.fixture(scope="module")
def reference() -> pathlib.Path:
    return pathlib.Path(get_competitor("HaDMC").resolve_checkpoint("SA1"))


# ----------------------------------------------------------------------------------- subprocess
def _fifo(tmp: pathlib.Path) -> list[str]:
    path = tmp / "fifo.json"
    os.mkfifo(path)
    return [str(path)]


def _dev_zero(tmp: pathlib.Path) -> list[str]:
    link = tmp / "zero.json"
    link.symlink_to("/dev/zero")
    return [str(link)]


SPECIAL_FILES: dict[str, tuple[Callable[[pathlib.Path], list[str]], str]] = {
    "a symlink to /dev/zero": (_dev_zero, "not a regular file (a character device)"),
    "a FIFO with no writer": (_fifo, "not a regular file (a FIFO)"),
}
"""Files that could block or never end: run in a subprocess with a timeout, so a regression fails
instead of hanging the suite."""


# ----------------------------------------------------------------------------------- tests
def test_the_unmutated_file_is_accepted(base_text, db, tmp_path, capsys):
    """The control: without a mutation the file is accepted, so each refusal below is the mutation's."""
    path = _write(tmp_path, base_text)
    assert main(["submit", str(path), "--db", str(db)]) == 0
    assert capsys.readouterr().out.startswith("accepted ")


def test_the_suite_holds_at_least_120_kinds():
    assert len(CASES) + len(LEARNED) + len(SPECIAL_FILES) >= 120


@pytest.mark.parametrize("case", list(CASES))
def test_hostile_submission_is_refused(case, base_text, db, tmp_path, capsys):
    make, expect = CASES[case]
    path = make(base_text, tmp_path)
    err = refused(["submit", str(path)], db, capsys)
    assert any(e in err for e in ((expect,) if isinstance(expect, str) else expect)), err


def test_the_unmutated_learned_file_is_accepted(learned_text, reference, db, tmp_path, capsys):
    path = _write(tmp_path, learned_text)
    ckdir = tmp_path / "ck"
    ckdir.mkdir()
    shutil.copy(reference, ckdir / "SA1.pt")
    assert main(["submit", str(path), "--db", str(db), "--checkpoints", str(ckdir)]) == 0
    assert "replayed + re-run" in capsys.readouterr().out


@pytest.mark.parametrize("case", list(LEARNED))
def test_hostile_learned_submission_is_refused(case, learned_text, reference, db, tmp_path, capsys):
    argv, expect = LEARNED[case]
    err = refused(["submit", *argv(learned_text, tmp_path, reference)], db, capsys)
    assert expect in err, err


@pytest.mark.parametrize("case", list(SPECIAL_FILES))
def test_special_files_are_refused_without_hanging(case, db, tmp_path):
    make, expect = SPECIAL_FILES[case]
    before = sha(db)
    proc = subprocess.run(
        [sys.executable, "-m", "leaderboard.cli", "submit", *make(tmp_path), "--db", str(db)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc
    assert len(proc.stderr.splitlines()) == 1 and proc.stderr.startswith("refused "), proc.stderr
    assert expect in proc.stderr and proc.stdout == ""
    assert sha(db) == before
