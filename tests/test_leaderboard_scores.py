"""Scores (bootstrap CIs, IQM, probability of improvement, profiles), ranking, the table
formats and the figures, on stores built from real GRD submissions plus a fake oracle."""

from __future__ import annotations

import copy
import csv
import io
import json
from html.parser import HTMLParser

import numpy as np
import pytest

from drone_charger_marl.episodes import replay_stages
from drone_charger_marl.errors import ConfigError, SubmissionError, UnknownNameError
from drone_charger_marl.standard_set import get_deployment
from leaderboard import plots, scores
from leaderboard.evaluation import evaluate
from leaderboard.ranking import build_rows
from leaderboard.store import Store
from leaderboard.table import (
    FORMATS,
    HTML_DETAILS,
    HTML_MAIN,
    HTML_MAX_COLUMNS,
    ORACLE_MARK,
    display_columns,
    render,
    to_html,
)
from leaderboard.verify import verify_submission


# ----------------------------------------------------------------------------------- scores
def test_iqm_is_the_mean_of_the_middle_half():
    assert scores.iqm(np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0])) == pytest.approx(3.5)
    with pytest.raises(ConfigError, match="empty"):
        scores.iqm(np.array([]))


def test_bootstrap_is_deterministic_and_brackets_the_point():
    rng = np.random.default_rng(1)
    strata = {"SA1": rng.random((3, 50)), "SR1": rng.random((3, 50)) + 1.0}
    a = scores.stratified_bootstrap(strata, n_boot=500, seed=7)
    b = scores.stratified_bootstrap(strata, n_boot=500, seed=7)
    c = scores.stratified_bootstrap(strata, n_boot=500, seed=8)
    assert a == b and a != c
    mean, iqm = a
    assert mean.point == pytest.approx((strata["SA1"].mean() + strata["SR1"].mean()) / 2)
    assert mean.low < mean.point < mean.high and iqm.low < iqm.point < iqm.high
    assert mean.high - mean.low < 0.2


def test_bootstrap_resamples_deployments_even_with_one_seed():
    one_seed = {"SA1": np.linspace(0.0, 1.0, 50)[None, :]}
    mean, _ = scores.stratified_bootstrap(one_seed, n_boot=500)
    assert mean.high - mean.low > 0.05
    constant = {"SA1": np.full((3, 50), 0.4)}
    mean, iqm = scores.stratified_bootstrap(constant, n_boot=100)
    assert mean.low == mean.high == pytest.approx(0.4) and iqm.point == pytest.approx(0.4)


def test_bootstrap_rejects_bad_input():
    with pytest.raises(ConfigError, match="at least one"):
        scores.stratified_bootstrap({})
    with pytest.raises(ConfigError, match="n_boot"):
        scores.stratified_bootstrap({"A": np.ones((1, 2))}, n_boot=0)
    with pytest.raises(ConfigError, match="matrix"):
        scores.stratified_bootstrap({"A": np.ones(3)})


def test_probability_of_improvement_by_hand():
    x = {"d1": [2.0, 3.0], "d2": [1.0], "only_x": [9.0]}
    y = {"d1": [2.0], "d2": [5.0], "only_y": [0.0]}
    # d1: vs 2.0 -> tie (0.5) and win (1) = 0.75; d2: loss = 0; mean = 0.375
    assert scores.probability_of_improvement(x, y) == pytest.approx(0.375)
    assert scores.probability_of_improvement(y, y) == pytest.approx(0.5)
    assert scores.probability_of_improvement({"a": [1.0]}, {"b": [1.0]}) is None


def test_performance_profile():
    prof = scores.performance_profile(np.array([0.1, 0.5, 0.9, 1.0]), np.array([0.0, 0.5, 0.95, 1.0]))
    assert prof.tolist() == [1.0, 0.5, 0.25, 0.0]


def test_known_optimum_tolerates_missing_ids():
    def lookup(did: str) -> float:
        if did == "x":
            raise UnknownNameError("no optimum")
        return 0.0 if did == "zero" else 0.004

    assert scores.known_optimum(lookup, "x") is None
    assert scores.known_optimum(lookup, "zero") is None
    assert scores.known_optimum(lookup, "y") == 0.004
    assert scores.known_optimum(None, "y") is None


# ----------------------------------------------------------------------------------- ranking
SCEN = ["SA1", "SR1"]


def oracle_submission(grd: dict) -> dict:
    """A fake 'oracle' whose objective we know: GRD's traces renamed (same metrics)."""
    sub = copy.deepcopy(grd)
    sub["competitor"], sub["version"], sub["kind"] = "FakeOPT", "0", "oracle"
    return sub


@pytest.fixture(scope="module")
def grd() -> dict:
    return evaluate("GRD", SCEN, "test", seed=0, progress=False)


