"""The recoverable set in a report: a simulation study's IC sweeps drawn inside it, and the report of a
recoverable-set study itself.

The recoverable ranges are read by ``reports.recoverable`` from recoverable-set
study directories; an IC sweep is compared only with the range of the same
torque limits and friction coefficient mu. Edges in m, shown in cm.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from logbalance.reports import figures
from logbalance.reports import recoverable as rec
from logbalance.reports import statistics as st
from logbalance.reports.document import Doc, cm, num, torques_text
from logbalance.reports.study_rows import IC_COLUMN, NOT_IN_STUDY, Sweep, muscle_study, swept_columns
from logbalance.results.study_files import Study


def _sweep_limits(sweep: Sweep, manifest: dict[str, Any]) -> str:
    """The torque limits an IC sweep was judged by, as a spec names them ("muscles" for a muscle loop)."""
    muscle = sweep.rows["muscles.enabled"].astype(bool).all() if "muscles.enabled" in sweep.rows else None
    if muscle or (muscle is None and muscle_study(manifest)):
        return rec.MUSCLES
    return rec.sweep_limits(sweep.rows, manifest)


def _bracket(edge: float, beyond: float) -> str:
    """An edge of the recoverable set [m] in cm to 0.1 mm, with where the search stopped finding."""
    found = f"{100 * edge:.2f} cm"
    return found + (f" (not found at {100 * beyond:.2f})" if np.isfinite(beyond) else " (outer point)")


def recoverable_section(
    doc: Doc, sweeps: list[Sweep], manifest: dict[str, Any], recoverable: list[Study], fig_dir: Path
) -> list[Path]:
    """Add to ``doc`` the controller's stabilizable ranges inside the recoverable set of the same limits
    and mu; return the figure files written.

    Parameters
    ----------
    doc : Doc
        The report being written.
    sweeps : list of Sweep
        The study's IC sweeps.
    manifest : dict
        The study's manifest.json (its limits and mu where the table has no column of them).
    recoverable : list of Study
        The recoverable-set studies to compare with.
    fig_dir : Path
        Where the figure is written.
    """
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


def recoverable_report(doc: Doc, study: Study, fig_dir: Path) -> list[Path]:
    """Add to ``doc`` the report of the recoverable-set ``study`` itself: edges, ranges, every solve's
    outcome; return the figure files written.

    Parameters
    ----------
    doc : Doc
        The report being written.
    study : Study
        A recoverable-set study (a results column ``recovered``).
    fig_dir : Path
        Where the figure is written.
    """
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
