"""Throughput of the study harness, measured side by side in one run.

Prints:

1. ``studies/paper_kicks.toml`` end to end (1000 runs of 10 s, the local
   executor on every CPU, into a temporary directory): wall time, and per run.
2. The yardstick (``compiled_loop.py``): a compiled C loop of the same plant
   under a sampled LQR on one core, the same 1000 kick schedules for 10 s,
   and the end-to-end run's cost over it, both per simulated second and
   counted in core-seconds (the end-to-end wall time times its worker
   processes; the C loop runs on one core). Target: within 10x.
3. The plant's derivative per instance at batch 1000: Drake's
   CalcTimeDerivatives of the batched HumanOnLog and
   ``dynamics.forward_dynamics`` on float arrays, over the C derivative of
   the same equations. Target: within 3x.
4. The per-run cost of the same closed loop on the same scenarios (the
   paper's kick protocol, ``--horizon`` seconds each):
   - pydrake's MonteCarloSimulation, batch size 1, ``--mc-runs`` scenarios
     (it runs serially from Python);
   - BatchSimulator at batch sizes 1, 100 and 1000, in this process;
   and MonteCarloSimulation's cost over the batch-1000 cost. Target: >= 30x.

The machine may be shared: every figure is a wall time of this one run.

    python benchmarks/study_throughput.py [--horizon 1.0] [--mc-runs 20] [--skip-end-to-end]

Which Drake produced the figures is printed first.
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time
from importlib.metadata import version
from pathlib import Path

import numpy as np
from compiled_loop import compile_loop, lqr_gain
from plant_eval import cost_per_call
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import MonteCarloSimulation, ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import EventStatus

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.dynamics import equilibrium
from logbalance.studies.executors import LocalExecutor
from logbalance.studies.runner import run_study
from logbalance.studies.scenarios import KickProtocol, kick_schedule
from logbalance.studies.spec import load_spec
from logbalance.systems.loop.simulation import BatchSimulator

STUDY = Path(__file__).resolve().parents[1] / "studies" / "paper_kicks.toml"
SEED = 867


def scenarios(n: int, horizon: float) -> tuple[np.ndarray, np.ndarray]:
    """n scenarios of the paper's kick protocol squeezed into the horizon: (n, 6) states, (n, 3, 4) kicks."""
    window = round(min(8.0, 0.8 * horizon), 1)
    protocol = KickProtocol(count=3, window=window, duration=0.1, mean=50.0, std=80.0)
    kicks = np.array([kick_schedule(protocol, SEED, i) for i in range(n)])
    return np.tile(equilibrium(BodyParams()).state, (n, 1)), kicks


def end_to_end(workers: int | None) -> float:
    """Run paper_kicks; print its wall time; return its cost in core-seconds per simulated second."""
    spec = load_spec(STUDY)
    with tempfile.TemporaryDirectory() as out, LocalExecutor(workers) as executor:
        start = time.perf_counter()
        outcome = run_study(spec, out, executor=executor, progress=False)
        wall = time.perf_counter() - start
    c = outcome.counts
    print(
        f"paper_kicks end to end: {c['scenarios']} runs of {spec.settings.horizon:g} s "
        f"in {c['chunks']} chunks of {spec.settings.chunk_size} on {executor.workers} worker processes: "
        f"{wall:.1f} s wall "
        f"({1e3 * wall / c['scenarios']:.1f} ms per run); {c['stabilized']} stabilized, {c['errors']} errors"
    )
    return wall * executor.workers / (c["scenarios"] * spec.settings.horizon)


def yardstick(runs: int, horizon: float) -> float:
    """Run the compiled C loop on the paper's kick schedules; return seconds per simulated second."""
    p = BodyParams()
    loop = compile_loop(p)
    eq = equilibrium(p)
    x0, kicks = scenarios(runs, horizon)
    period = 1e-3
    start = time.perf_counter()
    final = loop.simulate(x0, kicks, horizon, period, lqr_gain(p), eq.state, eq.tau)
    seconds = time.perf_counter() - start
    upright = int(np.sum(np.abs(final[:, 1]) < 0.5))
    print(
        f"compiled C loop (sampled LQR, RK3 at {1e3 * period:g} ms, one core): {runs} runs of {horizon:g} s "
        f"in {seconds:.2f} s ({1e6 * seconds / (runs * horizon):.1f} us per simulated second); "
        f"{upright} end upright"
    )
    return seconds / (runs * horizon)


def derivative_costs(repeats: int = 200) -> None:
    """Print the plant's derivative per instance at batch 1000, each over the C derivative's."""
    p = BodyParams()
    loop = compile_loop(p)
    rng = np.random.default_rng(0)
    x = equilibrium(p).state + rng.normal(0, 0.01, (1000, 6))
    u = np.concatenate([np.tile(equilibrium(p).tau, (1000, 1)), np.zeros((1000, 2))], axis=1)
    timings = {}
    start = time.perf_counter()
    for _ in range(repeats * 10):
        loop.derivatives(x, u)
    timings["C derivative"] = (time.perf_counter() - start) / (repeats * 10 * 1000)
    start = time.perf_counter()
    for _ in range(repeats):
        dynamics.forward_dynamics(x[:, :3], x[:, 3:], u[:, :2], u[:, 2:], p)
    timings["dynamics.forward_dynamics, float arrays"] = (time.perf_counter() - start) / (repeats * 1000)
    timings["HumanOnLog CalcTimeDerivatives through Drake"] = cost_per_call(1000, repeats) / 1000
    c = timings["C derivative"]
    print("plant derivative per instance at batch 1000:")
    for name, t in timings.items():
        ratio = t / c
        verdict = "" if name == "C derivative" else f"; target <= 3x: {'met' if ratio <= 3 else 'NOT met'}"
        print(f"  {name:46s} {1e9 * t:8.1f} ns  ({ratio:5.1f}x the C derivative{verdict})")


