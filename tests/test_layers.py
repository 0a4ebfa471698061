"""The packages are layers whose imports only point down, read from the source (``ast``, every
import statement, lazy ones inside functions included), so a violation fails here before any
user meets it as a cycle or a slow, torch-importing ``import drone_charger_marl``:

    drone_charger_marl  <  baselines, hadmc  <  leaderboard

- the env imports none of the others;
- ``baselines`` imports no ``hadmc`` and no ``leaderboard``; ``baselines.common`` (the learners'
  shared code) imports only itself and the env;
- ``hadmc`` imports no ``leaderboard`` and of ``baselines`` only ``baselines.common``;
- no learner (``hadmc``, ``baselines`` outside its heuristics) imports a heuristic or the
  optimum (``baselines.grd``, ``baselines.grd_ed``, ``baselines.optimal``);
- the referee (``leaderboard.submission``, ``verify``, ``store``, ``scores``, ``table`` and the
  ``ranking`` the table is made of) imports only the env and itself: no registry, no learner;
- the registry (``leaderboard.competitors``) is imported by the commands, the sweep and
  evaluation only;
- no two modules import each other, directly or around a loop.

Subprocess checks then confirm the costs these rules buy: ``import drone_charger_marl`` and
the referee import no torch.
"""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
PACKAGES = ("drone_charger_marl", "baselines", "hadmc", "leaderboard")
LAYER = {"drone_charger_marl": 0, "baselines": 1, "hadmc": 1, "leaderboard": 2}
HEURISTICS = ("baselines.grd", "baselines.grd_ed", "baselines.optimal")
"""The hand-written competitors and the optimum; ``baselines.heuristics`` lists them."""
REFEREE = tuple(f"leaderboard.{m}" for m in ("submission", "verify", "store", "scores", "table", "ranking"))
REGISTRY = "leaderboard.competitors"
REGISTRY_USERS = tuple(
    f"leaderboard.{m}" for m in ("cli", "commands", "arguments", "sweep", "evaluation", "reproduce")
)
"""The commands (and ``arguments``' ``name_list``), the sweep with the reproduction built on it,
and evaluation."""


