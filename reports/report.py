"""A study directory as a report: report.md and a self-contained report.html.

A study directory DIR holds DIR/results.parquet (one row per scenario),
DIR/manifest.json (spec, seed, versions, timings; optional here) and
optionally DIR/trajectories.mcap. ``write_report(DIR)`` reads those files
only (it never simulates: numbers come from the table, figures from the
table and the log) and writes, into DIR or ``out_dir``:

    report.md      the report, figures linked from figures/
    report.html    the same, figures embedded as base64 PNG, no external CSS or JS
    figures/       each figure as PNG and SVG

Contents: first the success, valid (the results' ``success`` column:
stabilized and within the contact's and the body's limits at every control
sample) beside the paper's criterion (``stabilized``: no contact or torque
limit checked), each labelled (``reports.verdict``); a table from before the
verdict says it has none. Then a headline table "paper vs this run" over the
rows of the paper's results that the study can answer
(shared/paper/NOTES.md), compared with the paper's kick count only on the
paper's protocol; the invalid runs by the limit broken first and every
limit's margins; peak torques beside every success rate with the human
limits of ``logbalance.plants.human_limits.HUMAN``; the figures; the
stabilization-criterion sensitivity; where the model's assumptions stop
holding; a trajectory when the study logged any; provenance.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from logbalance.plants.human_limits import HUMAN, HUMAN_PER_LEG
from logbalance.plants.validity import ValidityLimits
from logbalance.reports import figures
from logbalance.reports import recoverable as rec
from logbalance.reports import statistics as st
from logbalance.reports import verdict as vd
from logbalance.reports.document import Doc, cm, num, rate_text, to_html, to_markdown, torques_text
from logbalance.results.atomic import atomic_output
from logbalance.results.study_files import MANIFEST, RESULTS, TRAJECTORIES, Study, load_study, lookup
from logbalance.systems.loop.fall_monitor import SETTLE_BAND
from logbalance.systems.torque_controller.controller_params import SupervisorParams

__all__ = ["ReportFiles", "Study", "load_study", "lookup", "swept_columns", "write_report"]

NOT_IN_STUDY = "not in this study"
#: The paper's kick result: 867 of 1000 runs stabilized (by its criterion: no limit checked).
PAPER_KICK = (867, 1000)
#: Swept columns with more distinct values than this are drawn binned, not per value.
MAX_SWEEP_VALUES = 60
#: Column and value that mark the paper's flat-ground baseline controller.
CONTROLLER_COLUMN, BASELINE_KIND = "controller.kind", "flat_ground"
IC_COLUMN = "initial.com_x"
#: The runner's derived column: time [s] from the last kick back to Case 1.
REENTRY = "reentry_case1_after_last_kick"


@dataclass(frozen=True)
class ReportFiles:
    """The files write_report wrote."""

    markdown: Path
    html: Path
    figures: tuple[Path, ...] = ()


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
    lead: vd.Criterion  # the success the report leads with: valid success, or the paper's for old tables


def _split(df: pd.DataFrame, manifest: dict[str, Any]) -> _Parts:
    rows = st.usable(df)
    base = _baseline_mask(rows)
    main = rows[~base]
    count = st.peak_kick(main)["count"]
    lead = vd.lead_criterion(manifest, rows)
    return _Parts(rows, rows[base], main, main[count > 0], main[count == 0], len(df) - len(rows), lead)


@dataclass(frozen=True)
class _Sweep:
    """One initial-condition sweep: its label (the other swept values), rows, and stabilizable ranges.

    ``found`` is judged by the lead criterion (valid success where the table
    has the verdict), ``paper`` by the paper's criterion (``stabilized``).
    """

    label: str
    rows: pd.DataFrame
    found: st.StabilizableRange
    paper: st.StabilizableRange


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
        found = st.stabilizable_range(rows, IC_COLUMN)
        paper = st.stabilizable_range(rows, IC_COLUMN, success=st.PAPER_CRITERION)
        sweeps.append(_Sweep(label, rows, found, paper))
    return sweeps


def _both(df: pd.DataFrame, lead: vd.Criterion) -> str:
    """The lead rate and the paper's criterion's, each named: "valid success k of n (...); paper's ..."."""
    paper = f"{vd.PAPER.name} {rate_text(st.success_rate(df, st.PAPER_CRITERION))}"
    if lead is vd.PAPER:
        return f"{paper}; no validity verdict"
    return f"{lead.name} {rate_text(st.success_rate(df, lead.column))}; {paper}"


def _span(r: st.StabilizableRange) -> str:
    return f"[{cm(r.low)}, {cm(r.high)}] cm" if r.found else f"none (COM_x = {cm(r.center)} cm fails)"


# --- success, valid and by the paper's criterion ----------------------------------------------------


def _success_section(doc: Doc, parts: _Parts, sweeps: list[_Sweep], manifest: dict[str, Any]) -> None:
    """The report's lead: valid success, with the paper's criterion beside it, each labelled."""
    lead, rows = parts.lead, parts.rows
    paper = st.success_rate(rows, st.PAPER_CRITERION)
    doc.heading("Success")
    verdict = lead is not vd.PAPER
    if verdict:
        valid = st.success_rate(rows, lead.column)
        invalid = int((st.success_mask(rows, st.PAPER_CRITERION) & ~st.success_mask(rows, lead.column)).sum())
        doc.para(
            f"Valid success {rate_text(valid)}: runs stabilized and within "
            f"{vd.validity_limits(manifest, rows)} at every control sample "
            f"(the results' `{lead.column}` column, the simulator's verdict). Paper's criterion "
            f"{rate_text(paper)} (`{st.PAPER_CRITERION}`; contact and torque limits not checked). "
            f"{invalid} runs stabilized by the paper's criterion broke a limit and are not successes. "
            "Every other rate in this report is valid success unless it says the paper's criterion."
        )
    else:
        doc.para(
            f"{vd.NO_VERDICT[0].upper()}{vd.NO_VERDICT[1:]}: every rate in this report is the paper's "
            f"criterion (`{st.PAPER_CRITERION}`; contact and torque limits not checked), and a run it "
            f"counts may have slipped, lifted off or exceeded a human torque. Paper's criterion "
            f"{rate_text(paper)}."
        )
    table = []
    for name, pool in (
        ("all runs", rows),
        ("kicked", parts.kicked),
        ("no kick", parts.unkicked),
        ("flat-ground baseline", parts.baseline),
    ):
        if not len(pool):
            continue
        broke = st.success_mask(pool, st.PAPER_CRITERION) & ~st.success_mask(pool, lead.column)
        table.append(
            [
                name,
                rate_text(st.success_rate(pool, lead.column)) if verdict else vd.NO_VERDICT,
                rate_text(st.success_rate(pool, st.PAPER_CRITERION)),
                str(int(broke.sum())) if verdict else "-",
            ]
        )
    for s in sweeps:
        table.append(
            [
                "stabilizable initial COM_x" + (f" ({s.label})" if s.label else ""),
                _span(s.found) if verdict else vd.NO_VERDICT,
                _span(s.paper),
                "-",
            ]
        )
    doc.table(
        ["runs", lead.label if verdict else "valid success", vd.PAPER.label, "stabilized but invalid"], table
    )


def _invalid_section(doc: Doc, parts: _Parts) -> None:
    """The invalid runs by the limit each broke first, and every limit's worst margins over the runs."""
    doc.heading("Invalid runs: the limit broken first, and the margins")
    rows = parts.rows
    if parts.lead is vd.PAPER:
        doc.para(f"{vd.NO_VERDICT[0].upper()}{vd.NO_VERDICT[1:]}.")
        return
    if _lacks(doc, rows, ("valid", "first_violation", "first_violation_time")):
        return
    counts = st.violation_counts(rows)
    invalid = ~st.success_mask(rows, "valid")
    p = st.wilson_interval(int(invalid.sum()), len(rows))
    times = rows.loc[invalid, "first_violation_time"].astype(float)
    stabilized = int(counts["stabilized"].sum())
    doc.para(
        f"Invalid {rate_text(p)}: runs that broke a limit at some control sample; {stabilized} of them "
        "were stabilized by the paper's criterion. First violation at median "
        f"{num(times.median(), '.3g', 's')} "
        "(from the start of the run). A margin is a limit's worst slack over a run, in the limit's unit: "
        "mu F_n - |F_t| [N], F_n - F_min [N], distance of the contact inside the sole [m], torque to its "
        "bound [N m], angle to the joint's range [rad]; negative means violated."
    )
    doc.table(
        ["first limit broken", "runs", "share of invalid", "of them stabilized", "median time", "latest"],
        [
            [
                r.limit,
                str(r.runs),
                _num_pct(r.share),
                str(r.stabilized),
                num(r.time_median, ".3g", "s"),
                num(r.time_max, ".3g", "s"),
            ]
            for r in counts.itertuples()
        ],
    )
    margins = st.margin_summary(rows, 0.05)
    if not len(margins):
        doc.para(f"{NOT_IN_STUDY}: the results table has no margin_ column")
        return
    doc.table(
        ["limit", "unit", "runs checked", "median margin", "5th percentile", "worst", "runs below 0"],
        [
            [
                r.limit,
                r.unit,
                str(r.n),
                num(r.median, ".3g"),
                num(r.q, ".3g"),
                num(r.min, ".3g"),
                str(r.violated),
            ]
            if r.n
            else [r.limit, r.unit, "0", "not checked", "", "", ""]
            for r in margins.itertuples()
        ],
    )


