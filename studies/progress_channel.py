"""How a chunk's simulated time reaches the run while the chunk is still running.

A chunk's simulations report their simulated time to the sink in
``systems.loop.simulation.simulated_time``. In the run's own process (the
serial executor) the sink calls the run's callback directly (``with_sink``).
A local worker process puts (the item's ``index``, t [s], horizon [s]) on a
multiprocessing queue it inherited at start (``keep_queue``; the task is submitted
through ``submit_task`` and ``tracked``), and the run, while it waits for its chunks
(``wait_reporting``), passes what it finds there to its callback every
``PROGRESS_POLL`` s. Messages are small, at most one per half second of
simulated time per worker; one lost or late only shows late.
"""

from __future__ import annotations

import queue as queues
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Any

#: Seconds between two looks of a waiting run at its workers' progress messages.
PROGRESS_POLL = 0.5
#: What a run is told of a chunk's progress: (the item's index, simulated time [s], horizon [s]).
ProgressCallback = Callable[[Any, float, float], None]
#: This worker process's queue to its run (``keep_queue``); None outside a local worker.
_RUN_QUEUE: ContextVar[Any] = ContextVar("logbalance_run_queue", default=None)


@dataclass
class Link:
    """A local run's progress channel.

    Attributes
    ----------
    queue : multiprocessing queue
        Where its workers put their messages.
    progress : callable
        The run's callback (``ProgressCallback``).
    """

    queue: Any
    progress: ProgressCallback


def keep_queue(queue: Any) -> None:
    """In a worker process as it starts: report progress on ``queue`` (inherited from the run).

    Parameters
    ----------
    queue : multiprocessing queue
        The run's queue.
    """
    queue.cancel_join_thread()  # a worker's exit never waits for messages nobody reads
    _RUN_QUEUE.set(queue)


def with_sink(sink: Callable[[float, float], None], task: Callable, payload: Any, item: Any) -> Any:
    """task(payload, item) with ``sink`` as its simulations' ``simulated_time``.

    Parameters
    ----------
    sink : callable
        Called with (t [s], horizon [s]).
    task : callable
        The chunk function.
    payload : Any
        Its first argument (the spec).
    item : Any
        Its second (the chunk).
    """
    # Imported here: a worker imports this module as it starts, and must start its watch (executors.watch_run)
    # before it spends seconds importing the closed loop.
    from logbalance.systems.loop.simulation import simulated_time

    token = simulated_time.set(sink)
    try:
        return task(payload, item)
    finally:
        simulated_time.reset(token)


def tracked(task: Callable, payload: Any, item: Any) -> Any:
    """task(payload, item) in a local worker, its progress put on the run's queue as it goes.

    Parameters
    ----------
    task : callable
        The chunk function.
    payload : Any
        Its first argument (the spec).
    item : Any
        Its second (the chunk); its ``index`` names the messages.
    """
    queue, index = _RUN_QUEUE.get(), getattr(item, "index", None)
    if queue is None:  # not started by keep_queue: nobody to tell
        return task(payload, item)

    def send(t: float, horizon: float) -> None:
        try:
            queue.put_nowait((index, t, horizon))
        except (OSError, ValueError):  # the run's end of the queue is gone: progress is not worth a chunk
            pass

    return with_sink(send, task, payload, item)


def drain(queue: Any, progress: ProgressCallback) -> None:
    """Pass every message waiting on ``queue`` to ``progress``.

    Parameters
    ----------
    queue : multiprocessing queue
        The run's queue.
    progress : callable
        The run's callback.
    """
    while True:
        try:
            index, t, horizon = queue.get_nowait()
        except (queues.Empty, OSError, EOFError, ValueError):
            return
        progress(index, t, horizon)


def submit_task(
    pool: ProcessPoolExecutor, task: Callable, payload: Any, item: Any, link: Link | None
) -> Future:
    """Submit task(payload, item) to ``pool``, through ``tracked`` if the run hears progress (``link``).

    Parameters
    ----------
    pool : ProcessPoolExecutor
        The run's workers.
    task : callable
        The chunk function.
    payload : Any
        Its first argument.
    item : Any
        Its second.
    link : Link or None
        The run's progress channel; None: no progress.
    """
    if link is None:
        return pool.submit(task, payload, item)
    return pool.submit(tracked, task, payload, item)


def wait_reporting(running: dict[Future, Any] | set[Future], link: Link | None) -> set[Future]:
    """The finished futures of ``running`` once one is done, passing progress on every PROGRESS_POLL s.

    Parameters
    ----------
    running : collection of Future
        The futures in flight.
    link : Link or None
        The run's progress channel; None: wait without looking.
    """
    if link is None:
        return wait(running, return_when=FIRST_COMPLETED)[0]
    while True:
        done = wait(running, timeout=PROGRESS_POLL, return_when=FIRST_COMPLETED)[0]
        drain(link.queue, link.progress)
        if done:
            return done
