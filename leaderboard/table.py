"""Leaderboard rendering: a rich table for the terminal, markdown, csv, json, and a
self-contained HTML page (table plus figures embedded as PNG data URIs)."""

from __future__ import annotations

import base64
import csv
import html
import io
import json
from collections.abc import Callable
from typing import Any

from drone_charger_marl.constants import SCENARIOS, SPEC_VERSION
from drone_charger_marl.errors import UnknownNameError
from leaderboard.ranking import BASELINE, TIME_PARTS, LeaderboardRow, ranked_by_normalised
from leaderboard.verify import REPLAYED, RERUN

FORMATS = ("rich", "markdown", "csv", "html", "json")
ORACLE_MARK = "†"
ORACLE_NOTE = f"{ORACLE_MARK} oracle: reads the whole deployment; an upper bound, not ranked."
KNOWLEDGE_NOTE = (
    "knowledge = the class the competitor declares, least to most: none (observations, reward and "
    "action masks only; enforced by the harness), features, rules, lookahead, oracle (docs/protocol.md)."
)
TRAINING_NOTE = (
    "training = what a learned row trained on (split: the scenario's 100 train deployments; generator: "
    "fresh deployments of its generator, seeds disjoint from the standard set) and the env options it trained "
    "with (docs/protocol.md); rows that differ in it are separate rows."
)
UNDECLARED = "-"
UNDECLARED_NOTE = f"knowledge {UNDECLARED}: stored before SPEC v1.1, when no class was declared."
VERIFICATION_NOTE = (
    f"verified = {REPLAYED}: every trace replayed through the simulator and its metrics recomputed; "
    f"{RERUN}: also reproduced action for action by re-running the registered competitor (learned ones "
    "from the checkpoint files of the submitted sha256s); a row shows the weaker of its counted submissions."
)


DATA_COLUMNS = ("competitor", "version", "kind", "knowledge", "budget", "training", "date")
"""Display columns whose text comes from a submission: escaped by every writer."""
MARKDOWN_SPECIAL = "\\`|*_[]<>#~$"
CSV_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def markdown_escape(text: str) -> str:
    """``text`` as literal markdown table-cell text: markdown's specials (``|``, backticks, ``*``,
    ``[``, a leading ``#``, ...) backslash-escaped, line breaks made spaces."""
    text = " ".join(str(text).splitlines())
    return "".join(f"\\{ch}" if ch in MARKDOWN_SPECIAL else ch for ch in text)


def csv_cell(value: Any) -> Any:
    """A csv cell a spreadsheet will not run: text starting with ``= + - @``, a tab or CR gets a
    leading ``'`` (numbers are left as they are); a CR becomes a newline, which csv quotes."""
    if not isinstance(value, str):
        return value
    if value.startswith(CSV_FORMULA_START):
        value = "'" + value
    return value.replace("\r\n", "\n").replace("\r", "\n")  # a bare CR would not be quoted