def _num_pct(share: float) -> str:
    return num(100 * share, ".1f", "%")


# --- the headline: one function per row of the paper's table, returning (this run, torques, note) ----

_Row = tuple[str, str, str] | None  # None: not in this study


def _baseline_row(parts: _Parts) -> _Row:
    base = parts.baseline
    if not len(base):
        return None
    p = st.success_rate(base, parts.lead.column)
    verdict = "fails" if p.successes == 0 else ("stabilizes" if p.successes == p.trials else "mixed")
    reasons = figures.outcome(base).value_counts()
    note = ", ".join(f"{k} {v}" for k, v in reasons.items())
    if IC_COLUMN in base:
        note += "; initial COM_x " + ", ".join(f"{cm(v)}" for v in sorted(base[IC_COLUMN].unique())) + " cm"
    return f"{verdict}: {_both(base, parts.lead)}", torques_text(base), note


def _edge_text(edge: float, beyond: float | None, which: str) -> str:
    """Where the true edge lies, given the last stabilized value and the failed one beyond it."""
    if beyond is None:
        return f"{which} edge at the end of the sweep: the true edge is at {cm(edge)} cm or beyond"
    lo, hi = sorted((edge, beyond))
    return f"{which} edge between {cm(lo)} and {cm(hi)} cm"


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
            words.append(f"{side} edge reaches {whose} {cm(ref)} cm")
        elif beyond is None:
            words.append(f"the sweep stops short of {whose} {side} edge {cm(ref)} cm")
        else:
            words.append(f"{side} edge short of {whose} {cm(ref)} cm")
    return ", ".join(words)


