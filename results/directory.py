"""The guard of a study directory: a run continues its own study there, and refuses another one.

A directory holds one study. ``open_directory`` creates it, or finds the
manifest of the study it holds: the same study (same identity and chunk
size) continues; another one, or chunks without a manifest, are refused with
a ``StudyDirectoryError`` unless forced, and then only this harness's files
are removed (``discard``). A run holds the directory's lock
(``results.lock``) before it opens the directory here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from logbalance.plants.validation import InputError
from logbalance.results import manifest as layout
from logbalance.results.foxglove_layout import layout_path
from logbalance.results.study_files import CHUNKS, MANIFEST, RESULTS, TRAJECTORIES, TRAJECTORY_CHUNKS


class StudyDirectoryError(InputError):
    """The output directory cannot take this study: it holds another one, or it is not a directory.

    ``--force`` discards another study's files; the message says what to do.
    """


def discard(out: Path) -> None:
    """Remove this harness's files from ``out`` (and nothing else).

    Parameters
    ----------
    out : Path
        The study directory.
    """
    for sub in (CHUNKS, TRAJECTORY_CHUNKS):
        for p in (out / sub).glob("*"):
            if p.is_file():
                p.unlink()
            elif p.is_dir() and sub == CHUNKS:  # a side table's chunks
                for f in p.glob("*.parquet"):
                    f.unlink()
                (out / f"{p.name}.parquet").unlink(missing_ok=True)
    for name in (RESULTS, MANIFEST, TRAJECTORIES):
        (out / name).unlink(missing_ok=True)
    layout_path(out / TRAJECTORIES).unlink(missing_ok=True)


def refuse_non_directory(out: Path) -> None:
    """A StudyDirectoryError if ``out`` (or a parent of it) is an existing file.

    Parameters
    ----------
    out : Path
        The study directory, there or not yet.
    """
    for path in (out, *out.parents):
        if path.exists():
            if not path.is_dir():
                where = "is a file" if path == out else f"is inside the file {path}"
                raise StudyDirectoryError(f"{out}: {where}, not a directory; choose another --out")
            return


def open_directory(out: Path, *, identity: str, chunk_size: int, force: bool) -> dict[str, Any] | None:
    """Create ``out`` if missing; return the manifest of the study to continue there, or None.

    Parameters
    ----------
    out : Path
        The study directory.
    identity : str
        The study's identity (``StudySpec.identity()``).
    chunk_size : int
        Its chunk size.
    force : bool
        Discard another study's files instead of refusing them.

    Returns
    -------
    dict or None
        The manifest found (same study, same chunk size), or None for a fresh start.
    """
    refuse_non_directory(out)
    (out / CHUNKS).mkdir(parents=True, exist_ok=True)
    old = layout.read_manifest(out / MANIFEST)
    if old is not None:
        same_study = layout.identity(old) == identity
        same = same_study and layout.chunk_size(old) == chunk_size
        if not same and not force:
            if not same_study:
                what = "a different study"
                how = "pass --force to discard its results, or choose another --out"
            else:
                what = f"this study in chunks of {layout.chunk_size(old)}, not {chunk_size}"
                how = f"pass --chunk-size {layout.chunk_size(old)} to resume it, or --force to start again"
            raise StudyDirectoryError(f"{out} holds {what} (from {layout.spec_path(old)}); {how}")
        if not same:
            discard(out)
            old = None
    elif any((out / CHUNKS).glob("chunk_*.parquet")) or (out / RESULTS).exists():
        if not force:
            raise StudyDirectoryError(f"{out} holds chunks but no manifest; pass --force to discard them")
        discard(out)
    return old
