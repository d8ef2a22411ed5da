"""A study directory's file names, and reading a finished study: the results, the manifest, the log.

A study directory DIR, as ``logbalance run`` writes it, holds::

    manifest.json                  the study's record (``results.manifest``: its fixed layout)
    results.parquet                every chunk's rows, sorted by scenario (``results.schema``)
    chunks/chunk_00012.parquet     one per finished chunk, its record in the file's metadata
                                   (``results.chunks``)
    chunks/<table>/chunk_00012.parquet, <table>.parquet
                                   side tables of a study kind that has them (a recoverable-set
                                   study's ``solves``), per chunk and assembled
    trajectories/chunk_00012.mcap  the recorded trajectories of a chunk, if the spec records any
    trajectories.mcap              every chunk's recorded trajectories in one log (``results.mcap_log``)

Nothing here computes: it names and reads.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa

from logbalance.plants.validation import InputError
from logbalance.results import manifest as manifest_layout

RESULTS = "results.parquet"
MANIFEST = "manifest.json"
TRAJECTORIES = "trajectories.mcap"
#: Folder of the chunk files (and of the side tables' chunk folders).
CHUNKS = "chunks"
#: Folder of the chunks' trajectory logs.
TRAJECTORY_CHUNKS = "trajectories"


class StudyFileError(InputError):
    """A file of a study directory cannot be read (truncated, corrupt, not what it should hold).

    The message is one line naming the file.
    """


class MissingStudyFileError(StudyFileError, FileNotFoundError):
    """A study directory lacks a file it must hold; the message names it."""


def chunk_name(index: int, suffix: str = ".parquet") -> str:
    """The file name of chunk ``index``, e.g. ``chunk_00012.parquet``.

    Parameters
    ----------
    index : int
        The chunk's number, >= 0.
    suffix : str
        The file's suffix.
    """
    return f"chunk_{index:05d}{suffix}"


def chunk_path(out: Path, index: int) -> Path:
    """DIR/chunks/chunk_<index>.parquet.

    Parameters
    ----------
    out : Path
        The study directory.
    index : int
        The chunk's number.
    """
    return out / CHUNKS / chunk_name(index)


def side_chunk_path(out: Path, table: str, index: int) -> Path:
    """DIR/chunks/<table>/chunk_<index>.parquet: one chunk's rows of a side table.

    Parameters
    ----------
    out : Path
        The study directory.
    table : str
        The side table's name, e.g. "solves".
    index : int
        The chunk's number.
    """
    return out / CHUNKS / table / chunk_name(index)


def side_table_path(out: Path, table: str) -> Path:
    """DIR/<table>.parquet: a side table assembled from its chunks.

    Parameters
    ----------
    out : Path
        The study directory.
    table : str
        The side table's name.
    """
    return out / f"{table}.parquet"


def trajectory_chunk_path(out: Path, index: int) -> Path:
    """DIR/trajectories/chunk_<index>.mcap: the trajectories chunk ``index`` recorded.

    Parameters
    ----------
    out : Path
        The study directory.
    index : int
        The chunk's number.
    """
    return out / TRAJECTORY_CHUNKS / chunk_name(index, ".mcap")


def read_json_object(path: Path) -> dict[str, Any]:
    """The JSON object in the file ``path``; an InputError naming the file if it is not one.

    Parameters
    ----------
    path : Path
        A JSON file.
    """
    try:
        value = json.loads(path.read_bytes())
    except ValueError as err:  # JSONDecodeError and UnicodeDecodeError
        raise StudyFileError(f"{path}: not valid JSON ({str(err).splitlines()[0]})") from None
    if not isinstance(value, dict):
        raise StudyFileError(f"{path}: must hold a JSON object, not {type(value).__name__}")
    return value


@dataclass(frozen=True)
class Study:
    """What a study directory holds: the results table, the manifest (maybe empty), the log's path.

    Attributes
    ----------
    directory : Path
        The study directory.
    results : DataFrame
        DIR/results.parquet, one row per scenario.
    manifest : dict
        DIR/manifest.json (``results.manifest``), or {} where there is none.
    trajectories : Path or None
        DIR/trajectories.mcap, if the study recorded trajectories.
    """

    directory: Path
    results: pd.DataFrame
    manifest: dict[str, Any]
    trajectories: Path | None


def load_study(study_dir: str | os.PathLike) -> Study:
    """Read the study directory ``study_dir``.

    A missing results.parquet is a MissingStudyFileError (an InputError and a
    FileNotFoundError), an unreadable one a StudyFileError, each naming it. A
    missing manifest.json gives an empty manifest; one that is not a JSON
    object is an InputError naming the file.

    Parameters
    ----------
    study_dir : path-like
        The study directory.
    """
    directory = Path(study_dir)
    results_path = directory / RESULTS
    if not results_path.is_file():
        raise MissingStudyFileError(
            f"{results_path}: no {RESULTS} in study directory {directory}; a study directory holds "
            f"{RESULTS} (one row per scenario) and {MANIFEST}, as written by `logbalance run`"
        )
    try:
        results = pd.read_parquet(results_path)
    except (OSError, ValueError, pa.ArrowException) as err:
        first = (str(err).strip().splitlines() or [type(err).__name__])[0]
        raise StudyFileError(
            f"{results_path}: not a readable results table ({first}); run the study again into {directory}"
        ) from None
    manifest_path = directory / MANIFEST
    manifest = read_json_object(manifest_path) if manifest_path.is_file() else {}
    log = directory / TRAJECTORIES
    return Study(directory, results, manifest, log if log.is_file() else None)


def lookup(manifest: dict[str, Any], path: str) -> Any:
    """The value at dotted ``path`` (e.g. "validity.mu") in the manifest's resolved spec, else None.

    Parameters
    ----------
    manifest : dict
        A study's manifest (``Study.manifest``); may be empty.
    path : str
        Key path into the resolved spec, as in a spec file ("controller.case1.hip_kp").

    Returns
    -------
    Any
        The value (a nested dict for a table), or None where the resolved spec lacks it.
    """
    value: Any = manifest_layout.resolved_spec(manifest)
    for key in path.split("."):
        value = value.get(key) if isinstance(value, dict) else None
        if value is None:
            return None
    return value
