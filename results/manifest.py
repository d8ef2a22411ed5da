"""manifest.json: a study directory's record, in one fixed layout written and read here only.

The layout (top-level keys, in the order written)::

    format_version   int     FORMAT_VERSION
    name             str     the study's name (the spec's ``name``)
    spec             object  the spec as given: {path, text (the file as written), given (parsed)}
    resolved         object  the spec with every default filled in (``StudySpec.resolved()``);
                             ``lookup`` reads here
    identity         str     hash of what determines the results (``StudySpec.identity()``)
    seed             int     the study's seed
    chunk_size       int     scenarios per chunk
    sessions         list    one object per run on the directory: id, started, finished,
                             executor, workers, host, versions, git, chunks_run, wall_time [s],
                             and for a session that failed: status, reason (one line)
    status           str     "running" while a session works, "complete" after, "failed" or
                             "interrupted" (Ctrl-C) if it ended without completing
    versions, git, host      the last session's (``results.provenance``)
    counts           object  the kind's outcome counts (on completion)
    chunks           list    every chunk's record (``results.chunks``), by index (on completion)
    wall_time        float   seconds of every session together (on completion)
"""

from __future__ import annotations

import json
import uuid
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from logbalance.results import provenance
from logbalance.results.atomic import atomic_output

FORMAT_VERSION = 1
#: Key of the resolved spec.
RESOLVED = "resolved"
RUNNING, COMPLETE, FAILED, INTERRUPTED = "running", "complete", "failed", "interrupted"
#: The keys a manifest holds from its creation on (``new_manifest``), with their JSON types.
REQUIRED: dict[str, type | tuple[type, ...]] = {
    "format_version": int,
    "name": (str, type(None)),
    "spec": dict,
    RESOLVED: dict,
    "identity": str,
    "seed": int,
    "chunk_size": int,
    "sessions": list,
}


def new_manifest(
    *,
    name: str,
    spec_path: str,
    spec_text: str | None,
    spec_given: Mapping[str, Any],
    resolved: Mapping[str, Any],
    identity: str,
    seed: int,
    chunk_size: int,
) -> dict[str, Any]:
    """A fresh study's manifest, before its first session.

    Parameters
    ----------
    name : str
        The study's name.
    spec_path : str
        Where the spec came from (its file, in messages).
    spec_text : str or None
        The spec file as written.
    spec_given : mapping
        The spec as parsed.
    resolved : mapping
        The spec with every default filled in.
    identity : str
        The hash of what determines the results.
    seed : int
        The study's seed.
    chunk_size : int
        Scenarios per chunk.
    """
    return {
        "format_version": FORMAT_VERSION,
        "name": name,
        "spec": {"path": spec_path, "text": spec_text, "given": dict(spec_given)},
        RESOLVED: dict(resolved),
        "identity": identity,
        "seed": seed,
        "chunk_size": chunk_size,
        "sessions": [],
    }


def new_session(executor: str, workers: int) -> dict[str, Any]:
    """A session's record as it starts: a fresh id, the time, where it runs.

    Parameters
    ----------
    executor : str
        The executor's name ("local", "dask", "serial").
    workers : int
        Its workers.
    """
    return {
        "id": uuid.uuid4().hex[:12],
        "started": provenance.now(),
        "finished": None,
        "executor": executor,
        "workers": workers,
        "host": provenance.host(),
        "versions": provenance.versions(),
        "git": provenance.git_commit(),
        "chunks_run": 0,
    }


def begin_session(manifest: dict[str, Any], session: dict[str, Any]) -> None:
    """Mark ``manifest`` running under ``session`` (appended to its sessions).

    Parameters
    ----------
    manifest : dict
        The study's manifest, updated in place.
    session : dict
        From ``new_session``.
    """
    manifest.update(status=RUNNING, sessions=[*manifest.get("sessions", []), session])
    manifest.update(versions=session["versions"], git=session["git"], host=session["host"])


