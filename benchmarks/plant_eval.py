"""Cost of one HumanOnLog time-derivative evaluation through Drake.

Prints the cost per call at batch size 1 and the cost per instance at batch
size 1000, measured side by side in one run, and their ratio. Target: at most
1 us per instance at batch size 1000.

    python benchmarks/plant_eval.py [--repeats 2000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from logbalance.plants import BodyParams, HumanOnLog, equilibrium


def cost_per_call(batch_size: int, repeats: int) -> float:
    """Median seconds per EvalTimeDerivatives over 5 rounds of `repeats` calls."""
    p = BodyParams()
    plant = HumanOnLog(p, batch_size=batch_size)
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(0)
    x = np.tile(equilibrium(p).state, batch_size) + rng.normal(0, 0.01, 6 * batch_size)
    plant.get_tau_input_port().FixValue(context, np.tile(equilibrium(p).tau, batch_size))
    derivatives = plant.AllocateTimeDerivatives()
    rounds = []
    for _ in range(5):
        start = time.perf_counter()
        for i in range(repeats):
            # A new state each call, as in an integrator step, so no cache is hit.
            x[0] = 1e-9 * i
            context.SetContinuousState(x)
            plant.CalcTimeDerivatives(context, derivatives)
        rounds.append((time.perf_counter() - start) / repeats)
    return float(np.median(rounds))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2000)
    args = parser.parse_args()
    single = cost_per_call(1, args.repeats)
    batch = cost_per_call(1000, max(args.repeats // 10, 20))
    per_instance = batch / 1000
    print(f"batch size    1: {single * 1e6:8.2f} us per call")
    print(f"batch size 1000: {batch * 1e6:8.2f} us per call, {per_instance * 1e6:6.3f} us per instance")
    print(
        f"speed-up per instance: {single / per_instance:6.1f}x; target <= 1 us per instance: "
        f"{'met' if per_instance <= 1e-6 else 'NOT met'}"
    )


if __name__ == "__main__":
    main()
