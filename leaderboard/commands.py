"""The leaderboard's ``dcmarl`` subcommands: submit, leaderboard, plot, sweep, benchmark, reproduce.

Each is an ``add_*`` (arguments) / ``cmd_*`` (run) pair that ``leaderboard.cli`` registers.
Refusals print one line and return a non-zero exit code, never a traceback. Everything a
command needs beyond argparse is imported inside it, so ``dcmarl --help`` stays fast.
"""

from __future__ import annotations

import argparse
import pathlib
import sqlite3
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from drone_charger_marl import constants as C
from drone_charger_marl.errors import DroneChargerError, SubmissionError
from drone_charger_marl.protocol import BUDGETS, Competitor
from leaderboard.arguments import add_scenario_option, int_range_list, name_list, scenario_list, seed_list

if TYPE_CHECKING:
    from leaderboard.store import Store

EXIT_REFUSED = 2
Command = Callable[[argparse.Namespace], int]


def _db_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--db", default=None, help="leaderboard SQLite file (default: $DCMARL_DB or the user data dir)"
    )


def _store(args: argparse.Namespace) -> Store:
    from leaderboard.store import Store

    return Store(args.db)


# ----------------------------------------------------------------------------------- submit
def add_submit(p: argparse.ArgumentParser) -> None:
    p.add_argument("files", nargs="+", help="submission JSON file(s); each is verified and stored on its own")
    p.add_argument(
        "--checkpoints",
        metavar="DIR",
        default=None,
        help="folder holding the checkpoint files of learned submissions (any names, subfolders too: "
        "each scenario's file is the one whose sha256 the submission's 'checkpoints' gives); the policy "
        "is re-run from it and must reproduce every trace (required for a registered learned name; default: none, so only unregistered learned names are accepted)",
    )
    p.add_argument(
        "--replace",
        action="store_true",
        help="store a submission whose (competitor, version, budget, seed, scenario, split) is stored already; "
        "it counts instead of the earlier one (default: such a submission is refused)",
    )
    _db_arg(p)


def submit_file(
    store: Store,
    path: str,
    *,
    checkpoint_files: dict[str, pathlib.Path] | None = None,
    replace: bool = False,
) -> tuple[bool, str]:
    """Verify (replay; re-run a registered competitor) and store one file: (accepted, one-line
    message). ``checkpoint_files``: sha256 -> file, from ``evaluation.checkpoint_index(DIR)``."""
    from leaderboard.competitors import registry
    from leaderboard.evaluation import rerun_registered
    from leaderboard.submission import read_submission
    from leaderboard.verify import verify_submission

    try:
        v = verify_submission(read_submission(path), registered=registry())
        store.refuse_duplicate(v.digest)  # before the re-run: a duplicate costs no re-run
        v = rerun_registered(v, registered=registry(), checkpoint_files=checkpoint_files)
        sub_id = store.add(v, replace=replace)
    except SubmissionError as e:
        return False, f"refused {_shown(path)}: {str(e).removeprefix(f'{path}: ')}"
    objs = [e.metrics["objective"] for e in v.episodes]
    return True, (
        f"accepted {_shown(path)} as #{sub_id}: {v.competitor} {v.version} ({v.kind}, knowledge {v.knowledge}), "
        f"seed {v.seed}, "
        f"{len(v.scenarios)} scenario(s), {len(objs)} episodes {v.verification}, "
        f"mean objective {sum(objs) / len(objs):.6f}"
    )


def _shown(path: str) -> str:
    """``path`` for a one-line message: quoted with escapes if it holds a newline or another
    unprintable character."""
    return path if str(path).isprintable() else repr(str(path))


def cmd_submit(args: argparse.Namespace) -> int:
    store = _store(args)
    files = None
    if args.checkpoints is not None:
        from leaderboard.evaluation import checkpoint_index

        files = checkpoint_index(args.checkpoints)
    refused = 0
    for path in args.files:
        ok, msg = submit_file(store, path, checkpoint_files=files, replace=args.replace)
        print(msg, file=sys.stdout if ok else sys.stderr)
        refused += not ok
    return EXIT_REFUSED if refused else 0


# ----------------------------------------------------------------------------------- leaderboard
def add_leaderboard(p: argparse.ArgumentParser) -> None:
    from leaderboard.table import FORMATS

    _db_arg(p)
    p.add_argument("--format", choices=FORMATS, default="rich", help="output format")
    p.add_argument("--out", default=None, help="write to this file instead of printing (default: stdout)")
    p.add_argument("--split", choices=C.SPLITS, default="test", help="which split's episodes to rank")
    p.add_argument("--bootstrap", type=int, default=2000, help="bootstrap replicates of each CI")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")


