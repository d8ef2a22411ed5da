"""Success rates of a study's results table, with Wilson intervals, and the summaries beside them.

Pure functions on the results DataFrame of a study (one row per scenario; the
metric columns the simulator writes and the swept columns named by dotted
spec path). Nothing here simulates or re-judges a run: a success is a row
whose success column is true, as the simulator wrote it. By default that
column is ``success`` (stabilized by the paper's criterion and valid: within
the contact's and the body's limits at every control sample) where the table
has one, and ``stabilized`` (the paper's criterion alone) for a table without
the validity verdict (``success_column``). Rows the harness could not run
(``fall_reason == "error"``) are outcomes of no physics and are left out of
every rate (``usable``). Intervals are Wilson score intervals, 95 % by
default. Torques in N m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

#: The harness's fall_reason for a scenario that raised instead of running.
ERROR_REASON = "error"
#: The simulator's verdict: stabilized by the paper's criterion and valid (within every limit).
VALID_SUCCESS = "success"
#: The paper's criterion alone: no contact or torque limit checked.
PAPER_CRITERION = "stabilized"


@dataclass(frozen=True)
class Proportion:
    """A success count with its Wilson score interval.

    Attributes
    ----------
    successes, trials : int
        Counts; trials >= successes >= 0.
    rate : float
        successes / trials [1]; NaN when trials = 0.
    low, high : float
        The interval's bounds [1] at ``confidence``; [0, 1] when trials = 0.
    confidence : float
        Coverage of the interval, e.g. 0.95.
    """

    successes: int
    trials: int
    rate: float
    low: float
    high: float
    confidence: float = 0.95

    def contains(self, p: float) -> bool:
        """Whether the rate p [1] lies inside [low, high]."""
        return bool(self.low <= p <= self.high)


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> Proportion:
    """Wilson score interval of a binomial proportion.

    The bounds are scipy's ``binomtest(k, n).proportion_ci(method="wilson")``:
    the p where the score test (k/n - p)^2 = z^2 p (1 - p) / n is at its
    critical value, z the normal quantile of (1 + confidence)/2. Unlike
    p +- z sqrt(p(1-p)/n) it stays inside [0, 1] and keeps its coverage near
    0 and n successes, which is where a stabilizable range's edges and strong
    kicks put a study.

    Parameters
    ----------
    successes, trials : int
        0 <= successes <= trials.
    confidence : float
        In (0, 1).

    Returns
    -------
    Proportion
        [0, 1] as the interval when trials = 0.
    """
    k, n = int(successes), int(trials)
    if n < 0 or not 0 <= k <= n:
        raise ValueError(f"wilson_interval: need 0 <= successes <= trials, got {k} of {n}")
    if not 0 < confidence < 1:
        raise ValueError(f"wilson_interval: confidence = {confidence!r} must lie in (0, 1)")
    if n == 0:
        return Proportion(0, 0, float("nan"), 0.0, 1.0, confidence)
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    p = k / n
    # Clip rounding only: the exact interval contains p, and is [0, .] at k = 0 and [., 1] at k = n.
    return Proportion(k, n, p, min(p, max(0.0, float(ci.low))), max(p, min(1.0, float(ci.high))), confidence)


def usable(df: pd.DataFrame) -> pd.DataFrame:
    """The rows of df that ran: all but the harness's ``fall_reason == "error"`` rows."""
    if "fall_reason" not in df:
        return df
    return df[df["fall_reason"].astype(str) != ERROR_REASON]


def has_verdict(df: pd.DataFrame) -> bool:
    """Whether the results table df carries the validity verdict (a ``success`` column)."""
    return VALID_SUCCESS in df


def success_column(df: pd.DataFrame, column: str | None = None) -> str:
    """The success column to judge df by: ``column`` if given, else "success" where df has it, else
    "stabilized" (a table from before the validity verdict)."""
    if column is not None:
        return column
    return VALID_SUCCESS if has_verdict(df) else PAPER_CRITERION


