"""Kick schedules as the results tables hold them, and their impulse: the one measure of a kick's size.

A results row holds kick k's start, end [s] and force [N] in its columns
kick<k>_t, kick<k>_t_end, kick<k>_F_x, kick<k>_F_y (``studies.scenarios.kick_columns``).
A schedule's impulse is sum_k |F_x| (t_end - t_start) [N s] over its kicks:
the quantity a falsification search minimizes (``studies.falsification_search``)
and its report sets beside the random draws of a simulation study.
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

_KICK_FORCE = re.compile(r"^kick(\d+)_F_x$")


def impulse(kicks: np.ndarray) -> np.ndarray:
    """(n,) total impulse sum_k |F_x| (t_end - t_start) [N s] of (n, K, 4) kicks (NaN rows: none).

    Parameters
    ----------
    kicks : array (n, K, 4)
        Kick schedules [t_start, t_end [s], F_x, F_y [N]].
    """
    k = np.asarray(kicks, dtype=float)
    return np.nansum(np.abs(k[..., 2]) * (k[..., 1] - k[..., 0]), axis=1)


def schedules(table: pd.DataFrame) -> np.ndarray:
    """(n, K, 4) kick schedules [t_start, t_end [s], F_x, F_y [N]] from a table's kick<k>_* columns.

    K is the number of kick<k>_F_x columns, in k order; F_y is zero where the
    table has no kick<k>_F_y.

    Parameters
    ----------
    table : DataFrame
        Rows with kick<k>_t, kick<k>_t_end and kick<k>_F_x columns.
    """
    found = sorted((int(m.group(1)), c) for c in table.columns if (m := _KICK_FORCE.match(str(c))))
    out = np.full((len(table), len(found), 4), np.nan)
    for k, (_, column) in enumerate(found):
        stem = column.removesuffix("_F_x")
        out[:, k, 0] = table[f"{stem}_t"].to_numpy(float)
        out[:, k, 1] = table[f"{stem}_t_end"].to_numpy(float)
        out[:, k, 2] = table[column].to_numpy(float)
        out[:, k, 3] = table[f"{stem}_F_y"].to_numpy(float) if f"{stem}_F_y" in table else 0.0
    return out