def leaderboard_text(args: argparse.Namespace) -> tuple[list[Any], Any]:
    from leaderboard.plots import CAPTIONS, png_bytes, summary_figures
    from leaderboard.ranking import build_rows
    from leaderboard.scores import optimum_lookup
    from leaderboard.table import render

    store = _store(args)
    optimum = optimum_lookup()
    rows = build_rows(store.episodes(args.split), optimum, n_boot=args.bootstrap, seed=args.seed)
    figures = None
    if args.format == "html":
        figures = {k: png_bytes(f) for k, f in summary_figures(store, optimum, args.split).items()}
    return rows, render(rows, args.format, figures, CAPTIONS)


def cmd_leaderboard(args: argparse.Namespace) -> int:
    from rich.console import Console

    rows, out = leaderboard_text(args)
    if not rows:
        print(f"the leaderboard store {str(_store(args).path)!r} holds no {args.split} submissions yet.")
        return 0
    if args.format == "rich":
        console = Console(record=args.out is not None, width=None if sys.stdout.isatty() else 200)
        console.print(out)
        if args.out:
            pathlib.Path(args.out).write_text(console.export_text())
    elif args.out:
        pathlib.Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        pathlib.Path(args.out).write_text(str(out))
        print(f"wrote {args.out}")
    else:
        sys.stdout.write(str(out))
    return 0


# ----------------------------------------------------------------------------------- plot
def add_plot(p: argparse.ArgumentParser) -> None:
    from leaderboard.plots import FIGURES

    _db_arg(p)
    p.add_argument("--out-dir", default="figures", help="folder for the PNG files")
    p.add_argument("--figures", default="all", help=f"'all' or comma-separated from {list(FIGURES)}")
    p.add_argument("--competitor", default="GRD", help="map figure: whose schedule to draw")
    p.add_argument("--deployment", default="SA1/test/000", help="map figure: standard deployment id")
    p.add_argument("--split", choices=C.SPLITS, default="test", help="which split's episodes to plot")


def cmd_plot(args: argparse.Namespace) -> int:
    from leaderboard.plots import FIGURES, map_figure, summary_figures
    from leaderboard.scores import optimum_lookup

    wanted = list(FIGURES) if args.figures == "all" else [f.strip() for f in args.figures.split(",")]
    bad = [f for f in wanted if f not in FIGURES]
    if bad:
        raise SubmissionError(f"figures ({args.figures!r}) must be 'all' or names from {list(FIGURES)}.")
    store = _store(args)
    figs = summary_figures(store, optimum_lookup(), args.split) if set(wanted) - {"map"} else {}
    if not figs and set(wanted) - {"map"}:
        print(f"the leaderboard store {str(store.path)!r} holds no {args.split} submissions yet.")
        return 0
    if "map" in wanted:
        figs["map"] = map_figure(store, args.competitor, args.deployment)
    out = pathlib.Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name in wanted:
        path = out / f"{name}.png"
        figs[name].savefig(path)
        print(f"wrote {path}")
    return 0


# ----------------------------------------------------------------------------------- sweep
def add_sweep(p: argparse.ArgumentParser) -> None:
    p.add_argument("--competitors", type=name_list, required=True, help="comma-separated names or 'all'")
    add_scenario_option(p)
    p.add_argument("--seeds", type=seed_list, default="0,1,2", help="comma-separated training seeds")
    p.add_argument("--budget", choices=list(BUDGETS), default="cpu", help="training budget of every cell")
    p.add_argument("--backend", choices=("local", "ray"), default="local", help="where the cells run")
    p.add_argument(
        "--address",
        default=None,
        help="Ray cluster address (ray backend), e.g. auto or ray://host:10001 (default: start a local Ray)",
    )
    p.add_argument("--workers", type=int, default=2, help="local backend: worker processes")
    p.add_argument("--out-dir", default="runs", help="checkpoints and submission files, one folder per cell")
    _db_arg(p)


def cmd_sweep(args: argparse.Namespace) -> int:
    from collections import Counter

    from leaderboard.sweep import run_sweep

    outcomes = run_sweep(
        args.competitors,
        args.scenarios,
        args.seeds,
        args.budget,
        out_dir=args.out_dir,
        store=_store(args),
        backend=args.backend,
        address=args.address,
        workers=args.workers,
    )
    for o in outcomes:
        if o.status == "failed":
            print(f"cell {o.cell.label()} failed: {o.detail}", file=sys.stderr)
    counts = Counter(o.status for o in outcomes)
    print("sweep: " + ", ".join(f"{counts[k]} {k}" for k in ("stored", "skipped", "duplicate", "failed")))
    if args.backend == "ray":
        import ray

        ray.shutdown()
    return EXIT_REFUSED if counts["failed"] else 0


