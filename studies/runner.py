"""Running a study: chunks on cached simulators, resumption, atomic writes, the manifest, the results.

An output directory holds::

    manifest.json                  the spec as given and as resolved, the seed, versions, git commit,
                                   host, the sessions that worked on it, wall time per chunk, counts
    chunks/chunk_00012.parquet     one per finished chunk, written atomically (temp file + os.replace)
    trajectories/chunk_00012.mcap  the recorded trajectories of that chunk, if the spec records any
    results.parquet                every chunk's rows, sorted by scenario, assembled at the end
    chunks/<table>/chunk_00012.parquet, <table>.parquet
                                   side tables of a study kind that has them (a recoverable-set
                                   study's solves), written before their chunk's file, assembled alike

The chunk files are the record of what is done: a rerun on the same directory
skips every chunk whose file exists (and retries chunks recorded as errors),
and a different study on it is refused unless forced. Scenarios are grouped
by parameter set and each group cut into chunks of ``chunk_size``; a worker
runs a chunk on the BatchSimulator it keeps for that parameter set.
"""

from __future__ import annotations

import json
import math
import os
import platform
import socket
import subprocess
import sys
import threading
import time
import uuid
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.studies.executors import LocalExecutor, Outcome
from logbalance.studies.scenarios import (
    initial_columns,
    kick_columns,
    kick_schedule,
    last_kick_start,
    stack_kicks,
)
from logbalance.studies.spec import ParameterSet, StudySpec
from logbalance.systems.loop.simulation import BatchSimulator

MANIFEST_VERSION = 1
#: Parquet schema-metadata key of a chunk file's JSON record.
CHUNK_METADATA_KEY = b"logbalance"
#: Result columns that depend on how the study was cut or run, not on the scenario.
BOOKKEEPING_COLUMNS = ("chunk",)
#: The least batch size. A matrix product over a batch takes another BLAS kernel (and rounding) for
#: a single row than for several; the controller's gains avoid it (systems.batched.apply_gain) but
#: the fall monitor's joint-range test does not, so a batch of one could differ in the last bit from
#: a larger batch. A batch of two costs the same as one (the cost is per call, not per instance).
MIN_BATCH_SIZE = 2


class StudyDirectoryError(ValueError):
    """The output directory holds another study (or unknown chunks); --force discards them."""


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
        One row per scenario of the chunk.
    trajectories : list of (int, DataFrame)
        Recorded trajectories by scenario id.
    body : BodyParams
        The chunk's body (for the trajectory log's scene).
    wall_time : float
        Seconds the worker spent on the chunk.
    host : str
    pid : int
    tables : dict of str to DataFrame
        Side tables by name, e.g. every solve of a recoverable-set study.
    """

    frame: pd.DataFrame
    trajectories: list[tuple[int, pd.DataFrame]] = field(default_factory=list)
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    body: BodyParams | None = None
    wall_time: float = 0.0
    host: str = ""
    pid: int = 0


def plan_chunks(spec: StudySpec) -> list[Chunk]:
    """The study's chunks: scenarios grouped by parameter set (in order of first scenario), cut in chunk_size.

    The batch size of a group is its chunk size, or the group's size if smaller, and at least
    MIN_BATCH_SIZE.
    """
    n, size = spec.n_scenarios, spec.settings.chunk_size
    groups: dict[tuple, list[int]] = {}
    if spec.sweeps_parameter_sets:
        for i in range(n):
            groups.setdefault(spec.parameter_set_key(spec.values(i)), []).append(i)
    else:  # one parameter set: no need to rebuild every scenario's values to find it
        groups[()] = list(range(n))
    chunks = []
    for ids in groups.values():
        batch = max(MIN_BATCH_SIZE, min(size, len(ids)))
        for start in range(0, len(ids), size):
            chunks.append(Chunk(len(chunks), tuple(ids[start : start + size]), batch))
    return chunks


# -- in the worker --------------------------------------------------------------------------------

_SIMULATORS: dict[tuple, tuple[BatchSimulator, threading.Lock]] = {}
_SIMULATORS_LOCK = threading.Lock()


def simulator_for(p: ParameterSet, batch_size: int, max_kicks: int) -> tuple[BatchSimulator, threading.Lock]:
    """This process's simulator for a parameter set, built on first use and kept (never freed anyway)."""
    key = (p, batch_size, max_kicks)
    with _SIMULATORS_LOCK:
        if key not in _SIMULATORS:
            simulator = BatchSimulator(
                body=p.body,
                controller=p.controller,
                batch_size=batch_size,
                horizon=p.horizon,
                max_kicks=max_kicks,
                criteria=p.criteria,
                validity=p.validity,
                integrator=p.integrator,
                stabilization=p.stabilization,
                muscles=p.muscles,
            )
            # A Dask worker may run tasks on several threads; one run at a time per simulator.
            _SIMULATORS[key] = (simulator, threading.Lock())
        return _SIMULATORS[key]


