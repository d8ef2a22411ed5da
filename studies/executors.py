"""Where chunks run: in this process, in local worker processes, or on a Dask cluster.

An executor takes a task function, one payload (the study spec) and the
chunks, and yields one Outcome per chunk as chunks finish, in any order.
Tasks take specs and return plain data (Drake objects do not pickle), and a
worker keeps its simulators between tasks (a Diagram holding a Python system
is never freed), so a worker process lives for the whole study.

Every executor retries a failed chunk once; a chunk that fails twice comes
back as an Outcome with its error, never silently dropped. A worker process
that dies breaks a local pool for every chunk in flight, so those chunks are
retried one at a time, each alone in a fresh process, and only a chunk that
kills its worker on its own is recorded as failed.

A local worker ends with the run that started it. Each worker runs a daemon
thread (``watch_run``) that looks every ``WATCH_POLL`` seconds whether the
run is still there and ends the worker once it is not (the run died, by
``kill -9`` too).
A run that is interrupted (Ctrl-C, or SIGTERM raised as ``KeyboardInterrupt``
by the command line) terminates its workers instead of waiting for the chunks
they hold.

Progress within a chunk: ``run(..., progress=f)`` calls f(index, t, horizon)
in the caller's thread with the simulated time t [s] of a chunk's run (the
item's ``index``), as ``systems.loop.simulation.simulated_time`` reports it.
A local worker puts these on a queue to the run, which the run reads every
``PROGRESS_POLL`` s while it waits; a message lost or late only shows late.
The Dask executor reports finished chunks only.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

from logbalance.plants.validation import InputError
from logbalance.studies.progress_channel import (
    Link,
    ProgressCallback,
    keep_queue,
    submit_task,
    wait_reporting,
    with_sink,
)

#: Executor names of the command line.
EXECUTORS = ("local", "dask", "serial")
#: Seconds between two looks of a local worker at the run that started it.
WATCH_POLL = 0.25
#: Seconds a DaskExecutor waits for its scheduler to answer before refusing its address.
CONNECT_TIMEOUT = 5.0
#: Seconds an interrupted LocalExecutor waits for a terminated worker before killing it.
STOP_GRACE = 5.0


class SchedulerAddressError(InputError):
    """A Dask scheduler address that is malformed, or where no scheduler answers."""


@dataclass
class Outcome:
    """A chunk's end: its result, or (result None) the error of its last attempt.

    Attributes
    ----------
    item : Any
        The chunk as submitted.
    result : Any or None
        What the task returned.
    error : str
        "" on success; else what went wrong, one line.
    attempts : int
        1 or 2.
    """

    item: Any
    result: Any | None
    error: str
    attempts: int


def describe(err: BaseException) -> str:
    """One line for an error: a dead worker said as such, else "Type: message".

    Parameters
    ----------
    err : BaseException
        What a task raised.
    """
    if isinstance(err, BrokenProcessPool):
        return "the worker process died (killed, out of memory, or crashed in native code)"
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0] if text else ''}".rstrip(": ")


def available_cpus() -> int:
    """CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def watch_run(run: int) -> None:
    """Start a daemon thread that ends this process (exit status 1) once the run ``run`` is gone.

    The initializer of every local worker. A spawn-started worker is the
    run's child: the run is gone once ``os.getppid()`` is no longer ``run``
    (an orphan is handed to init or a subreaper). A forkserver's child is the
    fork server's, which outlives the run while its children live: the run
    is gone once no process ``run`` exists (a run that died but is not yet
    reaped by its own parent still counts as there).

    Parameters
    ----------
    run : int
        The process id of the run that started the worker.
    """
    if os.getppid() == run:

        def there() -> bool:
            return os.getppid() == run
    else:

        def there() -> bool:
            try:
                os.kill(run, 0)
            except ProcessLookupError:
                return False
            except PermissionError:  # a process of another user took the pid
                return False
            return True

    def watch() -> None:
        while there():
            time.sleep(WATCH_POLL)
        os._exit(1)  # the run is gone: nobody will read this worker's chunk

    threading.Thread(target=watch, name="logbalance-run-watch", daemon=True).start()


