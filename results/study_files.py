"""A study directory's files, read: the results table, the manifest, the trajectory log's path.

A study directory DIR, as ``logbalance run`` writes it, holds
DIR/results.parquet (one row per scenario), DIR/manifest.json (the spec as
given and resolved, seed, versions, timings) and optionally
DIR/trajectories.mcap. Nothing here computes: it reads.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

RESULTS = "results.parquet"
MANIFEST = "manifest.json"
TRAJECTORIES = "trajectories.mcap"


def read_json_object(path: Path) -> dict[str, Any]:
    """The JSON object in the file ``path``; a ValueError naming the file if it is not one."""
    try:
        value = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(value, dict):
        raise ValueError(f"{path}: must hold a JSON object, not {type(value).__name__}")
    return value


@dataclass(frozen=True)
class Study:
    """What a study directory holds: the results table, the manifest (maybe empty), the log's path."""

    directory: Path
    results: pd.DataFrame
    manifest: dict[str, Any]
    trajectories: Path | None


def load_study(study_dir: str | os.PathLike) -> Study:
    """Read the study directory ``study_dir``; a missing results.parquet is a FileNotFoundError naming it.

    A missing manifest.json gives an empty manifest; one that is not a JSON
    object is a ValueError naming the file.
    """
    directory = Path(study_dir)
    results_path = directory / RESULTS
    if not results_path.is_file():
        raise FileNotFoundError(
            f"{results_path}: no {RESULTS} in study directory {directory}; a study directory holds "
            f"{RESULTS} (one row per scenario) and {MANIFEST}, as written by `logbalance run`"
        )
    results = pd.read_parquet(results_path)
    manifest_path = directory / MANIFEST
    manifest = read_json_object(manifest_path) if manifest_path.is_file() else {}
    log = directory / TRAJECTORIES
    return Study(directory, results, manifest, log if log.is_file() else None)


def lookup(manifest: dict[str, Any], path: str) -> Any:
    """The value at dotted ``path`` (e.g. "validity.mu") in the manifest's resolved spec, else None.

    The runner's layout is not fixed yet, so every nested object is searched,
    those under a key containing "resolved" first (the resolved spec has the
    defaults filled in; the spec as given may lack them).
    """
    keys = path.split(".")
    queue: list[tuple[int, Any]] = [(0, manifest)]
    found: list[tuple[int, Any]] = []
    while queue:
        rank, node = queue.pop(0)
        if not isinstance(node, dict):
            continue
        value: Any = node
        for k in keys:
            value = value.get(k) if isinstance(value, dict) else None
            if value is None:
                break
        if value is not None:
            found.append((rank, value))
        for k, child in node.items():
            queue.append((rank if "resolved" in str(k) else rank + 1, child))
    return min(found, key=lambda rv: rv[0])[1] if found else None
