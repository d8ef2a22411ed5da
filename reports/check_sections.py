"""The report's sections on what the verdict rests on: the stabilization criterion as the study ran
it, and where the model's assumptions stop holding.

Both read the study's files only: the criterion from the manifest's resolved
``stabilization`` table (the verdict is the results' ``stabilized`` column,
never re-applied), the assumption checks from the runs' peak columns.
"""

from __future__ import annotations

from typing import Any

import pandas as pd

from logbalance.plants.validity import ValidityLimits
from logbalance.reports import statistics as st
from logbalance.reports import verdict as vd
from logbalance.reports.document import Doc, num, rate_text
from logbalance.reports.sensitivity import criterion_sensitivity
from logbalance.reports.study_rows import NOT_IN_STUDY, Parts, lacks
from logbalance.results.study_files import lookup
from logbalance.systems.loop.stabilization import STABILIZATION_COLUMNS, StabilizationCriterion

#: The stabilization criterion's keys in the manifest's resolved spec, with their unit and what the
#: simulator takes for None (the supervisor's band of the same quantity).
_CRITERION_KEYS = (
    ("window", "s", None),
    ("com_band", "m", "controller.supervisor.com_enter_case2"),
    ("beta_band", "rad", "controller.supervisor.beta_enter_case3"),
    ("settled", "m", None),
)


def _criterion_value(
    manifest: dict[str, Any], rows: pd.DataFrame, key: str, unit: str, fallback: str | None
) -> str:
    value, source = vd.spec_value(manifest, rows, f"stabilization.{key}")
    if source == "per run":
        return "per run (swept)"
    if source == "missing":
        return NOT_IN_STUDY
    if value is None and fallback is not None:
        band, band_source = vd.spec_value(manifest, rows, fallback)
        shown = f"{band:g} {unit}" if isinstance(band, int | float) and band_source != "missing" else "-"
        return f"{shown} (None: the supervisor's {fallback.rpartition('.')[2]})"
    return f"{value:g} {unit}" if isinstance(value, int | float) else str(value)


def criterion_section(doc: Doc, parts: Parts, manifest: dict[str, Any]) -> None:
    """Add to ``doc`` the stabilization criterion the simulator judged the runs by, from the manifest.

    The verdict itself is the results' ``stabilized`` column; it is not
    re-applied here.

    Parameters
    ----------
    doc : Doc
        The report being written.
    parts : Parts
        The results' rows, grouped (a swept stabilization.* column is read per run).
    manifest : dict
        The study's manifest.json; its resolved ``stabilization`` table.
    """
    doc.heading("The stabilization criterion")
    doc.para(
        "A run is stabilized by the simulator's verdict (the results' `stabilized` column, read as "
        "written): not fallen over the horizon, in Case 1 at the end, |COM_x| within the COM band and "
        "|beta - beta0| within the beta band over the final window, and converging (|COM_x| over the "
        "window's later half below its maximum over the earlier half, or below the settled bound). "
        "Below the criterion, the same rule (`systems.loop.stabilization.stabilized`) re-applied to the "
        "recorded window columns at other COM bands."
    )
    values = [
        [f"stabilization.{key}", _criterion_value(manifest, parts.rows, key, unit, fallback)]
        for key, unit, fallback in _CRITERION_KEYS
    ]
    if all(value == NOT_IN_STUDY for _, value in values):
        doc.para(f"{NOT_IN_STUDY}: the manifest has no resolved `stabilization` table")
        return
    doc.table(["criterion", "this study"], values)
    _sensitivity_table(doc, parts, manifest)


def _float_or(value: Any, default: float | None) -> float | None:
    number = vd.as_number(value)
    return default if number is None else number


def _sensitivity_table(doc: Doc, parts: Parts, manifest: dict[str, Any]) -> None:
    """The stabilized rate with the simulator's rule re-applied at other COM bands (paper's criterion)."""
    if lacks(doc, parts.rows, STABILIZATION_COLUMNS):
        return
    beta = _float_or(lookup(manifest, "stabilization.beta_band"), None)
    if beta is None:
        beta = _float_or(lookup(manifest, "controller.supervisor.beta_enter_case3"), None)
    settled = _float_or(lookup(manifest, "stabilization.settled"), StabilizationCriterion.settled)
    table = criterion_sensitivity(parts.rows, beta_band=beta, settled=settled)
    beta_text = f"|beta - beta0| <= {beta:g} rad as run" if beta is not None else "no beta band"
    doc.para(
        f"Sensitivity: the rule re-applied at each COM band ({beta_text}; settled {settled * 1000:g} mm); "
        "the re-applied rows are the paper's criterion, no contact or torque limit checked."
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


def _friction(parts: Parts, manifest: dict[str, Any]) -> tuple[float | pd.Series, str]:
    """The friction coefficient [1] of the runs, and where it came from: validity.mu (body.mu in
    tables and manifests from before the verdict), per run where swept, else ValidityLimits' default."""
    for key in ("validity.mu", "body.mu"):
        if key in parts.rows:
            return parts.rows[key].astype(float), f"the swept {key} of each run"
        value = vd.as_number(lookup(manifest, key))
        if value is not None:
            return value, f"the manifest's {key}"
    return ValidityLimits.mu, f"the default {ValidityLimits.mu:g}"


def assumption_section(doc: Doc, parts: Parts, manifest: dict[str, Any]) -> None:
    """Add to ``doc`` the share of runs per assumption check (``statistics.assumption_checks``).

    Parameters
    ----------
    doc : Doc
        The report being written.
    parts : Parts
        The results' rows, grouped.
    manifest : dict
        The study's manifest.json (its friction coefficient, where the table has no column of it).
    """
    mu, source = _friction(parts, manifest)
    doc.heading("Where the model's assumptions stop holding")
    if lacks(doc, parts.rows, st.ASSUMPTION_COLUMNS):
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