def _f(x: float | None, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _obj(x: float | None) -> str:
    return "-" if x is None else f"{x * 1000:.4f}"


def notes(rows: list[LeaderboardRow], esc: Callable[[str], str] = str) -> list[str]:
    """Footnotes every format prints under the table; ``esc`` escapes the names in them."""
    out = [
        f"SPEC {SPEC_VERSION}, test split. Normalised score = objective / optimum per deployment, mean over "
        "scenarios, 95% stratified bootstrap CI over seeds and deployments; IQM = interquartile mean.",
        "Objectives are x1000 (obj x1e3: mean over scenarios). Times (flight, obs = observing, chg = charging, "
        "wait = waiting) are means over successful episodes. "
        f"P(>{BASELINE}) = probability of improvement over {BASELINE}.",
    ]
    if rows and not ranked_by_normalised(rows):
        out.append("Optima unavailable for some rows: ranked by mean objective instead of normalised score.")
    partial = [r.competitor for r in rows if r.normalised is not None and r.normalised_coverage < r.episodes]
    if partial:
        names = ", ".join(esc(p) for p in partial)
        out.append(f"Normalised score over deployments with a known optimum only for: {names}.")
    short = [r for r in rows if len(r.scenarios) < len(SCENARIOS)]
    if short:
        listed = "; ".join(
            f"{esc(r.competitor)} {esc(r.version)} ({esc(r.budget or '-')}, {esc(r.training or '-')}): "
            f"{', '.join(r.scenarios)}"
            for r in short
        )
        out.append(
            f"Rows over fewer than the {len(SCENARIOS)} scenarios (their scores are means over the scenarios "
            f"they ran, not comparable with full rows): {listed}."
        )
    out.append(KNOWLEDGE_NOTE)
    if any(r.training is not None for r in rows):
        out.append(TRAINING_NOTE)
    out.append(VERIFICATION_NOTE)
    if any(r.knowledge is None for r in rows):
        out.append(UNDECLARED_NOTE)
    if any(r.is_oracle for r in rows):
        out.append(ORACLE_NOTE)
    return out


def display_columns(row: LeaderboardRow) -> dict[str, str]:
    """Header -> formatted cell, in display order (shared by rich, markdown and HTML)."""
    n = row.normalised
    cols = {
        "rank": "-" if row.rank is None else str(row.rank),
        "competitor": row.competitor + (f" {ORACLE_MARK}" if row.is_oracle else ""),
        "version": row.version,
        "kind": row.kind,
        "knowledge": row.knowledge or UNDECLARED,
        "budget": row.budget or "-",
        "training": row.training or "-",
        "seeds": str(len(row.seeds)),
        "norm. score [95% CI]": "-" if n is None else f"{n.point:.3f} [{n.low:.3f}, {n.high:.3f}]",
        "IQM": "-" if row.iqm is None else f"{row.iqm.point:.3f}",
        f"P(>{BASELINE})": _f(row.improvement_over_grd, 2),
        "obj x1e3": _obj(row.mean_objective),
    }
    for s in SCENARIOS:
        cols[s] = _obj(row.objective_by_scenario.get(s))
    cols["success"] = f"{row.success_rate:.1%}"
    cols["time"] = _f(row.completion_time, 1)
    for part, short in zip(TIME_PARTS, ("flight", "obs", "chg", "wait")):
        cols[short] = _f(row.time_split[part], 1)
    cols["verified"] = row.verification if row.verified else "no"
    cols["date"] = row.date[:10]
    return cols


def flat_record(row: LeaderboardRow) -> dict[str, Any]:
    """Numbers, unformatted, for csv."""
    rec: dict[str, Any] = {
        "rank": row.rank,
        "competitor": row.competitor,
        "version": row.version,
        "kind": row.kind,
        "knowledge": row.knowledge,
        "oracle": row.is_oracle,
        "budget": row.budget,
        "training": row.training,
        "seeds": " ".join(map(str, row.seeds)),
        "episodes": row.episodes,
    }
    for name, iv in (("normalised", row.normalised), ("iqm", row.iqm)):
        rec[name] = iv.point if iv else None
        rec[f"{name}_ci_low"] = iv.low if iv else None
        rec[f"{name}_ci_high"] = iv.high if iv else None
    rec["normalised_coverage"] = row.normalised_coverage
    rec[f"p_improvement_over_{BASELINE}"] = row.improvement_over_grd
    rec["mean_objective"] = row.mean_objective
    for s in SCENARIOS:
        rec[f"objective_{s}"] = row.objective_by_scenario.get(s)
    rec["success_rate"] = row.success_rate
    rec["completion_time"] = row.completion_time
    rec.update(row.time_split)
    rec["charging_stops"] = row.charging_stops
    rec["verified"] = row.verified
    rec["verification"] = row.verification
    rec["date"] = row.date
    return rec


def to_markdown(rows: list[LeaderboardRow]) -> str:
    cols = [display_columns(r) for r in rows]
    heads = list(cols[0]) if cols else ["rank", "competitor"]
    lines = ["| " + " | ".join(heads) + " |", "|" + "|".join("---" for _ in heads) + "|"]
    lines += [
        "| " + " | ".join(markdown_escape(c[h]) if h in DATA_COLUMNS else c[h] for h in heads) + " |"
        for c in cols
    ]
    return "\n".join(lines + [""] + [f"- {n}" for n in notes(rows, markdown_escape)]) + "\n"


def to_csv(rows: list[LeaderboardRow]) -> str:
    buf = io.StringIO()
    recs = [flat_record(r) for r in rows]
    if recs:
        writer = csv.DictWriter(buf, fieldnames=list(recs[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows({k: csv_cell(v) for k, v in rec.items()} for rec in recs)
    return buf.getvalue()


def to_json(rows: list[LeaderboardRow]) -> str:
    doc = {
        "spec": SPEC_VERSION,
        "ranked_by": "normalised" if ranked_by_normalised(rows) else "mean_objective",
        "rows": [r.to_dict() for r in rows],
        "notes": notes(rows),
    }
    return json.dumps(doc, indent=2, allow_nan=False) + "\n"


def to_rich(rows: list[LeaderboardRow]) -> Any:
    """Two rich tables (the ranking, then mean objective per scenario) as one renderable."""
    from rich.console import Group
    from rich.table import Table
    from rich.text import Text

    cols = [display_columns(r) for r in rows]
    heads = list(cols[0]) if cols else ["rank", "competitor"]
    per_scenario = ["competitor", *SCENARIOS]
    main = [h for h in heads if h not in SCENARIOS and h != "version"]
    left = ("competitor", "kind", "knowledge", "budget", "training", "version")
    tables = []
    for title, wanted in (
        (f"drone-charger-marl leaderboard (SPEC {SPEC_VERSION}, test split)", main),
        ("mean objective x1000 per scenario", per_scenario),
    ):
        table = Table(title=title)
        for h in wanted:
            table.add_column(
                h,
                justify="left" if h in left else "right",
                no_wrap=h in ("competitor", "rank", "norm. score [95% CI]"),
            )
        for r, c in zip(rows, cols):
            # Text, never a markup string: a name such as "[/x]" is shown as it is
            cells = [Text(c[h] if h != "competitor" else f"{c[h]} {r.version}") for h in wanted]
            table.add_row(*cells, style="italic dim" if r.is_oracle else None)
        tables.append(table)
    return Group(*tables, *(Text(n) for n in notes(rows)))


def png_data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


HTML_MAX_COLUMNS = 12
"""The widest table of the HTML board has at most this many columns, so it fits 1,280 px."""
HTML_MAIN = (
    "rank",
    "competitor",
    "kind",
    "knowledge",
    "budget",
    "seeds",
    "norm. score [95% CI]",
    "IQM",
    f"P(>{BASELINE})",
    "obj x1e3",
    "success",
    "time",
)
"""The HTML board's ranking table; the rest of ``display_columns`` is behind a ``<details>`` toggle."""
HTML_DETAILS = (
    ("Mean objective x1000 per scenario", ("competitor", *SCENARIOS)),
    (
        "Completion time split (successful episodes) and provenance",
        ("competitor", "time", "flight", "obs", "chg", "wait", "version", "training", "verified", "date"),
    ),
)
HTML_STYLE = (
    "body{font-family:system-ui,sans-serif;margin:1.5em auto;max-width:1240px;padding:0 12px;color:#222}"
    "h1{font-size:1.6em}h2{font-size:1.2em;margin-top:1.5em}"
    "table{border-collapse:collapse;font-size:14px;margin:0.5em 0}"
    "th,td{border:1px solid #ccc;padding:4px 8px;text-align:right;white-space:nowrap}"
    "th{background:#f0f0f0}"
    ".ranking td:nth-child(n+2):nth-child(-n+5),.ranking th:nth-child(n+2):nth-child(-n+5),"
    ".detail td:first-child,.detail th:first-child{text-align:left}"
    "tr.oracle{font-style:italic;color:#666}"
    "details{margin:1em 0}summary{cursor:pointer;font-weight:600}"
    "figure{margin:1.5em 0}img{width:100%;max-width:1200px;height:auto}"
    "figcaption{font-size:14px;color:#333;max-width:1200px}"
)


def _html_table(
    rows: list[LeaderboardRow], cols: list[dict[str, str]], heads: tuple[str, ...], cls: str
) -> str:
    body = ["<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in heads) + "</tr>"]
    same = [(r.competitor, r.version, r.budget) for r in rows]
    for r, c in zip(rows, cols):
        oracle = ' class="oracle"' if r.is_oracle else ""
        shown = {**c, "competitor": c["competitor"] if "version" in heads else f"{r.competitor} {r.version}"}
        if "training" not in heads and same.count((r.competitor, r.version, r.budget)) > 1:
            shown["competitor"] += f" ({r.training or '-'})"  # rows that differ only in training
        if r.is_oracle and "version" not in heads:
            shown["competitor"] += f" {ORACLE_MARK}"
        body.append(f"<tr{oracle}>" + "".join(f"<td>{html.escape(shown[h])}</td>" for h in heads) + "</tr>")
    return f'<table class="{cls}">{"".join(body)}</table>'


def to_html(
    rows: list[LeaderboardRow],
    figures: dict[str, bytes] | None = None,
    captions: dict[str, str] | None = None,
) -> str:
    """One self-contained page (no external CSS, scripts or images) that fits a 1,280 px window:
    the ranking table (``HTML_MAIN``, at most ``HTML_MAX_COLUMNS`` columns), the per-scenario
    objectives and the time split behind a ``<details>`` toggle, the notes, then each figure at
    full width with its caption (``captions[name]``, else the name)."""
    cols = [display_columns(r) for r in rows]
    main = _html_table(rows, cols, HTML_MAIN, "ranking") if rows else "<table></table>"
    details = "".join(
        f"<details><summary>{html.escape(title)}</summary>{_html_table(rows, cols, heads, 'detail')}</details>"
        for title, heads in HTML_DETAILS
        if rows
    )
    figs = "".join(
        f'<figure><img alt="{html.escape(name)}" src="{png_data_uri(png)}"><figcaption><b>Figure {k}.</b> '
        f"{html.escape((captions or {}).get(name, name))}</figcaption></figure>"
        for k, (name, png) in enumerate((figures or {}).items(), 1)
    )
    note_html = "".join(f"<li>{html.escape(n)}</li>" for n in notes(rows))
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>drone-charger-marl leaderboard (SPEC {SPEC_VERSION})</title><style>{HTML_STYLE}</style></head><body>"
        f"<h1>drone-charger-marl leaderboard (SPEC {SPEC_VERSION}, test split)</h1>"
        f"{main}{details}<ul>{note_html}</ul>{'<h2>Figures</h2>' if figs else ''}{figs}</body></html>\n"
    )


RENDERERS: dict[str, Callable[[list[LeaderboardRow]], Any]] = {
    "rich": to_rich,
    "markdown": to_markdown,
    "csv": to_csv,
    "json": to_json,
    "html": to_html,
}


def render(
    rows: list[LeaderboardRow],
    fmt: str,
    figures: dict[str, bytes] | None = None,
    captions: dict[str, str] | None = None,
) -> Any:
    """The leaderboard in ``fmt`` (one of ``FORMATS``): a string, or a rich Table for ``rich``."""
    if fmt not in RENDERERS:
        raise UnknownNameError(f"format ({fmt!r}) is not one of {list(FORMATS)}.")
    if fmt == "html":
        return to_html(rows, figures, captions)
    return RENDERERS[fmt](rows)
