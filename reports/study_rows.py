"""The results table's rows as a report groups them: usable, kicked, unkicked, and the IC sweeps.

Also the report's shared wording of what a study lacks ("not in this study")
and of a rate pair (the lead criterion's beside the paper's). Everything is
read from the results table and the manifest; the success columns are the
simulator's (``reports.verdict`` names them). COM_x in m, shown in cm.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pandas as pd

from logbalance.reports import statistics as st
from logbalance.reports import verdict as vd
from logbalance.reports.document import Doc, cm, rate_text
from logbalance.results.study_files import lookup

#: What a report says where the study cannot answer.
NOT_IN_STUDY = "not in this study"

#: Swept columns with more distinct values than this are drawn binned, not per value.
MAX_SWEEP_VALUES = 60

#: The swept initial COM_x [m] of an initial-condition sweep.
IC_COLUMN = "initial.com_x"


def swept_columns(df: pd.DataFrame) -> list[str]:
    """Columns of ``df`` named by a dotted spec path (e.g. "body.r") that take at least two values."""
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


@dataclass(frozen=True)
class Parts:
    """A results table's rows as the report groups them.

    Attributes
    ----------
    rows : DataFrame
        The usable rows (``statistics.usable``: all but the harness's error rows).
    kicked : DataFrame
        The usable rows with at least one kick.
    unkicked : DataFrame
        The usable rows without a kick.
    errors : int
        Rows the harness lost (left out of every rate).
    lead : Criterion
        The success the report leads with: valid success, or the paper's
        criterion for a table without the validity verdict.
    """

    rows: pd.DataFrame
    kicked: pd.DataFrame
    unkicked: pd.DataFrame
    errors: int
    lead: vd.Criterion


def split_rows(df: pd.DataFrame, manifest: dict[str, Any]) -> Parts:
    """The rows of the results table ``df`` grouped (``Parts``), the lead criterion read from ``manifest``.

    Parameters
    ----------
    df : DataFrame
        The study's results table, error rows included.
    manifest : dict
        The study's manifest.json (its resolved validity table names the limits).
    """
    rows = st.usable(df)
    count = st.peak_kick(rows)["count"]
    lead = vd.lead_criterion(manifest, rows)
    return Parts(rows, rows[count > 0], rows[count == 0], len(df) - len(rows), lead)


@dataclass(frozen=True)
class Sweep:
    """One initial-condition sweep: its label (the other swept values), rows, and stabilizable ranges.

    Attributes
    ----------
    label : str
        The other swept columns' values, "c = v, ..."; "" for the only sweep.
    rows : DataFrame
        The sweep's rows.
    found : StabilizableRange
        Judged by the lead criterion (valid success where the table has the verdict).
    paper : StabilizableRange
        Judged by the paper's criterion (``stabilized``).
    """

    label: str
    rows: pd.DataFrame
    found: st.StabilizableRange
    paper: st.StabilizableRange


def ic_sweeps(unkicked: pd.DataFrame) -> list[Sweep]:
    """The IC sweeps in the ``unkicked`` rows: one per combination of the other swept columns.

    None (an empty list) where IC_COLUMN takes fewer than three values.
    """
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
        sweeps.append(Sweep(label, rows, found, paper))
    return sweeps


def both_rates(df: pd.DataFrame, lead: vd.Criterion) -> str:
    """The ``lead`` rate of ``df`` and the paper's criterion's, each named.

    "valid success k of n (...); paper's criterion k of n (...)".
    """
    paper = f"{vd.PAPER.name} {rate_text(st.success_rate(df, st.PAPER_CRITERION))}"
    if lead is vd.PAPER:
        return f"{paper}; no validity verdict"
    return f"{lead.name} {rate_text(st.success_rate(df, lead.column))}; {paper}"


def span_text(r: st.StabilizableRange) -> str:
    """Range r as "[low, high] cm", or "none (COM_x = c cm fails)" where it has none."""
    return f"[{cm(r.low)}, {cm(r.high)}] cm" if r.found else f"none (COM_x = {cm(r.center)} cm fails)"


def lacks(doc: Doc, df: pd.DataFrame, columns: tuple[str, ...]) -> bool:
    """Say in ``doc`` which of ``columns`` the table ``df`` lacks, if any; True when it lacks one."""
    missing = [c for c in columns if c not in df]
    if missing:
        doc.para(f"{NOT_IN_STUDY}: the results table has no column " + ", ".join(f"`{c}`" for c in missing))
    return bool(missing)


def muscle_study(manifest: dict[str, Any]) -> bool:
    """Whether the study's runs drove the plant through the muscles: the ``manifest``'s resolved
    ``muscles.enabled`` is true."""
    return lookup(manifest, "muscles.enabled") is True
