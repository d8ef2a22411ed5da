"""DIR/.lock: one run at a time in a study directory.

A run holds an exclusive ``flock`` on DIR/.lock while it works in DIR; the
file holds its owner (process id, host, start time; JSON) for the message
that refuses a second run. The kernel releases a flock when the process
holding it ends, however it ends (``kill -9`` included), so a lock file whose
flock nobody holds is stale: the next run takes it over and says so in one
line. Released, the file is removed. Readers (``logbalance report``) take no
lock.

The lock file is opened close-on-exec, so worker processes never hold it.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

from logbalance.results.directory import StudyDirectoryError, refuse_non_directory
from logbalance.results.provenance import now

#: The lock file's name in a study directory.
LOCK = ".lock"


class StudyLockError(StudyDirectoryError):
    """Another run works in the study directory (it holds DIR/.lock), or the lock cannot be taken."""


@dataclass(frozen=True)
class LockOwner:
    """Who holds (or held) a study directory's lock.

    Attributes
    ----------
    pid : int
        The owning run's process id.
    host : str
        The host it runs on.
    started : str
        When it took the lock (UTC, ISO 8601).
    """

    pid: int
    host: str
    started: str

    def describe(self) -> str:
        """ "pid P on HOST, since T"."""
        return f"pid {self.pid} on {self.host}, since {self.started}"


def _say(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _read_owner(fd: int) -> LockOwner | None:
    """The owner written in the open lock file ``fd``; None if it is empty or unreadable."""
    try:
        data = json.loads(os.pread(fd, 4096, 0).decode())
        return LockOwner(int(data["pid"]), str(data["host"]), str(data["started"]))
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _same_file(fd: int, path: Path) -> bool:
    """Whether ``path`` still names the file open as ``fd`` (a released lock file is unlinked)."""
    try:
        return os.stat(path).st_ino == os.fstat(fd).st_ino
    except FileNotFoundError:
        return False


def _acquire(path: Path) -> tuple[int, LockOwner | None]:
    """Open and flock ``path``; return its descriptor and the stale owner found in it, if any."""
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = _read_owner(fd)
            os.close(fd)
            held = f"another run ({owner.describe()})" if owner else "another run, starting now,"
            raise StudyLockError(
                f"{path.parent}: {held} is working in this directory; wait for it to end, or stop it"
            ) from None
        except OSError as err:
            os.close(fd)
            raise StudyLockError(f"{path}: cannot lock it ({err.strerror}); choose another --out") from None
        if _same_file(fd, path):  # not a file its last owner unlinked while this run opened it
            return fd, _read_owner(fd)
        os.close(fd)


@contextmanager
def study_lock(out: Path, *, say: Callable[[str], None] = _say) -> Iterator[LockOwner]:
    """Hold ``out``'s lock for the block (creating ``out`` if missing); StudyLockError if a run holds it.

    A stale lock (its file there, its flock not held: the run that took it
    ended without releasing it) is taken over, and ``say`` is told in one line.

    Parameters
    ----------
    out : Path
        The study directory.
    say : callable
        Takes the one line about a stale lock taken over; default: print it on stderr.

    Yields
    ------
    LockOwner
        This run, as written in the lock file.
    """
    refuse_non_directory(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / LOCK
    fd, stale = _acquire(path)
    try:
        me = LockOwner(os.getpid(), socket.gethostname(), now())
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(asdict(me)).encode(), 0)
        if stale is not None:
            say(f"{out}: took over a stale lock ({stale.describe()}): that run ended without releasing it")
        yield me
    finally:
        if _same_file(fd, path):
            path.unlink()
        os.close(fd)