@pytest.fixture(scope="module")
def weak(grd) -> dict:
    """A worse heuristic: GRD's traces with every observation cut to tau_min (replayed)."""
    sub = copy.deepcopy(grd)
    sub["competitor"], sub["version"], sub["kind"] = "Lazy", "1", "heuristic"
    for res in sub["results"]:
        for ep in res["episodes"]:
            for st in ep["stages"]:
                if st["drone_0"][0] == 1:
                    st["drone_0"][1] = 4.0
            ep["metrics"] = replay_stages(get_deployment(ep["deployment_id"]), ep["stages"])
    return sub


@pytest.fixture()
def filled(tmp_path, grd, weak) -> Store:
    st = Store(tmp_path / "lb.sqlite")
    for sub in (grd, weak, oracle_submission(grd)):
        st.add(verify_submission(sub))
    return st


def fake_optimum(did: str) -> float:
    return 0.004 if did.startswith("SA1") else 0.005


def test_rows_are_ranked_and_scored(filled, grd):
    rows = build_rows(filled.episodes(), fake_optimum, n_boot=300)
    by = {r.competitor: r for r in rows}
    assert [r.competitor for r in rows if not r.is_oracle] == ["GRD", "Lazy"]
    assert by["GRD"].rank == 1 and by["Lazy"].rank == 2 and by["FakeOPT"].rank is None
    objs = {e["deployment_id"]: e["metrics"]["objective"] for r in grd["results"] for e in r["episodes"]}
    expect = np.mean([np.mean([objs[d] / fake_optimum(d) for d in objs if d.startswith(s)]) for s in SCEN])
    assert by["GRD"].normalised.point == pytest.approx(expect)
    assert by["GRD"].normalised.low < expect < by["GRD"].normalised.high
    assert by["GRD"].objective_by_scenario["SA1"] == pytest.approx(
        np.mean([v for d, v in objs.items() if "SA1" in d])
    )
    assert by["Lazy"].improvement_over_grd < 0.5 and by["GRD"].improvement_over_grd is None
    assert by["FakeOPT"].improvement_over_grd == pytest.approx(0.5)  # same traces: all ties
    assert by["GRD"].success_rate == pytest.approx(
        np.mean([e["metrics"]["success"] for r in grd["results"] for e in r["episodes"]])
    )
    split = by["GRD"].time_split
    assert sum(split.values()) == pytest.approx(by["GRD"].completion_time)
    assert by["GRD"].seeds == (0,) and by["GRD"].verified and by["GRD"].normalised_coverage == 100


def test_without_optima_rank_by_mean_objective(filled):
    rows = build_rows(filled.episodes(), None, n_boot=100)
    assert all(r.normalised is None for r in rows)
    assert [r.competitor for r in rows if r.rank] == ["GRD", "Lazy"]
    assert "ranked by mean objective" in render(rows, "markdown")


def test_resubmission_of_a_cell_replaces_it(tmp_path, grd, weak):
    """The same (competitor, version, seed, deployment) counts once: the latest wins (a
    resubmission of a stored cell is refused unless ``replace=True``, ``dcmarl submit --replace``)."""
    st = Store(tmp_path / "lb.sqlite")
    st.add(verify_submission(grd))
    relabelled = copy.deepcopy(weak)
    relabelled["competitor"], relabelled["version"], relabelled["kind"] = "GRD", "1.0", "heuristic"
    with pytest.raises(SubmissionError, match="is stored already"):
        st.add(verify_submission(relabelled))
    st.add(verify_submission(relabelled), replace=True)
    (row,) = build_rows(st.episodes(), None, n_boot=50)
    assert row.episodes == 100
    lazy = np.mean([e["metrics"]["objective"] for e in weak["results"][0]["episodes"]])
    assert row.objective_by_scenario["SA1"] == pytest.approx(lazy)


# ----------------------------------------------------------------------------------- formats
@pytest.mark.parametrize("fmt", FORMATS)
def test_every_format_renders_and_marks_the_oracle(filled, fmt):
    rows = build_rows(filled.episodes(), fake_optimum, n_boot=100)
    out = render(rows, fmt)
    if fmt == "rich":
        from rich.console import Console

        console = Console(record=True, width=250)
        console.print(out)
        text = console.export_text()
    else:
        text = out
    if fmt == "json":
        doc = json.loads(text)
        assert doc["ranked_by"] == "normalised"
        assert [r["competitor"] for r in doc["rows"]][:2] == ["FakeOPT", "GRD"]
        assert doc["rows"][0]["kind"] == "oracle" and doc["rows"][0]["rank"] is None
    elif fmt == "csv":
        recs = list(csv.DictReader(io.StringIO(text)))
        assert [r["competitor"] for r in recs] == ["FakeOPT", "GRD", "Lazy"]
        assert recs[0]["oracle"] == "True" and float(recs[1]["normalised_ci_low"]) < float(
            recs[1]["normalised"]
        )
    else:
        assert f"FakeOPT {ORACLE_MARK}" in text and "oracle" in text
        assert "GRD" in text and "Lazy" in text


