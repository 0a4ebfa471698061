"""``dcmarl reproduce``: the paper's evaluation regenerated as one page, ``report.md`` + figures.

The pipeline is a sweep (``leaderboard.sweep``) of every competitor x scenario x seed at one
budget into ``runs_dir``, with its own leaderboard store there, so a rerun reuses every
finished cell and resumes interrupted trainings. Then, from the stored test episodes only:
the paper's figures (reward curves from each run's ``metrics.csv``, objective and completion
time per scenario with CIs, time assignment, the latent-dimension heatmaps, deployment maps
with schedules), every competitor's fraction of the optimum, and the table of the paper's
claims (``leaderboard.claims``) with a verdict each.
"""

from __future__ import annotations

import csv
import dataclasses
import datetime
import importlib.metadata
import json
import pathlib
import platform
import subprocess
from collections import Counter
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from drone_charger_marl import constants as C
from drone_charger_marl.errors import ConfigError
from leaderboard import claims as claims_mod
from leaderboard import plots
from leaderboard.competitors import competitor_names, get_budget, get_competitor
from leaderboard.ranking import build_rows, group_cells
from leaderboard.scores import optimum_lookup
from leaderboard.store import Store
from leaderboard.sweep import SUBMISSION_FILE, CellOutcome, SweepCell, run_sweep
from leaderboard.table import to_markdown
from leaderboard.verify import training_label

REPORT = "report.md"
STORE = "leaderboard.sqlite"
PACKAGES = (
    "drone-charger-marl",
    "numpy",
    "scipy",
    "torch",
    "gymnasium",
    "pettingzoo",
    "stable-baselines3",
    "sb3-contrib",
    "highspy",
    "matplotlib",
)
PROTOCOL_SEEDS = 3
"""Training seeds per learned (competitor, scenario) that the leaderboard protocol asks for."""
TYPES = {
    "A": [s for s in C.SCENARIOS if s.startswith("SA")],
    "R": [s for s in C.SCENARIOS if s.startswith("SR")],
}


@dataclasses.dataclass(frozen=True)
class ReproduceConfig:
    """What to reproduce and where; the defaults are the paper's whole evaluation."""

    budget: str = "cpu"
    seeds: tuple[int, ...] = (0, 1, 2)
    out_dir: pathlib.Path = pathlib.Path("docs/reproduction")
    """Where report.md and the PNG figures go."""
    runs_dir: pathlib.Path = pathlib.Path("runs/reproduce")
    """The sweep's cells (checkpoints, logs, submissions) and its store; reused by a rerun."""
    competitors: tuple[str, ...] | None = None
    """None: every registered competitor."""
    scenarios: tuple[str, ...] = tuple(C.SCENARIOS)
    workers: int = 2
    backend: str = "local"
    address: str | None = None
    latent_scenarios: tuple[str, ...] = ("SA4", "SR4")
    """The paper draws the latent study for SA4 and SR4; empty skips it."""
    latent_kappa1: tuple[int, ...] = tuple(range(1, 20))
    latent_kappa2: tuple[int, ...] = tuple(range(1, 20))
    latent_pretrain_steps: int = 200
    map_deployments: tuple[str, ...] = ("SA1/test/000", "SR4/test/000")
    map_competitors: tuple[str, ...] = ("OPT", "GRD", "HaDMC")
    n_boot: int = 2000
    train: bool = True
    """False: train nothing; report from the cells finished so far (the others are "missing")."""

    def __post_init__(self) -> None:
        get_budget(self.budget)
        if not self.seeds or any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in self.seeds):
            raise ConfigError(
                f"seeds ({list(self.seeds)!r}) must be a non-empty list of non-negative integers."
            )
        bad = [s for s in (*self.scenarios, *self.latent_scenarios) if s not in C.SCENARIO_SIZES]
        if bad or not self.scenarios:
            raise ConfigError(
                f"scenarios ({bad or list(self.scenarios)!r}) must be names from {list(C.SCENARIOS)}."
            )
        if isinstance(self.n_boot, bool) or not isinstance(self.n_boot, int) or self.n_boot < 1:
            raise ConfigError(f"n_boot ({self.n_boot!r}) must be a positive integer (bootstrap replicates).")
        if self.latent_pretrain_steps < 1 or not self.latent_kappa1 or not self.latent_kappa2:
            raise ConfigError(
                f"latent study: kappa1 ({list(self.latent_kappa1)}), kappa2 ({list(self.latent_kappa2)}) must be "
                f"non-empty and latent_pretrain_steps ({self.latent_pretrain_steps}) >= 1."
            )

    def names(self) -> list[str]:
        names = list(self.competitors) if self.competitors is not None else competitor_names()
        for n in names:
            get_competitor(n)  # unknown names fail here, listing the known ones
        return names