def _settling(rows: pd.DataFrame, lead: vd.Criterion) -> str:
    """How the successful runs settle: median time to stay within SETTLE_BAND, COM_x sign changes."""
    if not {"settle_time", "com_x_crossings"} <= set(rows.columns):
        return ""
    ok = rows[st.success_mask(rows, lead.column)]
    if not len(ok):
        return ""
    t, crossings = ok["settle_time"].astype(float), ok["com_x_crossings"].astype(float)
    return (
        f"; {lead.runs} settle (|COM_x| < {1e3 * SETTLE_BAND:g} mm for good) in median "
        f"{t.median():.2g} s (max {t.max():.2g} s) with median {crossings.median():.0f} COM_x sign changes"
    )


def _range_row(sweep: _Sweep, lead: vd.Criterion, case1_band: float | None = None) -> _Row:
    """An IC sweep's headline row; with ``case1_band`` [m] (the muscle row) compared with the Case 1 band.

    The edges and the comparison are of the lead criterion's range; the paper's criterion's range is
    given beside it.
    """
    r = sweep.found
    reference = figures.PAPER_COM_RANGE if case1_band is None else (-case1_band, case1_band)
    whose = "the paper's" if case1_band is None else "Case 1's"
    if r.found:
        value = f"{lead.name} [{cm(r.low)}, {cm(r.high)}] cm"
        note = f"{_edge_text(r.low, r.below, 'lower')}; {_edge_text(r.high, r.above, 'upper')}"
        note += f"; sweep step {cm(r.resolution)} cm; {_versus_paper(r, reference, whose)}"
        note += _settling(sweep.rows, lead)
    else:
        value, note = f"{lead.name}: none, COM_x = {cm(r.center)} cm is not a {lead.run}", ""
    if r.isolated:
        note += "; isolated successes at " + ", ".join(cm(v) for v in r.isolated) + " cm"
    if lead is vd.PAPER:
        value += "; no validity verdict"
    else:
        value += f"; {vd.PAPER.name} {_span(sweep.paper)}"
        if sweep.paper.found:
            note += f"; {vd.PAPER.name}: {_versus_paper(sweep.paper, reference, whose)}"
    return value, torques_text(sweep.rows), note


def _kick_row(kicked: pd.DataFrame, lead: vd.Criterion, manifest: dict[str, Any]) -> _Row:
    """A kick group's row: both rates; the comparison with the paper's 86.7 % only on the paper's protocol."""
    if not len(kicked):
        return None
    counts = ", ".join(str(int(k)) for k in sorted(st.peak_kick(kicked)["count"].unique()))
    # The protocol as the table shows it, beside the paper's N(50 N, 80 N) in the first 8 s.
    forces = kicked[st.kick_force_columns(kicked)].to_numpy(float)
    forces = forces[np.isfinite(forces)]
    starts = [c.replace("_F_x", "_t") for c in st.kick_force_columns(kicked)]
    t = kicked[[c for c in starts if c in kicked]].to_numpy(float)
    t = t[np.isfinite(t)]
    sd = forces.std(ddof=1) if forces.size > 1 else 0.0
    drawn = f"kicks per run {counts}; F_x mean {forces.mean():.3g} N, sd {sd:.3g} N"
    if t.size:
        drawn += f"; starts in [{t.min():.3g}, {t.max():.3g}] s"
    differences = vd.protocol_differences(manifest, kicked)
    if differences:
        versus = f"not the paper's protocol ({'; '.join(differences)}): no comparison with its 86.7 %"
    else:
        p = st.success_rate(kicked, st.PAPER_CRITERION)
        inside = "inside" if p.contains(PAPER_KICK[0] / PAPER_KICK[1]) else "outside"
        versus = (
            f"the paper's protocol; the paper's 86.7 % lies {inside} this run's 95 % interval by the "
            "paper's criterion (the paper checked no contact or torque limit)"
        )
    return _both(kicked, lead), torques_text(kicked), f"{versus}; {drawn}"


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


#: The longest Case 2 episode [s] that began after the run's first kick; CASE2_ANY also counts the
#: episodes the initial lean began before any kick.
CASE2_KICKED, CASE2_ANY = "case2_longest_kicked", "case2_longest"


def _case2_row(kicked: pd.DataFrame, lead: vd.Criterion) -> _Row:
    column = CASE2_KICKED if CASE2_KICKED in kicked else CASE2_ANY
    if not len(kicked) or not {column, "time_case3"} <= set(kicked.columns):
        return None
    fallback = (
        f"; from `{CASE2_ANY}`: this table has no `{CASE2_KICKED}`, so an episode the initial lean began "
        "before any kick counts too"
        if column == CASE2_ANY
        else ""
    )
    longest = kicked[column].astype(float)
    entered = longest > 0
    if not entered.any():
        return "no run entered Case 2 after a kick", "", fallback.removeprefix("; ")
    under = int((longest[entered] < 1.0).sum())
    value = (
        f"longest {longest.max():.3g} s; every episode < 1 s in {under}/{int(entered.sum())} runs "
        "that entered Case 2 after a kick"
    )
    ok = st.success_mask(kicked, lead.column)
    visited3 = int((kicked["time_case3"] > 0).sum())
    note = f"{lead.runs}: longest {num(longest[ok].max(), '.3g', 's')}; "
    note += f"{visited3}/{len(kicked)} visited Case 3{fallback}"
    return value, "", note