@dataclass
class _Inputs:
    table: pd.DataFrame  # scenario, chunk, swept values, initial state, kick schedule
    parameters: ParameterSet
    x0: np.ndarray  # (n, 6)
    kicks: np.ndarray  # (n, max(1, K), 4), zeros where no kick
    last_kick: np.ndarray  # (n,) [s]
    errors: list[str]


def scenario_inputs(spec: StudySpec, chunk: Chunk) -> _Inputs:
    """The chunk's scenarios rebuilt from the spec and their ids (errors per scenario, not raised)."""
    ids = chunk.scenarios
    values = [spec.values(i) for i in ids]
    p = spec.parameter_set(values[0])
    n, width = len(ids), max(1, spec.max_kicks)
    x0 = np.tile(dynamics.equilibrium(p.body).state, (n, 1))
    schedules, errors = [], [""] * n
    key = spec.parameter_set_key(values[0])
    for j, v in enumerate(values):
        if spec.parameter_set_key(v) != key:
            raise RuntimeError(f"chunk {chunk.index} mixes parameter sets")
        try:
            x0[j] = spec.initial_state(v, p)
            schedules.append(
                kick_schedule(spec.kick_protocol(v), spec.settings.seed, spec.draw_index(ids[j]))
            )
        except ValueError as err:  # a draw the spec could not rule out, e.g. an unreachable COM_x
            errors[j] = str(err)
            schedules.append(np.zeros((0, 4)))
    kicks = stack_kicks(schedules, width)
    table = pd.DataFrame({"scenario": np.array(ids, dtype=np.int64), "chunk": chunk.index})
    labels = [spec.labels(v) for v in values]
    for path in spec.swept_paths:
        table[path] = [row[path] for row in labels]
    for name, column in {**initial_columns(x0, p.body), **kick_columns(kicks, spec.max_kicks)}.items():
        table[name] = column
    bad = np.array([bool(e) for e in errors])
    for name in initial_columns(x0[:1], p.body):
        table.loc[bad, name] = np.nan
    return _Inputs(table, p, x0, np.nan_to_num(kicks, nan=0.0), last_kick_start(kicks), errors)


def _simulate(
    sim: BatchSimulator,
    x0: np.ndarray,
    kicks: np.ndarray,
    record: list[int] | None = None,
    record_period: float | None = None,
) -> tuple[pd.DataFrame | None, list[str], dict[int, pd.DataFrame]]:
    """Metrics of rows (None if every row failed), an error message per row ("" if none), trajectories.

    A diverging scenario is the simulator's to record as fallen; this only
    catches what it raises, and then splits the rows until each failing one
    stands alone, so one bad scenario cannot take its chunk with it (the
    trajectories of a chunk that had to be split are not kept).
    """
    try:
        result = sim.run(x0, kicks, record=record or (), record_period=record_period)
        return result.metrics.reset_index(drop=True), [""] * len(x0), result.trajectories
    except Exception as err:  # isolated below, then recorded per scenario
        if len(x0) == 1:
            return None, [f"{type(err).__name__}: {err}"], {}
    h = len(x0) // 2
    (m1, e1, _), (m2, e2, _) = _simulate(sim, x0[:h], kicks[:h]), _simulate(sim, x0[h:], kicks[h:])
    if m1 is None and m2 is None:
        return None, e1 + e2, {}
    columns = (m1 if m1 is not None else m2).columns
    parts = [
        m if m is not None else pd.DataFrame(index=range(n), columns=columns)
        for m, n in ((m1, h), (m2, len(x0) - h))
    ]
    return pd.concat(parts, ignore_index=True), e1 + e2, {}


