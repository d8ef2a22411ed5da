"""Where and with what a study ran: package versions, the source's git commit, the host, the time."""

from __future__ import annotations

import base64
import hashlib
import json
import os
import platform
import socket
import subprocess
import tomllib
from datetime import UTC, datetime
from importlib.metadata import Distribution, PackageNotFoundError, distributions, version
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlsplit

#: The packages whose versions make the numbers.
PACKAGES = ("logbalance", "drake", "numpy", "pandas", "pyarrow")


def versions() -> dict[str, str]:
    """Versions of Python and of ``PACKAGES`` ("not installed" for a missing one)."""
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def checkout(directory: Path, tracked: str | None = None) -> dict[str, Any] | None:
    """The commit of the git checkout holding ``directory`` and whether it has local changes.

    None if ``directory`` is in no git checkout, git cannot be run, or
    ``tracked`` (a file name in ``directory``) is not tracked there (a
    virtual environment inside some other repository is not that repository's code).

    Parameters
    ----------
    directory : Path
        A directory of the checkout.
    tracked : str, optional
        A file in ``directory`` that the checkout must track.
    """

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(directory), *args], capture_output=True, text=True, timeout=10, check=True
        ).stdout

    try:
        if tracked is not None:
            git("ls-files", "--error-unmatch", tracked)
        commit = git("rev-parse", "HEAD").strip()
        status = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "dirty": bool(status.strip())}


def _package_dirs(source: Path) -> dict[str, str]:
    """Package name -> folder in ``source``: its pyproject's setuptools ``package-dir`` (or none)."""
    try:
        data = tomllib.loads((source / "pyproject.toml").read_text())
    except (OSError, tomllib.TOMLDecodeError):
        return {}
    return dict(data.get("tool", {}).get("setuptools", {}).get("package-dir", {}))


def _folder(package: tuple[str, ...], folders: dict[str, str]) -> Path:
    """The source folder of ``package`` (its name's parts): its nearest mapped parent's, then the rest."""
    for k in range(len(package), -1, -1):
        mapped = folders.get(".".join(package[:k]))
        if mapped is not None:
            return Path(mapped, *package[k:])
    return Path(*package)


def installed_differs(dist: Distribution, source: Path) -> list[str]:
    """The installed Python files of ``dist`` that differ from (or are missing in) ``source`` now.

    Each file the distribution's RECORD lists with a hash, ``pkg/sub/mod.py``,
    is compared with its file in ``source`` under the folder that
    ``source``'s pyproject.toml maps the package ``pkg.sub`` to.

    Parameters
    ----------
    dist : Distribution
        The installed distribution.
    source : Path
        The directory it was built from.
    """
    folders = _package_dirs(source)
    differs = []
    for entry in dist.files or ():
        if entry.hash is None or entry.hash.mode != "sha256" or entry.suffix != ".py":
            continue
        where = source / _folder(entry.parts[:-1], folders) / entry.name
        try:
            digest = base64.urlsafe_b64encode(hashlib.sha256(where.read_bytes()).digest()).rstrip(b"=")
        except OSError:
            differs.append(str(entry))
            continue
        if digest.decode() != entry.hash.value:
            differs.append(str(entry))
    return differs


def installed_source(dist: Distribution | None) -> dict[str, Any]:
    """The commit an installed (non-editable) distribution was built from, as far as pip recorded it.

    From its ``direct_url.json`` (PEP 610): a VCS install names the commit
    (``vcs_info.commit_id``); a local-directory install names the directory,
    whose checkout's commit is taken if the installed files equal that
    directory's files now (``installed_differs``). Else the commit is None
    and ``reason`` says why.

    Parameters
    ----------
    dist : Distribution or None
        The installed distribution; None if none is installed.

    Returns
    -------
    dict
        commit (str or None), dirty (bool or None), source (where the commit
        was read), and reason (why the commit is None) when it is None.
    """

    def unknown(source: str, reason: str) -> dict[str, Any]:
        return {"commit": None, "dirty": None, "source": source, "reason": reason}

    if dist is None:
        return unknown("none", "the package is not installed, and its source is in no git checkout")
    text = dist.read_text("direct_url.json")
    if text is None:
        return unknown("package index", "installed from a package index; pip records no source commit then")
    try:
        record = json.loads(text)
    except json.JSONDecodeError:
        return unknown("direct_url.json", "pip's direct_url.json of the installed package is not JSON")
    url = str(record.get("url", ""))
    vcs = record.get("vcs_info")
    if isinstance(vcs, dict) and vcs.get("commit_id"):
        return {"commit": str(vcs["commit_id"]), "dirty": False, "source": f"pip's VCS record of {url}"}
    if "archive_info" in record:
        return unknown(url, "installed from an archive (a wheel or sdist), which records no git commit")
    if not url.startswith("file://"):
        return unknown(url, "installed from a URL that is neither a VCS nor a local directory")
    directory = Path(unquote(urlsplit(url).path))
    found = checkout(directory)
    if found is None:
        return unknown(str(directory), f"installed from {directory}, which is not a git checkout (now)")
    differs = installed_differs(dist, directory)
    if differs:
        return unknown(
            str(directory),
            f"installed from the git checkout {directory}, whose files have changed since "
            f"({len(differs)} installed modules differ, e.g. {differs[0]})",
        )
    return {**found, "source": f"the checkout {directory} it was installed from (its files unchanged)"}


def git_commit() -> dict[str, Any]:
    """The git commit of the code that runs, whether it has local changes, and where that was read.

    This package's own directory if a git checkout tracks it (a source tree
    or an editable install); else what the installed distribution records
    (``installed_source``).

    Returns
    -------
    dict
        commit (str or None), dirty (bool or None), source, and reason when commit is None.
    """
    here = Path(__file__).resolve()
    found = checkout(here.parent, here.name)
    if found is not None:
        return {**found, "source": f"the package's own directory {here.parent.parent}"}
    # The distribution installed beside this file (site-packages/logbalance/results/provenance.py),
    # not another one that happens to come first on sys.path.
    beside = [d for d in distributions(path=[str(here.parents[2])]) if d.metadata["Name"] == "logbalance"]
    return installed_source(beside[0] if beside else None)


def host() -> dict[str, Any]:
    """This machine: its name, platform string and CPU count."""
    return {"name": socket.gethostname(), "platform": platform.platform(), "cpus": os.cpu_count()}


def now() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return datetime.now(UTC).isoformat(timespec="seconds")
