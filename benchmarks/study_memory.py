"""Memory of a long study: a 20,000-run sweep must stay under 2 GiB and not grow with the chunks.

Runs a sweep of drawn initial leans with one random hip kick each (``--runs``
scenarios of ``--horizon`` s, chunks of ``--chunk-size``) on the local
executor, and prints after each chunk the resident memory (RSS) of this
process and of each worker process (psutil). A sampling thread keeps the peak
of the whole process tree between chunks. Verdicts: peak under 2 GiB, and the
workers' RSS over the second half of the chunks growing by less than 1 MiB
per chunk (the first chunks build the simulator and warm numpy's caches).

The machine may be shared; the figures are those of this one run.

    python benchmarks/study_memory.py [--runs 20000] [--horizon 1.0] [--chunk-size 1000] [--workers 2]
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import threading
import time

import numpy as np
import psutil

from logbalance.studies.executors import LocalExecutor
from logbalance.studies.runner import run_study
from logbalance.studies.spec import parse_spec

MIB = 2**20
LIMIT = 2 * 2**30


def sweep(runs: int, horizon: float, chunk_size: int) -> dict:
    """The study, as a parsed spec would be."""
    return {
        "name": "memory_sweep",
        "seed": 2024,
        "runs": runs,
        "horizon": horizon,
        "chunk_size": chunk_size,
        "initial": {"family": "rigid_lean", "com_x": {"dist": "uniform", "low": -0.03, "high": 0.06}},
        "kicks": {"count": 1, "window": round(0.5 * horizon, 1), "duration": 0.1, "mean": 50.0, "std": 80.0},
    }


class TreeMemory:
    """RSS of this process and its children, now and at the peak (sampled every ``period`` s)."""

    def __init__(self, period: float = 0.2):
        self.me = psutil.Process()
        self.peak = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, args=(period,), daemon=True)
        self._thread.start()

    def now(self) -> tuple[int, dict[int, int]]:
        """(this process's RSS, {worker pid: RSS}) [bytes]."""
        workers = {}
        for child in self.me.children(recursive=True):
            try:
                if "resource_tracker" not in " ".join(child.cmdline()):  # multiprocessing's helper
                    workers[child.pid] = child.memory_info().rss
            except psutil.Error:  # gone meanwhile
                pass
        return self.me.memory_info().rss, workers

    def _sample(self, period: float) -> None:
        while not self._stop.wait(period):
            mine, workers = self.now()
            self.peak = max(self.peak, mine + sum(workers.values()))

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20_000)
    parser.add_argument("--horizon", type=float, default=1.0, help="simulated seconds per run")
    parser.add_argument("--chunk-size", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()

    spec = parse_spec(sweep(args.runs, args.horizon, args.chunk_size), "<study_memory>")
    memory = TreeMemory()
    history: list[dict[int, int]] = []
    start = time.perf_counter()

    def after_chunk(record: dict) -> None:
        mine, workers = memory.now()
        history.append(workers)
        per_worker = "  ".join(f"{pid}: {rss / MIB:6.0f}" for pid, rss in sorted(workers.items()))
        print(
            f"chunk {len(history):3d}/{spec.n_scenarios // args.chunk_size} (#{record['index']:3d}) "
            f"t = {time.perf_counter() - start:6.1f} s   main {mine / MIB:5.0f} MiB   "
            f"workers [MiB] {per_worker}",
            flush=True,
        )

    with tempfile.TemporaryDirectory() as out, LocalExecutor(args.workers) as executor:
        outcome = run_study(spec, out, executor=executor, progress=False, on_chunk=after_chunk)
    memory.stop()
    wall = time.perf_counter() - start
    children_max = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024  # Linux: KiB
    self_max = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024

    # Growth: each worker's RSS against the chunk count over the second half of the run.
    half = history[len(history) // 2 :]
    slopes = []
    for pid in {p for h in half for p in h}:
        series = [(k, h[pid]) for k, h in enumerate(half) if pid in h]
        if len(series) >= 3:
            k, rss = np.array(series, dtype=float).T
            slopes.append(np.polyfit(k, rss, 1)[0])
    growth = max(slopes, default=0.0)
    print(
        f"\n{outcome.counts['scenarios']} runs of {args.horizon:g} s in {outcome.counts['chunks']} chunks, "
        f"{executor.workers} workers, {wall:.0f} s wall"
    )
    print(
        f"peak RSS, sampled over the process tree: {memory.peak / MIB:.0f} MiB; largest single process "
        f"(getrusage): main {self_max / MIB:.0f} MiB, a worker {children_max / MIB:.0f} MiB"
    )
    print(f"peak of the tree under 2 GiB: {'yes' if memory.peak < LIMIT else 'NO'}")
    print(
        f"worker RSS growth over the second half: {growth / MIB:+.2f} MiB per chunk; "
        f"not growing (< 1 MiB per chunk): {'yes' if growth < MIB else 'NO'}"
    )


if __name__ == "__main__":
    main()
