"""Sweeps: train -> evaluate -> submit for every (competitor, scenario, seed) cell.

Cells run in workers (a local process pool, or Ray tasks on ``ray.init(address=...)``, so a
cluster runs the identical command); the driver alone verifies and writes the store, as
results arrive. A cell is finished when its submission file exists and is in the store;
rerunning a sweep skips finished cells (resumable), and a cell whose file exists but did
not reach the store is only verified and submitted again. The driver verifies a cell as
``dcmarl submit --checkpoints`` does: replayed, then re-run (a learned cell from the checkpoint
its evaluation used), so sweep cells are "replayed + re-run". A cell whose folder holds an
earlier training attempt (interrupted, or finished without a submission) calls ``train`` with
``TrainOptions(resume=True)``: the run continues from its checkpoint, and a finished run
returns at once (a plugin that cannot resume decides itself, e.g. starts over).
With ``train=False`` no learned cell runs: those without a submission file are reported as
"missing" (a report from what has finished so far, while trainings run elsewhere).

Layout of ``out_dir``: ``{competitor}/{budget}/{scenario}/seed{seed}/`` holding what
``train`` writes (checkpoints) and ``submission.json``.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import multiprocessing
import pathlib
import re
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from tqdm.auto import tqdm

from drone_charger_marl.errors import CheckpointError, ConfigError, SubmissionError
from drone_charger_marl.protocol import Competitor, TrainOptions, get_budget
from drone_charger_marl.standard_set import check_scenario
from leaderboard.competitors import get_competitor, registry
from leaderboard.evaluation import evaluate, own_checkpoint_files, rerun_registered
from leaderboard.store import Store
from leaderboard.submission import read_submission, write_submission
from leaderboard.verify import verify_submission

BACKENDS = ("local", "ray")
SUBMISSION_FILE = "submission.json"


@dataclasses.dataclass(frozen=True)
class SweepCell:
    """One unit of a sweep: train (learned only) and evaluate on the test split."""

    competitor: str
    scenario: str
    seed: int
    budget: str | None
    """Training budget name; None for competitors that do not train."""

    def directory(self, out_dir: pathlib.Path) -> pathlib.Path:
        return out_dir / self.competitor / (self.budget or "untrained") / self.scenario / f"seed{self.seed}"

    def label(self) -> str:
        return f"{self.competitor}/{self.budget or '-'}/{self.scenario}/seed{self.seed}"


@dataclasses.dataclass(frozen=True)
class CellOutcome:
    cell: SweepCell
    status: str
    """"stored", "skipped" (finished before), "duplicate", "failed" or "missing" (``train=False``)."""
    detail: str = ""


def plan_cells(
    competitors: Sequence[Competitor], scenarios: Sequence[str], seeds: Sequence[int], budget: str
) -> list[SweepCell]:
    """Every cell of the sweep, in a stable order. Non-learned competitors get budget None."""
    get_budget(budget)
    if not competitors or not scenarios or not seeds:
        raise ConfigError(
            f"a sweep needs competitors ({len(competitors)}), scenarios ({len(scenarios)}) and seeds ({len(seeds)})."
        )
    for c in competitors:
        if c.is_learned and c.train is None:
            raise ConfigError(f"competitor {c.name!r} is learned but gives no train(); it cannot be swept.")
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int):
            raise ConfigError(f"seed ({s!r}) must be an integer.")
    return [
        SweepCell(c.name, check_scenario(s), seed, budget if c.is_learned else None)
        for c in competitors
        for s in scenarios
        for seed in seeds
    ]


def run_cell(competitor: Competitor, cell: SweepCell, out_dir: str) -> str:
    """Train (if learned) and evaluate one cell in a worker; the submission file's path."""
    cdir = cell.directory(pathlib.Path(out_dir))
    cdir.mkdir(parents=True, exist_ok=True)
    checkpoint = None
    if competitor.is_learned:
        if competitor.train is None or cell.budget is None:
            raise CheckpointError(f"cell {cell.label()}: learned competitor without train() or budget.")
        # an interrupted or finished earlier attempt is continued, never redone
        options = TrainOptions(progress=False, resume=_holds_training(cdir))
        checkpoint = str(competitor.train(cell.scenario, get_budget(cell.budget), cell.seed, cdir, options))
    sub = evaluate(
        competitor,
        [cell.scenario],
        "test",
        seed=cell.seed,
        checkpoint=checkpoint,
        budget=cell.budget,
        progress=False,
    )
    path = cdir / SUBMISSION_FILE
    write_submission(sub, path)
    return str(path)


def _holds_training(cdir: pathlib.Path) -> bool:
    """Whether a cell folder holds files of an earlier training attempt (not only our own logs)."""
    return any(p.name != SUBMISSION_FILE for p in cdir.iterdir())


def _submit_file(
    store: Store, cell: SweepCell, path: pathlib.Path, competitors: dict[str, Competitor] | None = None
) -> CellOutcome:
    """Verify a cell's file and store it. The sweep evaluated it itself, so it is re-run as
    ``dcmarl submit`` re-runs a registered name: from the checkpoint files the file's results name
    (``own_checkpoint_files``), with the sweep's own ``competitors`` counted as registered (the
    registry's entry wins a name both hold)."""
    registered = {**(competitors or {}), **registry()}
    try:
        sub = read_submission(path)
        verified = verify_submission(sub, registered=registered)
        if store.has_digest(verified.digest):
            return CellOutcome(cell, "duplicate", "already in the store")
        verified = rerun_registered(
            verified, registered=registered, checkpoint_files=own_checkpoint_files(sub)
        )
        store.add(verified)
    except SubmissionError as e:
        return CellOutcome(cell, "failed", f"refused: {e}")
    return CellOutcome(cell, "stored", str(path))


