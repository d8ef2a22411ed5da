"""A recorded trajectory as an OpenSim Storage file (``.sto``, version 1), beside its Parquet and MCAP forms.

The file OpenSim's ``Storage`` and ``TimeSeriesTable`` readers take::

    scenario_3                 the name line (default: the file's stem)
    version=1
    nRows=501                  data rows
    nColumns=21                columns, time included
    inDegrees=yes
    endheader
    time  theta  alpha  ...    the labels, tab-separated, time first
    0.0   1.2    -3.4   ...    one row per sample, tab-separated

The columns are the simulator's trajectory contract
(``systems.loop.simulation.TRAJECTORY_COLUMNS``) in its order, ``t`` [s]
renamed ``time``. With ``inDegrees=yes`` OpenSim reads rotational values in
degrees, so the ANGLE_COLUMNS (theta, alpha, beta, theta_des) are written in
degrees and their rates (theta_dot, alpha_dot, beta_dot) in degrees per
second; every other column keeps its unit (m, m/s, N, N m, 1). Values are
written with 17 significant digits, so reading a file back and converting
the angles to radians returns the recorded doubles to within rounding of
the degree conversion. ``export_log`` writes one file per scenario of a
trajectory log (``logbalance replay LOG --sto DIR``).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from logbalance.plants.validation import InputError
from logbalance.results.atomic import atomic_output
from logbalance.results.mcap_log import read_mcap
from logbalance.systems.loop.simulation import TRAJECTORY_COLUMNS  # the producer owns the contract

#: Columns in radians, written in degrees.
ANGLE_COLUMNS: tuple[str, ...] = ("theta", "alpha", "beta", "theta_des")
#: Columns in radians per second, written in degrees per second.
RATE_COLUMNS: tuple[str, ...] = ("theta_dot", "alpha_dot", "beta_dot")
#: The time column's label in the file (OpenSim's).
TIME_LABEL = "time"


def sto_table(df: pd.DataFrame) -> pd.DataFrame:
    """The table a .sto file holds: ``time`` first, then TRAJECTORY_COLUMNS, angles in degrees.

    Parameters
    ----------
    df : pandas.DataFrame
        A trajectory with every column of TRAJECTORY_COLUMNS (units of the
        simulator: rad, rad/s, m, N, N m); other columns are left out.
    """
    missing = [c for c in TRAJECTORY_COLUMNS if c not in df.columns]
    if missing:
        raise InputError(f"a trajectory for a .sto file lacks the columns {', '.join(missing)}")
    table = df[list(TRAJECTORY_COLUMNS)].astype(float).rename(columns={"t": TIME_LABEL})
    for name in (*ANGLE_COLUMNS, *RATE_COLUMNS):
        table[name] = np.degrees(table[name].to_numpy())
    return table


def write_sto(df: pd.DataFrame, path: str | os.PathLike, name: str | None = None) -> Path:
    """Write a trajectory as an OpenSim .sto file (atomically); return its path.

    Parameters
    ----------
    df : pandas.DataFrame
        A trajectory with every column of TRAJECTORY_COLUMNS (``sto_table``).
    path : path-like
        The file to write; its folder must exist.
    name : str, optional
        The header's name line; default the file's stem.
    """
    path = Path(path)
    table = sto_table(df)
    title = path.stem if name is None else name
    if not title.strip() or "\n" in title:
        raise InputError(f"the .sto name line {title!r} must be one non-empty line")
    header = [
        title,
        "version=1",
        f"nRows={len(table)}",
        f"nColumns={table.shape[1]}",
        "inDegrees=yes",
        "endheader",
        "\t".join(table.columns),
    ]
    rows = ("\t".join(format(v, ".17g") for v in row) for row in table.to_numpy())
    with atomic_output(path) as tmp:
        with open(tmp, "w", encoding="ascii", newline="\n") as f:
            f.write("\n".join(header) + "\n")
            for line in rows:
                f.write(line + "\n")
    return path


def export_log(log: str | os.PathLike, out_dir: str | os.PathLike, scenario: int | None = None) -> list[Path]:
    """Write ``out_dir/scenario_<id>.sto`` for every scenario of an MCAP trajectory log; return the paths.

    Parameters
    ----------
    log : path-like
        A log written by ``results.mcap_log.write_mcap``.
    out_dir : path-like
        The folder to write into; created if missing.
    scenario : int, optional
        Only this scenario id; every scenario of the log if omitted.
    """
    frames = read_mcap(log)
    if scenario is not None:
        frames = [f for f in frames if f.attrs.get("scenario") == scenario]
        if not frames:
            raise InputError(f"{log}: scenario {scenario} is not in the log")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [write_sto(f, out / f"scenario_{f.attrs.get('scenario', i)}.sto") for i, f in enumerate(frames)]