def test_html_is_self_contained_with_figures(filled):
    rows = build_rows(filled.episodes(), fake_optimum, n_boot=100)
    figs = {k: plots.png_bytes(f) for k, f in plots.summary_figures(filled, fake_optimum).items()}
    page = to_html(rows, figs)
    assert page.startswith("<!DOCTYPE html>") and page.count("data:image/png;base64,") == 4
    assert "http://" not in page and "https://" not in page and "<script" not in page
    assert 'class="oracle"' in page


class _Layout(HTMLParser):
    """Cells per table row, <details> count, figure captions: the board's layout without a browser."""

    def __init__(self) -> None:
        super().__init__()
        self.widest: list[int] = []  # per table: the most cells in one row
        self.details = 0
        self.captions: list[str] = []
        self._row = 0
        self._caption: list[str] | None = None

    def handle_starttag(self, tag: str, attrs: list) -> None:
        if tag == "table":
            self.widest.append(0)
        elif tag == "tr":
            self._row = 0
        elif tag in ("td", "th"):
            self._row += 1
            self.widest[-1] = max(self.widest[-1], self._row)
        elif tag == "details":
            self.details += 1
        elif tag == "figcaption":
            self._caption = []

    def handle_endtag(self, tag: str) -> None:
        if tag == "figcaption" and self._caption is not None:
            self.captions.append("".join(self._caption))
            self._caption = None

    def handle_data(self, data: str) -> None:
        if self._caption is not None:
            self._caption.append(data)


def test_html_fits_1280_px_with_details_and_captions(filled):
    """The layout check behind docs/leaderboard.md's screenshot command: no table wider than
    HTML_MAX_COLUMNS columns, per-scenario detail behind <details>, a page width cap, and a caption
    that says what each figure plots."""
    rows = build_rows(filled.episodes(), fake_optimum, n_boot=100)
    figs = {k: plots.png_bytes(f) for k, f in plots.summary_figures(filled, fake_optimum).items()}
    page = to_html(rows, figs, plots.CAPTIONS)
    layout = _Layout()
    layout.feed(page)
    assert HTML_MAX_COLUMNS == 12 and max(layout.widest) <= HTML_MAX_COLUMNS, layout.widest
    assert layout.details == 2 and "<summary>Mean objective x1000 per scenario</summary>" in page
    assert "max-width:1240px" in page and "img{width:100%;max-width:1200px" in page
    assert len(layout.captions) == 4
    for name, caption in zip(figs, layout.captions):
        assert caption.endswith(plots.CAPTIONS[name]) and len(plots.CAPTIONS[name]) > 80
    every = display_columns(rows[0])
    shown = set(HTML_MAIN) | {h for _, heads in HTML_DETAILS for h in heads}
    assert shown == set(every)  # nothing of the wide table is lost


def test_every_competitor_has_its_own_style_in_every_figure(filled):
    builtins = [
        "OPT",
        "GRD",
        "GRD-ED",
        "HaDMC",
        "HaDMC-AAE",
        "HaDMC-ML",
        "DQN",
        "TD3",
        "PPO-Mask",
        "HPPO",
        "HyAR",
    ]
    styles = plots.competitor_styles([*builtins, "Plugin1", "Plugin2", "Plugin3", "Plugin4"])
    colours = [styles[n]["color"] for n in builtins]
    assert len(set(colours)) == len(builtins) and styles["DQN"]["color"] != styles["TD3"]["color"]
    assert len({(st["color"], st["hatch"]) for st in styles.values()}) == len(styles)
    assert len({(st["color"], st["linestyle"], st["marker"]) for st in styles.values()}) == len(styles)
    assert plots.competitor_styles(["TD3"])["TD3"] == styles["TD3"]  # the same colour on every board
    figs = plots.summary_figures(filled, fake_optimum)
    for name in ("objective", "time"):
        ax = figs[name].axes[0]
        bars = {c.get_label(): c.patches[0].get_facecolor() for c in ax.containers if hasattr(c, "patches")}
        assert len(bars) == 3 and len(set(bars.values())) == 3, name
        assert figs[name].get_size_inches()[0] * figs[name].dpi >= 1200  # readable in the board
    lines = {ln.get_label(): (ln.get_color(), ln.get_marker()) for ln in figs["profile"].axes[0].get_lines()}
    assert len(lines) == 3 and len(set(lines.values())) == 3


def test_unknown_format():
    with pytest.raises(UnknownNameError, match="format"):
        render([], "latex")


# ----------------------------------------------------------------------------------- figures
def test_figures_render_to_png(filled, tmp_path):
    figs = plots.summary_figures(filled, fake_optimum)
    figs["map"] = plots.map_figure(filled, "GRD", "SR1/test/004")
    assert sorted(figs) == sorted(plots.FIGURES)
    for fig in figs.values():
        png = plots.png_bytes(fig)
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    with pytest.raises(UnknownNameError, match="no stored episode"):
        plots.map_figure(filled, "GRD", "SA4/test/000")
    assert plots.summary_figures(Store(tmp_path / "empty.sqlite"), None) == {}
