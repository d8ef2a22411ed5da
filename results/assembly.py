"""Assembling a study's chunk files into its tables: results.parquet, the side tables, one trajectory log.

Reading comes first (``read_study``) and never raises on a damaged chunk:
a chunk file, side-table chunk or trajectory log that cannot be read is
returned as damaged, with why, for the runner to run again. Only a study
read whole is written (``write_study``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa

from logbalance.plants.body_params import BodyParams
from logbalance.results.atomic import atomic_output
from logbalance.results.chunks import PlannedChunk
from logbalance.results.foxglove_layout import write_layout
from logbalance.results.mcap_log import read_mcap, write_mcap
from logbalance.results.schema import ERROR, SCENARIO, conform
from logbalance.results.study_files import (
    CHUNKS,
    RESULTS,
    TRAJECTORIES,
    chunk_name,
    chunk_path,
    side_table_path,
    trajectory_chunk_path,
)

#: What reading a damaged file raises (``mcap_log.TrajectoryLogError`` is a ValueError).
READ_ERRORS = (OSError, ValueError, pa.ArrowException)


@dataclass
class Assembled:
    """A study's tables read from its chunk files, or the chunks that could not be read.

    Attributes
    ----------
    results : DataFrame or None
        Every chunk's rows (``assemble``); None if a chunk is damaged.
    tables : dict of str to DataFrame
        Each side table, its chunks concatenated in chunk order.
    trajectories : list of DataFrame
        Every recorded trajectory, sorted by scenario (``read_mcap``'s frames).
    damaged : dict of int to str
        Chunk index -> why it could not be read, one line; empty if the study was read whole.
    """

    results: pd.DataFrame | None = None
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    trajectories: list[pd.DataFrame] = field(default_factory=list)
    damaged: dict[int, str] = field(default_factory=dict)


def _why(err: BaseException) -> str:
    """A read error in one line: "unreadable (Type: first line)"."""
    text = str(err).strip().splitlines()
    return f"unreadable ({type(err).__name__}: {text[0] if text else ''})"


def assemble(frames: Sequence[pd.DataFrame]) -> pd.DataFrame:
    """The chunks' rows in one table sorted by scenario, in the results' dtypes (``schema.conform``).

    A chunk with rows that ran sets the dtypes of the columns an all-error
    chunk leaves empty; the columns are the widest chunk's, then any others.

    Parameters
    ----------
    frames : sequence of DataFrame
        Every chunk's rows, in chunk order (at least one).
    """
    widest = max(frames, key=lambda f: len(f.columns))
    columns = list(widest.columns)
    for f in frames:
        columns += [c for c in f.columns if c not in columns]
    dtypes = {}
    for f in frames:
        if ERROR in f and (f[ERROR] == "").any():  # a chunk with simulated rows sets the dtypes
            dtypes = {**{c: t for c, t in f.dtypes.items()}, **dtypes}
    aligned = [f.reindex(columns=columns) for f in frames]
    table = pd.concat(
        [f.astype({c: dtypes[c] for c in columns if c in dtypes}) for f in aligned], ignore_index=True
    )
    return conform(table.sort_values(SCENARIO, kind="stable").reset_index(drop=True))


def read_study(
    out: Path, plan: Sequence[PlannedChunk], records: Mapping[int, Mapping[str, Any]]
) -> Assembled:
    """Read every chunk's rows, side tables and trajectories; the unreadable chunks as ``damaged``.

    Parameters
    ----------
    out : Path
        The study directory.
    plan : sequence of PlannedChunk
        Every chunk of the study; each must have its file.
    records : mapping of int to dict
        Each chunk's record (``results.chunks``), by index.
    """
    found = Assembled()
    frames = []
    folders = sorted(p for p in (out / CHUNKS).glob("*") if p.is_dir())
    side: dict[str, list[pd.DataFrame]] = {folder.name: [] for folder in folders}
    trajectories = []
    for chunk in plan:
        try:
            frames.append(pd.read_parquet(chunk_path(out, chunk.index)))
            for folder in folders:
                path = folder / chunk_name(chunk.index)
                if path.exists():
                    side[folder.name].append(pd.read_parquet(path))
            if records[chunk.index].get("trajectories"):
                trajectories += read_mcap(trajectory_chunk_path(out, chunk.index))
        except READ_ERRORS as err:
            found.damaged[chunk.index] = _why(err)
    if found.damaged:
        return found
    found.results = assemble(frames)
    for name, parts in side.items():
        parts = [f for f in parts if len(f)]
        found.tables[name] = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()
    found.trajectories = sorted(trajectories, key=lambda f: f.attrs["scenario"])
    return found


def write_study(out: Path, study: Assembled) -> list[Path]:
    """Write DIR/results.parquet, DIR/<table>.parquet and DIR/trajectories.mcap from ``study``, atomically.

    One log holds one body (its scene draws it), so a study that records
    trajectories of several bodies keeps them in DIR/trajectories/ only.

    Parameters
    ----------
    out : Path
        The study directory.
    study : Assembled
        From ``read_study``, with nothing damaged.

    Returns
    -------
    list of Path
        The files written.
    """
    if study.results is None or study.damaged:
        raise ValueError(f"{out}: chunks {sorted(study.damaged)} are damaged; the study cannot be written")
    written = [out / RESULTS]
    with atomic_output(written[0]) as tmp:
        study.results.to_parquet(tmp, index=False)
    for name, table in study.tables.items():
        written.append(side_table_path(out, name))
        with atomic_output(written[-1]) as tmp:
            table.to_parquet(tmp, index=False)
    frames = study.trajectories
    if frames and len({json.dumps(f.attrs["body"], sort_keys=True) for f in frames}) == 1:
        written.append(write_mcap(out / TRAJECTORIES, frames, BodyParams(**frames[0].attrs["body"])))
        written.append(write_layout(out / TRAJECTORIES))
    return written