# ----------------------------------------------------------------------------------- benchmark
def add_benchmark(p: argparse.ArgumentParser) -> None:
    from leaderboard.table import FORMATS

    _db_arg(p)
    p.add_argument(
        "--competitors",
        type=name_list,
        default=None,
        help="comma-separated names (default: every registered one)",
    )
    add_scenario_option(p)
    p.add_argument("--seed", type=int, default=0, help="env.reset seed of every episode")
    p.add_argument(
        "--out-dir",
        default=None,
        help="where the submission files are written (default: results/ beside the store, see --db)",
    )
    p.add_argument("--format", choices=FORMATS, default="rich", help="leaderboard output format")
    p.add_argument("--out", default=None, help="write the leaderboard to this file (default: stdout)")
    p.add_argument("--bootstrap", type=int, default=2000, help="bootstrap replicates of each CI")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--split", choices=("test",), default="test", help=argparse.SUPPRESS)


def benchmark_out_dir(args: argparse.Namespace, store: Store) -> pathlib.Path:
    """Where ``benchmark`` writes its submission files: ``--out-dir``, else ``results/`` in the
    store's folder (never the current directory by default)."""
    return pathlib.Path(args.out_dir) if args.out_dir else store.path.parent / "results"


def merge_scenarios(competitor: Competitor, parts: list[dict[str, Any]]) -> dict[str, Any]:
    """One submission of ``competitor`` from its one-scenario ``evaluate`` parts (``benchmark``
    evaluates a scenario at a time for its progress bar): the results in order, and each part's
    checkpoint sha256 (without which a learned name is refused at submit). Parts trained differently
    are ``submission_fields``' ``ConfigError``, as one ``evaluate`` of every scenario would be."""
    from drone_charger_marl.protocol import submission_fields

    sub = {**parts[0], "results": [r for p in parts for r in p["results"]]}
    if "checkpoints" in sub:
        sub["checkpoints"] = {s: sha for p in parts for s, sha in p.get("checkpoints", {}).items()}
    records = [
        {"env": p.get("env", {}), "train_distribution": p.get("train_distribution", "split")} for p in parts
    ]
    submission_fields(competitor, records)
    return sub


def cmd_benchmark(args: argparse.Namespace) -> int:
    """Every registered competitor on the standard test set -> local store -> leaderboard.

    One progress bar runs over every (competitor, scenario) cell, with its ETA; each competitor's
    scenarios go into one submission file (``<out-dir>/<name>.json``), verified and stored."""
    from tqdm.auto import tqdm

    from drone_charger_marl.errors import CheckpointError
    from leaderboard.competitors import competitor_names, get_competitor
    from leaderboard.evaluation import evaluate, own_checkpoint_files
    from leaderboard.submission import write_submission

    store = _store(args)
    out_dir = benchmark_out_dir(args, store)
    print(f"store: {store.path}")
    print(f"submission files: {out_dir}")
    plan: list[tuple[str, list[str]]] = []
    for name in args.competitors or competitor_names():
        comp = get_competitor(name)
        scenarios = []
        for s in args.scenarios:
            try:
                comp.resolve_checkpoint(s)
                scenarios.append(s)
            except CheckpointError:
                pass
        missing = [s for s in args.scenarios if s not in scenarios]
        if missing:
            print(
                f"note: skipping {name} on {', '.join(missing)}: its reference checkpoints are not shipped yet "
                f"(train with `dcmarl sweep --competitors {name}`, then `dcmarl submit`)."
            )
        if scenarios:
            plan.append((name, scenarios))
    refused = 0
    cells = sum(len(scenarios) for _, scenarios in plan)
    with tqdm(
        total=cells, desc="benchmark", unit="cell", disable=args.no_progress, dynamic_ncols=True
    ) as bar:
        for name, scenarios in plan:
            parts = []
            for s in scenarios:
                bar.set_postfix_str(f"{name} {s}")
                parts.append(evaluate(name, [s], "test", seed=args.seed, progress=False))
                bar.update()
            sub = merge_scenarios(get_competitor(name), parts)
            path = out_dir / f"{name}.json"
            write_submission(sub, path)
            ok, msg = submit_file(store, str(path), checkpoint_files=own_checkpoint_files(sub))
            if not ok and "exact duplicate" in msg:
                bar.write(f"{name}: already in the store ({msg.split(': ', 1)[1]}); wrote {path}")
            else:
                bar.write(f"wrote {path}; {msg}", file=sys.stdout if ok else sys.stderr)
                refused += not ok
    if args.out:
        print(f"leaderboard: {args.out}")
    code = cmd_leaderboard(args)
    return EXIT_REFUSED if refused else code


