"""Did two training runs learn the same thing? Their logged metrics compared, key by key.

A change meant to leave training alone (evaluating more often, a refactor, another tree) should log
the same losses and episode metrics to the last digit. This reads both runs' ``metrics.csv``
(``step,key,value``; a resumed run's repeated rows count once, the last one) and compares every
(step, key) that both logged, except wall-clock speeds (``charts/steps_per_second``). The
held-out objective is compared only at the steps both runs evaluated; the command also prints
each run's best held-out objective and the step it came from, since that is the policy it ships.

    python experiments/same_training.py runs/alr1e4/HaDMC/SA4/seed1 runs/eval1k/HaDMC/SA4/seed1
"""

from __future__ import annotations

import argparse
import csv
import math
import pathlib
from dataclasses import dataclass

from drone_charger_marl.errors import ConfigError

IGNORED = frozenset({"charts/steps_per_second"})
"""Keys that measure the machine, not the learner."""

OBJECTIVE = "eval/objective"


def read_metrics(run: str | pathlib.Path) -> dict[tuple[int, str], float]:
    """(step, key) -> value of ``run/metrics.csv``; a (step, key) logged twice keeps its last value."""
    path = pathlib.Path(run) / "metrics.csv"
    if not path.is_file():
        raise ConfigError(f"run ({str(run)!r}) has no metrics.csv; pass a `dcmarl train --out` folder.")
    with path.open(newline="") as f:
        rows = csv.reader(f)
        header = next(rows, None)
        if header != ["step", "key", "value"]:
            raise ConfigError(f"{path} starts with {header!r}, not ['step', 'key', 'value'].")
        return {(int(step), key): float(value) for step, key, value in rows}


@dataclass(frozen=True)
class Comparison:
    compared: int
    """(step, key) pairs logged by both runs and compared."""
    mismatches: list[tuple[int, str, float, float]]
    """(step, key, value in a, value in b) where they differ, in step order."""
    last_step: int
    """The last step both runs logged."""


def compare(a: dict[tuple[int, str], float], b: dict[tuple[int, str], float]) -> Comparison:
    """Every (step, key) in both except ``IGNORED``, equal to the last digit (NaN equals NaN)."""
    common = sorted(k for k in a.keys() & b.keys() if k[1] not in IGNORED)
    differ = [
        (step, key, a[step, key], b[step, key])
        for step, key in common
        if not (a[step, key] == b[step, key] or (math.isnan(a[step, key]) and math.isnan(b[step, key])))
    ]
    return Comparison(len(common), differ, common[-1][0] if common else 0)


def best_objective(metrics: dict[tuple[int, str], float]) -> tuple[int, float]:
    """(step, value) of the first highest held-out objective: the policy the trainer keeps."""
    evals = sorted((step, v) for (step, key), v in metrics.items() if key == OBJECTIVE)
    if not evals:
        raise ConfigError(f"the run logged no {OBJECTIVE}; it has not reached its first evaluation.")
    return max(evals, key=lambda sv: (sv[1], -sv[0]))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("run_a")
    parser.add_argument("run_b")
    parser.add_argument("--show", type=int, default=5, help="mismatches to print (default 5)")
    args = parser.parse_args(argv)
    a, b = read_metrics(args.run_a), read_metrics(args.run_b)
    result = compare(a, b)
    verdict = "identical" if not result.mismatches else f"{len(result.mismatches)} differ"
    print(f"{result.compared} (step, key) pairs compared up to step {result.last_step}: {verdict}")
    for step, key, va, vb in result.mismatches[: args.show]:
        print(f"  step {step} {key}: {va!r} vs {vb!r}")
    for name, metrics in ((args.run_a, a), (args.run_b, b)):
        step, value = best_objective(metrics)
        evaluations = sum(1 for _, key in metrics if key == OBJECTIVE)
        print(f"{name}: best held-out objective {value:.6f} at step {step} ({evaluations} evaluations)")


if __name__ == "__main__":
    main()