@dataclasses.dataclass(frozen=True)
class Reproduction:
    report: pathlib.Path
    outcomes: list[CellOutcome]
    claims: list[claims_mod.Claim]
    figures: list[pathlib.Path]


def reproduce(cfg: ReproduceConfig, *, command: str, progress: bool = True) -> Reproduction:
    """Sweep (resumable), then write ``cfg.out_dir/report.md`` and its figures."""
    names = cfg.names()
    cfg.runs_dir.mkdir(parents=True, exist_ok=True)
    store = Store(cfg.runs_dir / STORE)
    outcomes = run_sweep(
        names,
        list(cfg.scenarios),
        list(cfg.seeds),
        cfg.budget,
        out_dir=cfg.runs_dir,
        store=store,
        backend=cfg.backend,
        address=cfg.address,
        workers=cfg.workers,
        progress=progress,
        train=cfg.train,
    )
    episodes = _this_run(store.episodes("test"), cfg, names, _cell_trainings(cfg, names))
    optimum = optimum_lookup()
    cells = group_cells(episodes)
    rows = build_rows(episodes, optimum, n_boot=cfg.n_boot) if episodes else []
    out = cfg.out_dir
    out.mkdir(parents=True, exist_ok=True)
    figures: dict[str, str] = {}  # file name -> caption

    def save(fig: Any, name: str, caption: str) -> None:
        fig.savefig(out / name)
        figures[name] = caption

    for kind, scen in TYPES.items():
        scen = [s for s in scen if s in cfg.scenarios]
        curves = _reward_curves(cfg, names, scen)
        if curves:
            save(
                plots.reward_curve_figure(curves, scen, get_budget(cfg.budget).env_steps),
                f"reward_curves_S{kind}.png",
                f"Training reward curves, {kind}-type scenarios (mean episode return per step bin; band: min-max over seeds)",
            )
    if cells:
        save(
            plots.objective_figure(cells, n_boot=cfg.n_boot),
            "objective.png",
            "Objective per scenario, 95% CIs",
        )
        save(
            plots.time_figure(cells), "completion_time.png", "Task-completion time t(E), successful episodes"
        )
        save(
            plots.assignment_figure(cells),
            "time_assignment.png",
            "Time assignment: flight / observing / charging / waiting",
        )
        save(
            plots.profile_figure(cells, optimum),
            "profiles.png",
            "Performance profiles of objective / optimum",
        )
        present = {k[0] for k in cells}
        for did in cfg.map_deployments:
            for comp in cfg.map_competitors:
                if comp in present and did.split("/")[0] in cfg.scenarios:
                    name = f"map_{did.replace('/', '_')}_{comp}.png"
                    save(plots.map_figure(store, comp, did), name, f"{did}: the schedule of {comp}")
    latent = _latent_studies(cfg, out, progress)
    for s in latent:
        figures[f"latent_{s.scenario}.png"] = (
            f"Latent-dimension study, {s.scenario} (variance of output frequencies)"
        )
    claims = (
        claims_mod.evaluate_claims(
            cells, optimum or (lambda _: None), n_boot=cfg.n_boot, configs=_training_configs(cfg, names)
        )
        if cells
        else []
    )
    claims += [_latent_claim(s) for s in latent]
    text = _report(cfg, command, names, outcomes, episodes, cells, rows, claims, figures, optimum)
    path = out / REPORT
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text(text)
    tmp.replace(path)
    write_cells_archive(cfg.runs_dir, out / f"cells-{cfg.budget}.tar.xz")
    return Reproduction(path, outcomes, claims, [out / f for f in figures])


CELL_FILES = ("submission.json", "metrics.csv", "config.json")
"""What the cells archive keeps of each finished cell (one with a ``submission.json``)."""


def write_cells_archive(runs_dir: pathlib.Path, path: pathlib.Path) -> int:
    """Pack every finished cell of ``runs_dir`` (its ``CELL_FILES``) into ``path``; the cell count.

    Byte-reproducible (sorted names, zeroed times and owners): a rebuild from the same cells
    writes the same bytes, so the archive changes in git only when its cells do."""
    import io
    import tarfile

    cells = sorted(p.parent for p in runs_dir.glob("*/*/*/seed*/" + CELL_FILES[0]))
    tmp = path.with_name(path.name + ".tmp")
    with tarfile.open(tmp, "w:xz") as tar:
        for cell in cells:
            for name in CELL_FILES:
                f = cell / name
                if f.is_file():
                    data = f.read_bytes()
                    info = tarfile.TarInfo("./" + f.relative_to(runs_dir).as_posix())
                    info.size, info.mode, info.mtime = len(data), 0o644, 0
                    tar.addfile(info, io.BytesIO(data))
    tmp.replace(path)
    return len(cells)


