"""The headline table "paper vs this run": one row per result of the paper's Section V.

Each row function returns (this run, peak torques, note) or None where the
study cannot answer ("not in this study"). Rates and ranges are the lead
criterion's (valid success where the table has the verdict) with the
paper's criterion beside them; a kick group is compared with the paper's
867 of 1000 only where it ran the paper's protocol (``verdict.protocol_differences``).
A muscle study (the manifest's resolved ``muscles.enabled``) answers the
muscle row with its IC sweeps, compared with the Case 1 band. COM_x in m,
shown in cm; times in s; torques in N m.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from logbalance.reports import figures
from logbalance.reports import statistics as st
from logbalance.reports import verdict as vd
from logbalance.reports.document import Doc, cm, num, torques_text
from logbalance.reports.study_rows import (
    MAX_SWEEP_VALUES,
    NOT_IN_STUDY,
    Parts,
    Sweep,
    both_rates,
    muscle_study,
    span_text,
    swept_columns,
)
from logbalance.results.study_files import lookup
from logbalance.systems.loop.fall_monitor import SETTLE_BAND
from logbalance.systems.torque_controller.controller_params import SupervisorParams

#: The paper's kick result: 867 of 1000 runs stabilized (by its criterion: no limit checked).
PAPER_KICK = (867, 1000)

#: The runner's derived column: time [s] from the last kick back to Case 1.
REENTRY = "reentry_case1_after_last_kick"

#: A headline row's (this run, peak torques, note); None: not in this study.
_Row = tuple[str, str, str] | None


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


def _range_row(sweep: Sweep, lead: vd.Criterion, case1_band: float | None = None) -> _Row:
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
        value += f"; {vd.PAPER.name} {span_text(sweep.paper)}"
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
    return both_rates(kicked, lead), torques_text(kicked), f"{versus}; {drawn}"


#: A headline result is split by the study's grid axes when they make at most this many groups.
MAX_HEADLINE_GROUPS = 6


def _groups(rows: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """(label, rows) per combination of the swept grid columns (all rows, unlabelled, if too many)."""
    axes = [c for c in swept_columns(rows) if rows[c].nunique() <= MAX_SWEEP_VALUES]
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


def headline_section(doc: Doc, parts: Parts, sweeps: list[Sweep], manifest: dict[str, Any]) -> None:
    """Add the heading, the note and the table "paper vs this run" to ``doc``.

    A muscle study answers the muscle row with its sweeps and labels its kicks.

    Parameters
    ----------
    doc : Doc
        The report being written.
    parts : Parts
        The results' rows, grouped.
    sweeps : list of Sweep
        The study's IC sweeps (``study_rows.ic_sweeps``).
    manifest : dict
        The study's manifest.json (kick protocol, muscles, supervisor bands).
    """
    lead = parts.lead
    muscle = muscle_study(manifest)
    rows: list[tuple[str, str, _Row]] = []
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
        ("foot angle tracking, RMS of theta - theta_des", '"quite well"', _tracking_row(parts.rows, lead)),
    ]
    muscle_name, muscle_paper = "muscle controller, no disturbance", "stabilizes Case 1 and slightly beyond"
    if muscle and sweeps:
        band = lookup(manifest, "controller.supervisor.com_enter_case2")
        band = float(band) if isinstance(band, int | float) else SupervisorParams.com_enter_case2
        rows += [
            (muscle_name + (f" ({s.label})" if s.label else ""), muscle_paper, _range_row(s, lead, band))
            for s in sweeps
        ]
    else:
        rows.append((muscle_name, muscle_paper, None))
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