def reentry_case1_after_last_kick(metrics: pd.DataFrame, last_kick: np.ndarray) -> np.ndarray:
    """Time [s] from the last kick's start to the last entry into Case 1.

    0 where the run was in Case 1 from before the kick on (it never left Case 1
    after it); NaN where it is not in Case 1 at the end (or fell), or had no kick.
    In Case 1 at the end means: never left it, or entered it after it last left.
    """
    entry = metrics["last_entry_case1"].to_numpy(dtype=float)
    exit_ = metrics["last_exit_case1"].to_numpy(dtype=float)
    fallen = metrics["fallen"].to_numpy(dtype=bool)
    with np.errstate(invalid="ignore"):
        in_case1 = ~fallen & (np.isnan(exit_) | (entry > exit_))
        after = np.where(np.isnan(entry), 0.0, np.maximum(entry - last_kick, 0.0))
    return np.where(in_case1 & ~np.isnan(last_kick), after, np.nan)


def conform(frame: pd.DataFrame) -> pd.DataFrame:
    """One schema for every chunk: nullable ints and flags (NA on error rows), stabilized False there."""
    for name in frame.columns:
        column = frame[name]
        if name == "stabilized":
            frame[name] = column.fillna(False).astype(bool)
        elif pd.api.types.is_bool_dtype(column) or name == "fallen":
            frame[name] = column.astype("boolean")
        elif pd.api.types.is_integer_dtype(column) and name not in ("scenario", "chunk"):
            frame[name] = column.astype("Int64")
    if "fall_reason" in frame:
        frame["fall_reason"] = frame["fall_reason"].fillna("error").astype(str)
    frame["error"] = frame["error"].fillna("").astype(str)
    return frame


def _with_errors(table: pd.DataFrame, errors: list[str]) -> pd.DataFrame:
    """Error rows: stabilized False, fall_reason "error", the message in ``error``."""
    bad = np.array([bool(e) for e in errors])
    if "stabilized" not in table:
        table["stabilized"] = False
    if "fall_reason" not in table:
        table["fall_reason"] = pd.Series([None] * len(table), dtype=object)
    table.loc[bad, "stabilized"] = False
    table["fall_reason"] = table["fall_reason"].astype(object)
    table.loc[bad, "fall_reason"] = "error"
    table["error"] = errors
    return conform(table)


def run_chunk(spec: StudySpec, chunk: Chunk) -> ChunkResult:
    """Simulate one chunk on this process's simulator for its parameter set; one row per scenario."""
    start = time.perf_counter()
    inputs = scenario_inputs(spec, chunk)
    ok = [j for j, e in enumerate(inputs.errors) if not e]
    errors = list(inputs.errors)
    table = inputs.table
    trajectories: list[tuple[int, pd.DataFrame]] = []
    if ok:
        try:
            sim, lock = simulator_for(inputs.parameters, chunk.batch_size, spec.max_kicks)
        except SystemExit as err:  # Drake's Riccati solver aborts so; the executors catch Exception
            raise RuntimeError(f"the closed loop could not be built for this parameter set: {err}") from None
        wanted = set(spec.record.scenarios)
        record = [k for k, j in enumerate(ok) if chunk.scenarios[j] in wanted]
        with lock:
            metrics, run_errors, recorded = _simulate(
                sim, inputs.x0[ok], inputs.kicks[ok], record, spec.record.period
            )
        for k, frame in recorded.items():
            scenario = chunk.scenarios[ok[k]]
            frame.attrs["scenario"] = scenario
            trajectories.append((scenario, frame))
        if metrics is not None:
            metrics["reentry_case1_after_last_kick"] = reentry_case1_after_last_kick(
                metrics, inputs.last_kick[ok]
            )
            metrics.index = ok
            table = table.join(metrics)
        for k, j in enumerate(ok):
            errors[j] = run_errors[k] and f"simulation failed: {run_errors[k]}"
    return ChunkResult(
        frame=_with_errors(table, errors),
        trajectories=trajectories,
        body=inputs.parameters.body,
        wall_time=time.perf_counter() - start,
        host=socket.gethostname(),
        pid=os.getpid(),
    )


def chunk_task(spec: StudySpec) -> Callable[[StudySpec, Chunk], ChunkResult]:
    """The chunk function for the spec's kind."""
    if spec.settings.kind == "recoverable_set":
        from logbalance.studies.recoverable_study import run_recoverable_chunk

        return run_recoverable_chunk
    return run_chunk