def _learned_cells(
    cfg: ReproduceConfig, names: Sequence[str], scenarios: Sequence[str] | None = None
) -> Iterator[tuple[str, str, int, pathlib.Path]]:
    """(competitor, scenario, seed, cell folder) of every learned cell of this reproduction."""
    for name in names:
        if not get_competitor(name).is_learned:
            continue
        for s in cfg.scenarios if scenarios is None else scenarios:
            for seed in cfg.seeds:
                yield name, s, seed, SweepCell(name, s, seed, cfg.budget).directory(cfg.runs_dir)


def _cell_trainings(cfg: ReproduceConfig, names: Sequence[str]) -> dict[tuple[str, str, int], str | None]:
    """(competitor, scenario, seed) -> the ``training_label`` of each learned cell's file in the runs
    folder: the one training of that cell that this reproduction reports (a store shared with other
    submissions may hold the same competitor trained with other env options)."""
    out: dict[tuple[str, str, int], str | None] = {}
    for name, s, seed, cdir in _learned_cells(cfg, names):
        try:
            doc = json.loads((cdir / SUBMISSION_FILE).read_text())
            out[(name, s, seed)] = training_label("learned", doc if isinstance(doc, dict) else {})
        except (OSError, ValueError, AttributeError, TypeError):
            continue
    return out


def _this_run(
    episodes: list[dict[str, Any]],
    cfg: ReproduceConfig,
    names: Sequence[str],
    trainings: dict[tuple[str, str, int], str | None] | None = None,
) -> list[dict[str, Any]]:
    """The stored episodes of this reproduction: its competitors (latest version), seeds, budget,
    and for a learned cell the training of its file in the runs folder (``trainings``)."""
    trainings = trainings or {}
    wanted = set(names)
    latest: dict[str, tuple[int, str]] = {}
    for e in episodes:
        if e["competitor"] in wanted:
            latest[e["competitor"]] = max(
                latest.get(e["competitor"], (-1, "")), (e["submission_id"], e["version"])
            )
    return [
        e
        for e in episodes
        if e["competitor"] in wanted
        and e["version"] == latest[e["competitor"]][1]
        and e["seed"] in cfg.seeds
        and e["scenario"] in cfg.scenarios
        and e["budget"] in (cfg.budget, None)
        and (
            e["kind"] != "learned"
            or e.get("training") == trainings.get((e["competitor"], e["scenario"], e["seed"]))
        )
    ]


def read_curve(path: pathlib.Path, key: str = "charts/episodic_return") -> tuple[np.ndarray, np.ndarray]:
    """(steps, values) of ``key`` in a run's long-format ``metrics.csv``."""
    steps, values = [], []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if row["key"] == key:
                steps.append(int(row["step"]))
                values.append(float(row["value"]))
    return np.array(steps), np.array(values)


def _reward_curves(
    cfg: ReproduceConfig, names: Sequence[str], scenarios: Sequence[str]
) -> dict[str, dict[str, list[tuple[np.ndarray, np.ndarray]]]]:
    """competitor -> scenario -> one (steps, returns) per seed, for the learned competitors' finished
    cells (those with a submission: a run still training elsewhere is left out)."""
    out: dict[str, dict[str, list[tuple[np.ndarray, np.ndarray]]]] = {}
    for name, s, _seed, cdir in _learned_cells(cfg, names, scenarios):
        path = cdir / "metrics.csv"
        if path.is_file() and (cdir / SUBMISSION_FILE).is_file():
            curve = read_curve(path)
            if curve[0].size:
                out.setdefault(name, {}).setdefault(s, []).append(curve)
    return out


