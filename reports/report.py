"""A study directory as a report: report.md and a self-contained report.html.

A study directory DIR holds DIR/results.parquet (one row per scenario),
DIR/manifest.json (spec, seed, versions, timings; optional here) and
optionally DIR/trajectories.mcap. ``write_report(DIR)`` reads those files
only (it never simulates: numbers come from the table, figures from the
table and the log) and writes, into DIR or ``out_dir``:

    report.md      the report, figures linked from figures/
    report.html    the same, figures embedded as base64 PNG, no external CSS or JS
    figures/       each figure as PNG and SVG

Contents: a headline table "paper vs this run" over the rows of the paper's
results that the study can answer (shared/paper/NOTES.md), peak torques
beside every success rate with the human limits of
``logbalance.plants.human_limits.HUMAN``, the figures, the
stabilization-criterion sensitivity, where the model's assumptions stop
holding, a trajectory when the study logged any, and provenance.
"""

from __future__ import annotations

import base64
import html
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from logbalance.plants.human_limits import HUMAN, HUMAN_PER_LEG
from logbalance.reports import figures
from logbalance.reports import recoverable as rec
from logbalance.reports import statistics as st
from logbalance.reports.mcap_log import atomic_output
from logbalance.systems.controller_params import SupervisorParams
from logbalance.systems.fall_monitor import SETTLE_BAND

RESULTS = "results.parquet"
MANIFEST = "manifest.json"
TRAJECTORIES = "trajectories.mcap"
NOT_IN_STUDY = "not in this study"
#: The paper's kick result: 867 of 1000 runs stabilized.
PAPER_KICK = (867, 1000)
#: Swept columns with more distinct values than this are drawn binned, not per value.
MAX_SWEEP_VALUES = 60
#: Column and value that mark the paper's flat-ground baseline controller.
CONTROLLER_COLUMN, BASELINE_KIND = "controller.kind", "flat_ground"
IC_COLUMN = "initial.com_x"
#: The runner's derived column: time [s] from the last kick back to Case 1.
REENTRY = "reentry_case1_after_last_kick"


@dataclass(frozen=True)
class Study:
    """What a study directory holds: the results table, the manifest (maybe empty), the log's path."""

    directory: Path
    results: pd.DataFrame
    manifest: dict[str, Any]
    trajectories: Path | None


@dataclass(frozen=True)
class ReportFiles:
    """The files write_report wrote."""

    markdown: Path
    html: Path
    figures: tuple[Path, ...] = ()


def load_study(study_dir: str | os.PathLike) -> Study:
    """Read the study directory ``study_dir``; a missing results.parquet is a FileNotFoundError naming it.

    A missing manifest.json gives an empty manifest; one that is not a JSON
    object is a ValueError naming the file.
    """
    directory = Path(study_dir)
    results_path = directory / RESULTS
    if not results_path.is_file():
        raise FileNotFoundError(
            f"{results_path}: no {RESULTS} in study directory {directory}; a study directory holds "
            f"{RESULTS} (one row per scenario) and {MANIFEST}, as written by `logbalance run`"
        )
    results = pd.read_parquet(results_path)
    manifest: dict[str, Any] = {}
    manifest_path = directory / MANIFEST
    if manifest_path.is_file():
        try:
            manifest = json.loads(manifest_path.read_text())
        except json.JSONDecodeError as err:
            raise ValueError(f"{manifest_path}: not valid JSON ({err})") from None
        if not isinstance(manifest, dict):
            raise ValueError(f"{manifest_path}: must hold a JSON object, not {type(manifest).__name__}")
    log = directory / TRAJECTORIES
    return Study(directory, results, manifest, log if log.is_file() else None)


def lookup(manifest: dict[str, Any], path: str) -> Any:
    """The value at dotted ``path`` (e.g. "body.mu") in the manifest's resolved spec, else None.

    The runner's layout is not fixed yet, so every nested object is searched,
    those under a key containing "resolved" first (the resolved spec has the
    defaults filled in; the spec as given may lack them).
    """
    keys = path.split(".")
    queue: list[tuple[int, Any]] = [(0, manifest)]
    found: list[tuple[int, Any]] = []
    while queue:
        rank, node = queue.pop(0)
        if not isinstance(node, dict):
            continue
        value: Any = node
        for k in keys:
            value = value.get(k) if isinstance(value, dict) else None
            if value is None:
                break
        if value is not None:
            found.append((rank, value))
        for k, child in node.items():
            queue.append((rank if "resolved" in str(k) else rank + 1, child))
    return min(found, key=lambda rv: rv[0])[1] if found else None


# --- the document: a list of blocks, rendered to Markdown and to HTML --------------------------------


@dataclass
class _Doc:
    blocks: list[tuple] = field(default_factory=list)

    def heading(self, text: str, level: int = 2) -> None:
        self.blocks.append(("h", level, text))

    def para(self, text: str) -> None:
        self.blocks.append(("p", text))

    def table(self, header: list[str], rows: list[list[str]]) -> None:
        # An empty table still says so, rather than leaving a bare header.
        rows = rows or [["no runs", *[""] * (len(header) - 1)]]
        self.blocks.append(("table", header, rows))

    def figure(self, png: Path, caption: str) -> None:
        self.blocks.append(("figure", png, caption))

    def code(self, text: str) -> None:
        self.blocks.append(("code", text))


def _md_cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _markdown(doc: _Doc, out_dir: Path) -> str:
    parts = []
    for block in doc.blocks:
        kind = block[0]
        if kind == "h":
            parts.append(f"{'#' * block[1]} {block[2]}")
        elif kind == "p":
            parts.append(block[1])
        elif kind == "table":
            header, rows = block[1], block[2]
            lines = ["| " + " | ".join(_md_cell(h) for h in header) + " |", "|" + "---|" * len(header)]
            lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in rows]
            parts.append("\n".join(lines))
        elif kind == "figure":
            parts.append(f"![{block[2]}]({block[1].relative_to(out_dir).as_posix()})\n\n*{block[2]}*")
        elif kind == "code":
            parts.append(f"```\n{block[1]}\n```")
    return "\n\n".join(parts) + "\n"


