"""The ``dcmarl`` command line (``dcmarl = leaderboard.cli:main``). Each subcommand is one
``add_*`` / ``cmd_*`` pair plus one entry in ``COMMANDS``; add new ones the same way.

The env and learner commands (scenarios, evaluate, render, solve, train, latent-study) are here,
the leaderboard's own in ``leaderboard.commands``. Every learner, the registry, torch, scipy and
matplotlib are imported inside the ``cmd_*`` that needs them, so ``--help`` loads none of them.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
from collections.abc import Callable
from typing import Any

from drone_charger_marl import constants as C
from drone_charger_marl.errors import DroneChargerError
from drone_charger_marl.protocol import BUDGETS
from leaderboard import commands as _lb  # submit, leaderboard, plot, sweep, reproduce, benchmark
from leaderboard.arguments import HelpFormatter, add_scenario_option, int_range_list


# ----------------------------------------------------------------------------------- scenarios
def add_scenarios(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-grd", action="store_true", help="skip running GRD for its mean objective")


def cmd_scenarios(args: argparse.Namespace) -> int:
    import numpy as np
    from rich.console import Console
    from rich.table import Table

    from baselines.grd import GRDPolicy
    from drone_charger_marl.episodes import run_episode
    from drone_charger_marl.standard_set import load_deployments

    table = Table(title=f"Standard deployment set (SPEC {C.SPEC_VERSION})")
    for col in ("scenario", "type", "n", "m", "train", "test"):
        table.add_column(col, justify="right")
    if not args.no_grd:
        table.add_column("GRD mean objective (test)", justify="right")
        table.add_column("GRD failures (test)", justify="right")
    for s in C.SCENARIOS:
        kind, n, m = C.SCENARIO_SIZES[s]
        row = [s, kind, str(n), str(m)] + [str(len(load_deployments(s, p))) for p in C.SPLITS]
        if not args.no_grd:
            metrics = [run_episode(GRDPolicy(), d).metrics for d in load_deployments(s, "test")]
            row.append(f"{np.mean([x['objective'] for x in metrics]):.6f}")
            row.append(str(sum(not x["success"] for x in metrics)))
        table.add_row(*row)
    Console().print(table)
    return 0


# ----------------------------------------------------------------------------------- evaluate
def add_evaluate(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", help="registered competitor (GRD, OPT, HaDMC, ...; plugins included)")
    add_scenario_option(p, dest="scenario")
    p.add_argument("--split", choices=C.SPLITS, default="test", help="which split of each scenario to play")
    p.add_argument("--seed", type=int, default=0, help="env.reset seed of every episode (the training seed)")
    p.add_argument(
        "--checkpoint",
        default=None,
        help="learned competitors: checkpoint to load ('{scenario}' is filled in); "
        "default: the reference checkpoint shipped with the competitor",
    )
    p.add_argument(
        "--budget",
        choices=list(BUDGETS),
        default=None,
        help="training budget recorded in the submission (default: cpu for shipped reference "
        "checkpoints, none for heuristics)",
    )
    p.add_argument("--out", required=True, help="submission JSON file to write")


def cmd_evaluate(args: argparse.Namespace) -> int:
    import numpy as np

    from leaderboard.evaluation import evaluate
    from leaderboard.submission import write_submission

    sub = evaluate(
        args.name, args.scenario, args.split, seed=args.seed, checkpoint=args.checkpoint, budget=args.budget
    )
    write_submission(sub, args.out)
    for res in sub["results"]:
        objs = [e["metrics"]["objective"] for e in res["episodes"]]
        ok = sum(e["metrics"]["success"] for e in res["episodes"])
        print(
            f"{args.name} {res['scenario']}/{res['split']}: mean objective {np.mean(objs):.6f}, "
            f"success {ok}/{len(objs)}"
        )
    print(f"wrote {args.out}")
    return 0


# ----------------------------------------------------------------------------------- render
def add_render(p: argparse.ArgumentParser) -> None:
    p.add_argument("--deployment", required=True, help="standard deployment id, e.g. SA1/test/000")
    p.add_argument("--competitor", default="GRD", help="whose schedule to draw")
    p.add_argument(
        "--checkpoint",
        default=None,
        help="learned competitors: checkpoint to load (default: the shipped reference checkpoint)",
    )
    p.add_argument("--out", required=True, help="PNG file to write (map and timeline)")


def cmd_render(args: argparse.Namespace) -> int:
    from drone_charger_marl.env import DroneChargerParallelEnv
    from drone_charger_marl.episodes import run_episode
    from drone_charger_marl.render import save_schedule_png
    from drone_charger_marl.standard_set import get_deployment
    from leaderboard.competitors import get_competitor

    d = get_deployment(args.deployment)
    env = DroneChargerParallelEnv(deployment=d)
    comp = get_competitor(args.competitor)
    rec = run_episode(
        comp.policy(d.scenario, args.checkpoint), d, env=env, observation_only=comp.observation_only
    )
    save_schedule_png(d, rec.stages, args.out, title=f"{d.id} - {args.competitor}")
    reason = rec.metrics["failure"] or ("truncated" if rec.metrics["truncated"] else None)
    failure = "" if rec.metrics["success"] else f" (failure: {reason})"
    print(
        f"{args.competitor} on {d.id}: objective {rec.metrics['objective']:.6f}, "
        f"success {rec.metrics['success']}{failure}; wrote {args.out}"
    )
    return 0


# ----------------------------------------------------------------------------------- solve
def add_solve(p: argparse.ArgumentParser) -> None:
    p.add_argument("--deployment", required=True, help="standard deployment id, e.g. SA1/test/000")
    p.add_argument(
        "--render",
        default=None,
        metavar="OUT.png",
        help="also draw the optimal schedule (map and timeline) to this PNG (default: none)",
    )


def cmd_solve(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.table import Table

    from baselines.optimal import solve
    from drone_charger_marl.standard_set import get_deployment

    d = get_deployment(args.deployment)
    sol = solve(d)
    table = Table(
        title=f"OPT on {d.id}: objective {sol.objective:.9f} (gap {sol.gap:.1e}, "
        f"{sol.iterations} Dinkelbach rounds)"
    )
    for col in ("stage", "drone", "target", "tau", "charger to", "tau~"):
        table.add_column(col, justify="right")
    done = 0
    for k, st in enumerate(sol.schedule, 1):
        (a, tau), (ck, tau_c) = st["drone_0"], st["charger_0"]
        if a == 1 and done < d.n:
            done += 1
            row = ["observe", f"p{done}", f"{tau:.4f}", f"c{ck}", ""]
        elif a == 1:
            row = ["fly home", "depot", "", f"c{ck}", ""]
        else:
            row = ["charge", f"c{ck}", "", f"c{ck}", f"{tau_c:.4f}"]
        table.add_row(str(k), *row)
    console = Console()
    console.print(table)
    m = sol.metrics
    console.print(
        f"utility {m['utility']:.6f}  time {m['total_time']:.4f} = flight {m['flight_time']:.4f} + "
        f"observing {m['observing_time']:.4f} + charging {m['charging_time']:.4f} + waiting "
        f"{m['waiting_time']:.4f}; {m['charging_stops']} charging stops"
    )
    if args.render:
        from drone_charger_marl.render import save_schedule_png

        save_schedule_png(d, sol.schedule, args.render, title=f"{d.id} - OPT")
        console.print(f"wrote {args.render}")
    return 0


# ----------------------------------------------------------------------------------- train
def add_train(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", help="a learned competitor (HaDMC, HaDMC-AAE, HaDMC-ML, DQN, ...)")
    p.add_argument("--scenario", required=True, choices=C.SCENARIOS, help="the one scenario to train on")
    p.add_argument(
        "--budget",
        choices=list(BUDGETS),
        default="cpu",
        help="training budget (docs/protocol.md, 'Training budgets')",
    )
    p.add_argument("--seed", type=int, default=0, help="training seed")
    p.add_argument(
        "--out-dir", "--out", dest="out", required=True, help="run directory (checkpoints, logs, policy)"
    )
    p.add_argument("--device", default="auto", help="torch device: auto, cpu, cuda")
    p.add_argument(
        "--threads",
        type=int,
        default=None,
        help="torch CPU threads; 1 for runs side by side. Default: every core here for HaDMC and its "
        "ablations (their numbers do not depend on it), 1 for the other learners",
    )
    p.add_argument("--resume", action="store_true", help="continue from the run directory's checkpoint")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        type=config_override,
        help="override a field of the competitor's config (a JSON value: --set exploration_noise=0.2 "
        "--set hidden=[128,128]); repeatable (default: none)",
    )


def config_override(text: str) -> tuple[str, Any]:
    """``FIELD=VALUE`` -> (field, value); the value is read as JSON, else kept as a string. A JSON
    list becomes a tuple: the configs' sequence fields (``hidden=[128,128]``) are tuples."""
    field, sep, value = text.partition("=")
    if not sep or not field.strip():
        raise argparse.ArgumentTypeError(
            f"--set ({text!r}) must look like FIELD=VALUE, e.g. exploration_noise=0.2."
        )
    try:
        parsed = json.loads(value)
    except json.JSONDecodeError:
        return field.strip(), value
    return field.strip(), tuple(parsed) if isinstance(parsed, list) else parsed


