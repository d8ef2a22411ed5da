"""Chunk files: a chunk's rows with its record, written atomically, and the records read back.

A chunk's record is JSON in the Parquet schema metadata of its file (key
``CHUNK_METADATA_KEY``): index, first (scenario id), count, status ("ok" or
"error"), error, attempts, wall_time [s], host, pid, session, finished (UTC),
errors (error rows), trajectories (the scenario ids it recorded) and tables
(the side tables it wrote). A chunk file is written last, after its side
tables and trajectories, so its presence means the chunk is done.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from logbalance.plants.body_params import BodyParams
from logbalance.results.atomic import atomic_output
from logbalance.results.mcap_log import write_mcap
from logbalance.results.study_files import (
    CHUNKS,
    TRAJECTORY_CHUNKS,
    chunk_path,
    side_chunk_path,
    trajectory_chunk_path,
)

#: Parquet schema-metadata key of a chunk file's JSON record.
CHUNK_METADATA_KEY = b"logbalance"
#: The record's status of a chunk that ran (its rows may still hold per-scenario errors).
OK = "ok"


class PlannedChunk(Protocol):
    """What the files need to know of a planned chunk: its number and its scenario ids.

    Attributes
    ----------
    index : int
        The chunk's number.
    scenarios : tuple of int
        Its scenario ids, ascending.
    """

    index: int
    scenarios: tuple[int, ...]


def write_chunk(out: Path, frame: pd.DataFrame, record: Mapping[str, Any]) -> Path:
    """Write a chunk's rows with its record (JSON in the Parquet schema metadata), atomically.

    Parameters
    ----------
    out : Path
        The study directory.
    frame : DataFrame
        The chunk's rows (``results.schema``).
    record : mapping
        The chunk's record; its "index" names the file.
    """
    table = pa.Table.from_pandas(frame, preserve_index=False)
    metadata = {**(table.schema.metadata or {}), CHUNK_METADATA_KEY: json.dumps(record).encode()}
    path = chunk_path(out, record["index"])
    with atomic_output(path) as tmp:
        pq.write_table(table.replace_schema_metadata(metadata), tmp)
    return path


def write_side_chunk(out: Path, table: str, index: int, frame: pd.DataFrame) -> Path:
    """Write one chunk's rows of side table ``table``, atomically.

    Parameters
    ----------
    out : Path
        The study directory.
    table : str
        The side table's name.
    index : int
        The chunk's number.
    frame : DataFrame
        Its rows.
    """
    path = side_chunk_path(out, table, index)
    path.parent.mkdir(exist_ok=True)
    with atomic_output(path) as tmp:
        frame.to_parquet(tmp, index=False)
    return path


def write_trajectory_chunk(out: Path, index: int, frames: Sequence[pd.DataFrame], body: BodyParams) -> Path:
    """Write the trajectories one chunk recorded into DIR/trajectories/chunk_<index>.mcap.

    Parameters
    ----------
    out : Path
        The study directory.
    index : int
        The chunk's number.
    frames : sequence of DataFrame
        The trajectories, each with ``attrs["scenario"]``.
    body : BodyParams
        The body they were simulated with.
    """
    (out / TRAJECTORY_CHUNKS).mkdir(exist_ok=True)
    return write_mcap(trajectory_chunk_path(out, index), list(frames), body)


def read_chunk_record(path: Path) -> dict[str, Any] | None:
    """A chunk file's record, or None if the file is not a readable chunk.

    Parameters
    ----------
    path : Path
        A chunk file.
    """
    try:
        metadata = pq.read_schema(path).metadata or {}
        return json.loads(metadata[CHUNK_METADATA_KEY])
    except (OSError, KeyError, ValueError, pa.ArrowException):
        return None


def chunk_records(out: str | Path) -> list[dict[str, Any]]:
    """The records of every chunk file in ``out``, by index.

    Parameters
    ----------
    out : path-like
        The study directory.
    """
    paths = sorted((Path(out) / CHUNKS).glob("chunk_*.parquet"))
    return [r for r in (read_chunk_record(p) for p in paths) if r is not None]


def remove_temporaries(out: Path) -> None:
    """Delete the temporary files a killed run left in the chunk and trajectory folders.

    Parameters
    ----------
    out : Path
        The study directory.
    """
    for folder in (CHUNKS, TRAJECTORY_CHUNKS):
        for tmp in (out / folder).glob(".*.tmp"):
            tmp.unlink(missing_ok=True)


def finished(out: Path, plan: Iterable[PlannedChunk]) -> dict[int, dict[str, Any]]:
    """Records of the planned chunks already done: status ok, and the planned scenarios.

    Parameters
    ----------
    out : Path
        The study directory.
    plan : iterable of PlannedChunk
        The study's chunks.

    Returns
    -------
    dict
        Chunk index -> its record, for each chunk whose file holds its scenarios and ran.
    """
    done = {}
    for chunk in plan:
        record = read_chunk_record(chunk_path(out, chunk.index))
        if (
            record
            and record.get("status") == OK
            and record.get("first") == chunk.scenarios[0]
            and (record.get("count") == len(chunk.scenarios))
        ):
            done[chunk.index] = record
    return done
