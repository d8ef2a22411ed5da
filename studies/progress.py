"""What a running study shows of its progress: runs done and, for a simulation study, simulated seconds.

The runner counts a chunk's runs when its file is written (``Progress.update``)
and hears the simulated time of the chunks still running from the executor
(``Progress.advance``, fed by ``studies.progress_channel``), so a long chunk
moves the bar as it runs.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Iterable
from typing import TextIO

from logbalance.plants.validation import InputError
from logbalance.studies.chunk import Chunk
from logbalance.studies.spec import StudySpec


class Progress:
    """A tqdm bar with an ETA on a terminal; plain lines at most every ``interval`` s otherwise (CI logs).

    It counts runs as chunks finish and, given each chunk's simulated seconds
    (``seconds``), the simulated time of the chunks still running too
    (``advance``): the bar then counts simulated seconds across the study.

    Parameters
    ----------
    total : int
        Runs of the study.
    done : int
        Runs already done (resumed).
    seconds : dict of int to float, optional
        Simulated seconds of each chunk (its runs times its horizon [s]), by
        index, for every chunk of the study; None: runs only.
    finished : collection of int
        Indices of the chunks already done.
    stream : text stream, optional
        Where to write; default stderr.
    interval : float
        Least seconds between two plain lines.
    """

    def __init__(
        self,
        total: int,
        done: int,
        *,
        seconds: dict[int, float] | None = None,
        finished: Iterable[int] = (),
        stream: TextIO | None = None,
        interval: float = 10.0,
    ):
        self.stream = stream or sys.stderr
        self.total, self.done = total, done
        self.seconds = seconds
        self.finished = set(finished)
        self.running: dict[int, float] = {}  # chunk index -> its simulated seconds done so far
        self.start = self.last = time.monotonic()
        self.start_value = self.value()
        self.interval = interval
        self.bar = None
        if self.stream.isatty():
            from tqdm import tqdm

            goal, unit = (total, "run") if seconds is None else (self.total_seconds(), "sim s")
            self.bar = tqdm(total=goal, initial=self.value(), unit=unit, file=self.stream, dynamic_ncols=True)

    def total_seconds(self) -> float:
        """Simulated seconds of the whole study (0 without ``seconds``)."""
        return float(sum((self.seconds or {}).values()))

    def simulated(self) -> float:
        """Simulated seconds done: the finished chunks' and the running chunks' so far."""
        if self.seconds is None:
            return 0.0
        return sum(self.seconds[i] for i in self.finished) + sum(self.running.values())

    def value(self) -> float:
        """What the bar counts: simulated seconds done if known, else runs done."""
        return self.done if self.seconds is None else self.simulated()

    def update(self, runs: int, index: int | None = None) -> None:
        """Count ``runs`` more runs done, of chunk ``index``; show them if it is time.

        Parameters
        ----------
        runs : int
            The chunk's runs.
        index : int, optional
            The chunk's index (its simulated seconds then count as done).
        """
        if index is not None:
            if index in self.finished:  # run again after failing its checks: counted already
                return
            self.finished.add(index)
            self.running.pop(index, None)
        self.done += runs
        self._show(force=self.done >= self.total)

    def advance(self, index: int, t: float, horizon: float) -> None:
        """Chunk ``index``'s run has reached simulated time ``t`` of ``horizon`` [s]; show it if it is time.

        Parameters
        ----------
        index : int
            The chunk's index; a chunk already finished is ignored.
        t : float
            Simulated time reached [s].
        horizon : float
            The run's horizon [s].
        """
        if self.seconds is None or index in self.finished or index not in self.seconds or horizon <= 0:
            return
        so_far = self.seconds[index] * min(t / horizon, 1.0)
        self.running[index] = max(self.running.get(index, 0.0), so_far)
        self._show(force=False)

    def _show(self, *, force: bool) -> None:
        if self.bar is not None:
            if self.seconds is not None:
                self.bar.set_postfix_str(f"{self.done}/{self.total} runs", refresh=False)
            self.bar.update(self.value() - self.bar.n)
            return
        now_ = time.monotonic()
        if now_ - self.last < self.interval and not force:
            return
        self.last = now_
        elapsed = now_ - self.start
        goal = self.total if self.seconds is None else self.total_seconds()
        rate = (self.value() - self.start_value) / elapsed if elapsed > 0 else 0.0
        eta = (goal - self.value()) / rate if rate > 0 else math.inf
        percent = 100.0 * self.value() / goal if goal > 0 else 100.0
        runs = f"{self.done}/{self.total} runs"
        if self.seconds is not None:
            runs += f", {self.simulated():.1f} of {goal:.1f} simulated s"
        print(
            f"{runs} ({percent:.0f}%), {elapsed:.0f} s elapsed, ETA {eta:.0f} s",
            file=self.stream,
            flush=True,
        )

    def close(self) -> None:
        """Close the bar, if any."""
        if self.bar is not None:
            self.bar.close()


class Silent:
    """The reporter of a quiet run: it shows nothing."""

    def update(self, runs: int, index: int | None = None) -> None:
        """Nothing to show.

        Parameters
        ----------
        runs : int
            The chunk's runs.
        index : int, optional
            The chunk's index.
        """

    def close(self) -> None:
        """Nothing to close."""


def chunk_seconds(spec: StudySpec, plan: list[Chunk]) -> dict[int, float]:
    """Simulated seconds of each chunk of a simulation study: its runs times its horizon [s], by index.

    A chunk whose parameter set is invalid (its rows are errors) simulates nothing: 0.

    Parameters
    ----------
    spec : StudySpec
        The study.
    plan : list of Chunk
        Its chunks (``plan_chunks``).
    """
    horizons: dict[tuple, float] = {}  # one parameter set, one horizon
    out = {}
    for chunk in plan:
        values = spec.values(chunk.scenarios[0])
        key = spec.parameter_set_key(values)
        if key not in horizons:
            try:
                horizons[key] = spec.parameter_set(values).horizon
            except InputError:
                horizons[key] = 0.0
        out[chunk.index] = len(chunk.scenarios) * horizons[key]
    return out