def start_worker(run: int, progress: Any = None) -> None:
    """The initializer of every local worker: ``watch_run(run)``; keep ``progress`` to report on.

    Parameters
    ----------
    run : int
        The process id of the run that started the worker.
    progress : multiprocessing queue, optional
        Where its tasks put their progress messages (``progress_channel.tracked``).
    """
    watch_run(run)
    if progress is not None:
        keep_queue(progress)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Shut ``pool`` down without waiting for its chunks: cancel what is queued, terminate its workers."""
    processes = list((getattr(pool, "_processes", None) or {}).values())  # before shutdown forgets them
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(STOP_GRACE)
        if process.is_alive():
            process.kill()
            process.join()


class SerialExecutor:
    """Runs chunks one after another in this process (for debugging and the benchmarks)."""

    name = "serial"
    workers = 1

    def __enter__(self) -> SerialExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Nothing to release."""

    def run(
        self,
        task: Callable[[Any, Any], Any],
        payload: Any,
        items: Iterable[Any],
        progress: ProgressCallback | None = None,
    ) -> Iterator[Outcome]:
        """Yield the Outcome of task(payload, item) for each of ``items``, retrying a failure once.

        ``progress``, if given, hears each chunk's simulated time as it runs (the module docstring).
        """
        for item in items:
            index = getattr(item, "index", None)
            for attempt in (1, 2):
                try:
                    if progress is None:
                        result = task(payload, item)
                    else:
                        result = with_sink(lambda t, h, i=index: progress(i, t, h), task, payload, item)
                    outcome = Outcome(item, result, "", attempt)
                    break
                except Exception as err:  # a failed chunk is retried, then recorded, never raised
                    outcome = Outcome(item, None, describe(err), attempt)
            yield outcome


class LocalExecutor:
    """Worker processes on this machine (concurrent.futures, spawn or forkserver start).

    Parameters
    ----------
    workers : int, optional
        Worker processes, >= 1; default: the CPUs available.
    start_method : str
        "spawn" (default) or "forkserver". Not "fork": a forked child of a
        process with Drake and BLAS threads is not safe.
    """

    name = "local"

    def __init__(self, workers: int | None = None, start_method: str = "spawn"):
        self.workers = available_cpus() if workers is None else workers
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise ValueError(f"workers = {workers!r}: must be an integer >= 1")
        if start_method not in ("spawn", "forkserver"):
            raise ValueError(f"start_method = {start_method!r}: must be spawn or forkserver")
        self._context = multiprocessing.get_context(start_method)
        self._run = os.getpid()

    def _pool(self, workers: int, progress: Any = None) -> ProcessPoolExecutor:
        """A pool of ``workers`` processes, each watching this process, reporting on ``progress``."""
        return ProcessPoolExecutor(
            workers, mp_context=self._context, initializer=start_worker, initargs=(self._run, progress)
        )

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Nothing held between runs: each run's pool is shut down when it ends."""

    def run(
        self,
        task: Callable[[Any, Any], Any],
        payload: Any,
        items: Iterable[Any],
        progress: ProgressCallback | None = None,
    ) -> Iterator[Outcome]:
        """Yield an Outcome of task(payload, item) per one of ``items`` as they finish on the workers.

        ``progress``, if given, hears each chunk's simulated time as it runs (the module docstring).
        """
        pending = deque(items)
        link = Link(self._context.Queue(), progress) if progress is not None else None
        try:
            while pending:
                suspects = yield from self._pass(task, payload, pending, link)
                for item, attempts in suspects:
                    yield self._alone(task, payload, item, attempts + 1, link)
        finally:
            if link is not None:
                link.queue.close()

    def _pass(self, task, payload, pending: deque, link: Link | None) -> Iterator[Outcome]:
        """Run items from ``pending`` until none is left or the pool breaks; return those in flight then.

        The returned items, with their attempts so far, are to be retried alone.
        """
        pool = self._pool(self.workers, link and link.queue)
        # At most one item per worker in flight: when a worker dies, the items it may have
        # killed are exactly those running, and a finished item is written before more start.
        running: dict[Future, tuple[Any, int]] = {}
        suspects: list[tuple[Any, int]] = []
        broken = False

        def submit(item: Any, attempt: int) -> bool:
            try:
                running[submit_task(pool, task, payload, item, link)] = (item, attempt)
                return True
            except BrokenProcessPool:  # a worker died since the last look
                return False

        try:
            while (pending and not broken) or running:
                while not broken and pending and len(running) < self.workers:
                    item = pending.popleft()
                    if not submit(item, 1):
                        pending.appendleft(item)
                        broken = True
                if not running:
                    break
                done = wait_reporting(running, link)
                for future in done:
                    item, attempt = running.pop(future)
                    try:
                        result = future.result()
                    except BrokenProcessPool:
                        broken = True
                        suspects.append((item, attempt))
                        continue
                    except Exception as err:  # the task raised: the worker lives, so retry it in place
                        if attempt > 1:
                            yield Outcome(item, None, describe(err), attempt)
                        elif broken or not submit(item, 2):
                            broken = True
                            suspects.append((item, attempt))
                        continue
                    yield Outcome(item, result, "", attempt)
        except BaseException:  # interrupted, or the consumer failed: do not wait for running chunks
            _stop_workers(pool)
            raise
        pool.shutdown(wait=True)
        return suspects

    def _alone(self, task, payload, item, attempt: int, link: Link | None) -> Outcome:
        """The last attempt of an item that was in flight when a worker died, in a process of its own."""
        pool = self._pool(1, link and link.queue)
        try:
            future = submit_task(pool, task, payload, item, link)
            wait_reporting({future: item}, link)
            outcome = Outcome(item, future.result(), "", attempt)
        except Exception as err:  # recorded as the chunk's error, not raised
            outcome = Outcome(item, None, describe(err), attempt)
        except BaseException:  # interrupted: do not wait for the chunk
            _stop_workers(pool)
            raise
        pool.shutdown(wait=True)
        return outcome