def _training_configs(cfg: ReproduceConfig, names: Sequence[str]) -> dict[str, list[dict[str, Any]]]:
    """competitor -> the training config (``config.json``'s ``config``, which HaDMC's trainer writes)
    of each of its cells that has one: what the ablation claims check for confounds. Each is read
    through ``HaDMCConfig.from_dict``, so a field added after a cell was trained counts at its default,
    which is what that cell ran (``num_envs``, ``train_freq``, ``gradient_steps`` at 1, 1, 1 are the
    one-env loop with one update per env step of the runs before them, ``tests/test_offpolicy_vector.py``);
    one it refuses is kept as written."""
    from hadmc.config import HaDMCConfig

    out: dict[str, list[dict[str, Any]]] = {}
    for name, _s, _seed, cdir in _learned_cells(cfg, names):
        path = cdir / "config.json"
        if not path.is_file():
            continue
        try:
            config = json.loads(path.read_text()).get("config")
        except (json.JSONDecodeError, AttributeError):
            config = None
        if isinstance(config, dict):
            try:
                config = HaDMCConfig.from_dict(config).to_dict()
            except (ConfigError, TypeError):
                pass
            out.setdefault(name, []).append(config)
    return out


def _latent_studies(cfg: ReproduceConfig, out: pathlib.Path, progress: bool) -> list[Any]:
    """The latent-dimension study per scenario, reused from ``latent_<s>.csv`` when its grid matches."""
    if not cfg.latent_scenarios:
        return []
    from hadmc.config import HaDMCConfig
    from hadmc.latent_study import LatentStudy, latent_study

    studies = []
    for s in cfg.latent_scenarios:
        csv_path = out / f"latent_{s}.csv"
        study = LatentStudy.from_csv(s, csv_path) if csv_path.is_file() else None
        if study is None or (study.kappa1, study.kappa2) != (cfg.latent_kappa1, cfg.latent_kappa2):
            base = HaDMCConfig(pretrain_steps=cfg.latent_pretrain_steps, pretrain_buffer_size=20_000)
            study = latent_study(s, cfg.latent_kappa1, cfg.latent_kappa2, base, progress=progress)
            study.to_csv(csv_path)
        study.plot(out / f"latent_{s}.png")
        studies.append(study)
    return studies


def _latent_claim(study: Any) -> claims_mod.Claim:
    """The paper: with kappa1 > 9 and kappa2 > 5 the table's output variance tends to zero."""
    text = f"Embedding-table output variance tends to zero for kappa1 > 9, kappa2 > 5 ({study.scenario})"
    k1, k2 = np.array(study.kappa1), np.array(study.kappa2)
    big = study.table_variance[np.ix_(k1 > 9, k2 > 5)]
    small = study.table_variance[k1 == k1.min()]
    if big.size == 0 or k1.min() > 9:
        return claims_mod.Claim(
            text, "the grid has no kappa1 > 9 with kappa2 > 5, or no small kappa1", claims_mod.UNSURE
        )
    ratio = float(big.mean() / small.mean()) if small.mean() > 0 else float("inf")
    measured = (
        f"mean variance {big.mean():.2e} for kappa1 > 9, kappa2 > 5 vs {small.mean():.2e} at kappa1 = "
        f"{k1.min()} (ratio {ratio:.3f}; 'tends to zero' = ratio < 0.1)"
    )
    return claims_mod.Claim(text, measured, claims_mod.HOLDS if ratio < 0.1 else claims_mod.FAILS)


def _seed_coverage(cells: Any, names: Sequence[str]) -> list[tuple[str, str]]:
    """(competitor, "SA1: 0,1,2, SA2: 0") for every learned competitor with fewer than
    ``PROTOCOL_SEEDS`` seeds on some scenario."""
    seeds: dict[str, dict[str, set[int]]] = {}
    for (comp, *_), by_cell in cells.items():
        for (seed, _did), e in by_cell.items():
            seeds.setdefault(comp, {}).setdefault(e["scenario"], set()).add(seed)
    out = []
    for n in names:
        if n in seeds and get_competitor(n).is_learned and min(map(len, seeds[n].values())) < PROTOCOL_SEEDS:
            by_scen = seeds[n]
            text = ", ".join(
                f"{s}: {','.join(map(str, sorted(by_scen[s])))}" for s in C.SCENARIOS if s in by_scen
            )
            out.append((n, text))
    return out


def _versions() -> list[tuple[str, str]]:
    out = [("python", platform.python_version()), ("platform", platform.platform())]
    for p in PACKAGES:
        try:
            out.append((p, importlib.metadata.version(p)))
        except importlib.metadata.PackageNotFoundError:
            out.append((p, "not installed"))
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=10, check=False
        ).stdout.strip()
    except OSError:
        commit = ""
    out.append(("git commit", commit or "unknown"))
    return out