def guarded(run: Command) -> Command:
    """Turn file-system errors of a cmd_* into one-line refusals (main() prints DroneChargerError)."""

    def wrapper(args: argparse.Namespace) -> int:
        try:
            return run(args)
        except DroneChargerError:
            raise
        except OSError as e:
            raise SubmissionError(f"{e.strerror or e}: {e.filename}") from None
        except sqlite3.Error as e:  # e.g. --db names a file that is not an SQLite database
            raise SubmissionError(f"leaderboard store ({args.db or 'default'}): {e}.") from None

    return wrapper


# ----------------------------------------------------------------------------------- reproduce
def add_reproduce(p: argparse.ArgumentParser) -> None:
    p.add_argument("--budget", choices=list(BUDGETS), default="cpu", help="training budget of every cell")
    p.add_argument("--seeds", type=seed_list, default="0,1,2", help="comma-separated training seeds")
    p.add_argument(
        "--out-dir",
        "--out",
        dest="out",
        default="docs/reproduction",
        help="folder for report.md and the figures",
    )
    p.add_argument(
        "--runs-dir",
        default="runs/reproduce",
        help="the sweep's cells and store (a rerun reuses finished cells)",
    )
    p.add_argument(
        "--competitors",
        type=name_list,
        default=None,
        help="comma-separated names (default: every registered one)",
    )
    add_scenario_option(p)
    p.add_argument("--workers", type=int, default=2, help="local backend: worker processes")
    p.add_argument("--backend", choices=("local", "ray"), default="local", help="where the cells run")
    p.add_argument(
        "--address", default=None, help="Ray cluster address (ray backend; default: start a local Ray)"
    )
    p.add_argument(
        "--latent-scenarios",
        type=lambda v: [] if v == "none" else scenario_list(v),
        default="SA4,SR4",
        help="scenarios of the latent-dimension study, or 'none'",
    )
    p.add_argument("--latent-kappa1", type=int_range_list, default="1-19", help="sizes of z, e.g. 1-19")
    p.add_argument("--latent-kappa2", type=int_range_list, default="1-19", help="sizes of x, e.g. 1-19")
    p.add_argument(
        "--latent-pretrain-steps", type=int, default=200, help="decoder steps per latent-study cell"
    )
    p.add_argument("--bootstrap", type=int, default=2000, help="bootstrap replicates of every CI")
    p.add_argument(
        "--no-train",
        action="store_true",
        help="train nothing: report from the cells finished so far; learned cells without a "
        "submission file are listed as missing",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def cmd_reproduce(args: argparse.Namespace) -> int:
    import shlex

    from leaderboard.reproduce import ReproduceConfig, reproduce

    cfg = ReproduceConfig(
        budget=args.budget,
        seeds=tuple(args.seeds),
        out_dir=pathlib.Path(args.out),
        runs_dir=pathlib.Path(args.runs_dir),
        competitors=tuple(args.competitors) if args.competitors else None,
        scenarios=tuple(args.scenarios),
        workers=args.workers,
        backend=args.backend,
        address=args.address,
        latent_scenarios=tuple(args.latent_scenarios),
        latent_kappa1=tuple(args.latent_kappa1),
        latent_kappa2=tuple(args.latent_kappa2),
        latent_pretrain_steps=args.latent_pretrain_steps,
        n_boot=args.bootstrap,
        train=not args.no_train,
    )
    command = "dcmarl reproduce " + " ".join(shlex.quote(a) for a in sys.argv[2:])
    result = reproduce(cfg, command=command, progress=not args.no_progress)
    failed = [o for o in result.outcomes if o.status == "failed"]
    for o in failed:
        print(f"cell {o.cell.label()} failed: {o.detail}", file=sys.stderr)
    verdicts = ", ".join(f"{c.verdict}: {c.text}" for c in result.claims)
    print(f"wrote {result.report} and {len(result.figures)} figures; claims: {verdicts}")
    return EXIT_REFUSED if failed else 0