def _case_order_row(kicked: pd.DataFrame, lead: vd.Criterion) -> _Row:
    if not len(kicked) or not set(st.OUT_OF_ORDER_SWITCHES) <= set(kicked.columns):
        return None
    order = st.in_paper_case_order(kicked)
    ok = st.success_mask(kicked, lead.column)
    left = kicked["switches"].astype(float) > 0
    counts = ", ".join(f"{c[-2]} -> {c[-1]} {int(kicked[c].sum())}" for c in st.OUT_OF_ORDER_SWITCHES)
    value = f"{int((order & left).sum())}/{int(left.sum())} runs that left Case 1"
    note = (
        f"{lead.runs}: {int((order & ok & left).sum())}/{int((ok & left).sum())}; "
        f"median {kicked['switches'].median():.0f} switches a run; out-of-order switches: {counts}"
    )
    return value, "", note


def _reentry_row(kicked: pd.DataFrame, lead: vd.Criterion) -> _Row:
    if not len(kicked) or REENTRY not in kicked:
        return None
    ok = st.success_mask(kicked, lead.column)
    back = kicked.loc[ok, REENTRY].astype(float)
    s = st.summary(back)
    missing = f"over the {lead.runs}; {int(ok.sum()) - s['n']} of them without a value"
    if not s["n"]:
        return f"no {lead.run} has a value", "", missing
    within = int(((back >= 2) & (back <= 3)).sum())
    iqr = f"{num(s['q25'])}-{num(s['q75'])} s"
    return f"median {num(s['median'])} s (IQR {iqr}); {within}/{s['n']} within 2-3 s", "", missing


def _tracking_row(main: pd.DataFrame, lead: vd.Criterion) -> _Row:
    if not len(main) or "theta_tracking_rms" not in main:
        return None
    ok = st.success_mask(main, lead.column)
    pool, who = (main[ok], lead.runs) if ok.any() else (main, f"runs (no {lead.run})")
    s = st.summary(pool["theta_tracking_rms"].astype(float))
    value = f"median {num(s['median'], '.3g', 'rad')} ({num(np.degrees(s['median']), '.2g', 'deg')})"
    return f"{value}, 95 % {num(s['q95'], '.3g', 'rad')}", "", f"over the whole run of {s['n']} {who}"


def _muscle_row(rows: pd.DataFrame, lead: vd.Criterion) -> _Row:
    if CONTROLLER_COLUMN not in rows:
        return None
    muscle = rows[rows[CONTROLLER_COLUMN].astype(str).str.contains("muscle")]
    return (_both(muscle, lead), torques_text(muscle), "") if len(muscle) else None


def _muscle_study(manifest: dict[str, Any]) -> bool:
    """Whether every run of the study drove the plant through the muscles ([muscles] enabled = true)."""
    return lookup(manifest, "muscles.enabled") is True


def _headline(
    doc: Doc, parts: _Parts, sweeps: list[_Sweep], manifest: dict[str, Any], muscle: bool = False
) -> None:
    """The paper's rows; a muscle study answers the muscle row with its sweeps, and labels its kicks."""
    lead = parts.lead
    rows: list[tuple[str, str, _Row]] = [
        ("flat-ground posture controller, COM_x(0) = 0.005 m", "fails", _baseline_row(parts))
    ]
    name, paper = "stabilizable initial COM_x, no disturbance", "[-5, 9.6] cm"
    torque_sweeps = [] if muscle else sweeps
    rows += [
        (name + (f" ({s.label})" if s.label else ""), paper, _range_row(s, lead)) for s in torque_sweeps
    ] or [(name, paper, None)]
    kick_groups = _groups(parts.kicked) if len(parts.kicked) else [("", parts.kicked)]
    who = "muscle controller" if muscle and len(parts.kicked) else ""
    for label, group in kick_groups:
        tag = ", ".join(x for x in (who, label) if x)
        rows.append(
            (
                "3 random hip kicks per run" + (f" ({tag})" if tag else ""),
                "867 of 1000 (86.7 %)",
                _kick_row(group, lead, manifest),
            )
        )
    rows += [
        ("Case 2 after a kick", "< 1 s every time", _case2_row(parts.kicked, lead)),
        (
            "case order: only 1 -> 2 -> 3 -> 1, once per kick",
            "1 -> 2 -> 3 -> 1",
            _case_order_row(parts.kicked, lead),
        ),
        ("back in Case 1 after the last kick", "after 2-3 s", _reentry_row(parts.kicked, lead)),
        ("foot angle tracking, RMS of theta - theta_des", '"quite well"', _tracking_row(parts.main, lead)),
    ]
    muscle_name, muscle_paper = "muscle controller, no disturbance", "stabilizes Case 1 and slightly beyond"
    if muscle and sweeps:
        band = lookup(manifest, "controller.supervisor.com_enter_case2")
        band = float(band) if isinstance(band, int | float) else SupervisorParams().com_enter_case2
        rows += [
            (muscle_name + (f" ({s.label})" if s.label else ""), muscle_paper, _range_row(s, lead, band))
            for s in sweeps
        ]
    else:
        rows.append((muscle_name, muscle_paper, _muscle_row(parts.rows, lead)))
    doc.heading("Paper vs this run")
    judged = (
        "Rates and ranges are valid success first and the paper's criterion beside it; the paper checked "
        "no contact or torque limit, so its numbers compare with the paper's criterion."
        if lead is not vd.PAPER
        else f"Rates and ranges are the paper's criterion: {vd.NO_VERDICT}."
    )
    doc.para(
        "The rows of the paper's results (its Section V); those this study cannot answer say "
        f'"{NOT_IN_STUDY}". {judged} Peak torques: median / 95th percentile of the runs\' peak |tau| '
        "[N m], beside the human limits (both legs)."
    )
    table = [
        [result, paper, *(row if row is not None else (NOT_IN_STUDY, "", ""))] for result, paper, row in rows
    ]
    doc.table(["result", "paper", "this run", "peak torques [N m]", "note"], table)