def success_mask(df: pd.DataFrame, column: str | None = None) -> pd.Series:
    """Boolean success per row of df from its ``column`` (default ``success_column(df)``).

    A missing value counts as no success.
    """
    column = success_column(df, column)
    if column not in df:
        raise KeyError(f"the results table has no column {column!r}")
    return df[column].astype("boolean").fillna(False).astype(bool)


def success_rate(df: pd.DataFrame, column: str | None = None, confidence: float = 0.95) -> Proportion:
    """Wilson interval at ``confidence`` of the success rate over df's usable rows.

    ``column`` is the boolean success column, default ``success_column(df)``.
    """
    rows = usable(df)
    return wilson_interval(int(success_mask(rows, column).sum()), len(rows), confidence)


def peak_torques(df: pd.DataFrame, quantile: float = 0.95) -> dict[str, float]:
    """Median and ``quantile`` of peak_tau1 and peak_tau2 [N m] over df's rows (NaN if none).

    Keys: tau1_median, tau1_q, tau2_median, tau2_q.
    """
    out = {}
    for name in ("tau1", "tau2"):
        column = f"peak_{name}"
        values = df[column].to_numpy(float) if column in df else np.array([])
        values = values[np.isfinite(values)]
        out[f"{name}_median"] = float(np.median(values)) if values.size else float("nan")
        out[f"{name}_q"] = float(np.quantile(values, quantile)) if values.size else float("nan")
    return out


def binned_success(
    df: pd.DataFrame,
    column: str | pd.Series,
    bins: int | np.ndarray = 8,
    success: str | None = None,
    confidence: float = 0.95,
) -> pd.DataFrame:
    """Success rate against a scalar, in bins, each with its Wilson interval.

    Parameters
    ----------
    df : DataFrame
        The results (usable rows are taken).
    column : str or Series
        The scalar, a column name or a Series aligned with df (e.g. the peak kick force).
    bins : int or array
        Number of equal-width bins over the finite values, or the bin edges.
    success : str, optional
        The boolean success column; default ``success_column(df)``.
    confidence : float
        Of the Wilson intervals.

    Returns
    -------
    DataFrame
        One row per bin: low, high (edges), center, n, successes, rate, rate_low,
        rate_high, and the median peak torques tau1_median, tau2_median [N m].
        Rows with a NaN scalar are left out.
    """
    rows = usable(df)
    x = (rows[column] if isinstance(column, str) else column.loc[rows.index]).astype(float)
    keep = np.isfinite(x.to_numpy())
    rows, x = rows[keep], x[keep]
    if isinstance(bins, int | np.integer):
        lo, hi = (float(x.min()), float(x.max())) if len(x) else (0.0, 1.0)
        edges = np.linspace(lo, hi if hi > lo else lo + 1.0, int(bins) + 1)
    else:
        edges = np.asarray(bins, dtype=float)
    which = pd.cut(x, edges, include_lowest=True, labels=False)
    ok = success_mask(rows, success)
    records = []
    for b in range(len(edges) - 1):
        inside = (which == b).to_numpy()
        p = wilson_interval(int(ok[inside].sum()), int(inside.sum()), confidence)
        t = peak_torques(rows[inside])
        records.append(
            {
                "low": edges[b],
                "high": edges[b + 1],
                "center": 0.5 * (edges[b] + edges[b + 1]),
                "n": p.trials,
                "successes": p.successes,
                "rate": p.rate,
                "rate_low": p.low,
                "rate_high": p.high,
                "tau1_median": t["tau1_median"],
                "tau2_median": t["tau2_median"],
            }
        )
    return pd.DataFrame.from_records(records)


def summary(values: pd.Series) -> dict[str, float]:
    """n, median, 25 %, 75 %, 95 % quantiles and max of the finite values (NaN if none)."""
    v = values.to_numpy(float)
    v = v[np.isfinite(v)]
    if not v.size:
        return {"n": 0, "median": np.nan, "q25": np.nan, "q75": np.nan, "q95": np.nan, "max": np.nan}
    q25, med, q75, q95 = np.quantile(v, [0.25, 0.5, 0.75, 0.95])
    return {"n": int(v.size), "median": med, "q25": q25, "q75": q75, "q95": q95, "max": float(v.max())}