OWNED_FIELDS = {
    "total_steps": "the env-step count comes from --budget (leaderboard.competitors.BUDGETS)",
    "variant": "the variant comes from the competitor's name (HaDMC, HaDMC-AAE, HaDMC-ML)",
}
"""Config fields ``dcmarl train`` sets from its own arguments, and where they come from."""


def cmd_train(args: argparse.Namespace) -> int:
    from drone_charger_marl.errors import ConfigError
    from drone_charger_marl.protocol import TrainOptions, get_budget
    from leaderboard.competitors import get_competitor

    comp = get_competitor(args.name)
    if comp.train is None:
        raise ConfigError(f"competitor {comp.name!r} ({comp.kind}) is not trainable; train a learned one.")
    overrides = dict(args.set)
    owned = sorted(set(overrides) & set(OWNED_FIELDS))
    if owned:  # the config builder sets these itself; a second value would be a bare TypeError
        raise ConfigError(f"--set {owned[0]}: {OWNED_FIELDS[owned[0]]}; it cannot be set with --set.")
    options = TrainOptions(
        device=args.device,
        threads=args.threads,
        resume=args.resume,
        progress=not args.no_progress,
        overrides=overrides,
    )
    out = pathlib.Path(args.out)
    made = not out.exists()
    out.mkdir(parents=True, exist_ok=True)  # TrainFn's out_dir exists, as in a sweep's cell
    try:  # an unknown field gets the budget_config's ConfigError (baselines.common.budget)
        path = comp.train(args.scenario, get_budget(args.budget), args.seed, out, options)
    except BaseException:
        if made and not any(out.iterdir()):  # a refused run leaves no folder behind
            out.rmdir()
        raise
    print(f"{comp.name} {args.scenario} seed {args.seed}: wrote {path}")
    return 0