def _torque_section(doc: Doc, parts: _Parts) -> None:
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
    lead = parts.lead
    ok = st.success_mask(parts.rows, lead.column)
    pools = [
        ("all runs", parts.rows),
        (lead.runs, parts.rows[ok]),
        (f"not a {lead.run}", parts.rows[~ok]),
        (f"kicked, {lead.runs}", parts.kicked[st.success_mask(parts.kicked, lead.column)]),
        ("flat-ground baseline", parts.baseline),
    ]
    if lead is not vd.PAPER:
        broke = st.success_mask(parts.rows, st.PAPER_CRITERION) & ~ok
        pools.insert(3, ("stabilized by the paper's criterion but invalid", parts.rows[broke]))
    rows = []
    for name, pool in pools:
        if not len(pool):
            continue
        t = st.peak_torques(pool)
        rows.append(
            [
                name,
                str(len(pool)),
                num(t["tau1_median"], ".0f"),
                num(t["tau1_q"], ".0f"),
                f"{HUMAN.upper[0]:g}",
                num(t["tau2_median"], ".0f"),
                num(t["tau2_q"], ".0f"),
                f"{HUMAN.upper[1]:g}",
            ]
        )
    doc.table(
        ["runs", "n", "tau1 median", "tau1 95 %", "tau1 limit", "tau2 median", "tau2 95 %", "tau2 limit"],
        rows,
    )


def _lacks(doc: Doc, df: pd.DataFrame, columns: tuple[str, ...]) -> bool:
    """Say which of the columns the table lacks, if any; True when the section cannot be computed."""
    missing = [c for c in columns if c not in df]
    if missing:
        doc.para(f"{NOT_IN_STUDY}: the results table has no column " + ", ".join(f"`{c}`" for c in missing))
    return bool(missing)


def _criterion_section(doc: Doc, parts: _Parts, manifest: dict[str, Any]) -> None:
    beta = lookup(manifest, "stabilization.beta_band")
    settled = lookup(manifest, "stabilization.settled")
    settled = float(settled) if isinstance(settled, int | float) else 1e-3
    beta = float(beta) if isinstance(beta, int | float) else None
    doc.heading("Sensitivity to the stabilization criterion")
    if _lacks(doc, parts.main, st.CRITERION_COLUMNS):
        return
    table = st.criterion_sensitivity(parts.main, beta_band=beta, settled=settled)
    doc.para(
        "The paper's criterion re-applied from the raw columns of the non-baseline runs (no contact or "
        "torque limit checked): not fallen, Case 1 at the "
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
            rate_text(st.Proportion(int(r.stabilized), int(r.n), r.rate, r.rate_low, r.rate_high)),
            f"{num(r.tau1_median, '.0f')} / {num(r.tau1_q, '.0f')}",
            f"{num(r.tau2_median, '.0f')} / {num(r.tau2_q, '.0f')}",
        ]
        for r in table.itertuples()
    ]
    doc.table(
        ["criterion", "stabilized", "peak tau1 median / 95 % [N m]", "peak tau2 median / 95 % [N m]"], rows
    )


def _friction(parts: _Parts, manifest: dict[str, Any]) -> tuple[float | pd.Series, str]:
    """The friction coefficient [1] of the runs, and where it came from: validity.mu (body.mu in
    tables and manifests from before the verdict), per run where swept, else ValidityLimits' default."""
    for key in ("validity.mu", "body.mu"):
        if key in parts.rows:
            return parts.rows[key].astype(float), f"the swept {key} of each run"
        value = lookup(manifest, key)
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value), f"the manifest's {key}"
    return ValidityLimits.mu, f"the default {ValidityLimits.mu:g}"


