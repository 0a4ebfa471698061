"""docs/plugins.md's "add your algorithm" guide runs as written: each example's files are the
page's code blocks (found by their ``<!-- guide:NAME/FILE -->`` markers, so the page and this test
cannot drift), written into a fresh folder, pip-installed into a private ``--target`` folder of the test (no deps, no
build isolation) that only the page's commands see (``PYTHONPATH``), then those commands run in a
subprocess. The interpreter's own site-packages is never touched, so trainings or tests running
beside this one never see a half-installed plugin."""

from __future__ import annotations

import json
import os
import pathlib
import re
import subprocess
import sys

import pytest

DOC = pathlib.Path(__file__).resolve().parent.parent / "docs" / "plugins.md"
BLOCK = re.compile(r"<!-- guide:(?P<example>[\w-]+)/(?P<file>[\w.-]+) -->\n```\w*\n(?P<body>.*?)```", re.S)


def guide(example: str) -> dict[str, str]:
    """file name -> text of the example's blocks; ``commands`` is the shell block."""
    blocks = {m["file"]: m["body"] for m in BLOCK.finditer(DOC.read_text()) if m["example"] == example}
    assert {"pyproject.toml", "commands"} <= set(blocks), (example, sorted(blocks))
    return blocks


def run_guide(example: str, tmp_path: pathlib.Path) -> subprocess.CompletedProcess:
    """Write the example, install it, run its commands (``pip install --target`` as the test's install;
    ``dcmarl`` as this interpreter's ``leaderboard.cli``; the store in ``tmp_path``)."""
    blocks = guide(example)
    folder = tmp_path / example
    folder.mkdir()
    for name, text in blocks.items():
        if name != "commands":
            (folder / name).write_text(text)
    lines = blocks["commands"].replace("\\\n", " ").splitlines()
    assert lines[0].strip() == "pip install -e .", "the guide installs the plugin first"
    script = "\n".join(line for line in lines[1:] if line.strip())
    site = tmp_path / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "--target",
            str(site),
            str(folder),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    repo = pathlib.Path(__file__).resolve().parent.parent
    env = {
        **os.environ,
        "DCMARL_DB": str(tmp_path / "lb.sqlite"),
        "PY": sys.executable,
        "OMP_NUM_THREADS": "1",
        "PYTHONPATH": os.pathsep.join([str(site), str(repo), os.environ.get("PYTHONPATH", "")]),
    }
    shell = 'dcmarl() { "$PY" -m leaderboard.cli "$@"; }\nset -euo pipefail\n' + script
    res = subprocess.run(["bash", "-c", shell], cwd=folder, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    return res


def board_row(out: str, name: str) -> list[str]:
    line = next(ln for ln in out.splitlines() if ln.startswith("|") and f" {name} " in ln)
    return [c.strip() for c in line.strip("|").split("|")]


def test_heuristic_plugin_guide_runs_as_written(tmp_path: pathlib.Path) -> None:
    res = run_guide("nearest", tmp_path)
    assert "Nearest SA1/test: mean objective" in res.stdout and "success 50/50" in res.stdout
    assert "accepted nearest.json" in res.stdout
    row = board_row(res.stdout, "Nearest")
    assert "heuristic" in row and "rules" in row
    sub = json.loads((tmp_path / "nearest" / "nearest.json").read_text())
    assert sub["competitor"] == "Nearest" and sub["knowledge"] == "rules" and sub["budget"] is None


def test_learned_plugin_guide_runs_as_written(tmp_path: pathlib.Path) -> None:
    res = run_guide("tausearch", tmp_path)
    assert "TauSearch SA1 seed 0: wrote runs/TauSearch/SA1/policy.json" in res.stdout
    saved = json.loads((tmp_path / "tausearch" / "runs" / "TauSearch" / "SA1" / "policy.json").read_text())
    assert saved["env_steps"] <= 2_000  # the smoke budget
    assert "accepted tausearch.json" in res.stdout
    row = board_row(res.stdout, "TauSearch")
    assert {"learned", "none", "smoke"} <= set(row)


@pytest.mark.parametrize("example", ["nearest", "tausearch"])
def test_guide_plugins_are_complete_modules(example: str) -> None:
    """Each module block compiles and the entry point names an object it defines."""
    blocks = guide(example)
    module, obj = re.search(r'^\w[\w-]* = "(\w+):(\w+)"', blocks["pyproject.toml"], re.M).groups()
    source = blocks[f"{module}.py"]
    compile(source, f"{module}.py", "exec")
    assert re.search(rf"^{obj} = Competitor\(", source, re.M)
    assert 'knowledge="' in source and "def make_policy(scenario, checkpoint)" in source
