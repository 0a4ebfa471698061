"""Training logs: TensorBoard scalars and a CSV file with the same namespaced keys.

Keys must start with ``charts/``, ``losses/`` or ``eval/`` (CleanRL's convention). The CSV is
long-format (``step,key,value``) so that any key can appear at any step. On resume, rows
and TensorBoard events after the checkpoint's step are dropped, since that work is redone.
"""

from __future__ import annotations

import csv
import pathlib
from collections.abc import Mapping

from torch.utils.tensorboard import SummaryWriter

from drone_charger_marl.errors import ConfigError

NAMESPACES = ("charts/", "losses/", "eval/")


class RunLogger:
    """Writes ``out_dir/metrics.csv`` and TensorBoard events under ``out_dir/tb``."""

    def __init__(self, out_dir: str | pathlib.Path, resume_step: int | None = None) -> None:
        self.out_dir = pathlib.Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.csv_path = self.out_dir / "metrics.csv"
        if resume_step is not None and self.csv_path.exists():
            self._truncate_csv(resume_step)
        else:
            with open(self.csv_path, "w", newline="") as f:
                csv.writer(f).writerow(["step", "key", "value"])
        self._csv = open(self.csv_path, "a", newline="")  # noqa: SIM115 (closed in close())
        self._writer = csv.writer(self._csv)
        self.tb = SummaryWriter(log_dir=str(self.out_dir / "tb"), purge_step=resume_step)

    def _truncate_csv(self, step: int) -> None:
        with open(self.csv_path, newline="") as f:
            rows = list(csv.reader(f))
        kept = [rows[0]] + [r for r in rows[1:] if len(r) == 3 and r[0].isdigit() and int(r[0]) <= step]
        with open(self.csv_path, "w", newline="") as f:
            csv.writer(f).writerows(kept)

    def log(self, step: int, scalars: Mapping[str, float]) -> None:
        for key, value in scalars.items():
            if not key.startswith(NAMESPACES):
                raise ConfigError(f"log key ({key!r}) must start with one of {NAMESPACES}.")
            self.tb.add_scalar(key, float(value), step)
            self._writer.writerow([step, key, repr(float(value))])

    def flush(self) -> None:
        self._csv.flush()
        self.tb.flush()

    def close(self) -> None:
        self.flush()
        self._csv.close()
        self.tb.close()
