"""The unit of work of a study and what a worker returns for it, as plain (picklable) data."""

from __future__ import annotations

import os
import socket
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from logbalance.plants.body_params import BodyParams
from logbalance.results.schema import CHUNK, ERROR, SCENARIO, conform

#: The least batch size. A matrix product over a batch takes another BLAS kernel (and rounding) for
#: a single row than for several; the controller's gains avoid it (systems.batched.apply_gain) but
#: the fall monitor's joint-range test does not, so a batch of one could differ in the last bit from
#: a larger batch. A batch of two costs the same as one (the cost is per call, not per instance).
MIN_BATCH_SIZE = 2


@dataclass(frozen=True)
class Chunk:
    """The unit of work: scenarios of one parameter set, run as one batch.

    Attributes
    ----------
    index : int
        Its number, in the file name chunk_<index>.parquet.
    scenarios : tuple of int
        Scenario ids, ascending.
    batch_size : int
        The simulator's batch size for its parameter set (>= len(scenarios)).
    """

    index: int
    scenarios: tuple[int, ...]
    batch_size: int


@dataclass
class ChunkResult:
    """What a worker returns for a chunk: plain data only.

    Attributes
    ----------
    frame : DataFrame
        One row per scenario of the chunk (``results.schema``).
    trajectories : list of (int, DataFrame)
        Recorded trajectories by scenario id.
    tables : dict of str to DataFrame
        Side tables by name, e.g. every solve of a recoverable-set study.
    body : BodyParams
        The chunk's body (for the trajectory log's scene).
    wall_time : float
        Seconds the worker spent on the chunk.
    host : str
        The worker's host name.
    pid : int
        The worker's process id.
    """

    frame: pd.DataFrame
    trajectories: list[tuple[int, pd.DataFrame]] = field(default_factory=list)
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    body: BodyParams | None = None
    wall_time: float = 0.0
    host: str = ""
    pid: int = 0


def worker_result(
    frame: pd.DataFrame,
    wall_time: float,
    *,
    trajectories: list[tuple[int, pd.DataFrame]] | None = None,
    tables: dict[str, pd.DataFrame] | None = None,
    body: BodyParams | None = None,
) -> ChunkResult:
    """A ChunkResult stamped with this process's host and pid.

    Parameters
    ----------
    frame : DataFrame
        The chunk's rows.
    wall_time : float
        Seconds spent on the chunk.
    trajectories : list of (int, DataFrame), optional
        Recorded trajectories by scenario id.
    tables : dict of str to DataFrame, optional
        Side tables by name.
    body : BodyParams, optional
        The chunk's body.
    """
    return ChunkResult(
        frame=frame,
        trajectories=trajectories or [],
        tables=tables or {},
        body=body,
        wall_time=wall_time,
        host=socket.gethostname(),
        pid=os.getpid(),
    )


def labelled_error_result(spec: Any, chunk: Chunk, message: str) -> ChunkResult:
    """Error rows for a chunk that could not be run: scenario, chunk, the swept values' labels, the message.

    Parameters
    ----------
    spec : StudySpec
        The study (its ``labels`` and ``values`` name each scenario's swept values).
    chunk : Chunk
        The chunk that failed.
    message : str
        Why, one line.
    """
    rows = [
        {SCENARIO: i, CHUNK: chunk.index, **spec.labels(spec.values(i)), ERROR: message}
        for i in chunk.scenarios
    ]
    return ChunkResult(frame=conform(pd.DataFrame(rows)))
