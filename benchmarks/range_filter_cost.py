"""What the joint-range safety filter costs a batch simulation, measured side by side in one run.

Prints the per-run wall time of BatchSimulator on the same scenarios (the
paper's kick protocol squeezed into ``--horizon`` seconds, batch ``--batch``),
with the controller's defaults and with ``range_filter.enabled``, alternating
the two ``--repeats`` times, and the ratio of their medians. There is no
target: the filter is an option, and this says what it costs.

    python benchmarks/range_filter_cost.py [--horizon 2.0] [--batch 100] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from logbalance.plants.body_params import BodyParams
from logbalance.plants.dynamics import equilibrium
from logbalance.studies.scenarios import KickProtocol, kick_schedule
from logbalance.systems.controller_params import ControllerParams, RangeFilterParams
from logbalance.systems.simulation import BatchSimulator


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=float, default=2.0, help="simulated seconds per run (default 2)")
    parser.add_argument("--batch", type=int, default=100, help="scenarios per batch (default 100)")
    parser.add_argument("--repeats", type=int, default=3, help="alternating repeats of each (default 3)")
    args = parser.parse_args()

    window = round(min(8.0, 0.8 * args.horizon), 1)
    protocol = KickProtocol(count=3, window=window, duration=0.1, mean=50.0, std=80.0)
    kicks = np.array([kick_schedule(protocol, 867, i) for i in range(args.batch)])
    x0 = np.tile(equilibrium(BodyParams()).state, (args.batch, 1))
    variants = {
        "defaults": ControllerParams(),
        "range_filter": ControllerParams(range_filter=RangeFilterParams(enabled=True)),
    }
    sims = {
        name: BatchSimulator(controller=c, batch_size=args.batch, horizon=args.horizon)
        for name, c in variants.items()
    }
    times: dict[str, list[float]] = {name: [] for name in sims}
    for _ in range(args.repeats):
        for name, sim in sims.items():
            start = time.perf_counter()
            sim.run(x0, kicks)
            times[name].append((time.perf_counter() - start) / args.batch)
    print(f"per-run cost, {args.horizon:g} s per run, batch {args.batch}, median of {args.repeats}:")
    for name, t in times.items():
        print(f"  {name:13s} {1e3 * float(np.median(t)):8.2f} ms per run")
    ratio = float(np.median(times["range_filter"]) / np.median(times["defaults"]))
    print(f"  range_filter / defaults: {ratio:.2f}x")


if __name__ == "__main__":
    main()