def _assumption_section(doc: Doc, parts: _Parts, manifest: dict[str, Any]) -> None:
    mu, source = _friction(parts, manifest)
    doc.heading("Where the model's assumptions stop holding")
    if _lacks(doc, parts.rows, st.ASSUMPTION_COLUMNS):
        return
    table = st.assumption_checks(parts.rows, mu=mu)
    doc.para(
        f"Share of runs per check from the runs' peak columns (Wilson 95 % intervals); friction "
        f"coefficient from {source}. The model assumes rolling without slip, a foot pressed onto the log, "
        "the contact on the foot, and takes any torque. The last column counts the runs stabilized by the "
        "paper's criterion."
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
    doc.table(["check", "threshold", "runs", "share", "of them stabilized (paper's criterion)"], rows)


def _outcomes_section(doc: Doc, parts: _Parts) -> None:
    doc.heading("Outcomes")
    verdict = parts.lead is not vd.PAPER
    rows = []
    for name, pool in (
        ("all runs", parts.rows),
        ("kicked", parts.kicked),
        ("no kick", parts.unkicked),
        ("flat-ground baseline", parts.baseline),
    ):
        if len(pool):
            kinds = figures.outcome(pool).value_counts()
            rates = [rate_text(st.success_rate(pool, c)) for c in (parts.lead.column, st.PAPER_CRITERION)]
            rows.append(
                [
                    name,
                    *(rates if verdict else rates[1:]),
                    torques_text(pool),
                    ", ".join(f"{k} {v}" for k, v in kinds.items()),
                ]
            )
    if parts.errors:
        dashes = ["-", "-"] if verdict else ["-"]
        rows.append(
            ["lost by the harness (error)", *dashes, "-", f"{parts.errors} rows, left out of every rate"]
        )
    rates = ["valid success", "paper's criterion"] if verdict else ["paper's criterion (no validity verdict)"]
    doc.table(["runs", *rates, "peak torques median / 95 % [N m]", "outcomes"], rows)


def _figure_section(doc: Doc, parts: _Parts, sweeps: list[_Sweep], fig_dir: Path) -> list[Path]:
    written: list[Path] = []
    doc.heading("Figures")

    def add(pair: tuple[Path, Path], caption: str) -> None:
        written.extend(pair)
        doc.figure(pair[0], caption)

    kicked, column = parts.kicked, parts.lead.column
    share = f"{figures.share_label(column).capitalize()} share"
    if len(kicked) >= 2:
        peak = st.peak_kick(kicked)
        ok = st.success_mask(kicked, column)
        fit = None
        try:
            fit = st.logistic_fit(peak["magnitude"].to_numpy(), ok.to_numpy())
        except ValueError:
            pass
        drawn = fit if fit is not None and not fit.all_equal else None  # a flat curve shows nothing
        add(
            figures.plot_success_vs_kick(kicked, fig_dir / "success_vs_kick", fit=drawn, success=column),
            f"{share} against the peak kick magnitude F = max |F_x|, Wilson 95 % intervals; "
            + _fit_text(fit),
        )
        add(
            figures.plot_success_vs_kick_time(kicked, fig_dir / "success_vs_kick_time", success=column),
            f"{share} against the start of each run's largest kick",
        )
    every = swept_columns(parts.rows)
    swept = [c for c in every if parts.rows[c].nunique() <= MAX_SWEEP_VALUES]
    for c in swept[:4]:
        add(
            figures.plot_sweep(parts.rows, [c], fig_dir / f"sweep_{_slug(c)}", success=column),
            f"{share} against {c}",
        )
    # Drawn parameters take a new value per run: bin them instead.
    drawn = [c for c in every if c not in swept and pd.api.types.is_numeric_dtype(parts.rows[c])]
    for c in drawn[:4]:
        add(
            figures.plot_binned_success(
                parts.rows, parts.rows[c], fig_dir / f"drawn_{_slug(c)}", c, success=column
            ),
            f"{share} against the drawn {c}, binned, Wilson 95 % intervals",
        )
    if len(swept) >= 2:
        add(
            figures.plot_sweep(
                parts.rows, swept[:2], fig_dir / f"sweep_{_slug(swept[0])}_{_slug(swept[1])}", success=column
            ),
            f"{share} over {swept[0]} and {swept[1]}",
        )
    for k, sweep in enumerate(sweeps[:4]):
        label = f" ({sweep.label})" if sweep.label else ""
        add(
            figures.plot_ic_sweep(sweep.rows, IC_COLUMN, fig_dir / f"ic_sweep_{k}", sweep.found),
            f"Outcome against the initial COM_x{label}; this run's range ({parts.lead.name}) solid, "
            "the paper's dashed",
        )
    if not written:
        doc.para("No figure: the study has no kicks, no swept column and no initial-condition sweep.")
    return written


def _fit_text(fit: st.LogisticFit | None) -> str:
    """The logistic fit of success against the peak kick F [N] in words; a 50 % point only if it has one."""
    if fit is None:
        return "no logistic fit (fewer than two distinct kick magnitudes)"
    if fit.all_equal:
        return (
            f"{'every' if fit.successes else 'no'} run of {fit.n} succeeded: no logistic fit, no 50 % point"
        )
    at = f"50 % at {fit.x50:.0f} N" if np.isfinite(fit.x50) else "no 50 % point within the observed F"
    if fit.separated:
        return (
            "the outcomes are separated by F (no finite maximum-likelihood fit); Firth's penalized fit: "
            f"{at} (n = {fit.n})"
        )
    sign = "-" if fit.slope < 0 else "+"
    return (
        f"logistic fit P = 1 / (1 + exp(-({fit.intercept:.3g} {sign} {abs(fit.slope):.3g} F/N))), "
        f"slope {fit.slope:.3g} +- {fit.slope_se:.2g} 1/N, {at} (n = {fit.n})"
    )


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_")


def _representative(recorded: pd.DataFrame, ids: pd.Series) -> tuple[int | None, str]:
    """A recorded scenario to show, and why: like the paper's Figure 4, a successful run (valid success
    where the table has the verdict) that left Case 1 if there is one; among the candidates the one
    nearest the median number of case switches, so neither a run that never moved nor the most erratic
    one is shown."""
    if not len(recorded):
        return None, ""
    ok = st.success_mask(recorded)
    what = figures.share_label(st.success_column(recorded))
    switches = (
        recorded["switches"].astype(float) if "switches" in recorded else pd.Series(0.0, recorded.index)
    )
    for mask, why in (
        (ok & (switches > 0), f"a recorded run that left Case 1, {what}"),
        (ok, f"a recorded run, {what}"),
        (pd.Series(True, recorded.index), f"a recorded run (none {what})"),
    ):
        if mask.any():
            sw = switches[mask]
            pick = (sw - sw.median()).abs().sort_values(kind="stable").index[0]
            return int(ids.loc[pick]), f"{why}, with the median number of case switches"
    return None, ""


def _trajectory_section(doc: Doc, study: Study, scenario: int | None, fig_dir: Path) -> list[Path]:
    if study.trajectories is None:
        if scenario is not None:
            raise ValueError(
                f"{study.directory}: scenario {scenario} asked for, but there is no {TRAJECTORIES}"
            )
        return []
    from logbalance.reports.trajectory_figure import plot_trajectory
    from logbalance.results.mcap_log import read_mcap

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
    """The torque limits an IC sweep was judged by, as a spec names them ("muscles" for a muscle loop)."""
    muscle = sweep.rows["muscles.enabled"].astype(bool).all() if "muscles.enabled" in sweep.rows else None
    if muscle or (muscle is None and _muscle_study(manifest)):
        return rec.MUSCLES
    return rec.sweep_limits(sweep.rows, manifest)


def _bracket(edge: float, beyond: float) -> str:
    """An edge of the recoverable set [m] in cm to 0.1 mm, with where the search stopped finding."""
    found = f"{100 * edge:.2f} cm"
    return found + (f" (not found at {100 * beyond:.2f})" if np.isfinite(beyond) else " (outer point)")


def _recoverable_section(
    doc: Doc, sweeps: list[_Sweep], manifest: dict[str, Any], recoverable: list[Study], fig_dir: Path
) -> list[Path]:
    """The controller's stabilizable ranges drawn inside the recoverable set of the same limits and mu."""
    doc.heading("Inside the physically recoverable set")
    ranges = [r for study in recoverable for r in rec.study_ranges(study)]
    judged = figures.share_label(st.success_column(sweeps[0].rows)) if sweeps else ""
    studies = ", ".join(f"`{study.directory}`" for study in recoverable)
    kind = "studies" if len(recoverable) > 1 else "study"
    doc.para(
        f"The recoverable set comes from the recoverable-set {kind} in {studies}: for each limit set "
        "and friction coefficient mu, the initial COM_x of the same "
        "rigid-lean family from which trajectory optimization found a torque history within the limits, "
        "the joint ranges, the foot's tilt bound, F_n >= 0 and |F_t| <= mu F_n that returns the body to "
        "the equilibrium at rest. A lean where no trajectory was found is not proven unrecoverable, so "
        "these are inner bounds of the true set. Each IC sweep is compared only with the recoverable "
        "range of the same torque limits (the body's, validity.torque_limits; controller.torque_limits "
        "in studies from before the validity verdict) and the same mu. Share: the part of the "
        f"recoverable interval the controller's contiguous range ({judged or 'stabilized'}) covers."
    )
    if not ranges:
        doc.para(f"{NOT_IN_STUDY}: no limit set with both edges searched in {studies}.")
        return []
    every = pd.concat([s.rows for s in sweeps]) if sweeps else pd.DataFrame()
    others = [c for c in swept_columns(every) if c not in _MATCHED_COLUMNS]
    rows, bars, assumed = [], [], False
    for sweep in sweeps:
        label = _sweep_limits(sweep, manifest)
        mu, guessed = rec.sweep_mu(sweep.rows, manifest)
        assumed |= guessed
        r = rec.match(label, mu, ranges)
        extra = ", ".join(
            f"{c} = {v}"
            for c, v in ((c, sweep.rows[c].iloc[0]) for c in others if c in sweep.rows)
            if not (c in _LIMIT_COLUMNS and rec.limits_label(v) == label)
        )
        shown = label if not extra else f"{label} ({extra})"
        mu_text = f"{mu:g}" + (" (assumed)" if guessed else "")
        found = sweep.found
        low, high = (found.low, found.high) if found.found else (None, None)
        bars.append((f"{shown}, mu = {mu_text}", low, high))
        ours = f"[{cm(low)}, {cm(high)}] cm" if found.found else "none"
        if r is None:
            missing = f"no recoverable set at mu = {mu:g} and these limits"
            rows.append([shown, mu_text, ours, missing, "-", torques_text(sweep.rows)])
            continue
        against = f"[{_bracket(r.low, r.low_beyond)}, {_bracket(r.high, r.high_beyond)}]"
        if r.limits != label:
            against += f" (limits {r.limits}: unlimited actuators have no recoverable set of their own)"
        value = rec.share(low, high, r)
        rows.append([shown, mu_text, ours, against, f"{100 * value:.0f} %", torques_text(sweep.rows)])
    header = f"controller's range ({judged})" if judged else "controller's range"
    share = f"share ({judged})" if judged else "share"
    doc.table(["torque limits", "mu", header, "recoverable range", share, "peak torques [N m]"], rows)
    width = "; ".join(f"{rec.range_label(r)}: {cm(r.width)} cm" for r in ranges)
    doc.para(f"Widths of the recoverable intervals: {width}.")
    notes = []
    if assumed:
        notes.append(
            f"this study's results and manifest give no friction coefficient (a study from before the "
            f"validity verdict): mu = {rec.DEFAULT_MU:g}, the simulator's default, is assumed"
        )
    if any(r.mu_assumed for r in ranges):
        notes.append(
            f"a recoverable-set study without a recorded friction coefficient is taken at the default "
            f"mu = {rec.DEFAULT_MU:g}"
        )
    if notes:
        doc.para("Note: " + "; ".join(notes) + ".")
    pair = rec.plot_ranges(
        bars, ranges, fig_dir / "recoverable_ranges", paper=figures.PAPER_COM_RANGE, judged=judged
    )
    doc.figure(
        pair[0],
        f"The controller's stabilizable ranges ({judged or 'stabilized'}, blue) inside the recoverable "
        "ranges (grey).",
    )
    return list(pair)


#: Columns shown in their own columns of the recoverable-set table, not in a sweep's label.
_MATCHED_COLUMNS = (IC_COLUMN, rec.MU, rec.BODY_MU)
#: Torque-limit columns: left out of a sweep's label where they name the limits it is matched by.
_LIMIT_COLUMNS = (rec.VALIDITY_LIMITS, rec.CONTROLLER_LIMITS)


def _recoverable_report(doc: Doc, study: Study, fig_dir: Path) -> list[Path]:
    """The report of a recoverable-set study itself: edges, ranges, every solve's outcome."""
    table = study.results
    doc.para(
        f"{len(table)} edge searches ({int((table['error'] != '').sum())} lost to errors). Each bisects "
        "the initial COM_x of a rigid lean between a recovered inner point and an outer one; a point "
        "counts as recovered only when the collocation defects, every constraint and an independent "
        "re-integration of every segment pass. Not found is not a proof that no trajectory exists."
    )
    doc.heading("Edges")
    fixed = rec.fixed_limits(study.manifest)
    given_mu = rec.fixed_mu(study.manifest)
    mu_column = next((c for c in (rec.MU, rec.BODY_MU) if c in table), None)

    def mu_text(r: pd.Series) -> str:
        mu = r[mu_column] if mu_column else given_mu
        return f"{rec.DEFAULT_MU:g} (assumed)" if mu is None or pd.isna(mu) else f"{float(mu):g}"

    rows = []
    for _, r in table.iterrows():
        if r["error"]:
            rows.append(
                [
                    str(r.get(rec.LIMITS, "")),
                    mu_text(r),
                    str(r.get(rec.SIDE, "")),
                    "error",
                    "",
                    "",
                    "",
                    r["error"],
                ]
            )
            continue
        rows.append(
            [
                str(r.get(rec.LIMITS, fixed)),
                mu_text(r),
                str(r["side"]),
                f"{cm(r['recovered'])} cm",
                "-" if not np.isfinite(r["not_found"]) else f"{cm(r['not_found'])} cm",
                f"{int(r['solves'])} in {r['solve_time']:.0f} s",
                f"{num(r['peak_tau1'], '.0f')}, {num(r['peak_tau2'], '.0f')}",
                f"{int(r['knots'])} knots, replay error {num(r['max_replay_error'], '.2g')}",
            ]
        )
    doc.table(
        [
            "limits",
            "mu",
            "side",
            "recovered",
            "not found at",
            "solves",
            "edge peak tau1, tau2 [N m]",
            "edge trajectory",
        ],
        rows,
    )
    ranges = rec.study_ranges(study)
    if ranges:
        doc.heading("Recoverable ranges")
        doc.table(
            ["limits", "mu", "recoverable initial COM_x", "width"],
            [
                [
                    r.limits,
                    f"{r.mu:g}" + (" (assumed)" if r.mu_assumed else ""),
                    f"[{_bracket(r.low, r.low_beyond)}, {_bracket(r.high, r.high_beyond)}]",
                    f"{cm(r.width)} cm",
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
        doc.figure(
            pair[0], "Recoverable initial COM_x per limit set and mu (black: the bracket of each edge)."
        )
        written += list(pair)
    return written


def _provenance(doc: Doc, study: Study) -> None:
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
    recoverable_dir: str | os.PathLike | Sequence[str | os.PathLike] | None = None,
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
    recoverable_dir : path-like or sequence of path-likes, optional
        One or several recoverable-set study directories: each IC sweep's
        range is then drawn inside the recoverable range of the same torque
        limits and friction coefficient mu from any of them (the first found),
        and given as a share of it.

    Returns
    -------
    ReportFiles
        The Markdown, the HTML and every figure file written.
    """
    study = load_study(study_dir)
    if recoverable_dir is None:
        recoverable_dirs: list[str | os.PathLike] = []
    elif isinstance(recoverable_dir, str | os.PathLike):
        recoverable_dirs = [recoverable_dir]
    else:
        recoverable_dirs = list(recoverable_dir)
    recoverable = [load_study(d) for d in recoverable_dirs]
    for r in recoverable:
        if "recovered" not in r.results:
            raise ValueError(f"{r.directory}: not a recoverable-set study (no column 'recovered')")
    out = Path(out_dir) if out_dir is not None else study.directory
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    given = study.manifest.get("name")
    name = given if isinstance(given, str) and given else study.directory.resolve().name
    if "recovered" in study.results:
        doc = Doc()
        doc.heading(f"Recoverable-set report: {name}", 1)
        written = _recoverable_report(doc, study, fig_dir)
        _provenance(doc, study)
        return _write_documents(doc, out, f"Recoverable-set report: {name}", written)
    parts = _split(study.results, study.manifest)
    sweeps = _ic_sweeps(parts.unkicked)
    doc = Doc()
    doc.heading(f"Study report: {name}", 1)
    doc.para(
        f"{len(study.results)} scenarios: {len(parts.kicked)} kicked, {len(parts.unkicked)} without a kick, "
        f"{len(parts.baseline)} on the flat-ground baseline, {parts.errors} lost by the harness. "
        "Every number is read from the study's files; nothing is simulated here."
    )
    _success_section(doc, parts, sweeps, study.manifest)
    _headline(doc, parts, sweeps, study.manifest, _muscle_study(study.manifest))
    _invalid_section(doc, parts)
    written = _recoverable_section(doc, sweeps, study.manifest, recoverable, fig_dir) if recoverable else []
    _outcomes_section(doc, parts)
    _torque_section(doc, parts)
    written += _figure_section(doc, parts, sweeps, fig_dir)
    written += _trajectory_section(doc, study, scenario, fig_dir)
    _criterion_section(doc, parts, study.manifest)
    _assumption_section(doc, parts, study.manifest)
    _provenance(doc, study)
    return _write_documents(doc, out, f"Study report: {name}", written)


def _write_documents(doc: Doc, out: Path, title: str, written: list[Path]) -> ReportFiles:
    md_path, html_path = out / "report.md", out / "report.html"
    for path, text in ((md_path, to_markdown(doc, out)), (html_path, to_html(doc, title))):
        with atomic_output(path) as tmp:
            tmp.write_text(text, encoding="utf-8")
    return ReportFiles(md_path, html_path, tuple(written))