def _fraction_table(cells: Any, optimum: Any, names: Sequence[str], n_boot: int) -> list[str]:
    """Markdown rows: mean objective / optimum with its CI, per competitor and scenario."""
    ev = claims_mod.Evidence(cells, optimum or (lambda _: None), n_boot=n_boot, seed=0)
    present = [n for n in names if ev.has(n)]
    scen = [s for s in C.SCENARIOS if any(s in ev.scenarios(n) for n in present)]
    lines = ["| competitor | " + " | ".join(scen) + " |", "|---|" + "---|" * len(scen)]
    for n in present:
        norm = ev.normalised(n)
        text = []
        for s in scen:
            if s in norm:
                m, lo, hi = ev.mean_ci(norm[s])
                text.append(f"{m:.3f} [{lo:.3f}, {hi:.3f}]")
            else:
                text.append("-")
        lines.append(f"| {n} | " + " | ".join(text) + " |")
    return lines


def _report(
    cfg: ReproduceConfig,
    command: str,
    names: Sequence[str],
    outcomes: Sequence[CellOutcome],
    episodes: Sequence[dict[str, Any]],
    cells: Any,
    rows: Any,
    claims: Sequence[claims_mod.Claim],
    figures: dict[str, str],
    optimum: Any,
) -> str:
    budget = get_budget(cfg.budget)
    counts = Counter(o.status for o in outcomes)
    failed = [o for o in outcomes if o.status == "failed"]
    verdicts = Counter(c.verdict for c in claims)
    lines = [
        f"# Reproducing the HaDMC paper's evaluation: budget `{cfg.budget}`",
        "",
        f"Generated {datetime.date.today().isoformat()} by:",
        "",
        "```",
        command,
        "```",
        "",
        f"Budget `{budget.name}`: {budget.env_steps:,} env steps per training run ({budget.description}). "
        f"Seeds: {', '.join(map(str, cfg.seeds))}. Scenarios: {', '.join(cfg.scenarios)}. "
        f"Every number below is over the 50 test deployments of each scenario. Cells (competitor x "
        f"scenario x seed): {len(outcomes)}, of which {counts['stored']} newly stored, {counts['skipped']} "
        f"reused from an earlier run, {counts['duplicate']} duplicates, {len(failed)} failed"
        + (f", {counts['missing']} missing (not trained)." if counts["missing"] else "."),
        "",
    ]
    if counts["missing"]:
        lines += [
            f"**Missing cells: {counts['missing']}** (built with `--no-train`: their trainings had not "
            "finished); the seed table below says which seeds each number stands on.",
            "",
        ]
    few = _seed_coverage(cells, names)
    if few:
        lines += [
            f"**Fewer than {PROTOCOL_SEEDS} training seeds** for the cells below: their CIs cover the "
            "variation over test deployments and the seeds there are, not over "
            f"{PROTOCOL_SEEDS} training seeds as the leaderboard protocol asks.",
            "",
            "| competitor | scenario: seeds |",
            "|---|---|",
            *[f"| {n} | {text} |" for n, text in few],
            "",
        ]
    for o in failed:
        lines.append(f"- failed cell {o.cell.label()}: {o.detail}")
    if failed:
        lines.append("")
    lines += [
        "## The paper's claims",
        "",
        f"{verdicts[claims_mod.HOLDS]} hold, {verdicts[claims_mod.FAILS]} do not hold, "
        f"{verdicts[claims_mod.UNSURE]} inconclusive (definitions below the table).",
        "",
        "| claim (Result Analysis) | measured here | verdict |",
        "|---|---|---|",
        *[f"| {c.text} | {c.measured} | **{c.verdict}** |" for c in claims],
        "",
        "Definitions (`leaderboard/claims.py`):",
        "",
        claims_mod.DEFINITIONS,
        "",
        "## Fraction of the optimum",
        "",
        "Mean objective / certified optimum per scenario, with 95% CIs (hierarchical bootstrap over "
        "seeds and deployments).",
        "",
        *_fraction_table(cells, optimum, names, cfg.n_boot),
        "",
        "## Leaderboard of this reproduction",
        "",
        to_markdown(rows) if rows else "(no stored episodes)",
        "",
        "## Figures",
        "",
    ]
    for name, caption in figures.items():
        lines += [f"### {caption}", "", f"![{caption}]({name})", ""]
    lines += [
        "## Software",
        "",
        "| package | version |",
        "|---|---|",
        *[f"| {k} | {v} |" for k, v in _versions()],
        "",
        f"Runs and their store: `{cfg.runs_dir}` ({len(episodes)} test episodes used). Rerunning the "
        "command reuses every finished cell.",
        "",
    ]
    return "\n".join(lines)
