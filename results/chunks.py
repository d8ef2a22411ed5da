"""Chunk files: a chunk's rows with its record, written atomically, checked before they are trusted.

A chunk's record is JSON in the Parquet schema metadata of its file (key
``CHUNK_METADATA_KEY``): index, first (scenario id), count, status ("ok" or
"error"), error, attempts, wall_time [s], host, pid, session, finished (UTC),
errors (error rows), trajectories (the scenario ids it recorded), tables
(the side tables it wrote), then its provenance (``PROVENANCE_KEYS``: the
study's identity, the logbalance version and the results' format version)
and ``checksums``: the sha256 of each side-table chunk and trajectory log it
wrote, by path relative to the study directory.

The order of writing is the chunk's side tables and trajectory log, then the
chunk file, then its checksum file ``chunk_<index>.parquet.sha256`` (the
sha256 of the chunk file's bytes), each atomically; so a chunk with its
checksum file is complete. ``check_chunk`` trusts a chunk only if its bytes
match the checksum file, its provenance is the study's, it holds the planned
scenarios and its side files match their checksums; ``trusted`` deletes
every other chunk (``discard_chunk``), saying why in one line each, so it is
run again.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from logbalance.plants.body_params import BodyParams
from logbalance.results import provenance
from logbalance.results.atomic import atomic_output
from logbalance.results.manifest import FORMAT_VERSION
from logbalance.results.mcap_log import write_mcap
from logbalance.results.study_files import (
    CHUNKS,
    TRAJECTORY_CHUNKS,
    chunk_name,
    chunk_path,
    side_chunk_path,
    trajectory_chunk_path,
)

#: Parquet schema-metadata key of a chunk file's JSON record.
CHUNK_METADATA_KEY = b"logbalance"
#: The record's status of a chunk that ran (its rows may still hold per-scenario errors).
OK = "ok"
#: The record's keys of what made the chunk: the study, the code and the files' format.
PROVENANCE_KEYS = ("identity", "logbalance", "format_version")
#: Suffix of a chunk file's checksum file (the sha256 of its bytes, hex).
CHECKSUM_SUFFIX = ".sha256"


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


def chunk_provenance(identity: str) -> dict[str, Any]:
    """What a chunk records of what made it (``PROVENANCE_KEYS``), for a study of ``identity``.

    ``StudySpec.identity()`` hashes the resolved spec only, so the code's
    version and the files' format are recorded beside it.

    Parameters
    ----------
    identity : str
        The study's identity (the manifest's ``identity``).
    """
    return {
        "identity": identity,
        "logbalance": provenance.versions()["logbalance"],
        "format_version": FORMAT_VERSION,
    }


def file_digest(path: Path) -> str:
    """The sha256 of the bytes of the file ``path``, hex.

    Parameters
    ----------
    path : Path
        A file.
    """
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def checksum_path(path: Path) -> Path:
    """The checksum file of chunk file ``path``: ``chunk_<index>.parquet.sha256`` beside it.

    Parameters
    ----------
    path : Path
        A chunk file.
    """
    return path.with_name(path.name + CHECKSUM_SUFFIX)


def write_chunk(out: Path, frame: pd.DataFrame, record: Mapping[str, Any]) -> Path:
    """Write a chunk's rows with its record (JSON in the Parquet schema metadata), then its checksum file.

    Both atomically, the checksum file last: the sha256 of the bytes written.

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
        digest = file_digest(tmp)
    with atomic_output(checksum_path(path)) as tmp:
        tmp.write_text(f"{digest}  {path.name}\n")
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
    """Delete the temporary files a killed run left in the chunk, side-table and trajectory folders.

    Parameters
    ----------
    out : Path
        The study directory.
    """
    folders = [out / CHUNKS, out / TRAJECTORY_CHUNKS, *(p for p in (out / CHUNKS).glob("*") if p.is_dir())]
    for folder in folders:
        for tmp in folder.glob(".*.tmp"):
            tmp.unlink(missing_ok=True)


def side_files(out: Path, index: int) -> list[Path]:
    """Every file chunk ``index`` wrote besides its chunk file: side-table chunks, trajectory log.

    Parameters
    ----------
    out : Path
        The study directory.
    index : int
        The chunk's number.
    """
    tables = [p / chunk_name(index) for p in sorted((out / CHUNKS).glob("*")) if p.is_dir()]
    return [p for p in (*tables, trajectory_chunk_path(out, index)) if p.exists()]


