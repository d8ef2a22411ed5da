"""The results table's schema: the columns every study kind writes and the dtypes they are stored in.

Every row of ``results.parquet`` is one scenario and carries

    scenario   int64     the scenario's id (0 .. n_scenarios - 1), the table's sort key
    chunk      int64     the chunk that ran it (bookkeeping: depends on how the study was cut)
    error      str       "" for a scenario that ran; else why it could not, one line

plus the swept values (one column per key path, e.g. ``body.r``) and the
kind's own columns. One rule for the dtypes of every chunk, so chunks
assemble into one table: flags are pandas' nullable ``boolean`` (NA on an
error row), integer metrics nullable ``Int64``, ``stabilized`` a plain bool
(False on an error row), ``fall_reason`` a string ("error" on an error row).

Optional columns, present only where the study computes them: a simulation
on the MultibodyPlant twin (``[plant] model = "multibody"``) adds
TWIN_EVENT_COLUMNS, the fall monitor's measured contact events (float64:
largest slip distance [m], first slip time [s], time without contact [s],
first lift-off time [s]; a time NaN where the event did not happen); a
reduced-model study has none of them.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from logbalance.systems.loop.simulation import TWIN_EVENT_COLUMNS

#: The optional columns of a study on the MultibodyPlant twin (module docstring).
OPTIONAL_COLUMNS: tuple[str, ...] = TWIN_EVENT_COLUMNS

#: Column of a row's error message ("" if none).
ERROR = "error"
#: Column of the scenario id.
SCENARIO = "scenario"
#: Column of the chunk index.
CHUNK = "chunk"
#: Result columns that depend on how the study was cut or run, not on the scenario.
BOOKKEEPING_COLUMNS = (CHUNK,)
#: Integer columns kept as plain int64 (never NA).
_PLAIN_INTEGERS = (SCENARIO, CHUNK)


def conform(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` (modified in place and returned) in the results' dtypes.

    Parameters
    ----------
    frame : DataFrame
        Rows of a chunk (or the assembled table) with an ``error`` column.

    Returns
    -------
    DataFrame
        ``frame``: nullable ints and flags (NA on error rows), ``stabilized``
        False there, ``fall_reason`` "error" where missing, ``error`` "" where missing.
    """
    for name in frame.columns:
        column = frame[name]
        if name == "stabilized":
            frame[name] = column.fillna(False).astype(bool)
        elif pd.api.types.is_bool_dtype(column) or name == "fallen":
            frame[name] = column.astype("boolean")
        elif pd.api.types.is_integer_dtype(column) and name not in _PLAIN_INTEGERS:
            frame[name] = column.astype("Int64")
    if "fall_reason" in frame:
        frame["fall_reason"] = frame["fall_reason"].fillna("error").astype(str)
    frame[ERROR] = frame[ERROR].fillna("").astype(str)
    return frame


def with_errors(table: pd.DataFrame, errors: list[str]) -> pd.DataFrame:
    """A simulation chunk's table with its error rows marked, in the results' dtypes.

    Parameters
    ----------
    table : DataFrame
        One row per scenario; metrics may be missing (NaN) on error rows.
    errors : list of str
        One message per row, "" where the row ran.

    Returns
    -------
    DataFrame
        ``table`` with ``stabilized`` False and ``fall_reason`` "error" on
        the error rows and the messages in ``error`` (see ``conform``).
    """
    bad = np.array([bool(e) for e in errors])
    if "stabilized" not in table:
        table["stabilized"] = False
    if "fall_reason" not in table:
        table["fall_reason"] = pd.Series([None] * len(table), dtype=object)
    table.loc[bad, "stabilized"] = False
    table["fall_reason"] = table["fall_reason"].astype(object)
    table.loc[bad, "fall_reason"] = "error"
    table[ERROR] = errors
    return conform(table)


def comparable(table: pd.DataFrame) -> pd.DataFrame:
    """The results without the bookkeeping columns that depend on how the study was cut.

    Parameters
    ----------
    table : DataFrame
        A results table.

    Returns
    -------
    DataFrame
        ``table`` without ``BOOKKEEPING_COLUMNS``, for comparing two runs of one study.
    """
    return table.drop(columns=[c for c in BOOKKEEPING_COLUMNS if c in table])