def _inline(text: str) -> str:
    """HTML of one line of text: escaped, with `code` spans."""
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", html.escape(str(text)))


_CSS = (
    "body{font-family:sans-serif;max-width:60em;margin:2em auto;padding:0 1em;line-height:1.4}"
    "table{border-collapse:collapse;margin:1em 0}th,td{border:1px solid #bbb;padding:.25em .5em;"
    "text-align:left;vertical-align:top}th{background:#eee}figure{margin:1em 0}img{max-width:100%}"
    "pre{background:#f6f6f6;padding:.5em;overflow:auto}code{background:#f3f3f3}"
)


def _html(doc: _Doc, title: str) -> str:
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
    ]
    for block in doc.blocks:
        kind = block[0]
        if kind == "h":
            parts.append(f"<h{block[1]}>{_inline(block[2])}</h{block[1]}>")
        elif kind == "p":
            parts.append(f"<p>{_inline(block[1])}</p>")
        elif kind == "table":
            head = "".join(f"<th>{_inline(h)}</th>" for h in block[1])
            body = "".join(
                "<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in row) + "</tr>" for row in block[2]
            )
            parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
        elif kind == "figure":
            # Embedded, so the page is one file that opens offline and anywhere it is copied.
            data = base64.b64encode(block[1].read_bytes()).decode("ascii")
            caption = _inline(block[2])
            parts.append(
                f'<figure><img alt="{html.escape(block[2])}" src="data:image/png;base64,{data}">'
                f"<figcaption>{caption}</figcaption></figure>"
            )
        elif kind == "code":
            parts.append(f"<pre>{html.escape(block[1])}</pre>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


# --- formatting -----------------------------------------------------------------------------------


def _num(x: float | None, fmt: str = ".3g", unit: str = "") -> str:
    if x is None or not np.isfinite(x):
        return "-"
    return f"{x:{fmt}}{(' ' + unit) if unit else ''}"


def _rate(p: st.Proportion) -> str:
    if p.trials == 0:
        return "no runs"
    return f"{100 * p.rate:.1f} % ({p.successes}/{p.trials}; 95 % CI {100 * p.low:.1f}-{100 * p.high:.1f} %)"


def _torques(df: pd.DataFrame) -> str:
    t = st.peak_torques(df)
    if not np.isfinite(t["tau1_median"]):
        return "-"
    return (
        f"tau1 {t['tau1_median']:.0f} / {t['tau1_q']:.0f}, tau2 {t['tau2_median']:.0f} / {t['tau2_q']:.0f} "
        f"(limits {HUMAN.upper[0]:g}, {HUMAN.upper[1]:g})"
    )


def _cm(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.3g}"


# --- what the table holds -------------------------------------------------------------------------


def swept_columns(df: pd.DataFrame) -> list[str]:
    """Columns of df named by a dotted spec path (e.g. "body.r") that take at least two values."""
    swept = []
    for c in df.columns:
        if "." not in str(c):
            continue
        try:
            if df[c].nunique(dropna=True) >= 2:
                swept.append(c)
        except TypeError:  # unhashable cells (a preset stored as a mapping): not a sweep axis to plot
            continue
    return swept


def _baseline_mask(df: pd.DataFrame) -> pd.Series:
    if CONTROLLER_COLUMN not in df:
        return pd.Series(False, index=df.index)
    return df[CONTROLLER_COLUMN].astype(str) == BASELINE_KIND


@dataclass(frozen=True)
class _Parts:
    rows: pd.DataFrame  # usable rows
    baseline: pd.DataFrame  # flat-ground controller rows
    main: pd.DataFrame  # everything else
    kicked: pd.DataFrame  # main rows with at least one kick
    unkicked: pd.DataFrame  # main rows without kicks
    errors: int  # rows the harness lost


def _split(df: pd.DataFrame) -> _Parts:
    rows = st.usable(df)
    base = _baseline_mask(rows)
    main = rows[~base]
    count = st.peak_kick(main)["count"]
    return _Parts(rows, rows[base], main, main[count > 0], main[count == 0], len(df) - len(rows))


@dataclass(frozen=True)
class _Sweep:
    """One initial-condition sweep: its label (the other swept values), rows, and stabilizable range."""

    label: str
    rows: pd.DataFrame
    found: st.StabilizableRange


def _ic_sweeps(unkicked: pd.DataFrame) -> list[_Sweep]:
    """The IC sweeps in the unkicked rows: one per combination of the other swept columns."""
    if IC_COLUMN not in unkicked or unkicked[IC_COLUMN].nunique() < 3:
        return []
    others = [c for c in swept_columns(unkicked) if c != IC_COLUMN]
    groups = unkicked.groupby(others, sort=True, dropna=False) if others else [((), unkicked)]
    sweeps = []
    for key, rows in groups:
        values = key if isinstance(key, tuple) else (key,)
        label = ", ".join(f"{c} = {v}" for c, v in zip(others, values, strict=True))
        sweeps.append(_Sweep(label, rows, st.stabilizable_range(rows, IC_COLUMN)))
    return sweeps


# --- the headline: one function per row of the paper's table, returning (this run, torques, note) ----

_Row = tuple[str, str, str] | None  # None: not in this study


def _baseline_row(parts: _Parts) -> _Row:
    base = parts.baseline
    if not len(base):
        return None
    p = st.success_rate(base)
    verdict = "fails" if p.successes == 0 else ("stabilizes" if p.successes == p.trials else "mixed")
    reasons = figures.outcome(base).value_counts()
    note = ", ".join(f"{k} {v}" for k, v in reasons.items())
    if IC_COLUMN in base:
        note += "; initial COM_x " + ", ".join(f"{_cm(v)}" for v in sorted(base[IC_COLUMN].unique())) + " cm"
    return f"{verdict}: stabilized {_rate(p)}", _torques(base), note


def _edge_text(edge: float, beyond: float | None, which: str) -> str:
    """Where the true edge lies, given the last stabilized value and the failed one beyond it."""
    if beyond is None:
        return f"{which} edge at the end of the sweep: the true edge is at {_cm(edge)} cm or beyond"
    lo, hi = sorted((edge, beyond))
    return f"{which} edge between {_cm(lo)} and {_cm(hi)} cm"


def _versus_paper(
    r: st.StabilizableRange, paper: tuple[float, float] = figures.PAPER_COM_RANGE, whose: str = "the paper's"
) -> str:
    """How the found range's edges compare with the paper's [-5, 9.6] cm (or another reference)."""
    words = []
    for edge, beyond, ref, side, outward in (
        (r.low, r.below, paper[0], "lower", -1),
        (r.high, r.above, paper[1], "upper", 1),
    ):
        if outward * (edge - ref) >= -1e-12:
            words.append(f"{side} edge reaches {whose} {_cm(ref)} cm")
        elif beyond is None:
            words.append(f"the sweep stops short of {whose} {side} edge {_cm(ref)} cm")
        else:
            words.append(f"{side} edge short of {whose} {_cm(ref)} cm")
    return ", ".join(words)


def _settling(rows: pd.DataFrame) -> str:
    """How the stabilized runs settle: median time to stay within SETTLE_BAND, COM_x sign changes."""
    if not {"settle_time", "com_x_crossings"} <= set(rows.columns):
        return ""
    ok = rows[st.success_mask(rows)]
    if not len(ok):
        return ""
    t, crossings = ok["settle_time"].astype(float), ok["com_x_crossings"].astype(float)
    return (
        f"; stabilized runs settle (|COM_x| < {1e3 * SETTLE_BAND:g} mm for good) in median "
        f"{t.median():.2g} s (max {t.max():.2g} s) with median {crossings.median():.0f} COM_x sign changes"
    )


def _range_row(sweep: _Sweep, case1_band: float | None = None) -> _Row:
    """An IC sweep's headline row; with ``case1_band`` [m] (the muscle row) compared with the Case 1 band."""
    r = sweep.found
    if r.found:
        value = f"[{_cm(r.low)}, {_cm(r.high)}] cm"
        note = f"{_edge_text(r.low, r.below, 'lower')}; {_edge_text(r.high, r.above, 'upper')}"
        versus = (
            _versus_paper(r)
            if case1_band is None
            else _versus_paper(r, (-case1_band, case1_band), "Case 1's")
        )
        note += f"; sweep step {_cm(r.resolution)} cm; {versus}{_settling(sweep.rows)}"
    else:
        value, note = f"none: COM_x = {_cm(r.center)} cm is not stabilized", ""
    if r.isolated:
        note += "; isolated successes at " + ", ".join(_cm(v) for v in r.isolated) + " cm"
    return value, _torques(sweep.rows), note


def _kick_row(kicked: pd.DataFrame) -> _Row:
    if not len(kicked):
        return None
    p = st.success_rate(kicked)
    inside = "inside" if p.contains(PAPER_KICK[0] / PAPER_KICK[1]) else "outside"
    counts = ", ".join(str(int(k)) for k in sorted(st.peak_kick(kicked)["count"].unique()))
    # The protocol as the table shows it, to compare with the paper's N(50 N, 80 N) in the first 8 s.
    forces = kicked[st.kick_force_columns(kicked)].to_numpy(float)
    forces = forces[np.isfinite(forces)]
    starts = [c.replace("_F_x", "_t") for c in st.kick_force_columns(kicked)]
    t = kicked[[c for c in starts if c in kicked]].to_numpy(float)
    t = t[np.isfinite(t)]
    sd = forces.std(ddof=1) if forces.size > 1 else 0.0
    protocol = f"kicks per run {counts}; F_x mean {forces.mean():.3g} N, sd {sd:.3g} N"
    if t.size:
        protocol += f"; starts in [{t.min():.3g}, {t.max():.3g}] s"
    return _rate(p), _torques(kicked), f"the paper's 86.7 % lies {inside} this run's interval; {protocol}"


#: A headline result is split by the study's grid axes when they make at most this many groups.
MAX_HEADLINE_GROUPS = 6


def _groups(rows: pd.DataFrame, exclude: tuple[str, ...] = ()) -> list[tuple[str, pd.DataFrame]]:
    """(label, rows) per combination of the swept grid columns (all rows, unlabelled, if too many)."""
    axes = [c for c in swept_columns(rows) if c not in exclude and rows[c].nunique() <= MAX_SWEEP_VALUES]
    if not axes:
        return [("", rows)]
    groups = list(rows.groupby(axes, sort=False, dropna=False))
    if len(groups) > MAX_HEADLINE_GROUPS:
        return [("", rows)]
    out = []
    for key, part in groups:
        values = key if isinstance(key, tuple) else (key,)
        out.append((", ".join(f"{c} = {v}" for c, v in zip(axes, values, strict=True)), part))
    return out


def _case2_row(kicked: pd.DataFrame) -> _Row:
    if not len(kicked) or not {"case2_longest", "time_case3"} <= set(kicked.columns):
        return None
    longest = kicked["case2_longest"].astype(float)
    entered = longest > 0
    if not entered.any():
        return "no run entered Case 2", "", ""
    under = int((longest[entered] < 1.0).sum())
    value = (
        f"longest {longest.max():.3g} s; every episode < 1 s in {under}/{int(entered.sum())} runs in Case 2"
    )
    ok = st.success_mask(kicked)
    visited3 = int((kicked["time_case3"] > 0).sum())
    note = f"stabilized runs: longest {_num(longest[ok].max(), '.3g', 's')}; "
    note += f"{visited3}/{len(kicked)} visited Case 3"
    return value, "", note


def _case_order_row(kicked: pd.DataFrame) -> _Row:
    if not len(kicked) or not set(st.OUT_OF_ORDER_SWITCHES) <= set(kicked.columns):
        return None
    order = st.in_paper_case_order(kicked)
    ok = st.success_mask(kicked)
    left = kicked["switches"].astype(float) > 0
    counts = ", ".join(f"{c[-2]} -> {c[-1]} {int(kicked[c].sum())}" for c in st.OUT_OF_ORDER_SWITCHES)
    value = f"{int((order & left).sum())}/{int(left.sum())} runs that left Case 1"
    note = (
        f"stabilized runs: {int((order & ok & left).sum())}/{int((ok & left).sum())}; "
        f"median {kicked['switches'].median():.0f} switches a run; out-of-order switches: {counts}"
    )
    return value, "", note


def _reentry_row(kicked: pd.DataFrame) -> _Row:
    if not len(kicked) or REENTRY not in kicked:
        return None
    ok = st.success_mask(kicked)
    back = kicked.loc[ok, REENTRY].astype(float)
    s = st.summary(back)
    missing = f"{int(ok.sum()) - s['n']} stabilized runs without a value"
    if not s["n"]:
        return "no stabilized run has a value", "", missing
    within = int(((back >= 2) & (back <= 3)).sum())
    iqr = f"{_num(s['q25'])}-{_num(s['q75'])} s"
    return f"median {_num(s['median'])} s (IQR {iqr}); {within}/{s['n']} within 2-3 s", "", missing


def _tracking_row(main: pd.DataFrame) -> _Row:
    if not len(main) or "theta_tracking_rms" not in main:
        return None
    ok = st.success_mask(main)
    pool, who = (main[ok], "stabilized runs") if ok.any() else (main, "runs (none stabilized)")
    s = st.summary(pool["theta_tracking_rms"].astype(float))
    value = f"median {_num(s['median'], '.3g', 'rad')} ({_num(np.degrees(s['median']), '.2g', 'deg')})"
    return f"{value}, 95 % {_num(s['q95'], '.3g', 'rad')}", "", f"over the whole run of {s['n']} {who}"


def _muscle_row(rows: pd.DataFrame) -> _Row:
    if CONTROLLER_COLUMN not in rows:
        return None
    muscle = rows[rows[CONTROLLER_COLUMN].astype(str).str.contains("muscle")]
    return (_rate(st.success_rate(muscle)), _torques(muscle), "") if len(muscle) else None


def _muscle_study(manifest: dict[str, Any]) -> bool:
    """Whether every run of the study drove the plant through the muscles ([muscles] enabled = true)."""
    return lookup(manifest, "muscles.enabled") is True


def _headline(
    doc: _Doc, parts: _Parts, sweeps: list[_Sweep], manifest: dict[str, Any], muscle: bool = False
) -> None:
    """The paper's rows; a muscle study answers the muscle row with its sweeps, and labels its kicks."""
    rows: list[tuple[str, str, _Row]] = [
        ("flat-ground posture controller, COM_x(0) = 0.005 m", "fails", _baseline_row(parts))
    ]
    name, paper = "stabilizable initial COM_x, no disturbance", "[-5, 9.6] cm"
    torque_sweeps = [] if muscle else sweeps
    rows += [(name + (f" ({s.label})" if s.label else ""), paper, _range_row(s)) for s in torque_sweeps] or [
        (name, paper, None)
    ]
    kick_groups = _groups(parts.kicked) if len(parts.kicked) else [("", parts.kicked)]
    who = "muscle controller" if muscle and len(parts.kicked) else ""
    for label, group in kick_groups:
        tag = ", ".join(x for x in (who, label) if x)
        rows.append(
            (
                "3 random hip kicks per run" + (f" ({tag})" if tag else ""),
                "867 of 1000 (86.7 %)",
                _kick_row(group),
            )
        )
    rows += [
        ("Case 2 after a kick", "< 1 s every time", _case2_row(parts.kicked)),
        (
            "case order: only 1 -> 2 -> 3 -> 1, once per kick",
            "1 -> 2 -> 3 -> 1",
            _case_order_row(parts.kicked),
        ),
        ("back in Case 1 after the last kick (stabilized runs)", "after 2-3 s", _reentry_row(parts.kicked)),
        ("foot angle tracking, RMS of theta - theta_des", '"quite well"', _tracking_row(parts.main)),
    ]
    muscle_name, muscle_paper = "muscle controller, no disturbance", "stabilizes Case 1 and slightly beyond"
    if muscle and sweeps:
        band = lookup(manifest, "controller.supervisor.com_enter_case2")
        band = float(band) if isinstance(band, int | float) else SupervisorParams().com_enter_case2
        rows += [
            (muscle_name + (f" ({s.label})" if s.label else ""), muscle_paper, _range_row(s, band))
            for s in sweeps
        ]
    else:
        rows.append((muscle_name, muscle_paper, _muscle_row(parts.rows)))
    doc.heading("Paper vs this run")
    doc.para(
        "The rows of the paper's results (its Section V); those this study cannot answer say "
        f'"{NOT_IN_STUDY}". Peak torques: median / 95th percentile of the runs\' peak |tau| [N m], beside '
        "the human limits (both legs)."
    )
    table = [
        [result, paper, *(row if row is not None else (NOT_IN_STUDY, "", ""))] for result, paper, row in rows
    ]
    doc.table(["result", "paper", "this run", "peak torques [N m]", "note"], table)


def _torque_section(doc: _Doc, parts: _Parts) -> None:
    doc.heading("Peak torques and human limits")
    lo, hi, leg = HUMAN.lower, HUMAN.upper, HUMAN_PER_LEG
    doc.para(
        "Limits: `logbalance.plants.human_limits.HUMAN`, both legs in parallel as the planar model lumps "
        f"them: tau1 in [{lo[0]:g}, {hi[0]:g}] N m, tau2 in [{lo[1]:g}, {hi[1]:g}] N m, twice the per-leg "
        f"isometric maximal voluntary torques (ankle plantarflexion {leg.upper[0]:g} N m, Anderson, Madigan "
        f"& Nussbaum 2007, J Biomech 40:3105; hip extension {leg.upper[1]:g} N m and flexion "
        f"{-leg.lower[1]:g} N m, Harbo, Brincks & Andersen 2012, Eur J Appl Physiol 112:267). The recorded "
        "peaks are of |tau|, without sign."
    )
    ok = st.success_mask(parts.rows)
    rows = []
    for name, pool in (
        ("all runs", parts.rows),
        ("stabilized", parts.rows[ok]),
        ("not stabilized", parts.rows[~ok]),
        ("kicked, stabilized", parts.kicked[st.success_mask(parts.kicked)]),
        ("flat-ground baseline", parts.baseline),
    ):
        if not len(pool):
            continue
        t = st.peak_torques(pool)
        rows.append(
            [
                name,
                str(len(pool)),
                _num(t["tau1_median"], ".0f"),
                _num(t["tau1_q"], ".0f"),
                f"{HUMAN.upper[0]:g}",
                _num(t["tau2_median"], ".0f"),
                _num(t["tau2_q"], ".0f"),
                f"{HUMAN.upper[1]:g}",
            ]
        )
    doc.table(
        ["runs", "n", "tau1 median", "tau1 95 %", "tau1 limit", "tau2 median", "tau2 95 %", "tau2 limit"],
        rows,
    )


def _lacks(doc: _Doc, df: pd.DataFrame, columns: tuple[str, ...]) -> bool:
    """Say which of the columns the table lacks, if any; True when the section cannot be computed."""
    missing = [c for c in columns if c not in df]
    if missing:
        doc.para(f"{NOT_IN_STUDY}: the results table has no column " + ", ".join(f"`{c}`" for c in missing))
    return bool(missing)


def _criterion_section(doc: _Doc, parts: _Parts, manifest: dict[str, Any]) -> None:
    beta = lookup(manifest, "stabilization.beta_band")
    settled = lookup(manifest, "stabilization.settled")
    settled = float(settled) if isinstance(settled, int | float) else 1e-3
    beta = float(beta) if isinstance(beta, int | float) else None
    doc.heading("Sensitivity to the stabilization criterion")
    if _lacks(doc, parts.main, st.CRITERION_COLUMNS):
        return
    table = st.criterion_sensitivity(parts.main, beta_band=beta, settled=settled)
    doc.para(
        "The criterion re-applied from the raw columns of the non-baseline runs: not fallen, Case 1 at the "
        "end, |COM_x| within the band over the final window, and (converging) the window's later half below "
        f"its earlier half or below {settled * 1000:g} mm. "
        + (
            f"|beta - beta0| <= {beta:g} rad re-applied."
            if beta is not None
            else "The beta band is not re-applied."
        )
    )
    rows = [
        [
            r.criterion,
            _rate(st.Proportion(int(r.stabilized), int(r.n), r.rate, r.rate_low, r.rate_high)),
            f"{_num(r.tau1_median, '.0f')} / {_num(r.tau1_q, '.0f')}",
            f"{_num(r.tau2_median, '.0f')} / {_num(r.tau2_q, '.0f')}",
        ]
        for r in table.itertuples()
    ]
    doc.table(
        ["criterion", "stabilized", "peak tau1 median / 95 % [N m]", "peak tau2 median / 95 % [N m]"], rows
    )


def _assumption_section(doc: _Doc, parts: _Parts, manifest: dict[str, Any]) -> None:
    if "body.mu" in parts.rows:
        mu: float | pd.Series = parts.rows["body.mu"].astype(float)
        source = "the swept body.mu of each run"
    else:
        value = lookup(manifest, "body.mu")
        mu, source = (
            (float(value), "the manifest's body.mu") if isinstance(value, int | float) else (0.6, "default")
        )
    doc.heading("Where the model's assumptions stop holding")
    if _lacks(doc, parts.rows, st.ASSUMPTION_COLUMNS):
        return
    table = st.assumption_checks(parts.rows, mu=mu)
    doc.para(
        f"Share of runs per check (Wilson 95 % intervals); friction coefficient from {source}. "
        "The model assumes rolling without slip, a foot pressed onto the log, the contact on the foot, and "
        "takes any torque."
    )
    rows = [
        [
            r.check,
            r.threshold,
            f"{r.runs}/{r.n}",
            f"{100 * r.share:.1f} % ({100 * r.share_low:.1f}-{100 * r.share_high:.1f} %)" if r.n else "-",
            str(r.stabilized_runs),
        ]
        for r in table.itertuples()
    ]
    doc.table(["check", "threshold", "runs", "share", "of them stabilized"], rows)


def _outcomes_section(doc: _Doc, parts: _Parts) -> None:
    doc.heading("Outcomes")
    rows = []
    for name, pool in (
        ("all runs", parts.rows),
        ("kicked", parts.kicked),
        ("no kick", parts.unkicked),
        ("flat-ground baseline", parts.baseline),
    ):
        if len(pool):
            kinds = figures.outcome(pool).value_counts()
            rows.append(
                [
                    name,
                    _rate(st.success_rate(pool)),
                    _torques(pool),
                    ", ".join(f"{k} {v}" for k, v in kinds.items()),
                ]
            )
    if parts.errors:
        rows.append(["lost by the harness (error)", "-", "-", f"{parts.errors} rows, left out of every rate"])
    doc.table(["runs", "stabilized", "peak torques median / 95 % [N m]", "outcomes"], rows)


def _figure_section(doc: _Doc, parts: _Parts, sweeps: list[_Sweep], fig_dir: Path) -> list[Path]:
    written: list[Path] = []
    doc.heading("Figures")

    def add(pair: tuple[Path, Path], caption: str) -> None:
        written.extend(pair)
        doc.figure(pair[0], caption)

    kicked = parts.kicked
    if len(kicked) >= 2:
        peak = st.peak_kick(kicked)
        ok = st.success_mask(kicked)
        fit = None
        try:
            fit = st.logistic_fit(peak["magnitude"].to_numpy(), ok.to_numpy())
        except ValueError:
            pass
        add(
            figures.plot_success_vs_kick(kicked, fig_dir / "success_vs_kick", fit=fit),
            "Stabilized share against the peak kick magnitude F = max |F_x|, Wilson 95 % intervals; "
            + _fit_text(fit),
        )
        add(
            figures.plot_success_vs_kick_time(kicked, fig_dir / "success_vs_kick_time"),
            "Stabilized share against the start of each run's largest kick",
        )
    every = swept_columns(parts.rows)
    swept = [c for c in every if parts.rows[c].nunique() <= MAX_SWEEP_VALUES]
    for c in swept[:4]:
        add(
            figures.plot_sweep(parts.rows, [c], fig_dir / f"sweep_{_slug(c)}"),
            f"Stabilized share against {c}",
        )
    # Drawn parameters take a new value per run: bin them instead.
    drawn = [c for c in every if c not in swept and pd.api.types.is_numeric_dtype(parts.rows[c])]
    for c in drawn[:4]:
        add(
            figures.plot_binned_success(parts.rows, parts.rows[c], fig_dir / f"drawn_{_slug(c)}", c),
            f"Stabilized share against the drawn {c}, binned, Wilson 95 % intervals",
        )
    if len(swept) >= 2:
        add(
            figures.plot_sweep(parts.rows, swept[:2], fig_dir / f"sweep_{_slug(swept[0])}_{_slug(swept[1])}"),
            f"Stabilized share over {swept[0]} and {swept[1]}",
        )
    for k, sweep in enumerate(sweeps[:4]):
        label = f" ({sweep.label})" if sweep.label else ""
        add(
            figures.plot_ic_sweep(sweep.rows, IC_COLUMN, fig_dir / f"ic_sweep_{k}", sweep.found),
            f"Outcome against the initial COM_x{label}; this run's range solid, the paper's dashed",
        )
    if not written:
        doc.para("No figure: the study has no kicks, no swept column and no initial-condition sweep.")
    return written


def _fit_text(fit: st.LogisticFit | None) -> str:
    if fit is None:
        return "no logistic fit (fewer than two distinct kick magnitudes)"
    if fit.separated:
        # Without a finite maximum the coefficients are where the optimizer stopped: quote the split only.
        return f"the outcomes are separated by F (no finite logistic fit); the step is near {fit.x50:.0f} N"
    sign = "-" if fit.slope < 0 else "+"
    return (
        f"logistic fit P = 1 / (1 + exp(-({fit.intercept:.3g} {sign} {abs(fit.slope):.3g} F/N))), "
        f"slope {fit.slope:.3g} +- {fit.slope_se:.2g} 1/N, 50 % at {fit.x50:.0f} N (n = {fit.n})"
    )


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_")


def _representative(recorded: pd.DataFrame, ids: pd.Series) -> tuple[int | None, str]:
    """A recorded scenario to show, and why: like the paper's Figure 4, a stabilized run that left
    Case 1 if there is one; among the candidates the one nearest the median number of case switches,
    so neither a run that never moved nor the most erratic one is shown."""
    if not len(recorded):
        return None, ""
    ok = st.success_mask(recorded)
    switches = (
        recorded["switches"].astype(float) if "switches" in recorded else pd.Series(0.0, recorded.index)
    )
    for mask, why in (
        (ok & (switches > 0), "a stabilized recorded run that left Case 1"),
        (ok, "a stabilized recorded run"),
        (pd.Series(True, recorded.index), "a recorded run (none stabilized)"),
    ):
        if mask.any():
            sw = switches[mask]
            pick = (sw - sw.median()).abs().sort_values(kind="stable").index[0]
            return int(ids.loc[pick]), f"{why}, with the median number of case switches"
    return None, ""


def _trajectory_section(doc: _Doc, study: Study, scenario: int | None, fig_dir: Path) -> list[Path]:
    if study.trajectories is None:
        if scenario is not None:
            raise ValueError(
                f"{study.directory}: scenario {scenario} asked for, but there is no {TRAJECTORIES}"
            )
        return []
    from logbalance.reports.mcap_log import read_mcap
    from logbalance.reports.trajectory_figure import plot_trajectory

    by_id = {int(t.attrs["scenario"]): t for t in read_mcap(study.trajectories)}
    if not by_id:
        return []
    df = study.results
    ids = df["scenario"].astype(int) if "scenario" in df else pd.Series(df.index, index=df.index)
    if scenario is not None:
        if scenario not in by_id:
            raise ValueError(f"{study.trajectories}: no scenario {scenario}; the log holds {sorted(by_id)}")
        chosen, why = scenario, "as asked"
    else:
        chosen, why = _representative(df[ids.isin(list(by_id))], ids)
        if chosen is None:
            chosen, why = min(by_id), "the log's first scenario (not in the results table)"
    row = df[ids == chosen]
    fall = None
    columns = {"fallen", "fall_time", "fall_reason"}
    if len(row) and columns <= set(row.columns) and bool(row["fallen"].fillna(False).iloc[0]):
        fall = (float(row["fall_time"].iloc[0]), str(row["fall_reason"].iloc[0]))
    pair = plot_trajectory(by_id[chosen], fig_dir / f"trajectory_{chosen}", fall=fall)
    doc.heading("A trajectory")
    doc.figure(
        pair[0],
        f"Scenario {chosen} ({why}), in the layout of the paper's Figure 4: COM_x, angles with "
        "theta_des dotted, torques; Case 2 pink, Case 3 green"
        + (f"; it fell at {fall[0]:.3g} s ({fall[1]}), frozen after the dashed line" if fall else ""),
    )
    return list(pair)


def _sweep_limits(sweep: _Sweep, manifest: dict[str, Any]) -> str:
    """The torque limits an IC sweep ran with, by the name a spec gives them ("muscles" for a muscle loop)."""
    muscle = sweep.rows["muscles.enabled"].astype(bool).all() if "muscles.enabled" in sweep.rows else None
    if muscle or (muscle is None and _muscle_study(manifest)):
        return rec.MUSCLES
    if rec.CONTROLLER_LIMITS in sweep.rows:
        return rec.limits_label(sweep.rows[rec.CONTROLLER_LIMITS].iloc[0])
    return rec.limits_label(lookup(manifest, rec.CONTROLLER_LIMITS))


def _bracket(edge: float, beyond: float) -> str:
    """An edge of the recoverable set [m] in cm to 0.1 mm, with where the search stopped finding."""
    found = f"{100 * edge:.2f} cm"
    return found + (f" (not found at {100 * beyond:.2f})" if np.isfinite(beyond) else " (outer point)")


def _recoverable_section(
    doc: _Doc, sweeps: list[_Sweep], manifest: dict[str, Any], recoverable: Study, fig_dir: Path
) -> list[Path]:
    """The controller's stabilizable ranges drawn inside the recoverable set of the same limits."""
    doc.heading("Inside the physically recoverable set")
    ranges = rec.recoverable_ranges(recoverable.results, _fixed_limits(recoverable))
    doc.para(
        f"The recoverable set comes from the recoverable-set study in `{recoverable.directory}`: for each "
        "limit set, the initial COM_x of the same rigid-lean family from which trajectory optimization "
        "found a torque history within the limits, the joint ranges, the foot's tilt bound, F_n >= 0 and "
        "|F_t| <= mu F_n that returns the body to the equilibrium at rest. A lean where no trajectory "
        "was found is not proven unrecoverable, so these are inner bounds of the true set. Share: the "
        "part of the recoverable interval the controller's contiguous range covers."
    )
    if not ranges:
        doc.para(f"{NOT_IN_STUDY}: that study has no limit set with both edges searched.")
        return []
    rows, bars = [], []
    for sweep in sweeps:
        label = _sweep_limits(sweep, manifest)
        r = rec.match(label, ranges)
        plain = not sweep.label or rec.CONTROLLER_LIMITS in sweep.label
        shown = label if plain else f"{label} ({sweep.label})"
        found = sweep.found
        low, high = (found.low, found.high) if found.found else (None, None)
        bars.append((shown, low, high))
        ours = f"[{_cm(low)}, {_cm(high)}] cm" if found.found else "none"
        if r is None:
            rows.append([shown, ours, "not computed for these limits", "-", _torques(sweep.rows)])
            continue
        against = f"[{_bracket(r.low, r.low_beyond)}, {_bracket(r.high, r.high_beyond)}]"
        if r.limits != label:
            against += f" (limits {r.limits}: unlimited actuators have no recoverable set of their own)"
        value = rec.share(low, high, r)
        rows.append([shown, ours, against, f"{100 * value:.0f} %", _torques(sweep.rows)])
    doc.table(
        ["torque limits", "controller's range", "recoverable range", "share", "peak torques [N m]"], rows
    )
    width = ", ".join(f"{r.limits} {_cm(r.width)} cm" for r in ranges)
    doc.para(f"Widths of the recoverable intervals: {width}.")
    pair = rec.plot_ranges(bars, ranges, fig_dir / "recoverable_ranges", paper=figures.PAPER_COM_RANGE)
    doc.figure(pair[0], "The controller's stabilizable ranges (blue) inside the recoverable ranges (grey).")
    return list(pair)


def _fixed_limits(study: Study) -> str:
    """The limits of a recoverable-set study that did not sweep them, as a spec names them."""
    return rec.limits_label(lookup(study.manifest, "recoverable.limits") or "as given")


def _recoverable_report(doc: _Doc, study: Study, fig_dir: Path) -> list[Path]:
    """The report of a recoverable-set study itself: edges, ranges, every solve's outcome."""
    table = study.results
    doc.para(
        f"{len(table)} edge searches ({int((table['error'] != '').sum())} lost to errors). Each bisects "
        "the initial COM_x of a rigid lean between a recovered inner point and an outer one; a point "
        "counts as recovered only when the collocation defects, every constraint and an independent "
        "re-integration of every segment pass. Not found is not a proof that no trajectory exists."
    )
    doc.heading("Edges")
    fixed = _fixed_limits(study)
    rows = []
    for _, r in table.iterrows():
        if r["error"]:
            rows.append(
                [str(r.get(rec.LIMITS, "")), str(r.get(rec.SIDE, "")), "error", "", "", "", r["error"]]
            )
            continue
        rows.append(
            [
                str(r.get(rec.LIMITS, fixed)),
                str(r["side"]),
                f"{_cm(r['recovered'])} cm",
                "-" if not np.isfinite(r["not_found"]) else f"{_cm(r['not_found'])} cm",
                f"{int(r['solves'])} in {r['solve_time']:.0f} s",
                f"{_num(r['peak_tau1'], '.0f')}, {_num(r['peak_tau2'], '.0f')}",
                f"{int(r['knots'])} knots, replay error {_num(r['max_replay_error'], '.2g')}",
            ]
        )
    doc.table(
        [
            "limits",
            "side",
            "recovered",
            "not found at",
            "solves",
            "edge peak tau1, tau2 [N m]",
            "edge trajectory",
        ],
        rows,
    )
    ranges = rec.recoverable_ranges(table, _fixed_limits(study))
    if ranges:
        doc.heading("Recoverable ranges")
        doc.table(
            ["limits", "recoverable initial COM_x", "width"],
            [
                [
                    r.limits,
                    f"[{_bracket(r.low, r.low_beyond)}, {_bracket(r.high, r.high_beyond)}]",
                    f"{_cm(r.width)} cm",
                ]
                for r in ranges
            ],
        )
    solves_path = study.directory / "solves.parquet"
    written: list[Path] = []
    if solves_path.is_file():
        solves = pd.read_parquet(solves_path)
        doc.heading("Every solve")
        counts = solves.groupby(["found", "reason"], dropna=False).size().reset_index(name="n")
        doc.table(["found", "reason", "solves"], [[str(f), str(w), str(n)] for f, w, n in counts.to_numpy()])
    if ranges:
        pair = rec.plot_ranges([], ranges, fig_dir / "recoverable_ranges", paper=figures.PAPER_COM_RANGE)
        doc.figure(pair[0], "Recoverable initial COM_x per limit set (black: the bracket of each edge).")
        written += list(pair)
    return written


def _provenance(doc: _Doc, study: Study) -> None:
    doc.heading("Provenance")
    m = study.manifest
    rows = [["results", f"{study.directory / RESULTS} ({len(study.results)} rows)"]]
    if not m:
        rows.append(["manifest", f"no {MANIFEST}"])
    spec_keys = [k for k in m if "spec" in str(k) or "resolved" in str(k)]
    for key, value in m.items():
        if key in spec_keys:
            continue
        if isinstance(value, dict):
            rows += [[f"{key}.{k}", _short(v)] for k, v in value.items()]
        else:
            rows.append([str(key), _short(value)])
    doc.table(["item", "value"], rows)
    for key in spec_keys:
        doc.para(f"Manifest `{key}`:")
        doc.code(json.dumps(m[key], indent=2, sort_keys=True, default=str))


def _short(value: Any) -> str:
    if (
        isinstance(value, list)
        and value
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        v = np.asarray(value, dtype=float)
        return f"{len(v)} values, sum {v.sum():.4g}, median {np.median(v):.4g}, max {v.max():.4g}"
    text = value if isinstance(value, str) else json.dumps(value, default=str)
    return text if len(text) <= 300 else text[:297] + "..."


def write_report(
    study_dir: str | os.PathLike,
    out_dir: str | os.PathLike | None = None,
    scenario: int | None = None,
    recoverable_dir: str | os.PathLike | None = None,
) -> ReportFiles:
    """Write report.md, report.html and figures/ for the study in ``study_dir``.

    Parameters
    ----------
    study_dir : path-like
        The study directory (results.parquet required; manifest.json and
        trajectories.mcap optional).
    out_dir : path-like, optional
        Where to write (created if missing); default ``study_dir``.
    scenario : int, optional
        The scenario of trajectories.mcap to plot; default a representative one.
    recoverable_dir : path-like, optional
        A recoverable-set study directory: the IC sweeps' ranges are then
        drawn inside its recoverable ranges, and given as a share of them.

    Returns
    -------
    ReportFiles
        The Markdown, the HTML and every figure file written.
    """
    study = load_study(study_dir)
    recoverable = load_study(recoverable_dir) if recoverable_dir is not None else None
    if recoverable is not None and "recovered" not in recoverable.results:
        raise ValueError(f"{recoverable.directory}: not a recoverable-set study (no column 'recovered')")
    out = Path(out_dir) if out_dir is not None else study.directory
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    given = study.manifest.get("name")
    name = given if isinstance(given, str) and given else study.directory.resolve().name
    if "recovered" in study.results:
        doc = _Doc()
        doc.heading(f"Recoverable-set report: {name}", 1)
        written = _recoverable_report(doc, study, fig_dir)
        _provenance(doc, study)
        return _write_documents(doc, out, f"Recoverable-set report: {name}", written)
    parts = _split(study.results)
    sweeps = _ic_sweeps(parts.unkicked)
    doc = _Doc()
    doc.heading(f"Study report: {name}", 1)
    doc.para(
        f"{len(study.results)} scenarios: {len(parts.kicked)} kicked, {len(parts.unkicked)} without a kick, "
        f"{len(parts.baseline)} on the flat-ground baseline, {parts.errors} lost by the harness. "
        "Every number is read from the study's files; nothing is simulated here."
    )
    _headline(doc, parts, sweeps, study.manifest, _muscle_study(study.manifest))
    written = _recoverable_section(doc, sweeps, study.manifest, recoverable, fig_dir) if recoverable else []
    _outcomes_section(doc, parts)
    _torque_section(doc, parts)
    written += _figure_section(doc, parts, sweeps, fig_dir)
    written += _trajectory_section(doc, study, scenario, fig_dir)
    _criterion_section(doc, parts, study.manifest)
    _assumption_section(doc, parts, study.manifest)
    _provenance(doc, study)
    return _write_documents(doc, out, f"Study report: {name}", written)


def _write_documents(doc: _Doc, out: Path, title: str, written: list[Path]) -> ReportFiles:
    md_path, html_path = out / "report.md", out / "report.html"
    for path, text in ((md_path, _markdown(doc, out)), (html_path, _html(doc, title))):
        with atomic_output(path) as tmp:
            tmp.write_text(text, encoding="utf-8")
    return ReportFiles(md_path, html_path, tuple(written))
