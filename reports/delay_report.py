"""The report's delay section: valid success against the feedback delay, per compensation, with the
analytical critical delays marked.

A study sweeps the delay when its results have a numeric ``sensorimotor.sensory_delay`` or
``sensorimotor.motor_delay`` column; the total delay of a row is the two summed (the fixed one
read from the manifest's resolved spec). The rows are grouped by the other swept
``sensorimotor.*`` columns (the compensation, the noise level), one curve each, with Wilson 95 %
intervals; the critical delays come from the study directory's CRITICAL_DELAY_FILE, written
by ``logbalance.studies.delay_margin_record`` when the study ran. Nothing is computed here
but counts.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from logbalance.plants.validation import InputError
from logbalance.reports import figures
from logbalance.reports import statistics as st
from logbalance.reports.document import Doc
from logbalance.reports.study_rows import swept_columns
from logbalance.results.study_files import Study, lookup
from logbalance.systems.sensorimotor.critical_delay_record import CRITICAL_DELAY_FILE, CriticalDelays

#: The delay columns, summed into the total delay.
DELAY_COLUMNS = ("sensorimotor.sensory_delay", "sensorimotor.motor_delay")
#: The column the section adds: the total delay [ms].
TOTAL = "total_delay_ms"


def total_delay_ms(study: Study) -> pd.Series | None:
    """Each row's total delay [ms]; None unless a delay column is swept with one number per row.

    Parameters
    ----------
    study : Study
        The study directory's files.
    """
    rows = study.results
    swept = [c for c in DELAY_COLUMNS if c in rows and pd.api.types.is_numeric_dtype(rows[c])]
    if not swept:
        return None
    total = pd.Series(0.0, index=rows.index)
    for column in DELAY_COLUMNS:
        if column in swept:
            total += rows[column].astype(float)
            continue
        fixed = lookup(study.manifest, column)
        if isinstance(fixed, bool) or not isinstance(fixed, (int, float)):
            return None  # a per-channel fixed delay: no one total
        total += float(fixed)
    return (1e3 * total).round(6)


def read_critical_delays(study: Study) -> CriticalDelays | None:
    """The study directory's critical delays, None if it has none.

    Parameters
    ----------
    study : Study
        The study directory's files.
    """
    path = Path(study.directory) / CRITICAL_DELAY_FILE
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise InputError(f"{path}: not readable JSON: {err}") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: must hold a JSON object")
    return CriticalDelays.from_dict(data, str(path))


def rates_by_delay(rows: pd.DataFrame, variants: list[str], success: str) -> pd.DataFrame:
    """Valid successes per (variant, total delay): n, k, rate and its Wilson 95 % interval, and the
    rate over the variant's own zero-delay rate (NaN without a zero-delay point).

    Parameters
    ----------
    rows : DataFrame
        Results rows with TOTAL.
    variants : list of str
        The columns that tell the curves apart.
    success : str
        The boolean success column.
    """
    used = st.usable(rows)
    ok = st.success_mask(used, success)
    records = []
    for key, group in ok.groupby([used[c] for c in variants] + [used[TOTAL]], sort=True, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        p = st.wilson_interval(int(group.sum()), len(group))
        records.append(
            {**dict(zip([*variants, TOTAL], key, strict=True)), "k": p.successes, "n": p.trials}
            | {"rate": p.rate, "rate_low": p.low, "rate_high": p.high}
        )
    table = pd.DataFrame.from_records(records)
    keys = [tuple(r) for r in table[variants].itertuples(index=False)] if variants else [()] * len(table)
    base = {k: r for k, r, d in zip(keys, table["rate"], table[TOTAL], strict=True) if d == 0}
    table["kept"] = [r / base[k] if base.get(k) else np.nan for k, r in zip(keys, table["rate"], strict=True)]
    return table


def _label(variants: list[str], key: tuple) -> str:
    if not variants:
        return "all runs"
    return ", ".join(f"{c.removeprefix('sensorimotor.')} = {v}" for c, v in zip(variants, key, strict=True))


def plot_success_vs_delay(
    table: pd.DataFrame, variants: list[str], critical: CriticalDelays | None, path: Path, success: str
) -> tuple[Path, Path]:
    """Valid success against the total delay, one curve per variant with Wilson bands, the critical
    delays as vertical lines; saved as PNG and SVG.

    Parameters
    ----------
    table : DataFrame
        ``rates_by_delay``'s table.
    variants : list of str
        Its variant columns.
    critical : CriticalDelays or None
        The analytical critical delays, drawn where found.
    path : Path
        Where to save (suffix replaced).
    success : str
        The success column (for the axis label).
    """
    fig = Figure(figsize=(6.4, 4.2), layout="constrained")
    ax = fig.subplots()
    groups = table.groupby(variants, sort=True) if variants else [((), table)]
    for key, group in groups:
        key = key if isinstance(key, tuple) else (key,)
        x = group[TOTAL].to_numpy(float)
        (line,) = ax.plot(x, group["rate"], "o-", ms=3.5, lw=1.0, label=_label(variants, key))
        ax.fill_between(x, group["rate_low"], group["rate_high"], color=line.get_color(), alpha=0.2, lw=0)
    if critical is not None:
        for which, style in (("uncompensated", "--"), ("predictor", ":")):
            seconds = critical.seconds(which)
            if seconds is not None:
                ax.axvline(1e3 * seconds, color="black", ls=style, lw=1.0)
                ax.annotate(
                    f"critical delay, {which}: {1e3 * seconds:g} ms",
                    (1e3 * seconds, 1.02),
                    fontsize=7,
                    rotation=90,
                    va="top",
                    ha="right",
                )
    ax.set_ylim(-0.03, 1.05)
    ax.set_xlabel("total feedback delay [ms]")
    ax.set_ylabel(f"{figures.share_label(success)} [share]")
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.legend(fontsize=7, loc="lower left")
    return figures.save(fig, path)


def _critical_text(critical: CriticalDelays | None) -> str:
    if critical is None:
        return f"The study directory holds no {CRITICAL_DELAY_FILE}: no analytical critical delay is marked."
    parts = []
    for which in ("uncompensated", "predictor"):
        seconds = critical.seconds(which)
        top = 1e3 * critical.max_periods * critical.period
        parts.append(
            f"{which}: {1e3 * seconds:g} ms" if seconds is not None else f"{which}: none up to {top:g} ms"
        )
    return "Analytical critical total delay of the linearized Case 1 loop (" + "; ".join(parts) + ")."


def delay_section(doc: Doc, study: Study, fig_dir: Path) -> list[Path]:
    """Add the delay section to ``doc`` if the study sweeps the delay; return the files written.

    Parameters
    ----------
    doc : Doc
        The report being written.
    study : Study
        The study directory's files.
    fig_dir : Path
        Where the figure is written.
    """
    total = total_delay_ms(study)
    if total is None:
        return []
    rows = study.results.assign(**{TOTAL: total})
    success = st.success_column(rows)
    variants = [
        c
        for c in swept_columns(rows)
        if c.startswith("sensorimotor.") and c not in DELAY_COLUMNS and rows[c].nunique() > 1
    ]
    table = rates_by_delay(rows, variants, success)
    critical = read_critical_delays(study)
    doc.heading("Success against the feedback delay")
    doc.para(
        f"{figures.share_label(success).capitalize()} per total delay (sensory + motor), Wilson 95 % "
        "intervals, and the share kept of the same variant's zero-delay rate. " + _critical_text(critical)
    )
    header = [*(c.removeprefix("sensorimotor.") for c in variants), "delay [ms]", "k / n", "rate [95 % CI]"]
    body = [
        [*(str(r[c]) for c in variants), f"{r[TOTAL]:g}", f"{int(r['k'])} / {int(r['n'])}"]
        + [f"{r['rate']:.3f} [{r['rate_low']:.3f}, {r['rate_high']:.3f}]"]
        + ([f"{r['kept']:.1%}" if np.isfinite(r["kept"]) else "-"])
        for _, r in table.iterrows()
    ]
    doc.table([*header, "kept of zero delay"], body)
    pair = plot_success_vs_delay(table, variants, critical, fig_dir / "success_vs_delay", success)
    doc.figure(
        pair[0],
        f"{figures.share_label(success).capitalize()} against the total feedback delay, Wilson 95 % "
        "bands; vertical lines: the analytical critical delays (dashed: uncompensated, dotted: predictor).",
    )
    return list(pair)