def _finished(store: Store, path: pathlib.Path) -> bool:
    """Whether the cell's file is in the store (by digest: no registry rule is needed to tell, so
    a file stored before a rule was added still counts as finished)."""
    if not path.exists():
        return False
    try:
        return store.has_digest(verify_submission(read_submission(path)).digest)
    except SubmissionError:
        return False


def _local_runner(
    workers: int,
) -> Callable[[list[tuple[Competitor, SweepCell, str]]], Iterable[tuple[SweepCell, Any]]]:
    def run(jobs: list[tuple[Competitor, SweepCell, str]]) -> Iterable[tuple[SweepCell, Any]]:
        ctx = multiprocessing.get_context("spawn")  # no forked torch/Ray state in workers
        with concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futures = {pool.submit(run_cell, *job): job[1] for job in jobs}
            for fut in concurrent.futures.as_completed(futures):
                try:
                    yield futures[fut], fut.result()
                except Exception as e:  # a failing cell must not stop the others
                    yield futures[fut], e

    return run


def _ray_runner(
    address: str | None, runtime_env: dict[str, Any] | None
) -> Callable[[list[tuple[Competitor, SweepCell, str]]], Iterable[tuple[SweepCell, Any]]]:
    def run(jobs: list[tuple[Competitor, SweepCell, str]]) -> Iterable[tuple[SweepCell, Any]]:
        import ray

        if not ray.is_initialized():
            ray.init(address=address, runtime_env=runtime_env, include_dashboard=False, log_to_driver=False)
        remote = ray.remote(num_cpus=1, max_retries=0)(run_cell)
        pending = {remote.remote(*job): job[1] for job in jobs}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                cell = pending.pop(ref)
                try:
                    yield cell, ray.get(ref)
                except Exception as e:  # RayTaskError wraps the cell's exception
                    yield cell, e

    return run


def _last_line(error: BaseException) -> str:
    """The exception's own last line (Ray wraps it in a multi-line traceback with colours)."""
    lines = [ln.strip() for ln in re.sub(r"\x1b\[[0-9;]*m", "", str(error)).splitlines() if ln.strip()]
    return lines[-1] if lines else type(error).__name__


def run_sweep(
    competitors: Sequence[str | Competitor],
    scenarios: Sequence[str],
    seeds: Sequence[int],
    budget: str,
    *,
    out_dir: str | pathlib.Path,
    store: Store,
    backend: str = "local",
    address: str | None = None,
    workers: int = 2,
    runtime_env: dict[str, Any] | None = None,
    progress: bool = True,
    train: bool = True,
) -> list[CellOutcome]:
    """Run every unfinished cell and submit its result; one outcome per cell.

    Args:
        competitors: names (or ``Competitor`` objects, e.g. unregistered ones).
        scenarios: scenario names.
        seeds: training (and evaluation) seeds, >= 3 for learned competitors on the leaderboard.
        budget: training budget name (``smoke``, ``cpu``, ``paper``).
        out_dir: where cells write checkpoints and submission files.
        store: the leaderboard store that receives each cell's submission.
        backend: ``local`` (process pool of ``workers``) or ``ray`` (Ray tasks).
        address: Ray cluster address (``ray`` backend; None starts or joins a local Ray).
        workers: processes of the local pool.
        runtime_env: Ray runtime environment, when this call starts Ray (competitors must be
            importable on the workers: install their package there, or set e.g. PYTHONPATH).
        progress: show a tqdm bar over cells.
        train: False runs no learned cell: one without a submission file is "missing"
            (cells of non-learned competitors still run; they train nothing).
    """
    if backend not in BACKENDS:
        raise ConfigError(f"backend ({backend!r}) must be one of {list(BACKENDS)}.")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"workers ({workers!r}) must be a positive integer.")
    comps = [c if isinstance(c, Competitor) else get_competitor(c) for c in competitors]
    by_name = {c.name: c for c in comps}
    out = pathlib.Path(out_dir)
    outcomes: list[CellOutcome] = []
    jobs = []
    cells = plan_cells(comps, scenarios, seeds, budget)
    bar = tqdm(total=len(cells), desc="sweep", disable=not progress)
    for cell in cells:
        path = cell.directory(out) / SUBMISSION_FILE
        if _finished(store, path):
            outcomes.append(CellOutcome(cell, "skipped", "finished before"))
            bar.update()
        elif path.exists():
            outcomes.append(_submit_file(store, cell, path, by_name))
            bar.update()
        elif not train and by_name[cell.competitor].is_learned:
            outcomes.append(CellOutcome(cell, "missing", "no submission file, and train=False"))
            bar.update()
        else:
            jobs.append((by_name[cell.competitor], cell, str(out)))
    if jobs:
        runner = _local_runner(workers) if backend == "local" else _ray_runner(address, runtime_env)
        for cell, result in runner(jobs):
            if isinstance(result, Exception):
                outcomes.append(
                    CellOutcome(cell, "failed", f"{type(result).__name__}: {result}".splitlines()[0])
                )
            else:
                outcomes.append(_submit_file(store, cell, pathlib.Path(result), by_name))
            bar.set_postfix_str(f"{cell.label()}: {outcomes[-1].status}")
            bar.update()
    bar.close()
    order = {c: i for i, c in enumerate(cells)}
    return sorted(outcomes, key=lambda o: order[o.cell])