def side_checksums(out: Path, index: int) -> dict[str, str]:
    """The sha256 of each file chunk ``index`` wrote besides its chunk file, by path relative to ``out``.

    Parameters
    ----------
    out : Path
        The study directory.
    index : int
        The chunk's number.
    """
    return {p.relative_to(out).as_posix(): file_digest(p) for p in side_files(out, index)}


def discard_chunk(out: Path, index: int) -> None:
    """Delete chunk ``index``: its file, its checksum file, its side-table chunks and its trajectory log.

    Parameters
    ----------
    out : Path
        The study directory.
    index : int
        The chunk's number.
    """
    path = chunk_path(out, index)
    for p in (path, checksum_path(path), *side_files(out, index)):
        p.unlink(missing_ok=True)


def check_chunk(
    out: Path, chunk: PlannedChunk, made_by: Mapping[str, Any]
) -> tuple[dict[str, Any] | None, str]:
    """Whether chunk ``chunk``'s files may be trusted: (its record, "") if so, else (None, why).

    (None, "") if the chunk has no file. Trusted: the chunk file's sha256 is
    its checksum file's, its record's provenance is ``made_by``, it holds the
    planned scenarios, and every side file it recorded has its checksum.

    Parameters
    ----------
    out : Path
        The study directory.
    chunk : PlannedChunk
        The planned chunk.
    made_by : mapping
        The study's ``chunk_provenance``.
    """
    path = chunk_path(out, chunk.index)
    if not path.exists():
        return None, ""
    try:
        recorded = checksum_path(path).read_text().split()
    except FileNotFoundError:
        return None, f"no checksum file {checksum_path(path).name}"
    except (OSError, UnicodeDecodeError):
        return None, f"unreadable checksum file {checksum_path(path).name}"
    try:
        if not recorded or file_digest(path) != recorded[0]:
            return None, "checksum mismatch"
    except OSError as err:
        return None, f"unreadable ({err.strerror or type(err).__name__})"
    record = read_chunk_record(path)
    if not isinstance(record, dict):
        return None, "unreadable record"
    if record.get("identity") != made_by["identity"]:
        return None, f"from another study (identity {str(record.get('identity'))[:12]})"
    stamp = {k: record.get(k) for k in PROVENANCE_KEYS[1:]}
    if stamp != {k: made_by[k] for k in PROVENANCE_KEYS[1:]}:
        return None, (
            f"written by logbalance {stamp['logbalance']} (format {stamp['format_version']}), "
            f"not {made_by['logbalance']} (format {made_by['format_version']})"
        )
    if record.get("first") != chunk.scenarios[0] or record.get("count") != len(chunk.scenarios):
        return None, "holds other scenarios than planned"
    checksums = record.get("checksums")
    if not isinstance(checksums, dict):
        return None, "no checksums of its side files"
    for name, digest in checksums.items():
        try:
            if file_digest(out / name) != digest:
                return None, f"checksum mismatch in {name}"
        except OSError:
            return None, f"{name} missing or unreadable"
    return record, ""


def trusted(
    out: Path, plan: Iterable[PlannedChunk], made_by: Mapping[str, Any], say: Callable[[str], None]
) -> dict[int, dict[str, Any]]:
    """Records of the planned chunks whose files may be trusted (``check_chunk``); the others deleted.

    Each chunk deleted is said in one line, e.g. "chunk 3: checksum mismatch, re-running".

    Parameters
    ----------
    out : Path
        The study directory.
    plan : iterable of PlannedChunk
        The study's chunks.
    made_by : mapping
        The study's ``chunk_provenance``.
    say : callable
        Takes each line.

    Returns
    -------
    dict
        Chunk index -> its record, for each trusted chunk (of any status).
    """
    records = {}
    for chunk in plan:
        record, why = check_chunk(out, chunk, made_by)
        if record is not None:
            records[chunk.index] = record
        elif why:
            discard_chunk(out, chunk.index)
            say(f"chunk {chunk.index}: {why}, re-running")
    return records


def finished(
    out: Path, plan: Iterable[PlannedChunk], made_by: Mapping[str, Any], say: Callable[[str], None]
) -> dict[int, dict[str, Any]]:
    """Records of the planned chunks already done: trusted (``trusted``) and of status ok.

    A chunk recorded as an error is kept until it is run again.

    Parameters
    ----------
    out : Path
        The study directory.
    plan : iterable of PlannedChunk
        The study's chunks.
    made_by : mapping
        The study's ``chunk_provenance``.
    say : callable
        Takes the line of each chunk deleted.

    Returns
    -------
    dict
        Chunk index -> its record, for each chunk done.
    """
    return {i: r for i, r in trusted(out, plan, made_by, say).items() if r.get("status") == OK}
