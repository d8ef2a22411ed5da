"""Running a study: chunks planned, dispatched to an executor, stored as they finish, then assembled.

The runner orchestrates only. What a scenario computes is its kind's
(``studies.kinds``: the simulation, the recoverable set); how the study
directory is laid out, written and read is ``results``' (``study_files`` for
the names, ``chunks``, ``assembly``, ``manifest``, ``directory`` for the
guard). Scenarios are grouped by parameter set and each group cut into
chunks of ``chunk_size``; a worker runs a chunk (on the simulator it keeps for
that parameter set), and the chunk's file, written atomically once it is
done, is the record of what is done: a rerun on the same directory skips
every chunk whose file exists (and retries chunks recorded as errors), and a
different study on it is refused unless forced.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from logbalance.results import manifest as layout
from logbalance.results.assembly import Assembled, read_study, write_study
from logbalance.results.chunks import (
    OK,
    chunk_provenance,
    chunk_records,
    discard_chunk,
    finished,
    remove_temporaries,
    side_checksums,
    trusted,
    write_chunk,
    write_side_chunk,
    write_trajectory_chunk,
)
from logbalance.results.directory import StudyDirectoryError, open_directory
from logbalance.results.lock import study_lock
from logbalance.results.provenance import now
from logbalance.results.schema import ERROR, comparable
from logbalance.results.study_files import MANIFEST, RESULTS
from logbalance.studies.chunk import MIN_BATCH_SIZE, Chunk, ChunkResult
from logbalance.studies.executors import LocalExecutor, Outcome
from logbalance.studies.kinds import StudyKind, study_kind
from logbalance.studies.progress import Progress, Silent, chunk_seconds
from logbalance.studies.simulation_study import run_chunk
from logbalance.studies.spec import StudySpec

#: How many times a chunk that fails its checks after being run is run, before the study gives up.
CHECK_ROUNDS = 3


def plan_chunks(spec: StudySpec) -> list[Chunk]:
    """The study's chunks: scenarios grouped by parameter set (in order of first scenario), cut in chunk_size.

    The batch size of a group is its chunk size, or the group's size if smaller, and at least
    MIN_BATCH_SIZE.

    Parameters
    ----------
    spec : StudySpec
        The study.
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


@dataclass
class StudyOutcome:
    """What run_study did.

    Attributes
    ----------
    results : Path
        results.parquet.
    manifest : Path
        manifest.json.
    counts : dict
        scenarios, chunks, chunks_resumed, chunks_run, errors, and the kind's
        outcome counts (``StudyKind.counts``).
    wall_time : float
        This session's seconds.
    kind : str
        The study's kind (``studies.kinds``), which words the summary.
    """

    results: Path
    manifest: Path
    counts: dict[str, Any]
    wall_time: float
    kind: str

    def summary(self) -> str:
        """One paragraph for the terminal."""
        c = self.counts
        head = (
            f"{c['scenarios']} scenarios in {c['chunks']} chunks ({c['chunks_resumed']} already done, "
            f"{c['chunks_run']} run now, in {self.wall_time:.1f} s): "
        )
        return f"{head}{study_kind(self.kind).summary(c)}\nwrote {self.results} and {self.manifest}"


