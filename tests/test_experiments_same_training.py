"""experiments/same_training.py: two runs' logged metrics compared key by key."""

from __future__ import annotations

import pytest

from drone_charger_marl.errors import ConfigError
from experiments.same_training import best_objective, compare, main, read_metrics


def write_run(folder, rows) -> str:
    folder.mkdir()
    lines = ["step,key,value"] + [f"{s},{k},{v!r}" for s, k, v in rows]
    (folder / "metrics.csv").write_text("\n".join(lines) + "\n")
    return str(folder)


BASE = [
    (1000, "losses/critic", 0.5),
    (1000, "charts/steps_per_second", 30.0),
    (2000, "eval/objective", 0.0009),
    (2000, "losses/critic", 0.25),
    (4000, "eval/objective", 0.0011),
]


def test_equal_runs_compare_identical_and_machine_speed_is_ignored(tmp_path, capsys) -> None:
    a = write_run(tmp_path / "a", BASE)
    # the same learner evaluated more often (an extra evaluation at 3000), on a slower machine,
    # and resumed after 2000 (the rows after the checkpoint logged twice)
    b_rows = [(1000, "charts/steps_per_second", 12.0)] + [
        r for r in BASE if r[1] != "charts/steps_per_second"
    ]
    b_rows += [(2000, "losses/critic", 0.25), (3000, "eval/objective", 0.0013)]
    b = write_run(tmp_path / "b", b_rows)
    result = compare(read_metrics(a), read_metrics(b))
    assert (result.compared, result.mismatches, result.last_step) == (4, [], 4000)
    assert best_objective(read_metrics(b)) == (3000, 0.0013)
    main([a, b])
    out = capsys.readouterr().out
    assert "4 (step, key) pairs compared up to step 4000: identical" in out
    assert "best held-out objective 0.001100 at step 4000 (2 evaluations)" in out
    assert "best held-out objective 0.001300 at step 3000 (3 evaluations)" in out


def test_a_changed_value_is_named_with_both_values(tmp_path, capsys) -> None:
    a = write_run(tmp_path / "a", BASE)
    b = write_run(
        tmp_path / "b", [(s, k, v + 1e-12 if k == "losses/critic" and s == 2000 else v) for s, k, v in BASE]
    )
    result = compare(read_metrics(a), read_metrics(b))
    assert [(s, k) for s, k, _, _ in result.mismatches] == [(2000, "losses/critic")]
    main([a, b])
    assert "1 differ" in capsys.readouterr().out


def test_the_first_of_equal_best_objectives_is_the_kept_policy(tmp_path) -> None:
    run = write_run(tmp_path / "a", [(5000, "eval/objective", 0.002), (10000, "eval/objective", 0.002)])
    assert best_objective(read_metrics(run)) == (5000, 0.002)


def test_missing_or_foreign_files_and_runs_without_evaluations_are_refused(tmp_path) -> None:
    with pytest.raises(ConfigError, match=r"run \('.*nowhere'\) has no metrics.csv"):
        read_metrics(tmp_path / "nowhere")
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "metrics.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ConfigError, match=r"starts with \['a', 'b'\], not \['step', 'key', 'value'\]"):
        read_metrics(tmp_path / "foreign")
    early = write_run(tmp_path / "early", [(1000, "losses/critic", 0.5)])
    with pytest.raises(ConfigError, match="logged no eval/objective"):
        best_objective(read_metrics(early))
