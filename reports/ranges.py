"""The stabilizable range of an initial-condition sweep: the contiguous successful interval around zero."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from logbalance.reports.rates import success_mask, usable


@dataclass(frozen=True)
class StabilizableRange:
    """The contiguous stabilized interval of a sweep that contains the equilibrium value.

    Attributes
    ----------
    column : str
        The swept column (e.g. "initial.com_x", in its unit: m for COM_x).
    low, high : float or None
        Smallest and largest stabilized value of the interval; None when the
        value nearest ``zero`` is itself not stabilized.
    below, above : float or None
        The failed sweep values next to low and high: the true edges lie in
        (below, low] and [high, above). None where the interval reaches the
        end of the sweep (the edge is beyond what was swept).
    zero : float
        The equilibrium value the interval must contain.
    center : float
        The sweep value nearest ``zero`` (where the search starts).
    resolution : float
        Median spacing of the swept values.
    isolated : tuple of float
        Stabilized values outside [low, high] (beyond a failed value).
    n_values : int
        Distinct swept values.
    """

    column: str
    low: float | None
    high: float | None
    below: float | None
    above: float | None
    zero: float
    center: float
    resolution: float
    isolated: tuple[float, ...]
    n_values: int

    @property
    def found(self) -> bool:
        """Whether the value nearest zero was stabilized (so there is an interval)."""
        return self.low is not None


def stabilizable_range(
    df: pd.DataFrame,
    column: str,
    *,
    success: str | None = None,
    zero: float = 0.0,
    min_rate: float = 1.0,
) -> StabilizableRange:
    """Find the stabilizable interval of an initial-condition sweep, at the sweep's resolution.

    A swept value counts as stabilized when at least ``min_rate`` of its usable
    runs stabilized (1.0: all; replicates of a deterministic start agree).
    Starting at the value nearest ``zero``, the interval grows in both
    directions while the neighbouring values are stabilized; a failed value
    ends it. Stabilized values beyond a failure are reported as isolated, not
    merged: the range the paper quotes is the connected one.

    Parameters
    ----------
    df : DataFrame
        Rows of one sweep (one other-parameter combination).
    column : str
        The swept scalar.
    success : str, optional
        The boolean success column; default ``success_column(df)``.
    zero : float
        The equilibrium value of the column (0 for COM_x).
    min_rate : float
        In (0, 1].

    Returns
    -------
    StabilizableRange
    """
    rows = usable(df)
    x = rows[column].astype(float)
    ok = success_mask(rows, success)
    keep = np.isfinite(x.to_numpy())
    rate = ok[keep].groupby(x[keep]).mean().sort_index()
    if rate.empty:
        raise ValueError(f"stabilizable_range: no finite values in column {column!r}")
    values = rate.index.to_numpy(float)
    good = rate.to_numpy() >= min_rate - 1e-12
    start = int(np.argmin(np.abs(values - zero)))
    resolution = float(np.median(np.diff(values))) if values.size > 1 else float("nan")
    if not good[start]:
        isolated = tuple(float(v) for v in values[good])
        return StabilizableRange(
            column, None, None, None, None, zero, float(values[start]), resolution, isolated, values.size
        )
    i = start
    while i > 0 and good[i - 1]:
        i -= 1
    j = start
    while j < values.size - 1 and good[j + 1]:
        j += 1
    inside = np.zeros(values.size, dtype=bool)
    inside[i : j + 1] = True
    return StabilizableRange(
        column=column,
        low=float(values[i]),
        high=float(values[j]),
        below=float(values[i - 1]) if i > 0 else None,
        above=float(values[j + 1]) if j < values.size - 1 else None,
        zero=zero,
        center=float(values[start]),
        resolution=resolution,
        isolated=tuple(float(v) for v in values[good & ~inside]),
        n_values=int(values.size),
    )
