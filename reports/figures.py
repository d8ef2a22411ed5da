"""Figures of a study's results table, each saved as PNG and SVG.

Every function takes the results DataFrame (and what statistics.py computed
from it), draws with matplotlib's object API (``Figure``, no pyplot, so no
display and no global state), and writes ``path`` with its suffix replaced
by ``.png`` and ``.svg``, atomically. Success rates carry Wilson 95 %
intervals as error bars and are of ``statistics.success_column`` unless a
``success`` column is named: the verdict ``success`` (stabilized and valid)
where the table has it, else ``stabilized`` (the paper's criterion); the
axis says which. COM_x is drawn in cm, forces in N, times in s.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from logbalance.reports import statistics as st
from logbalance.results.atomic import atomic_output

#: The paper's stabilizable initial COM_x range [m] (its Section V).
PAPER_COM_RANGE = (-0.05, 0.096)
#: The outcome of a run stabilized by the paper's criterion that broke a limit, by the limit broken first.
INVALID = "stabilized but invalid ({})"
#: Outcome categories of the IC-sweep figure, bottom to top: the simulator's fall reasons, then standing.
OUTCOMES = (
    "error",
    "diverged",
    "hip_flexion",
    "hip_extension",
    "ankle_plantarflexion",
    "ankle_dorsiflexion",
    "contact_off_foot",
    "lift_off",
    "standing, not stabilized",
    *(INVALID.format(name) for name in st.LIMITS),
    "stabilized",
    "valid success",
)
#: The axis label of each success column.
SHARE_LABELS = {st.VALID_SUCCESS: "valid success", st.PAPER_CRITERION: "stabilized (paper's criterion)"}


def share_label(column: str) -> str:
    """What a share of the success column ``column`` is called on an axis, e.g. "valid success"."""
    return SHARE_LABELS.get(column, column)


def save(fig: Figure, path: str | os.PathLike) -> tuple[Path, Path]:
    """Write fig as ``path``.png (130 dpi) and ``path``.svg; return both paths."""
    base = Path(path)
    written = []
    for fmt in ("png", "svg"):
        target = base.with_suffix(f".{fmt}")
        with atomic_output(target) as tmp:
            fig.savefig(tmp, format=fmt, dpi=130)
        written.append(target)
    return written[0], written[1]


def _rate_axes(ax, xlabel: str, column: str) -> None:
    ax.set_ylim(-0.03, 1.1)  # room above 1 for the bins' n labels
    ax.set_ylabel(f"{share_label(column)} [share]")
    ax.set_xlabel(xlabel)
    ax.grid(True, lw=0.4, alpha=0.5)


def _errorbars(ax, table: pd.DataFrame, x: np.ndarray, **kw) -> None:
    shown = table["n"].to_numpy() > 0
    rate = table["rate"].to_numpy(float)
    err = np.vstack([rate - table["rate_low"], table["rate_high"] - rate])
    ax.errorbar(x[shown], rate[shown], yerr=err[:, shown], fmt="o", capsize=3, **kw)


def plot_binned_success(
    df: pd.DataFrame,
    x: pd.Series,
    path: str | os.PathLike,
    xlabel: str,
    bins: int = 8,
    fit: st.LogisticFit | None = None,
    success: str | None = None,
) -> tuple[Path, Path]:
    """Success against a scalar, in equal-width bins with Wilson 95 % intervals and each bin's n.

    Parameters
    ----------
    df : DataFrame
        Results rows.
    x : Series
        The scalar per row of df (NaN rows are left out), in the unit ``xlabel`` names.
    path : path-like
        Where to save; the suffix becomes .png and .svg.
    xlabel : str
        The x axis label, with the unit.
    bins : int
        Number of bins.
    fit : LogisticFit, optional
        A logistic fit against x, drawn as a curve over the bins' range; its
        50 % point is named only where it has one (``LogisticFit.x50``).
    success : str, optional
        The boolean success column; default ``statistics.success_column(df)``.

    Returns
    -------
    (Path, Path)
        The PNG and the SVG.
    """
    success = st.success_column(df, success)
    table = st.binned_success(df, x, bins, success=success)
    fig = Figure(figsize=(6.0, 4.0), layout="constrained")
    ax = fig.subplots()
    _errorbars(ax, table, table["center"].to_numpy(float), label="binned, Wilson 95 %")
    for row in table[table["n"] > 0].itertuples():
        ax.annotate(
            f"n={int(row.n)}",
            (row.center, row.rate_high),
            fontsize="x-small",
            ha="center",
            va="bottom",
            xytext=(0, 2),
            textcoords="offset points",
        )
    if fit is not None:
        grid = np.linspace(table["low"].min(), table["high"].max(), 200)
        ax.plot(grid, fit.predict(grid), "-", color="tab:red", label=fit_label(fit, xlabel))
    _rate_axes(ax, xlabel, success)
    ax.legend(fontsize="small", loc="best")
    return save(fig, path)


def fit_label(fit: st.LogisticFit, xlabel: str) -> str:
    """The legend of a logistic fit against x whose axis label ``xlabel`` ends in "[unit]".

    Names the 50 % point only where ``fit.x50`` is finite; says "Firth" for a
    penalized fit and "separated" where the outcomes are.
    """
    kind = "logistic fit" + (" (Firth)" if fit.method == "firth" else "")
    note = ", separated" if fit.separated else ""
    if not np.isfinite(fit.x50):
        return f"{kind}{note}, no 50 % point in the data"
    unit = re.search(r"\[([^\]]*)\]\s*$", xlabel)  # the unit of x, from "name [unit]"
    return f"{kind}, 50 % at {fit.x50:.3g}" + (f" {unit.group(1)}" if unit else "") + note


def plot_success_vs_kick(
    df: pd.DataFrame,
    path: str | os.PathLike,
    bins: int = 8,
    fit: st.LogisticFit | None = None,
    success: str | None = None,
) -> tuple[Path, Path]:
    """Success against the peak kick magnitude max_k |kick<k>_F_x| [N], binned, with the logistic fit.

    Parameters
    ----------
    df : DataFrame
        Results rows with kick<k>_F_x columns (NaN where a run had fewer kicks).
    path : path-like
        Where to save; the suffix becomes .png and .svg.
    bins : int
        Equal-width bins over the peak magnitudes.
    fit : LogisticFit, optional
        Of success against the peak magnitude [N]; drawn when given.
    success : str, optional
        The boolean success column; default ``statistics.success_column(df)``.

    Returns
    -------
    (Path, Path)
        The PNG and the SVG.
    """
    magnitude = st.peak_kick(df)["magnitude"]
    return plot_binned_success(df, magnitude, path, "peak kick magnitude max |F_x| [N]", bins, fit, success)


def plot_success_vs_kick_time(
    df: pd.DataFrame, path: str | os.PathLike, bins: int = 8, success: str | None = None
) -> tuple[Path, Path]:
    """Success against the start time [s] of each run's largest kick (kick<k>_t of the largest |F_x|).

    Parameters
    ----------
    df : DataFrame
        Results rows with kick<k>_t and kick<k>_F_x columns.
    path : path-like
        Where to save; the suffix becomes .png and .svg.
    bins : int
        Equal-width bins over the start times.
    success : str, optional
        The boolean success column; default ``statistics.success_column(df)``.

    Returns
    -------
    (Path, Path)
        The PNG and the SVG.
    """
    time = st.peak_kick(df)["time"]
    return plot_binned_success(df, time, path, "start of the largest kick [s]", bins, success=success)


def _rates_by(df: pd.DataFrame, columns: Sequence[str], success: str) -> pd.DataFrame:
    rows = st.usable(df)
    ok = st.success_mask(rows, success)
    records = []
    for key, group in ok.groupby([rows[c] for c in columns], sort=True, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        p = st.wilson_interval(int(group.sum()), len(group))
        records.append(
            {
                **dict(zip(columns, key, strict=True)),
                "n": p.trials,
                "rate": p.rate,
                "rate_low": p.low,
                "rate_high": p.high,
            }
        )
    return pd.DataFrame.from_records(records)


def plot_sweep(
    df: pd.DataFrame, columns: Sequence[str], path: str | os.PathLike, success: str | None = None
) -> tuple[Path, Path]:
    """Success against one swept column (rate with intervals) or two (a heat map, rate and n per cell).

    Parameters
    ----------
    df : DataFrame
        Results rows; a numeric column is drawn on a value axis, any other as categories.
    columns : sequence of str
        One or two swept columns (dotted spec paths, e.g. "body.r"); with two,
        the first is the heat map's x axis.
    path : path-like
        Where to save; the suffix becomes .png and .svg.
    success : str, optional
        The boolean success column; default ``statistics.success_column(df)``.

    Returns
    -------
    (Path, Path)
        The PNG and the SVG.
    """
    columns = list(columns)
    if len(columns) not in (1, 2):
        raise ValueError(f"plot_sweep: one or two swept columns, got {columns}")
    success = st.success_column(df, success)
    table = _rates_by(df, columns, success)
    fig = Figure(figsize=(6.0, 4.2), layout="constrained")
    ax = fig.subplots()
    if len(columns) == 1:
        (c,) = columns
        numeric = pd.api.types.is_numeric_dtype(table[c])
        x = table[c].to_numpy(float) if numeric else np.arange(len(table))
        _errorbars(ax, table, x, color="tab:blue")
        if numeric:  # a line between categories would suggest an order they do not have
            ax.plot(x, table["rate"], "-", lw=0.8, alpha=0.6, color="tab:blue")
        else:
            ax.set_xticks(x, [str(v) for v in table[c]], rotation=20)
            ax.set_xlim(-0.5, len(x) - 0.5)
        _rate_axes(ax, c, success)
        return save(fig, path)
    cx, cy = columns
    grid = table.pivot(index=cy, columns=cx, values="rate")
    count = table.pivot(index=cy, columns=cx, values="n")
    image = ax.imshow(grid.to_numpy(float), origin="lower", aspect="auto", vmin=0, vmax=1, cmap="viridis")
    ax.set_xticks(
        range(grid.shape[1]),
        [f"{v:g}" if isinstance(v, float) else str(v) for v in grid.columns],
        rotation=30,
    )
    ax.set_yticks(range(grid.shape[0]), [f"{v:g}" if isinstance(v, float) else str(v) for v in grid.index])
    for i in range(grid.shape[0]):
        for j in range(grid.shape[1]):
            r, n = grid.iat[i, j], count.iat[i, j]
            if np.isfinite(r):
                ax.text(
                    j,
                    i,
                    f"{r:.2f}\nn={int(n)}",
                    ha="center",
                    va="center",
                    fontsize="x-small",
                    color="white" if r < 0.6 else "black",
                )
    ax.set_xlabel(cx)
    ax.set_ylabel(cy)
    fig.colorbar(image, ax=ax, label=f"{share_label(success)} [share]")
    return save(fig, path)


def outcome(df: pd.DataFrame) -> pd.Series:
    """Per row of df its outcome, one of OUTCOMES.

    With the validity verdict (a ``success`` column): "valid success", or
    for a run stabilized by the paper's criterion that broke a limit
    "stabilized but invalid (<limit broken first>)". Without it:
    "stabilized". Otherwise "standing, not stabilized" or the fall reason.
    """
    stabilized = st.success_mask(df, st.PAPER_CRITERION)
    reason = df["fall_reason"].fillna("").astype(str)
    kind = np.where(stabilized, "stabilized", np.where(reason == "", "standing, not stabilized", reason))
    if st.has_verdict(df):
        first = (
            df["first_violation"].fillna("").astype(str)
            if "first_violation" in df
            else pd.Series("", index=df.index)
        )
        invalid = first.where(first != "", "unnamed").map(INVALID.format)
        kind = np.where(
            st.success_mask(df, st.VALID_SUCCESS), "valid success", np.where(stabilized, invalid, kind)
        )
    return pd.Series(kind, index=df.index)


def plot_ic_sweep(
    df: pd.DataFrame, column: str, path: str | os.PathLike, found: st.StabilizableRange | None = None
) -> tuple[Path, Path]:
    """Outcome (stabilized or fall reason) against the swept initial COM_x [cm], range edges marked.

    Parameters
    ----------
    df : DataFrame
        The rows of one sweep.
    column : str
        The swept initial COM_x [m], e.g. "initial.com_x"; drawn in cm.
    path : path-like
        Where to save; the suffix becomes .png and .svg.
    found : StabilizableRange, optional
        Its edges are drawn as solid lines; the paper's [-5, 9.6] cm always dashed.
        The outcomes are those of ``outcome``.

    Returns
    -------
    (Path, Path)
        The PNG and the SVG.
    """
    kinds = outcome(df)
    present = [k for k in OUTCOMES if (kinds == k).any()] + sorted(set(kinds) - set(OUTCOMES))
    level = {k: i for i, k in enumerate(present)}
    x = 100 * df[column].to_numpy(float)
    fig = Figure(figsize=(7.0, 1.6 + 0.35 * len(present)), layout="constrained")
    ax = fig.subplots()
    colors = {
        "stabilized": "tab:green",
        "valid success": "tab:green",
        "standing, not stabilized": "tab:orange",
    }
    for k in present:
        mine = (kinds == k).to_numpy()
        color = colors.get(k, "tab:purple" if k.startswith(INVALID.split("(")[0]) else "tab:red")
        ax.plot(x[mine], np.full(mine.sum(), level[k]), "o", ms=5, color=color, label=None)
    for edge in PAPER_COM_RANGE:
        ax.axvline(100 * edge, ls="--", color="black", lw=1.0)
    ax.plot([], [], ls="--", color="black", label="paper [-5, 9.6] cm")
    if found is not None and found.found:
        for edge in (found.low, found.high):
            ax.axvline(100 * edge, color="tab:green", lw=1.5)
        ax.plot([], [], color="tab:green", label=f"this run [{100 * found.low:g}, {100 * found.high:g}] cm")
    ax.set_yticks(range(len(present)), present)
    ax.set_ylim(-0.7, len(present) - 0.3)
    ax.set_xlabel(f"{column} [cm]")
    ax.grid(True, axis="x", lw=0.4, alpha=0.5)
    fig.legend(fontsize="small", loc="outside upper center", ncols=2, frameon=False)
    return save(fig, path)