def module_name(path: pathlib.Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def source_modules() -> dict[str, pathlib.Path]:
    """Every module of the four packages, by dotted name."""
    return {module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


MODULES = source_modules()


def imports_of(name: str, path: pathlib.Path) -> set[str]:
    """The first-party modules ``name`` imports anywhere in its source; ``from pkg import mod`` is
    ``pkg.mod`` when ``mod`` is a module, else ``pkg``."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: resolve against the importing package
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
        else:
            continue
        found.update(t for t in targets if t.split(".")[0] in LAYER)
    found.discard(name)
    return found


GRAPH = {name: imports_of(name, path) for name, path in MODULES.items()}


def is_under(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def upward_or_sideways(importer: str, imported: str) -> str | None:
    """Why ``importer`` may not import ``imported``, or None."""
    low, high = importer.split(".")[0], imported.split(".")[0]
    if LAYER[high] > LAYER[low]:
        return f"{high} is above {low}"
    if low == "hadmc" and high == "baselines" and not is_under(imported, "baselines.common"):
        return "hadmc may import baselines.common only, no competitor module of baselines"
    if low == "baselines" and high == "hadmc":
        return "baselines and hadmc are one layer: baselines imports no hadmc"
    if (
        is_under(importer, "baselines.common")
        and high == "baselines"
        and not is_under(imported, "baselines.common")
    ):
        return "baselines.common is shared by every learner: it imports no competitor module"
    return None


def learner_imports_heuristic(importer: str, imported: str) -> bool:
    is_learner = importer.split(".")[0] in ("hadmc", "baselines") and not any(
        is_under(importer, h) for h in (*HEURISTICS, "baselines.heuristics")
    )
    return is_learner and any(is_under(imported, h) for h in HEURISTICS)


def test_the_walk_sees_every_package_and_resolves_submodules():
    assert {m.split(".")[0] for m in MODULES} == set(PACKAGES)
    assert "leaderboard.commands" in GRAPH["leaderboard.cli"]  # `from leaderboard import commands`
    assert REGISTRY in GRAPH["leaderboard.evaluation"]


def test_imports_only_point_down():
    bad = [
        f"{importer} imports {imported}: {why}"
        for importer, targets in sorted(GRAPH.items())
        for imported in sorted(targets)
        if (why := upward_or_sideways(importer, imported))
    ]
    assert not bad, "\n".join(bad)


def test_no_learner_imports_a_heuristic():
    bad = [
        f"{importer} imports {imported}"
        for importer, targets in sorted(GRAPH.items())
        for imported in sorted(targets)
        if learner_imports_heuristic(importer, imported)
    ]
    assert not bad, "\n".join(bad)


def test_the_referee_imports_only_the_env_and_itself():
    assert all(m in MODULES for m in REFEREE)
    bad = [
        f"{importer} imports {imported}"
        for importer in REFEREE
        for imported in sorted(GRAPH[importer])
        if not (is_under(imported, "drone_charger_marl") or imported in REFEREE)
    ]
    assert not bad, "\n".join(bad)


def test_only_the_commands_the_sweep_and_evaluation_import_the_registry():
    importers = sorted(m for m, targets in GRAPH.items() if REGISTRY in targets)
    assert importers and set(importers) <= set(REGISTRY_USERS), importers


def test_no_import_cycles():
    """Tarjan's strongly connected components over the import graph; each one of size > 1 is a
    cycle (``drone_charger_marl.cli`` <-> ``leaderboard.commands`` was one)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in GRAPH.get(v, ()):
            if w not in GRAPH:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    assert not cycles, cycles


def test_a_rule_breaker_is_caught():
    """The checks fail on the imports they forbid (the walk's rules, not only today's code)."""
    assert upward_or_sideways("drone_charger_marl.episodes", "leaderboard.cli")
    assert upward_or_sideways("hadmc.trainer", "baselines.sb3_agents")
    assert upward_or_sideways("baselines.hyar.agent", "hadmc.networks")
    assert upward_or_sideways("baselines.common.loop", "baselines.ppo.train")
    assert upward_or_sideways("hadmc.agent", "baselines.common.td3") is None
    assert learner_imports_heuristic("baselines.common.loop", "baselines.grd_ed")
    assert learner_imports_heuristic("hadmc.trainer", "baselines.optimal.dp")
    assert not learner_imports_heuristic("baselines.optimal.milp", "baselines.grd_ed")


def _modules_after_import(code: str) -> set[str]:
    """The top-level names in ``sys.modules`` after ``code`` runs in a fresh interpreter."""
    probe = f"{code}\nimport sys\nprint(' '.join(sorted(sys.modules)))"
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT, check=True)
    return set(res.stdout.split())


@pytest.mark.parametrize(
    "code",
    [
        "import drone_charger_marl",
        "import drone_charger_marl.protocol, drone_charger_marl.standard_set",
        "import leaderboard.submission, leaderboard.verify, leaderboard.store, leaderboard.table",
    ],
)
def test_the_env_and_the_referee_import_no_torch_and_no_learner(code):
    loaded = _modules_after_import(code)
    forbidden = {"torch", "stable_baselines3", "sb3_contrib", "baselines", "hadmc", REGISTRY}
    assert not loaded & forbidden, sorted(loaded & forbidden)


def test_importing_the_registry_registers_nothing_until_first_use():
    loaded = _modules_after_import("import leaderboard.competitors as r\nassert 'COMPETITORS' not in vars(r)")
    assert not loaded & {"baselines", "hadmc", "torch"}, sorted(loaded & {"baselines", "hadmc", "torch"})
    names = _modules_after_import(
        "from leaderboard.competitors import competitor_names\nprint(*competitor_names())"
    )
    assert {"GRD", "OPT", "GRD-ED", "HaDMC", "DQN", "HyAR"} <= names
    assert "torch" not in names  # building the list imports no learner's model either
