"""Valid success against feedback delay, with and without the state predictor, on a study's first draws.

    python benchmarks/sensorimotor_delay_sweep.py [--study ci_kicks] [--runs 50] [--delays-ms 0 10 20 ...]
        [--stride 10]

Each delay is all sensory (the predictor's prediction horizon is the total delay
either way); every run is judged as the study judges it (stabilized and valid,
plants/validity.py). Prints one line per (delay, compensation): the valid
successes, the stabilized runs and the wall time. Noise is off.
"""

from __future__ import annotations

import argparse
import time

from logbalance.studies.chunk import Chunk
from logbalance.studies.simulation_study import scenario_inputs
from logbalance.studies.spec import load_spec
from logbalance.systems.loop.simulation import BatchSimulator
from logbalance.systems.sensorimotor.sensorimotor_params import SensorimotorParams


def main() -> None:
    """Run the sweep the command line asks for and print its table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", default="ci_kicks")
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--delays-ms", type=int, nargs="+", default=[0, 10, 20, 50, 100, 150, 200])
    parser.add_argument("--variants", nargs="+", default=["none", "predictor"])
    parser.add_argument("--stride", type=int, default=1, help="SensorimotorParams.predictor_stride")
    args = parser.parse_args()
    spec = load_spec(f"studies/{args.study}.toml")
    inputs = scenario_inputs(spec, Chunk(index=0, scenarios=tuple(range(args.runs)), batch_size=args.runs))
    p = inputs.parameters
    h = p.controller.control_period
    print(f"{args.study}: first {args.runs} draws, horizon {p.horizon} s, h = {h} s")
    print("delay_ms variant valid_success stabilized wall_s")
    for variant in args.variants:
        for ms in args.delays_ms:
            sm = SensorimotorParams(
                sensory_delay=round(ms * 1e-3 / h) * h,
                predictor=variant == "predictor",
                predictor_stride=args.stride,
            )
            sim = BatchSimulator(
                body=p.body,
                controller=p.controller,
                batch_size=args.runs,
                horizon=p.horizon,
                max_kicks=spec.max_kicks,
                criteria=p.criteria,
                integrator=p.integrator,
                stabilization=p.stabilization,
                validity=p.validity,
                sensorimotor=sm,
            )
            keys = [(spec.settings.seed % 2**53, spec.draw_index(i)) for i in range(args.runs)]
            start = time.perf_counter()
            table = sim.run(inputs.x0, inputs.kicks, noise_keys=keys).metrics
            wall = time.perf_counter() - start
            print(
                f"{ms} {variant} {int(table['success'].sum())}/{args.runs} "
                f"{int(table['stabilized'].sum())}/{args.runs} {wall:.0f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