# ----------------------------------------------------------------------------------- latent-study
def add_latent_study(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="SA4", choices=C.SCENARIOS, help="the scenario of the study")
    p.add_argument("--kappa1", type=int_range_list, default="1-19", help="sizes of z, e.g. 1-19 or 2,6,14")
    p.add_argument("--kappa2", type=int_range_list, default="1-19", help="sizes of x, e.g. 1-19 or 2,6,14")
    p.add_argument("--pretrain-steps", type=int, default=200, help="decoder pre-training steps per cell")
    p.add_argument("--pretrain-buffer", type=int, default=20_000, help="random transitions in R_pi")
    p.add_argument("--samples", type=int, default=10_000, help="uniform latent samples per cell")
    p.add_argument("--bins", type=int, default=20, help="bins counting the AAE's continuous output")
    p.add_argument("--seed", type=int, default=0, help="seed of the pre-training and the samples")
    p.add_argument(
        "--out-dir",
        "--out",
        dest="out",
        required=True,
        help="directory for latent_study.csv and latent_study.png",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def cmd_latent_study(args: argparse.Namespace) -> int:
    from hadmc.config import HaDMCConfig
    from hadmc.latent_study import latent_study

    base = HaDMCConfig(pretrain_steps=args.pretrain_steps, pretrain_buffer_size=args.pretrain_buffer)
    study = latent_study(
        args.scenario,
        args.kappa1,
        args.kappa2,
        base,
        seed=args.seed,
        samples=args.samples,
        bins=args.bins,
        progress=not args.no_progress,
    )
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    study.to_csv(out / "latent_study.csv")
    study.plot(out / "latent_study.png")
    i, j = divmod(int(study.table_variance.argmin()), len(study.kappa2))
    print(
        f"latent study {args.scenario}: lowest table variance at kappa1={study.kappa1[i]}, "
        f"kappa2={study.kappa2[j]}; wrote {out / 'latent_study.csv'} and {out / 'latent_study.png'}"
    )
    return 0


COMMANDS: dict[
    str, tuple[Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int], str]
] = {
    "scenarios": (add_scenarios, cmd_scenarios, "table of the standard scenarios"),
    "evaluate": (add_evaluate, cmd_evaluate, "run a competitor on a split, write a submission"),
    "render": (add_render, cmd_render, "draw a deployment with a competitor's schedule to PNG"),
    "solve": (add_solve, cmd_solve, "print the certified optimal schedule of a deployment (--render PNG)"),
    "train": (
        add_train,
        cmd_train,
        "train a learned competitor on one scenario (checkpoints, logs, --resume)",
    ),
    "latent-study": (add_latent_study, cmd_latent_study, "HaDMC's latent-dimension study as heatmaps"),
    "submit": (
        _lb.add_submit,
        _lb.guarded(_lb.cmd_submit),
        "verify submission files by replay and store them",
    ),
    "leaderboard": (_lb.add_leaderboard, _lb.guarded(_lb.cmd_leaderboard), "print the ranked leaderboard"),
    "plot": (_lb.add_plot, _lb.guarded(_lb.cmd_plot), "draw the leaderboard's figures to PNG files"),
    "sweep": (
        _lb.add_sweep,
        _lb.guarded(_lb.cmd_sweep),
        "train -> evaluate -> submit over competitors x scenarios x seeds",
    ),
    "reproduce": (
        _lb.add_reproduce,
        _lb.guarded(_lb.cmd_reproduce),
        "the paper's evaluation: sweep, figures, claims table -> report.md",
    ),
    "benchmark": (
        _lb.add_benchmark,
        _lb.guarded(_lb.cmd_benchmark),
        "evaluate every registered competitor on the test set, store, print the leaderboard",
    ),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dcmarl", description="drone-charger-marl benchmark")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (add, run, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text, formatter_class=HelpFormatter)
        add(p)
        p.set_defaults(run=run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except DroneChargerError as e:
        print(f"dcmarl {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
