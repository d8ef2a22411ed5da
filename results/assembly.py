"""Assembling a study's chunk files into its tables: results.parquet, the side tables, one trajectory log."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from logbalance.plants.body_params import BodyParams
from logbalance.results.atomic import atomic_output
from logbalance.results.chunks import PlannedChunk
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


def assemble(out: Path, plan: Sequence[PlannedChunk]) -> pd.DataFrame:
    """All chunks' rows in one table sorted by scenario, in the results' dtypes (``schema.conform``).

    A chunk with rows that ran sets the dtypes of the columns an all-error
    chunk leaves empty; the columns are the widest chunk's, then any others.

    Parameters
    ----------
    out : Path
        The study directory.
    plan : sequence of PlannedChunk
        Every chunk of the study; each must have its file.
    """
    frames = [pd.read_parquet(chunk_path(out, c.index)) for c in plan]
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


def write_results(out: Path, table: pd.DataFrame) -> Path:
    """Write the assembled ``table`` to DIR/results.parquet, atomically.

    Parameters
    ----------
    out : Path
        The study directory.
    table : DataFrame
        From ``assemble``.
    """
    path = out / RESULTS
    with atomic_output(path) as tmp:
        table.to_parquet(tmp, index=False)
    return path


def assemble_tables(out: Path, plan: Sequence[PlannedChunk]) -> list[Path]:
    """Each side table's chunk files, concatenated in chunk order into DIR/<name>.parquet.

    Parameters
    ----------
    out : Path
        The study directory.
    plan : sequence of PlannedChunk
        Every chunk of the study.
    """
    written = []
    for folder in sorted(p for p in (out / CHUNKS).glob("*") if p.is_dir()):
        files = [folder / chunk_name(c.index) for c in plan]
        frames = [pd.read_parquet(f) for f in files if f.exists()]
        frames = [f for f in frames if len(f)]
        table = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
        path = side_table_path(out, folder.name)
        with atomic_output(path) as tmp:
            table.to_parquet(tmp, index=False)
        written.append(path)
    return written


def merge_trajectories(out: Path, records: Sequence[dict[str, Any] | None]) -> Path | None:
    """Gather the chunks' trajectory logs into DIR/trajectories.mcap, sorted by scenario.

    One log holds one body (its scene draws it), so a study that records
    trajectories of several bodies keeps them in DIR/trajectories/ only.

    Parameters
    ----------
    out : Path
        The study directory.
    records : sequence of dict
        The chunks' records (``results.chunks``); None for a chunk without one.

    Returns
    -------
    Path or None
        The log, or None if no chunk recorded trajectories (or they hold several bodies).
    """
    paths = [trajectory_chunk_path(out, r["index"]) for r in records if r and r["trajectories"]]
    if not paths:
        return None
    frames = [frame for p in paths for frame in read_mcap(p)]
    bodies = {json.dumps(f.attrs["body"], sort_keys=True) for f in frames}
    if len(bodies) != 1:
        return None
    frames.sort(key=lambda f: f.attrs["scenario"])
    return write_mcap(out / TRAJECTORIES, frames, BodyParams(**frames[0].attrs["body"]))
