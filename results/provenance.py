"""Where and with what a study ran: package versions, the source's git commit, the host, the time."""

from __future__ import annotations

import os
import platform
import socket
import subprocess
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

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
    """This machine: its name, platform string and CPU count."""
    return {"name": socket.gethostname(), "platform": platform.platform(), "cpus": os.cpu_count()}


def now() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return datetime.now(UTC).isoformat(timespec="seconds")