def error_result(spec: StudySpec, chunk: Chunk, message: str) -> ChunkResult:
    """Error rows for every scenario of a chunk that could not be run."""
    if spec.settings.kind != "simulation":
        rows = [
            {"scenario": i, "chunk": chunk.index, **spec.labels(spec.values(i)), "error": message}
            for i in chunk.scenarios
        ]
        return ChunkResult(frame=conform(pd.DataFrame(rows)))
    try:
        table = scenario_inputs(spec, chunk).table
    except Exception:  # the chunk's scenarios cannot even be rebuilt: ids alone
        table = pd.DataFrame({"scenario": np.array(chunk.scenarios, dtype=np.int64), "chunk": chunk.index})
    return ChunkResult(frame=_with_errors(table, [message] * len(table)))


# -- files ----------------------------------------------------------------------------------------


def atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """Call write(temp) on a temporary file beside ``path``, then move it onto ``path``.

    A reader (or a resumed run) never sees a half-written file; a failed write leaves none.
    """
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        write(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def chunk_path(out: Path, index: int) -> Path:
    return out / "chunks" / f"chunk_{index:05d}.parquet"


def write_chunk(out: Path, frame: pd.DataFrame, record: Mapping[str, Any]) -> Path:
    """Write a chunk's rows with its record (JSON in the Parquet schema metadata), atomically."""
    table = pa.Table.from_pandas(frame, preserve_index=False)
    metadata = {**(table.schema.metadata or {}), CHUNK_METADATA_KEY: json.dumps(record).encode()}
    path = chunk_path(out, record["index"])
    atomic_write(path, lambda tmp: pq.write_table(table.replace_schema_metadata(metadata), tmp))
    return path


def read_chunk_record(path: Path) -> dict[str, Any] | None:
    """A chunk file's record, or None if the file is not a readable chunk."""
    try:
        metadata = pq.read_schema(path).metadata or {}
        return json.loads(metadata[CHUNK_METADATA_KEY])
    except (OSError, KeyError, ValueError, pa.ArrowException):
        return None


def _write_json(path: Path, data: Mapping[str, Any]) -> None:
    atomic_write(path, lambda tmp: tmp.write_text(json.dumps(data, indent=1, default=str) + "\n"))


# -- provenance -----------------------------------------------------------------------------------


def versions() -> dict[str, str]:
    """Versions of the packages that make the numbers."""
    out = {"python": platform.python_version()}
    for name in ("logbalance", "drake", "numpy", "pandas", "pyarrow"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def git_commit() -> dict[str, Any] | None:
    """The commit of this package's source tree and whether it has local changes; None outside git."""
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        status = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "dirty": bool(status.strip())}


def host() -> dict[str, Any]:
    return {"name": socket.gethostname(), "platform": platform.platform(), "cpus": os.cpu_count()}


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


# -- progress -------------------------------------------------------------------------------------


class Progress:
    """A tqdm bar with an ETA on a terminal; plain lines at most every ``interval`` s otherwise (CI logs)."""

    def __init__(self, total: int, done: int, *, stream: TextIO | None = None, interval: float = 10.0):
        self.stream = stream or sys.stderr
        self.total, self.done, self.start_done = total, done, done
        self.start = self.last = time.monotonic()
        self.interval = interval
        self.bar = None
        if self.stream.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=done, unit="run", file=self.stream, dynamic_ncols=True)

    def update(self, runs: int) -> None:
        self.done += runs
        if self.bar is not None:
            self.bar.update(runs)
            return
        now = time.monotonic()
        if now - self.last < self.interval and self.done < self.total:
            return
        self.last = now
        elapsed = now - self.start
        rate = (self.done - self.start_done) / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        percent = 100.0 * self.done / max(self.total, 1)
        print(
            f"{self.done}/{self.total} runs ({percent:.0f}%), {elapsed:.0f} s elapsed, ETA {eta:.0f} s",
            file=self.stream,
            flush=True,
        )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class _Silent:
    def update(self, runs: int) -> None:
        pass

    def close(self) -> None:
        pass


# -- the study ------------------------------------------------------------------------------------


