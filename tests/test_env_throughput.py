"""``benchmarks/env_throughput.py`` loads whichever ``simple_spread_vN`` the installed mpe2 has."""

from __future__ import annotations

import importlib.util
import pathlib

import pytest

BENCHMARK = pathlib.Path(__file__).resolve().parent.parent / "benchmarks" / "env_throughput.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("env_throughput", BENCHMARK)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_installed_mpe2_gives_a_simple_spread_env(bench):
    module = bench.latest_env_module("mpe2", "simple_spread")
    assert module.__name__.startswith("mpe2.simple_spread_v")
    env = module.parallel_env(max_cycles=2)
    env.reset(seed=0)
    assert env.possible_agents


def test_the_highest_version_wins_by_number_and_a_missing_env_is_named(bench, tmp_path, monkeypatch):
    pkg = tmp_path / "fake_mpe_pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    for name in ("simple_spread_v3", "simple_spread_v10", "simple_spread_v9", "simple_spreader_v99"):
        (pkg / f"{name}.py").write_text(f"NAME = {name!r}\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert bench.latest_env_module("fake_mpe_pkg", "simple_spread").NAME == "simple_spread_v10"
    with pytest.raises(ModuleNotFoundError, match=r"env \('simple_tag'\) has no simple_tag_vN module"):
        bench.latest_env_module("fake_mpe_pkg", "simple_tag")
