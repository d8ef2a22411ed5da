"""Metrics of the simulation study computed from the simulator's metrics and the scenario's kicks."""

from __future__ import annotations

import numpy as np
import pandas as pd


def reentry_case1_after_last_kick(metrics: pd.DataFrame, last_kick: np.ndarray) -> np.ndarray:
    """Time [s] from the last kick's start to the last entry into Case 1.

    0 where the run was in Case 1 from before the kick on (it never left Case 1
    after it); NaN where it is not in Case 1 at the end (or fell), or had no kick.
    In Case 1 at the end means: never left it, or entered it after it last left.

    Parameters
    ----------
    metrics : DataFrame
        The simulator's metrics, one row per run: ``last_entry_case1`` and
        ``last_exit_case1`` [s] (NaN if never), ``fallen``.
    last_kick : ndarray
        (n,) start [s] of each run's last kick, NaN for a run without kicks.
    """
    entry = metrics["last_entry_case1"].to_numpy(dtype=float)
    exit_ = metrics["last_exit_case1"].to_numpy(dtype=float)
    fallen = metrics["fallen"].to_numpy(dtype=bool)
    with np.errstate(invalid="ignore"):
        in_case1 = ~fallen & (np.isnan(exit_) | (entry > exit_))
        after = np.where(np.isnan(entry), 0.0, np.maximum(entry - last_kick, 0.0))
    return np.where(in_case1 & ~np.isnan(last_kick), after, np.nan)