def complete(
    manifest: dict[str, Any],
    session: dict[str, Any],
    *,
    wall_time: float,
    counts: Mapping[str, Any],
    chunks: list[dict[str, Any] | None],
) -> None:
    """Mark ``manifest`` complete: the session's end, the counts and the chunks' records.

    Parameters
    ----------
    manifest : dict
        The study's manifest, updated in place.
    session : dict
        The session that ends (one of the manifest's sessions).
    wall_time : float
        The session's seconds.
    counts : mapping
        The kind's outcome counts.
    chunks : list of dict
        Every chunk's record, by index.
    """
    session.update(finished=provenance.now(), wall_time=wall_time)
    manifest.update(status=COMPLETE, counts=dict(counts), chunks=chunks)
    manifest["wall_time"] = sum(s.get("wall_time", 0.0) for s in manifest["sessions"])


def end_session(manifest: dict[str, Any], session: dict[str, Any], *, status: str, reason: str) -> None:
    """Mark ``manifest`` as left by a session that ended without completing.

    Parameters
    ----------
    manifest : dict
        The study's manifest, updated in place.
    session : dict
        The session that ends (one of the manifest's sessions).
    status : str
        FAILED or INTERRUPTED.
    reason : str
        Why, one line.
    """
    session.update(finished=provenance.now(), status=status, reason=reason)
    manifest["status"] = status


def write_manifest(path: Path, manifest: Mapping[str, Any]) -> None:
    """Write ``manifest`` to ``path`` as indented JSON, atomically.

    Parameters
    ----------
    path : Path
        DIR/manifest.json.
    manifest : mapping
        The manifest.
    """
    with atomic_output(path) as tmp:
        tmp.write_text(json.dumps(manifest, indent=1, default=str) + "\n")


def read_manifest(path: Path) -> dict[str, Any] | None:
    """The manifest at ``path``; None if there is no file, {} if it is not a JSON object.

    Parameters
    ----------
    path : Path
        DIR/manifest.json.
    """
    if not path.exists():
        return None
    try:
        value = json.loads(path.read_bytes())
    except ValueError:
        return {}
    return value if isinstance(value, dict) else {}


def damage(path: Path) -> str | None:
    """Why the manifest at ``path`` is damaged (not JSON, not an object, a required key missing); else None.

    None also if there is no file.

    Parameters
    ----------
    path : Path
        DIR/manifest.json.
    """
    if not path.exists():
        return None
    try:
        value = json.loads(path.read_bytes())
    except (OSError, ValueError) as err:  # UnicodeDecodeError is a ValueError
        return f"not valid JSON: {str(err).splitlines()[0]}"
    if not isinstance(value, dict):
        return f"a JSON {type(value).__name__}, not an object"
    missing = [k for k in REQUIRED if k not in value]
    if missing:
        return f"lacks the key{'s' if len(missing) > 1 else ''} {', '.join(missing)}"
    wrong = [k for k, t in REQUIRED.items() if not isinstance(value[k], t) or isinstance(value[k], bool)]
    if wrong:
        return f"holds the wrong type at {', '.join(wrong)}"
    return None


def resolved_spec(manifest: Mapping[str, Any]) -> dict[str, Any]:
    """The resolved spec of ``manifest`` ({} if it has none).

    Parameters
    ----------
    manifest : mapping
        A study's manifest.
    """
    value = manifest.get(RESOLVED)
    return value if isinstance(value, dict) else {}


def identity(manifest: Mapping[str, Any]) -> str | None:
    """The study identity recorded in ``manifest``, or None.

    Parameters
    ----------
    manifest : mapping
        A study's manifest.
    """
    return manifest.get("identity")


def chunk_size(manifest: Mapping[str, Any]) -> int | None:
    """The chunk size recorded in ``manifest``, or None.

    Parameters
    ----------
    manifest : mapping
        A study's manifest.
    """
    return manifest.get("chunk_size")


def spec_path(manifest: Mapping[str, Any]) -> str:
    """Where the spec of ``manifest`` came from, or "?".

    Parameters
    ----------
    manifest : mapping
        A study's manifest.
    """
    spec = manifest.get("spec")
    return str(spec.get("path", "?")) if isinstance(spec, dict) else "?"
