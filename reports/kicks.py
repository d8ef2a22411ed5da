"""The kicks of a results table: their columns, each run's largest kick, and the paper's case order."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

_KICK_FORCE = re.compile(r"^kick(\d+)_F_x$")


def kick_force_columns(df: pd.DataFrame) -> list[str]:
    """The kick<k>_F_x columns of df, in k order."""
    found = [(int(m.group(1)), c) for c in df.columns if (m := _KICK_FORCE.match(str(c)))]
    return [c for _, c in sorted(found)]


#: The paper's order of the cases after a kick: switches only along 1 -> 2 -> 3 -> 1.
IN_ORDER_SWITCHES = ("switches_12", "switches_23", "switches_31")
OUT_OF_ORDER_SWITCHES = ("switches_13", "switches_21", "switches_32")


def in_paper_case_order(df: pd.DataFrame) -> pd.Series:
    """Per row of df: the run switched only 1 -> 2 -> 3 -> 1, entering Case 2 at most once per kick.

    False where a transition count is missing (a failed simulation). A run
    that never left Case 1 is in order.
    """
    columns = (*IN_ORDER_SWITCHES, *OUT_OF_ORDER_SWITCHES)
    if not set(columns) <= set(df.columns):
        raise KeyError(f"the results table lacks the transition counts {columns}")
    counts = df[list(columns)].astype(float)
    force_columns = kick_force_columns(df)
    kicks = df[force_columns].notna().sum(axis=1) if force_columns else 0
    ok = counts.notna().all(axis=1)
    order = (counts[list(OUT_OF_ORDER_SWITCHES)].sum(axis=1) == 0) & (counts["switches_12"] <= kicks)
    return ok & order


def peak_kick(df: pd.DataFrame) -> pd.DataFrame:
    """Per row of df, the largest kick: magnitude = max_k |kick<k>_F_x| [N], time = its kick<k>_t [s].

    Also count, the number of kicks (finite kick<k>_F_x). Magnitude and time
    are NaN for rows without a kick.
    """
    force_columns = kick_force_columns(df)
    out = pd.DataFrame(index=df.index, data={"magnitude": np.nan, "time": np.nan, "count": 0})
    if not force_columns:
        return out
    forces = np.abs(df[force_columns].to_numpy(float))
    times = np.column_stack(
        [
            df[c.replace("_F_x", "_t")].to_numpy(float)
            if c.replace("_F_x", "_t") in df
            else np.full(len(df), np.nan)
            for c in force_columns
        ]
    )
    some = np.isfinite(forces).any(axis=1)
    k = np.argmax(np.where(np.isfinite(forces), forces, -np.inf), axis=1)
    rows = np.arange(len(df))
    out["magnitude"] = np.where(some, forces[rows, k], np.nan)
    out["time"] = np.where(some, times[rows, k], np.nan)
    out["count"] = np.isfinite(forces).sum(axis=1)
    return out
