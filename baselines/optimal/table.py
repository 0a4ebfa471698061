"""Write ``drone_charger_marl/data/optima.json``: OPT's objective of every standard deployment.

Run ``python -m baselines.optimal.table`` after any change that could move an optimum (and
bump the SPEC version if it did). Every entry is certified (Dinkelbach gap <= 1e-12) and its
schedule replayed in the reference simulator by ``solve``.
"""

from __future__ import annotations

import argparse
import json

from baselines.optimal import solve
from drone_charger_marl import constants as C
from drone_charger_marl.optima import OPTIMA_FILE
from drone_charger_marl.standard_set import load_deployments


def compute_optima() -> dict[str, float]:
    """Solve every standard deployment (train and test of every scenario)."""
    return {
        d.id: solve(d).objective
        for s in C.SCENARIOS
        for split in C.SPLITS
        for d in load_deployments(s, split)
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(OPTIMA_FILE), help="file to write")
    args = parser.parse_args(argv)
    doc = {"spec": C.SPEC_VERSION, "optima": compute_optima()}
    with open(args.out, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    print(f"wrote {len(doc['optima'])} optima to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