@dataclass
class StudyOutcome:
    """What run_study did.

    Attributes
    ----------
    results : Path
        results.parquet.
    manifest : Path
    counts : dict
        scenarios, chunks, stabilized, fallen, not_stabilized, errors, fall_reasons, ...
    wall_time : float
        This session's seconds.
    """

    results: Path
    manifest: Path
    counts: dict[str, Any]
    wall_time: float

    def summary(self) -> str:
        """One paragraph for the terminal."""
        c = self.counts
        head = (
            f"{c['scenarios']} scenarios in {c['chunks']} chunks ({c['chunks_resumed']} already done, "
            f"{c['chunks_run']} run now, in {self.wall_time:.1f} s): "
        )
        if "stabilized" not in c:
            body = f"{c['edges_found']} edges bracketed, {c['errors']} errors."
        else:
            reasons = ", ".join(f"{k} {v}" for k, v in sorted(c["fall_reasons"].items()))
            body = (
                f"{c['stabilized']} stabilized, "
                f"{c['fallen']} fallen{f' ({reasons})' if reasons else ''}, "
                f"{c['not_stabilized']} standing but not stabilized, {c['errors']} errors."
            )
        return f"{head}{body}\nwrote {self.results} and {self.manifest}"


def _discard(out: Path) -> None:
    """Remove this harness's files from ``out`` (and nothing else)."""
    for sub in ("chunks", "trajectories"):
        for p in (out / sub).glob("*"):
            if p.is_file():
                p.unlink()
            elif p.is_dir() and sub == "chunks":  # a side table's chunks
                for f in p.glob("*.parquet"):
                    f.unlink()
                (out / f"{p.name}.parquet").unlink(missing_ok=True)
    for name in ("results.parquet", "manifest.json", "trajectories.mcap"):
        (out / name).unlink(missing_ok=True)


def _check_directory(out: Path, spec: StudySpec, force: bool) -> dict[str, Any] | None:
    """The manifest to continue, or None for a fresh start; refuses another study unless ``force``."""
    manifest_path = out / "manifest.json"
    old = None
    if manifest_path.exists():
        try:
            old = json.loads(manifest_path.read_text())
        except ValueError:
            old = {}
        same = old.get("identity") == spec.identity() and old.get("chunk_size") == spec.settings.chunk_size
        if not same and not force:
            if old.get("identity") != spec.identity():
                what, how = (
                    "a different study",
                    "pass --force to discard its results, or choose another --out",
                )
            else:
                what = f"this study in chunks of {old.get('chunk_size')}, not {spec.settings.chunk_size}"
                how = f"pass --chunk-size {old.get('chunk_size')} to resume it, or --force to start again"
            raise StudyDirectoryError(
                f"{out} holds {what} (from {old.get('spec', {}).get('path', '?')}); {how}"
            )
        if not same:
            _discard(out)
            old = None
    elif any((out / "chunks").glob("chunk_*.parquet")) or (out / "results.parquet").exists():
        if not force:
            raise StudyDirectoryError(f"{out} holds chunks but no manifest; pass --force to discard them")
        _discard(out)
    return old


def _finished(out: Path, plan: list[Chunk]) -> dict[int, dict[str, Any]]:
    """Records of the chunks already done (status ok, the planned scenarios); temp files of a kill removed."""
    for tmp in (out / "chunks").glob(".*.tmp"):
        tmp.unlink(missing_ok=True)
    for tmp in (out / "trajectories").glob(".*.tmp"):
        tmp.unlink(missing_ok=True)
    done = {}
    for chunk in plan:
        record = read_chunk_record(chunk_path(out, chunk.index))
        if (
            record
            and record.get("status") == "ok"
            and record.get("first") == chunk.scenarios[0]
            and (record.get("count") == len(chunk.scenarios))
        ):
            done[chunk.index] = record
    return done


def assemble(out: Path, plan: list[Chunk]) -> pd.DataFrame:
    """All chunks' rows in one table sorted by scenario, with one schema (see conform)."""
    frames = [pd.read_parquet(chunk_path(out, c.index)) for c in plan]
    widest = max(frames, key=lambda f: len(f.columns))
    columns = list(widest.columns)
    for f in frames:
        columns += [c for c in f.columns if c not in columns]
    dtypes = {}
    for f in frames:
        if "error" in f and (f["error"] == "").any():  # a chunk with simulated rows sets the dtypes
            dtypes = {**{c: t for c, t in f.dtypes.items()}, **dtypes}
    aligned = [f.reindex(columns=columns) for f in frames]
    table = pd.concat(
        [f.astype({c: dtypes[c] for c in columns if c in dtypes}) for f in aligned], ignore_index=True
    )
    table = conform(table.sort_values("scenario", kind="stable").reset_index(drop=True))
    return table