def _counts(
    kind: StudyKind, table: pd.DataFrame, plan: list[Chunk], resumed: int, ran: int
) -> dict[str, Any]:
    """The study's counts: scenarios, chunks, errors, then the kind's outcomes."""
    counts: dict[str, Any] = {
        "scenarios": len(table),
        "chunks": len(plan),
        "chunks_resumed": resumed,
        "chunks_run": ran,
        "errors": int((table[ERROR] != "").sum()),
    }
    counts.update(kind.counts(table))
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
        default: the spec's kind's ``run_chunk``.
    """
    out = Path(out)
    kind = study_kind(spec.settings.kind)
    task = task or kind.run_chunk
    begun = time.perf_counter()
    identity = spec.identity()  # a hash of the resolved spec: computed once per run
    made_by = chunk_provenance(identity)
    with study_lock(out):  # one run at a time in out, from before anything there is read
        _mend_manifest(out, spec, identity, force=force)
        old = open_directory(out, identity=identity, chunk_size=spec.settings.chunk_size, force=force)
        plan = plan_chunks(spec)
        remove_temporaries(out)
        done = finished(out, plan, made_by, _say)
        executor = executor or LocalExecutor()
        session = layout.new_session(executor.name, executor.workers)
        manifest = old or _new_manifest(spec, identity)
        layout.begin_session(manifest, session)
        layout.write_manifest(out / MANIFEST, manifest)
        try:
            todo = [c for c in plan if c.index not in done]
            if progress:
                print(
                    f"{spec.settings.name or spec.source}: {spec.n_scenarios} scenarios "
                    f"in {len(plan)} chunks ({len(done)} already done); {executor.name} executor, "
                    f"{executor.workers} worker{'s' if executor.workers != 1 else ''}; into {out}",
                    file=sys.stderr,
                    flush=True,
                )
            reporter = (
                Progress(
                    spec.n_scenarios,
                    sum(len(c.scenarios) for c in plan if c.index in done),
                    seconds=chunk_seconds(spec, plan) if kind.name == "simulation" else None,
                    finished=done,
                )
                if progress
                else Silent()
            )
            try:
                study, records = _run_and_read(
                    out, spec, kind, plan, todo, executor, task, session, made_by, reporter, on_chunk
                )
            finally:
                reporter.close()

            write_study(out, study)
            wall = time.perf_counter() - begun
            table = study.results
            counts = _counts(kind, table, plan, len(done), session["chunks_run"])
            layout.complete(manifest, session, wall_time=wall, counts=counts, chunks=records)
            layout.write_manifest(out / MANIFEST, manifest)
        except BaseException as err:
            _mark_ended(out, manifest, session, err)
            raise
    return StudyOutcome(out / RESULTS, out / MANIFEST, counts, wall, kind.name)


def _say(line: str) -> None:
    """One line on stderr (what the run found wrong with a file, and what it does about it)."""
    print(line, file=sys.stderr, flush=True)


def _new_manifest(spec: StudySpec, identity: str) -> dict[str, Any]:
    """The manifest of a fresh study of ``spec``."""
    return layout.new_manifest(
        name=spec.settings.name,
        spec_path=spec.source,
        spec_text=spec.text,
        spec_given=spec.data,
        resolved=spec.resolved(),
        identity=identity,
        seed=spec.settings.seed,
        chunk_size=spec.settings.chunk_size,
    )


def _mend_manifest(out: Path, spec: StudySpec, identity: str, *, force: bool) -> None:
    """Rebuild a damaged DIR/manifest.json from ``spec`` if the chunks in ``out`` are its study's.

    A damaged manifest beside chunks none of which is this study's is refused
    (a StudyDirectoryError saying it is damaged), or left to ``open_directory``
    to discard under ``force``.
    """
    path = out / MANIFEST
    why = layout.damage(path) if out.is_dir() else None
    if why is None:
        return
    records = chunk_records(out)
    ours = [r for r in records if r.get("identity") == identity]
    if records and not ours:
        if force:
            return
        raise StudyDirectoryError(
            f"{path}: the manifest is damaged ({why}) and none of the {len(records)} chunks in {out} "
            f"is this study's; pass --force to discard them, or choose another --out"
        )
    layout.write_manifest(path, _new_manifest(spec, identity))
    _say(
        f"{path}: the manifest was damaged ({why}); rebuilt from {spec.source} "
        f"and the {len(ours)} chunk{'s' if len(ours) != 1 else ''} of this study in {out}"
    )


def _run_and_read(
    out: Path,
    spec: StudySpec,
    kind: StudyKind,
    plan: list[Chunk],
    todo: list[Chunk],
    executor: Any,
    task: Callable[[StudySpec, Chunk], ChunkResult],
    session: dict[str, Any],
    made_by: dict[str, Any],
    reporter: Progress | Silent,
    on_chunk: Callable[[dict[str, Any]], None] | None,
) -> tuple[Assembled, list[dict[str, Any]]]:
    """Run ``todo``, check every chunk and read the study; run again the chunks that fail, a few times.

    Returns the study read whole and every chunk's record, by index; a
    StudyDirectoryError if chunks still fail after CHECK_ROUNDS runs.
    """
    for _ in range(CHECK_ROUNDS):
        listen = reporter.advance if isinstance(reporter, Progress) else None
        for outcome in executor.run(task, spec, todo, progress=listen):
            record = _store(out, spec, kind, outcome, session["id"], made_by)
            session["chunks_run"] += 1
            reporter.update(record["count"], record["index"])
            if on_chunk is not None:
                on_chunk(record)
        records = trusted(out, plan, made_by, _say)
        study = read_study(out, plan, records) if len(records) == len(plan) else Assembled()
        for index, why in study.damaged.items():
            discard_chunk(out, index)
            _say(f"chunk {index}: {why}, re-running")
        todo = [c for c in plan if c.index not in records or c.index in study.damaged]
        if not todo:
            return study, [records[c.index] for c in plan]
    raise StudyDirectoryError(
        f"{out}: chunks {', '.join(str(c.index) for c in todo)} still fail their checks after "
        f"{CHECK_ROUNDS} runs; is the disk under {out} failing?"
    )


def _mark_ended(out: Path, manifest: dict[str, Any], session: dict[str, Any], err: BaseException) -> None:
    """Record in DIR/manifest.json that ``session`` ended on ``err``: "interrupted" (Ctrl-C) or "failed"."""
    status = layout.INTERRUPTED if isinstance(err, KeyboardInterrupt) else layout.FAILED
    text = str(err).strip().splitlines()
    reason = f"{type(err).__name__}: {text[0]}" if text else type(err).__name__
    layout.end_session(manifest, session, status=status, reason=reason)
    try:
        layout.write_manifest(out / MANIFEST, manifest)
    except OSError as write_error:  # the error being raised says more than this one
        _say(f"{out / MANIFEST}: could not record that the run {status} ({write_error})")


def _store(
    out: Path, spec: StudySpec, kind: StudyKind, outcome: Outcome, session: str, made_by: dict[str, Any]
) -> dict[str, Any]:
    """Write one chunk's side tables, trajectories and then its file from its outcome; return its record.

    The chunk's earlier files, if any, are deleted first, so its record's checksums cover what it wrote now.
    """
    chunk: Chunk = outcome.item
    result = outcome.result if outcome.result is not None else kind.error_result(spec, chunk, outcome.error)
    discard_chunk(out, chunk.index)
    if result.trajectories:
        write_trajectory_chunk(out, chunk.index, [frame for _, frame in result.trajectories], result.body)
    record = {
        "index": chunk.index,
        "first": chunk.scenarios[0],
        "count": len(chunk.scenarios),
        "status": OK if outcome.result is not None else "error",
        "error": outcome.error,
        "attempts": outcome.attempts,
        "wall_time": result.wall_time,
        "host": result.host,
        "pid": result.pid,
        "session": session,
        "finished": now(),
        "errors": int((result.frame[ERROR] != "").sum()),
        "trajectories": [sid for sid, _ in result.trajectories],
    }
    for name, frame in result.tables.items():
        write_side_chunk(out, name, chunk.index, frame)
    record["tables"] = sorted(result.tables)
    record.update(made_by, checksums=side_checksums(out, chunk.index))
    write_chunk(out, result.frame, record)
    return record


__all__ = [
    "Chunk",
    "ChunkResult",
    "StudyDirectoryError",
    "StudyOutcome",
    "chunk_records",
    "comparable",
    "plan_chunks",
    "run_chunk",
    "run_study",
]
