"""What the MultibodyPlant twin costs against the reduced model, measured side by side in one run.

Runs the same scenarios (the paper's kick protocol squeezed into ``--horizon``
seconds, as benchmarks/study_throughput.py) through the same switched
controller on the reduced model (BatchSimulator, HumanOnLog integrated by RK3
at the control period) and on the twin (build_closed_loop with a TwinParams:
the MultibodyPlant stepped by SAP at 1 ms), at batch 1 and at ``--batch``,
alternating them ``--repeats`` times, and prints the median wall and CPU
time (this process's, which other load on the machine does not inflate) per
run and per simulated second of one run, the build time of each diagram, and
the twin's ratio to the reduced model.

    python benchmarks/twin_cost.py [--horizon 1.0] [--batch 100] [--repeats 1]
"""

from __future__ import annotations

import argparse
import time
from importlib.metadata import version

import numpy as np
from pydrake.systems.analysis import Simulator
from study_throughput import scenarios  # the same scenarios as the throughput benchmark (this folder)

from logbalance.plants.twin_params import TwinParams
from logbalance.systems.loop.closed_loop import build_closed_loop
from logbalance.systems.loop.simulation import BatchSimulator


class TwinRunner:
    """The twin's closed loop for a batch, built once, run from paper states and kicks."""

    def __init__(self, batch_size: int, horizon: float):
        self.horizon = horizon
        self.diagram = build_closed_loop(batch_size=batch_size, twin=TwinParams())

    def run(self, x0: np.ndarray, kicks: np.ndarray) -> np.ndarray:
        context = self.diagram.CreateDefaultContext()
        plant = self.diagram.GetSubsystemByName("plant")
        plant.set_paper_state(plant.GetMyMutableContextFromRoot(context), x0)
        hold = self.diagram.GetSubsystemByName("controller").GetSubsystemByName("sample")
        hold.GetMyMutableContextFromRoot(context).SetDiscreteState(x0.reshape(-1))
        schedule = self.diagram.GetSubsystemByName("hip_kicks")
        schedule.set_schedule(schedule.GetMyMutableContextFromRoot(context), kicks)
        Simulator(self.diagram, context).AdvanceTo(self.horizon)
        monitor = self.diagram.GetSubsystemByName("monitor")
        return monitor.metrics(monitor.GetMyContextFromRoot(context))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=float, default=1.0, help="simulated seconds per run (default 1)")
    parser.add_argument("--batch", type=int, default=100, help="the large batch (default 100)")
    parser.add_argument("--repeats", type=int, default=1, help="alternating repeats of each (default 1)")
    args = parser.parse_args()

    print(f"drake {version('drake')}, numpy {np.__version__}, horizon {args.horizon:g} s")
    rows = []
    for n in (1, args.batch):
        x0, kicks = scenarios(n, args.horizon)
        start = time.perf_counter()
        reduced = BatchSimulator(batch_size=n, horizon=args.horizon)
        build_reduced = time.perf_counter() - start
        start = time.perf_counter()
        twin = TwinRunner(n, args.horizon)
        build_twin = time.perf_counter() - start
        wall: dict[str, list[float]] = {"reduced": [], "twin": []}
        cpu: dict[str, list[float]] = {"reduced": [], "twin": []}
        runners = {"reduced": reduced.run, "twin": twin.run}
        for _ in range(args.repeats):
            for name, run in runners.items():
                start, start_cpu = time.perf_counter(), time.process_time()
                run(x0, kicks)
                wall[name].append(time.perf_counter() - start)
                cpu[name].append(time.process_time() - start_cpu)
        for name, build in (("reduced", build_reduced), ("twin", build_twin)):
            w, c = float(np.median(wall[name])), float(np.median(cpu[name]))
            rows.append((n, name, build, w / n, c / n, c / (n * args.horizon)))
        ratio_w = float(np.median(wall["twin"]) / np.median(wall["reduced"]))
        ratio_c = float(np.median(cpu["twin"]) / np.median(cpu["reduced"]))
        rows.append((n, "twin / reduced", float("nan"), ratio_w, ratio_c, ratio_c))
    header = ("batch", "plant", "build s", "wall s/run", "CPU s/run", "CPU s/sim s")
    print("{:>5s}  {:15s} {:>8s} {:>11s} {:>10s} {:>12s}".format(*header))
    for n, name, build, per_run, cpu_run, per_second in rows:
        if name.startswith("twin /"):
            print(f"{n:5d}  {name:15s} {'':8s} {per_run:10.2f}x {cpu_run:9.2f}x {per_second:11.2f}x")
        else:
            print(f"{n:5d}  {name:15s} {build:8.2f} {per_run:11.4f} {cpu_run:10.4f} {per_second:12.4f}")


if __name__ == "__main__":
    main()