def _counts(table: pd.DataFrame, plan: list[Chunk], resumed: int, ran: int) -> dict[str, Any]:
    error = table["error"] != ""
    counts: dict[str, Any] = {
        "scenarios": len(table),
        "chunks": len(plan),
        "chunks_resumed": resumed,
        "chunks_run": ran,
        "errors": int(error.sum()),
    }
    if "stabilized" not in table:  # a recoverable-set study: edges, not runs
        recovered = table["recovered"] if "recovered" in table else pd.Series(np.nan, index=table.index)
        counts["edges_found"] = int((recovered.notna() & ~error).sum())
        return counts
    fallen = (
        table["fallen"].fillna(False).astype(bool)
        if "fallen" in table
        else pd.Series(False, index=table.index)
    )
    reasons = Counter(table.loc[fallen & ~error, "fall_reason"]) if "fall_reason" in table else Counter()
    counts.update(
        stabilized=int(table["stabilized"].sum()),
        fallen=int((fallen & ~error).sum()),
        not_stabilized=int((~table["stabilized"] & ~fallen & ~error).sum()),
        fall_reasons={str(k): int(v) for k, v in reasons.items()},
    )
    return counts


def run_study(
    spec: StudySpec,
    out: str | Path,
    *,
    executor: Any = None,
    force: bool = False,
    progress: bool = True,
    on_chunk: Callable[[dict[str, Any]], None] | None = None,
    task: Callable[[StudySpec, Chunk], ChunkResult] | None = None,
) -> StudyOutcome:
    """Run (or resume) a study into directory ``out``; return where the results are and the counts.

    Parameters
    ----------
    spec : StudySpec
        From load_spec.
    out : path-like
        The output directory; created if missing.
    executor : executor, optional
        LocalExecutor (default, every CPU), DaskExecutor or SerialExecutor; the caller closes it.
    force : bool
        Discard the results of a different study (or another chunk size) found in ``out``.
    progress : bool
        Report progress on stderr (a bar on a terminal, lines otherwise).
    on_chunk : callable, optional
        Called with each chunk's record after its file is written (e.g. to watch memory).
    task : callable, optional
        The chunk function run on the workers (a module-level function, so it pickles);
        default: the one for the spec's kind (``run_chunk`` for simulations).
    """
    out = Path(out)
    task = task or chunk_task(spec)
    begun = time.perf_counter()
    (out / "chunks").mkdir(parents=True, exist_ok=True)
    old = _check_directory(out, spec, force)
    plan = plan_chunks(spec)
    done = _finished(out, plan)
    executor = executor or LocalExecutor()
    session = {
        "id": uuid.uuid4().hex[:12],
        "started": _now(),
        "finished": None,
        "executor": executor.name,
        "workers": executor.workers,
        "host": host(),
        "versions": versions(),
        "git": git_commit(),
        "chunks_run": 0,
    }
    manifest = old or {
        "format_version": MANIFEST_VERSION,
        "name": spec.settings.name,
        "spec": {"path": spec.source, "text": spec.text, "given": spec.data},
        "resolved": spec.resolved(),
        "identity": spec.identity(),
        "seed": spec.settings.seed,
        "chunk_size": spec.settings.chunk_size,
        "sessions": [],
    }
    manifest.update(status="running", sessions=[*manifest.get("sessions", []), session])
    manifest.update(versions=session["versions"], git=session["git"], host=session["host"])
    _write_json(out / "manifest.json", manifest)

    todo = [c for c in plan if c.index not in done]
    if progress:
        print(
            f"{spec.settings.name or spec.source}: {spec.n_scenarios} scenarios in {len(plan)} chunks "
            f"({len(done)} already done); {executor.name} executor, {executor.workers} "
            f"worker{'s' if executor.workers != 1 else ''}; into {out}",
            file=sys.stderr,
            flush=True,
        )
    reporter = (
        Progress(spec.n_scenarios, sum(len(c.scenarios) for c in plan if c.index in done))
        if progress
        else _Silent()
    )
    try:
        for outcome in executor.run(task, spec, todo):
            record = _store(out, spec, outcome, session["id"])
            session["chunks_run"] += 1
            reporter.update(record["count"])
            if on_chunk is not None:
                on_chunk(record)
    finally:
        reporter.close()

    table = assemble(out, plan)
    atomic_write(out / "results.parquet", lambda tmp: table.to_parquet(tmp, index=False))
    assemble_tables(out, plan)
    records = [read_chunk_record(chunk_path(out, c.index)) for c in plan]
    merge_trajectories(out, records)
    wall = time.perf_counter() - begun
    session.update(finished=_now(), wall_time=wall)
    counts = _counts(table, plan, len(done), len(todo))
    manifest.update(status="complete", counts=counts, chunks=records)
    manifest["wall_time"] = sum(s.get("wall_time", 0.0) for s in manifest["sessions"])
    _write_json(out / "manifest.json", manifest)
    return StudyOutcome(out / "results.parquet", out / "manifest.json", counts, wall)