def check_scheduler_address(address: Any) -> str:
    """``address`` if it is a Dask scheduler address, PROTOCOL://HOST:PORT; else SchedulerAddressError.

    The protocol is one distributed knows (tcp, tls, ws, wss, ucx; inproc
    takes any location); the port an integer in 1-65535.

    Parameters
    ----------
    address : str
        The address as given (e.g. --scheduler's).
    """
    from distributed.comm.registry import backends

    how = "expected PROTOCOL://HOST:PORT, e.g. tcp://127.0.0.1:8786"
    if not isinstance(address, str) or "://" not in address:
        raise SchedulerAddressError(f"Dask scheduler address {address!r}: no protocol; {how}")
    protocol, location = address.split("://", 1)
    if protocol not in backends:
        known = ", ".join(sorted(backends))
        raise SchedulerAddressError(
            f"Dask scheduler address {address!r}: unknown protocol {protocol!r} (one of {known}); {how}"
        )
    if protocol == "inproc":
        return address
    host, sep, port = location.rpartition(":")
    if not sep or not host.strip("[]") or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise SchedulerAddressError(
            f"Dask scheduler address {address!r}: not HOST:PORT with a port in 1-65535; {how}"
        )
    return address


class DaskExecutor:
    """Chunks as tasks on a Dask cluster (dask.distributed).

    Parameters
    ----------
    scheduler : str or distributed.Client
        The scheduler's address (e.g. "tcp://127.0.0.1:8786"), or a connected client.
        An address is checked first (``check_scheduler_address``), then
        connected to within ``CONNECT_TIMEOUT`` s; either failing is a
        ``SchedulerAddressError`` naming it.

    The workers need logbalance installed. Run them with one thread each
    (``dask worker --nthreads 1``): a simulator is pure Python stepping and
    holds the GIL, and each process keeps its own simulators. A worker that
    dies is handled by Dask first (it reschedules the task, up to its
    allowed-failures); a task that still fails is resubmitted once more here.
    """

    name = "dask"

    def __init__(self, scheduler: Any):
        from distributed import Client

        self._own = not isinstance(scheduler, Client)
        if self._own:
            address = check_scheduler_address(scheduler)
            try:
                self.client = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
            except (OSError, TimeoutError):  # refused, unreachable, or no scheduler answering
                raise SchedulerAddressError(
                    f"Dask scheduler {address}: no scheduler answered within {CONNECT_TIMEOUT:g} s; "
                    "start one there (`dask scheduler`) or fix --scheduler"
                ) from None
        else:
            self.client = scheduler
        self.address = self.client.scheduler.address

    @property
    def workers(self) -> int:
        """Threads across the cluster's workers now."""
        info = self.client.scheduler_info()
        return sum(w.get("nthreads", 1) for w in info.get("workers", {}).values()) or 1

    def __enter__(self) -> DaskExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Disconnect, if this executor made the client."""
        if self._own:
            self.client.close()

    def run(
        self,
        task: Callable[[Any, Any], Any],
        payload: Any,
        items: Iterable[Any],
        progress: ProgressCallback | None = None,
    ) -> Iterator[Outcome]:
        """Yield an Outcome of task(payload, item) per one of ``items`` as the cluster finishes them.

        ``progress`` is accepted and not called: a cluster's chunks report when they finish.
        """
        from distributed import as_completed

        token = os.urandom(4).hex()
        shared = self.client.scatter(payload, broadcast=True)

        def submit(item: Any, attempt: int) -> Future:
            key = f"logbalance-chunk-{getattr(item, 'index', id(item))}-{attempt}-{token}"
            return self.client.submit(task, shared, item, key=key, pure=False, retries=0)

        futures = {submit(item, 1): (item, 1) for item in items}
        completed = as_completed(list(futures), loop=self.client.loop)
        try:
            for future in completed:
                item, attempt = futures.pop(future)
                try:
                    result = future.result()
                except Exception as err:  # KilledWorker, or the task raised
                    if attempt == 1:
                        retry = submit(item, 2)
                        futures[retry] = (item, 2)
                        completed.add(retry)
                    else:
                        yield Outcome(item, None, describe(err), attempt)
                    continue
                finally:
                    future.release()
                yield Outcome(item, result, "", attempt)
        finally:
            if futures:
                self.client.cancel(list(futures))
