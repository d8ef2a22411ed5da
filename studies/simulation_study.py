"""The simulation study kind: each scenario one closed-loop run from its initial state under its kicks.

A chunk's scenarios share one parameter set, so a worker runs them as one
batch on the BatchSimulator it keeps for that set (built on first use; a
Diagram holding a Python system is never freed, so it is kept, not rebuilt).
Its rows: the scenario, the chunk, the swept values, the initial state
(``scenarios.initial_columns``), the kick schedule (``scenarios.kick_columns``),
the simulator's metrics and ``reentry_case1_after_last_kick``. A scenario
that cannot be built or run is an error row (``results.schema.with_errors``),
never a lost chunk.

The spec (``studies.spec.StudySpec``) is taken as an argument: this module
does not import the spec machinery, which imports the kind registry.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
import pandas as pd

from logbalance.plants import dynamics
from logbalance.plants.validation import InputError
from logbalance.results.schema import CHUNK, ERROR, SCENARIO, with_errors
from logbalance.studies.chunk import Chunk, ChunkResult, worker_result
from logbalance.studies.scenarios import (
    initial_columns,
    kick_columns,
    kick_schedule,
    last_kick_start,
    stack_kicks,
)
from logbalance.studies.simulation_metrics import reentry_case1_after_last_kick
from logbalance.systems.loop.simulation import BatchSimulator

# This process's simulators by (parameter set, batch size, kick width): a cache, built on first use.
_SIMULATORS: dict[tuple, tuple[BatchSimulator, threading.Lock]] = {}
_SIMULATORS_LOCK = threading.Lock()


def simulator_for(p: Any, batch_size: int, max_kicks: int) -> tuple[BatchSimulator, threading.Lock]:
    """This process's simulator for a parameter set, built on first use and kept, with its lock.

    Parameters
    ----------
    p : ParameterSet
        The parameter set (``studies.spec.ParameterSet``).
    batch_size : int
        The simulator's batch size.
    max_kicks : int
        Kicks per scenario in its schedule (the width of the kick input).

    Returns
    -------
    (BatchSimulator, Lock)
        The simulator and the lock to hold while running it (a Dask worker
        may run tasks on several threads).
    """
    key = (p, batch_size, max_kicks)
    with _SIMULATORS_LOCK:
        if key not in _SIMULATORS:
            simulator = BatchSimulator(
                body=p.body,
                controller=p.controller,
                batch_size=batch_size,
                horizon=p.horizon,
                max_kicks=max_kicks,
                criteria=p.criteria,
                validity=p.validity,
                integrator=p.integrator,
                stabilization=p.stabilization,
                muscles=p.muscles,
                twin=p.twin,
                sensorimotor=p.sensorimotor,
            )
            _SIMULATORS[key] = (simulator, threading.Lock())
        return _SIMULATORS[key]


@dataclass
class ScenarioInputs:
    """A chunk's scenarios rebuilt from the spec and their ids.

    Attributes
    ----------
    table : DataFrame
        scenario, chunk, swept values, initial state and kick schedule, one row per scenario.
    parameters : ParameterSet
        The chunk's parameter set.
    x0 : ndarray
        (n, 6) initial states [rad, rad/s].
    kicks : ndarray
        (n, max(1, K), 4) kick schedules (t_start [s], t_end [s], F_x, F_y [N]), zeros where no kick.
    last_kick : ndarray
        (n,) start [s] of each scenario's last kick, NaN without kicks.
    errors : list of str
        Per scenario, why it could not be built ("" if it could).
    noise_keys : ndarray
        (n, 2) keys (the study's seed, the scenario's draw index) of each scenario's noise streams.
    """

    table: pd.DataFrame
    parameters: Any
    x0: np.ndarray
    kicks: np.ndarray
    last_kick: np.ndarray
    errors: list[str]
    noise_keys: np.ndarray


def scenario_inputs(spec: Any, chunk: Chunk) -> ScenarioInputs:
    """The chunk's scenarios rebuilt from the spec and their ids (errors per scenario, not raised).

    Parameters
    ----------
    spec : StudySpec
        The study.
    chunk : Chunk
        Scenarios of one parameter set.
    """
    ids = chunk.scenarios
    values = [spec.values(i) for i in ids]
    p = spec.parameter_set(values[0])
    n, width = len(ids), max(1, spec.max_kicks)
    x0 = np.tile(dynamics.equilibrium(p.body).state, (n, 1))
    schedules, errors = [], [""] * n
    key = spec.parameter_set_key(values[0])
    for j, v in enumerate(values):
        if spec.parameter_set_key(v) != key:
            raise RuntimeError(f"chunk {chunk.index} mixes parameter sets")
        try:
            x0[j] = spec.initial_state(v, p)
            schedules.append(
                kick_schedule(spec.kick_protocol(v), spec.settings.seed, spec.draw_index(ids[j]))
            )
        except ValueError as err:  # a draw the spec could not rule out, e.g. an unreachable COM_x
            errors[j] = str(err)
            schedules.append(np.zeros((0, 4)))
    kicks = stack_kicks(schedules, width)
    table = pd.DataFrame({SCENARIO: np.array(ids, dtype=np.int64), CHUNK: chunk.index})
    labels = [spec.labels(v) for v in values]
    for path in spec.swept_paths:
        table[path] = [row[path] for row in labels]
    for name, column in {**initial_columns(x0, p.body), **kick_columns(kicks, spec.max_kicks)}.items():
        table[name] = column
    bad = np.array([bool(e) for e in errors])
    for name in initial_columns(x0[:1], p.body):
        table.loc[bad, name] = np.nan
    # The blocks hold keys as float parameters, exact below 2^53 (systems.sensorimotor.noise_keyed).
    keys = np.array([(spec.settings.seed % 2**53, spec.draw_index(i)) for i in ids], dtype=np.int64)
    return ScenarioInputs(table, p, x0, np.nan_to_num(kicks, nan=0.0), last_kick_start(kicks), errors, keys)


def _simulate(
    sim: BatchSimulator,
    x0: np.ndarray,
    kicks: np.ndarray,
    record: list[int] | None = None,
    record_period: float | None = None,
    noise_keys: np.ndarray | None = None,
) -> tuple[pd.DataFrame | None, list[str], dict[int, pd.DataFrame]]:
    """Metrics of rows (None if every row failed), an error message per row ("" if none), trajectories.

    A diverging scenario is the simulator's to record as fallen; this only
    catches what it raises, and then splits the rows until each failing one
    stands alone, so one bad scenario cannot take its chunk with it (the
    trajectories of a chunk that had to be split are not kept).
    """
    try:
        result = sim.run(x0, kicks, record=record or (), record_period=record_period, noise_keys=noise_keys)
        return result.metrics.reset_index(drop=True), [""] * len(x0), result.trajectories
    except Exception as err:  # isolated below, then recorded per scenario
        if len(x0) == 1:
            return None, [f"{type(err).__name__}: {err}"], {}
    h = len(x0) // 2
    keys = (None, None) if noise_keys is None else (noise_keys[:h], noise_keys[h:])
    (m1, e1, _) = _simulate(sim, x0[:h], kicks[:h], noise_keys=keys[0])
    (m2, e2, _) = _simulate(sim, x0[h:], kicks[h:], noise_keys=keys[1])
    if m1 is None and m2 is None:
        return None, e1 + e2, {}
    columns = (m1 if m1 is not None else m2).columns
    parts = [
        m if m is not None else pd.DataFrame(index=range(n), columns=columns)
        for m, n in ((m1, h), (m2, len(x0) - h))
    ]
    return pd.concat(parts, ignore_index=True), e1 + e2, {}


def run_chunk(spec: Any, chunk: Chunk) -> ChunkResult:
    """Simulate one chunk on this process's simulator for its parameter set; one row per scenario.

    Parameters
    ----------
    spec : StudySpec
        The study.
    chunk : Chunk
        Scenarios of one parameter set.
    """
    start = time.perf_counter()
    inputs = scenario_inputs(spec, chunk)
    ok = [j for j, e in enumerate(inputs.errors) if not e]
    errors = list(inputs.errors)
    table = inputs.table
    trajectories: list[tuple[int, pd.DataFrame]] = []
    if ok:
        try:
            sim, lock = simulator_for(inputs.parameters, chunk.batch_size, spec.max_kicks)
        except SystemExit as err:  # Drake's Riccati solver aborts so; the executors catch Exception
            raise RuntimeError(f"the closed loop could not be built for this parameter set: {err}") from None
        wanted = set(spec.record.scenarios)
        record = [k for k, j in enumerate(ok) if chunk.scenarios[j] in wanted]
        with lock:
            metrics, run_errors, recorded = _simulate(
                sim, inputs.x0[ok], inputs.kicks[ok], record, spec.record.period, inputs.noise_keys[ok]
            )
        for k, frame in recorded.items():
            scenario = chunk.scenarios[ok[k]]
            frame.attrs["scenario"] = scenario
            trajectories.append((scenario, frame))
        if metrics is not None:
            metrics["reentry_case1_after_last_kick"] = reentry_case1_after_last_kick(
                metrics, inputs.last_kick[ok]
            )
            metrics.index = ok
            table = table.join(metrics)
        for k, j in enumerate(ok):
            errors[j] = run_errors[k] and f"simulation failed: {run_errors[k]}"
    return worker_result(
        with_errors(table, errors),
        time.perf_counter() - start,
        trajectories=trajectories,
        body=inputs.parameters.body,
    )


def error_result(spec: Any, chunk: Chunk, message: str) -> ChunkResult:
    """Error rows for every scenario of a chunk that could not be run, its inputs kept where they rebuild.

    Parameters
    ----------
    spec : StudySpec
        The study.
    chunk : Chunk
        The chunk that failed.
    message : str
        Why, one line.
    """
    try:
        table = scenario_inputs(spec, chunk).table
    except Exception:  # the chunk's scenarios cannot even be rebuilt: ids alone
        table = pd.DataFrame({SCENARIO: np.array(chunk.scenarios, dtype=np.int64), CHUNK: chunk.index})
    return ChunkResult(frame=with_errors(table, [message] * len(table)))


class SimulationKind:
    """Closed-loop simulations: one run per scenario (see the module docstring).

    Attributes
    ----------
    name : str
        "simulation".
    reads : tuple of str
        The spec tables only this kind reads.
    refuses : mapping of str to str
        Spec tables this kind refuses, with the reason (none).
    side_tables : tuple of str
        Tables written besides results.parquet (none).
    simulates : bool
        True: each scenario integrates the closed loop over the horizon.
    parameter_table : str or None
        None: its parameters are the shared tables, no table of its own.
    """

    name = "simulation"
    reads = ("initial", "kicks", "record")
    refuses = MappingProxyType({})
    side_tables: tuple[str, ...] = ()
    simulates = True
    parameter_table: str | None = None

    def validate(
        self, spec: Any, parameter_sets: list[Any], scenario_values: list[dict[str, Any]]
    ) -> list[str]:
        """What stops this spec from running, one line each naming the file and key ([] if nothing).

        Every initial state is built (an unreachable or singular one is the
        spec's own error, its lines collected here); the kicks must act inside
        the horizon and on whole control periods; recorded scenarios must exist.

        Parameters
        ----------
        spec : StudySpec
            The study.
        parameter_sets : list of ParameterSet
            The parameter sets to check.
        scenario_values : list of dict
            Values of the scenario axes to check with each.
        """
        source, problems = spec.source, []
        for p in parameter_sets:
            for values in scenario_values:
                try:
                    spec.initial_state(values, p)
                    kicks = spec.kick_protocol(values)
                except InputError as err:  # the spec's error, naming file and key
                    problems += str(err).splitlines()
                    continue
                if kicks.count and kicks.window > p.horizon + 1e-12:
                    problems.append(
                        f"{source}: kicks.window = {kicks.window!r}: must be <= horizon = {p.horizon!r} "
                        "(a kick after the horizon never acts)"
                    )
                if kicks.count and kicks.duration < p.controller.control_period - 1e-12:
                    problems.append(
                        f"{source}: kicks.duration = {kicks.duration!r}: must be >= controller.control_period"
                        f" = {p.controller.control_period!r} (kicks act on whole control periods)"
                    )
        too_big = [i for i in spec.record.scenarios if i >= spec.n_scenarios]
        if too_big:
            problems.append(
                f"{source}: record.scenarios = {too_big}: the study has scenarios 0..{spec.n_scenarios - 1}"
            )
        return list(dict.fromkeys(problems))

    def run_chunk(self, spec: Any, chunk: Chunk) -> ChunkResult:
        """``run_chunk(spec, chunk)``: see there."""
        return run_chunk(spec, chunk)

    def error_result(self, spec: Any, chunk: Chunk, message: str) -> ChunkResult:
        """``error_result(spec, chunk, message)``: see there."""
        return error_result(spec, chunk, message)

    def counts(self, table: pd.DataFrame) -> dict[str, Any]:
        """Outcomes: stabilized, fallen (with the fall reasons), standing but not stabilized.

        Parameters
        ----------
        table : DataFrame
            The assembled results; error rows count in none of these.
        """
        error = table[ERROR] != ""
        fallen = (
            table["fallen"].fillna(False).astype(bool)
            if "fallen" in table
            else pd.Series(False, index=table.index)
        )
        reasons = Counter(table.loc[fallen & ~error, "fall_reason"]) if "fall_reason" in table else Counter()
        return {
            "stabilized": int(table["stabilized"].sum()),
            "fallen": int((fallen & ~error).sum()),
            "not_stabilized": int((~table["stabilized"] & ~fallen & ~error).sum()),
            "fall_reasons": {str(k): int(v) for k, v in reasons.items()},
        }

    def summary(self, counts: dict[str, Any]) -> str:
        """The outcome part of the run's summary line.

        Parameters
        ----------
        counts : dict
            The study's counts (``counts`` and ``errors``).
        """
        reasons = ", ".join(f"{k} {v}" for k, v in sorted(counts["fall_reasons"].items()))
        return (
            f"{counts['stabilized']} stabilized, "
            f"{counts['fallen']} fallen{f' ({reasons})' if reasons else ''}, "
            f"{counts['not_stabilized']} standing but not stabilized, {counts['errors']} errors."
        )


#: The simulation kind.
SIMULATION = SimulationKind()
