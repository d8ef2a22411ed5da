"""What the torque filters cost a batch simulation, measured side by side in one run.

Prints the per-run wall time of BatchSimulator on the same scenarios (the
paper's kick protocol squeezed into ``--horizon`` seconds, batch ``--batch``)
with every filter off, with the safety filter's contact rows alone, its
joint-range rows alone, Case 3's capture filter alone, and all of them (the
controller's defaults), alternating them ``--repeats`` times, and the ratio
of each median to that with all off. The fall monitor checks the validity
verdict in every variant, so the ratios are the filters' own cost. There is
no target: each filter can be turned off, and this says what they cost.

    python benchmarks/filter_cost.py [--horizon 2.0] [--batch 100] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time
from importlib.metadata import version

import numpy as np
from study_throughput import scenarios  # the same scenarios as the throughput benchmark (this folder)

from logbalance.systems.loop.simulation import BatchSimulator
from logbalance.systems.torque_controller.controller_params import (
    CaptureFilterParams,
    ContactFilterParams,
    ControllerParams,
    RangeFilterParams,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=float, default=2.0, help="simulated seconds per run (default 2)")
    parser.add_argument("--batch", type=int, default=100, help="scenarios per batch (default 100)")
    parser.add_argument("--repeats", type=int, default=3, help="alternating repeats of each (default 3)")
    args = parser.parse_args()

    x0, kicks = scenarios(args.batch, args.horizon)
    no_range, no_capture = RangeFilterParams(enabled=False), CaptureFilterParams(enabled=False)
    no_contact = ContactFilterParams(enabled=False)
    variants = {
        "all off": ControllerParams(range_filter=no_range, capture=no_capture, contact_filter=no_contact),
        "contact": ControllerParams(range_filter=no_range, capture=no_capture),
        "range": ControllerParams(capture=no_capture, contact_filter=no_contact),
        "capture": ControllerParams(range_filter=no_range, contact_filter=no_contact),
        "all (defaults)": ControllerParams(),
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
    print(f"drake {version('drake')}, numpy {np.__version__}")
    print(f"per-run cost, {args.horizon:g} s per run, batch {args.batch}, median of {args.repeats}:")
    for name, t in times.items():
        print(f"  {name:17s} {1e3 * float(np.median(t)):8.2f} ms per run")
    for name in ("contact", "range", "capture", "all (defaults)"):
        ratio = float(np.median(times[name]) / np.median(times["all off"]))
        print(f"  {name} / all off: {ratio:.2f}x")


if __name__ == "__main__":
    main()