def _store(out: Path, spec: StudySpec, outcome: Outcome, session: str) -> dict[str, Any]:
    """Write one chunk's file (and its trajectories) from its outcome; return the chunk's record."""
    chunk: Chunk = outcome.item
    result = outcome.result if outcome.result is not None else error_result(spec, chunk, outcome.error)
    if result.trajectories:
        from logbalance.results.mcap_log import write_mcap

        (out / "trajectories").mkdir(exist_ok=True)
        path = out / "trajectories" / f"chunk_{chunk.index:05d}.mcap"
        write_mcap(path, [frame for _, frame in result.trajectories], result.body)
    record = {
        "index": chunk.index,
        "first": chunk.scenarios[0],
        "count": len(chunk.scenarios),
        "status": "ok" if outcome.result is not None else "error",
        "error": outcome.error,
        "attempts": outcome.attempts,
        "wall_time": result.wall_time,
        "host": result.host,
        "pid": result.pid,
        "session": session,
        "finished": _now(),
        "errors": int((result.frame["error"] != "").sum()),
        "trajectories": [sid for sid, _ in result.trajectories],
    }
    for name, frame in result.tables.items():
        side = out / "chunks" / name / f"chunk_{chunk.index:05d}.parquet"
        side.parent.mkdir(exist_ok=True)
        atomic_write(side, lambda tmp, frame=frame: frame.to_parquet(tmp, index=False))
    record["tables"] = sorted(result.tables)
    write_chunk(out, result.frame, record)
    return record


def assemble_tables(out: Path, plan: list[Chunk]) -> list[Path]:
    """Each side table's chunk files, concatenated in chunk order into DIR/<name>.parquet."""
    written = []
    for folder in sorted(p for p in (out / "chunks").glob("*") if p.is_dir()):
        files = [folder / f"chunk_{c.index:05d}.parquet" for c in plan]
        frames = [pd.read_parquet(f) for f in files if f.exists()]
        frames = [f for f in frames if len(f)]
        table = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
        path = out / f"{folder.name}.parquet"
        atomic_write(path, lambda tmp, table=table: table.to_parquet(tmp, index=False))
        written.append(path)
    return written


def merge_trajectories(out: Path, records: list[dict[str, Any]]) -> Path | None:
    """Gather the chunks' trajectory logs into DIR/trajectories.mcap, sorted by scenario.

    One log holds one body (its scene draws it), so a study that records
    trajectories of several bodies keeps them in DIR/trajectories/ only.
    """
    paths = [
        out / "trajectories" / f"chunk_{r['index']:05d}.mcap" for r in records if r and r["trajectories"]
    ]
    if not paths:
        return None
    from logbalance.results.mcap_log import read_mcap, write_mcap

    frames = [frame for p in paths for frame in read_mcap(p)]
    bodies = {json.dumps(f.attrs["body"], sort_keys=True) for f in frames}
    if len(bodies) != 1:
        return None
    frames.sort(key=lambda f: f.attrs["scenario"])
    return write_mcap(out / "trajectories.mcap", frames, BodyParams(**frames[0].attrs["body"]))


def chunk_records(out: str | Path) -> list[dict[str, Any]]:
    """The records of every chunk file in ``out``, by index."""
    paths = sorted((Path(out) / "chunks").glob("chunk_*.parquet"))
    return [r for r in (read_chunk_record(p) for p in paths) if r is not None]


def comparable(table: pd.DataFrame) -> pd.DataFrame:
    """The results without the bookkeeping columns that depend on how the study was cut (for comparisons)."""
    return table.drop(columns=[c for c in BOOKKEEPING_COLUMNS if c in table])


__all__ = [
    "Chunk",
    "ChunkResult",
    "StudyDirectoryError",
    "StudyOutcome",
    "assemble",
    "chunk_records",
    "comparable",
    "plan_chunks",
    "run_chunk",
    "run_study",
]
