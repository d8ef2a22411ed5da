"""The report's figure sections: success against the kicks and the swept columns, the IC sweeps,
and one recorded trajectory.

Each figure is drawn from the results table or the trajectory log
(``trajectories.mcap``) and saved as PNG and SVG in the figures directory;
a section returns the files it wrote. Shares are of the lead criterion's
success column.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from logbalance.plants.validation import InputError
from logbalance.reports import figures
from logbalance.reports import statistics as st
from logbalance.reports.document import Doc
from logbalance.reports.study_rows import IC_COLUMN, MAX_SWEEP_VALUES, Parts, Sweep, swept_columns
from logbalance.reports.trajectory_figure import plot_trajectory
from logbalance.results.mcap_log import read_mcap
from logbalance.results.study_files import TRAJECTORIES, Study


def figure_section(doc: Doc, parts: Parts, sweeps: list[Sweep], fig_dir: Path) -> list[Path]:
    """Add the figures of ``parts`` and ``sweeps`` to ``doc``, saved in ``fig_dir``; return the files.

    Parameters
    ----------
    doc : Doc
        The report being written.
    parts : Parts
        The results' rows, grouped.
    sweeps : list of Sweep
        The study's IC sweeps; the first four are drawn.
    fig_dir : Path
        Where the figures are written.
    """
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


def trajectory_section(doc: Doc, study: Study, scenario: int | None, fig_dir: Path) -> list[Path]:
    """Add one recorded trajectory of ``study`` to ``doc`` (the paper's Figure 4 layout); return the files.

    Parameters
    ----------
    doc : Doc
        The report being written.
    study : Study
        The study; nothing is added without a trajectory log.
    scenario : int or None
        The scenario to draw; None: a representative recorded one.
    fig_dir : Path
        Where the figure is written.
    """
    if study.trajectories is None:
        if scenario is not None:
            raise InputError(
                f"{study.directory}: scenario {scenario} asked for, but there is no {TRAJECTORIES}"
            )
        return []
    by_id = {int(t.attrs["scenario"]): t for t in read_mcap(study.trajectories)}
    if not by_id:
        return []
    df = study.results
    ids = df["scenario"].astype(int) if "scenario" in df else pd.Series(df.index, index=df.index)
    if scenario is not None:
        if scenario not in by_id:
            raise InputError(f"{study.trajectories}: no scenario {scenario}; the log holds {sorted(by_id)}")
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