def monte_carlo(x0: np.ndarray, kicks: np.ndarray, horizon: float) -> tuple[float, np.ndarray]:
    """Seconds per run of MonteCarloSimulation over the scenarios, and each run's final theta.

    One closed-loop diagram at batch size 1 (a diagram holding Python systems is
    never freed, so it is built once). RandomSimulation resets every context to
    its defaults (SetRandomContext) before simulating, so scenario k is set by
    the simulator's monitor at its first call (initialization, t = 0), as
    BatchSimulator.run sets a context, before the first sample is taken.
    """
    sim = BatchSimulator(batch_size=1, horizon=horizon, max_kicks=kicks.shape[1])
    h = sim.controller.control_period / sim.integrator.steps_per_period
    count = iter(range(len(x0)))

    def make_simulator(generator: RandomGenerator) -> Simulator:
        k = next(count)
        simulator = Simulator(sim.diagram)
        integrator = ResetIntegratorFromFlags(simulator, sim.integrator.scheme, h)
        integrator.set_fixed_step_mode(True)
        pending = [True]

        def set_scenario(context) -> EventStatus:
            if pending and context.get_time() == 0.0:
                pending.clear()
                context.SetContinuousState(x0[k])
                sim.sample.GetMyMutableContextFromRoot(context).SetDiscreteState(x0[k])
                sim.kicks.set_schedule(sim.kicks.GetMyMutableContextFromRoot(context), kicks[k : k + 1])
            return EventStatus.Succeeded()

        simulator.set_monitor(set_scenario)
        return simulator

    def final_theta(system, context) -> float:
        return float(context.get_continuous_state_vector().GetAtIndex(0))

    start = time.perf_counter()
    results = MonteCarloSimulation(
        make_simulator=make_simulator,
        output=final_theta,
        final_time=horizon,
        num_samples=len(x0),
        generator=RandomGenerator(0),
    )
    per_run = (time.perf_counter() - start) / len(x0)
    return per_run, np.array([r.output for r in results])


def batch_cost(
    batch_size: int, x0: np.ndarray, kicks: np.ndarray, horizon: float
) -> tuple[float, np.ndarray]:
    """Seconds per run of BatchSimulator at a batch size over the scenarios (in chunks), and final theta."""
    sim = BatchSimulator(batch_size=batch_size, horizon=horizon, max_kicks=kicks.shape[1])
    theta = []
    start = time.perf_counter()
    for s in range(0, len(x0), batch_size):
        theta.append(sim.run(x0[s : s + batch_size], kicks[s : s + batch_size]).metrics["final_theta"])
    return (time.perf_counter() - start) / len(x0), np.concatenate(theta)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=float, default=1.0, help="simulated seconds per run (default 1)")
    parser.add_argument("--mc-runs", type=int, default=20, help="MonteCarloSimulation runs (default 20)")
    parser.add_argument("--batch1-runs", type=int, default=5, help="BatchSimulator runs at batch size 1")
    parser.add_argument("--workers", type=int, help="processes for the end-to-end run (default: every CPU)")
    parser.add_argument("--skip-end-to-end", action="store_true")
    args = parser.parse_args()
    print(f"Drake {version('drake')}, Python {platform.python_version()}")

    c_cost = yardstick(1000, 10.0)
    if not args.skip_end_to_end:
        cost = end_to_end(args.workers)
        ratio = cost / c_cost
        print(
            f"paper_kicks end to end / compiled C loop, core-seconds per simulated second: {ratio:.0f}x; "
            f"target <= 10x: {'met' if ratio <= 10 else 'NOT met'}"
        )
    derivative_costs()

    x0, kicks = scenarios(1000, args.horizon)
    mc, mc_theta = monte_carlo(x0[: args.mc_runs], kicks[: args.mc_runs], args.horizon)
    print(f"\nper-run cost, {args.horizon:g} s per run, the paper's kick protocol:")
    print(f"  pydrake MonteCarloSimulation, batch 1, {args.mc_runs:4d} runs: {1e3 * mc:9.2f} ms per run")
    costs = {}
    for batch_size, runs in ((1, args.batch1_runs), (100, 100), (1000, 1000)):
        costs[batch_size], theta = batch_cost(batch_size, x0[:runs], kicks[:runs], args.horizon)
        print(
            f"  BatchSimulator, batch {batch_size:4d}, {runs:4d} runs:         "
            f"{1e3 * costs[batch_size]:9.2f} ms per run"
        )
        if batch_size == 1:
            same = np.array_equal(theta, mc_theta[: len(theta)])
            print(
                f"    (the same closed loop: final theta {'equal' if same else 'DIFFERENT'} "
                "to MonteCarloSimulation's)"
            )
    ratio = mc / costs[1000]
    print(
        f"MonteCarloSimulation / BatchSimulator at batch 1000: {ratio:.0f}x per run; "
        f"target >= 30x: {'met' if ratio >= 30 else 'NOT met'}"
    )


if __name__ == "__main__":
    main()
