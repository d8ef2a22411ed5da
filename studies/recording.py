"""Trajectories of chosen outcomes: ``logbalance run SPEC --out DIR --record N``.

After a study has run, the first N stabilized and the first N fallen scenarios
(by scenario id) are simulated again, recording, and written with the
trajectories the spec itself asked for into DIR/trajectories.mcap, with a
Foxglove layout for its first scenario beside it
(``results.foxglove_layout.write_layout``). A scenario
is fully determined by the spec and its id, and its numbers do not depend on
its batch, so the rerun is the same run.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from logbalance.plants.validation import InputError
from logbalance.results.foxglove_layout import write_layout
from logbalance.results.mcap_log import read_mcap, write_mcap
from logbalance.results.study_files import RESULTS, TRAJECTORIES
from logbalance.studies.chunk import MIN_BATCH_SIZE, Chunk
from logbalance.studies.runner import plan_chunks
from logbalance.studies.simulation_study import scenario_inputs, simulator_for
from logbalance.studies.spec import StudySpec


def chosen_scenarios(results: pd.DataFrame, n: int) -> list[int]:
    """Ids of the first n stabilized and the first n fallen scenarios, ascending.

    Parameters
    ----------
    results : DataFrame
        A simulation study's results.
    n : int
        How many of each outcome.
    """
    ordered = results.sort_values("scenario")
    stabilized = ordered.loc[ordered["stabilized"].astype(bool), "scenario"].head(n)
    fallen = ordered.loc[ordered["fallen"].fillna(False).astype(bool), "scenario"].head(n)
    return sorted({int(i) for i in (*stabilized, *fallen)})


def record_outcomes(spec: StudySpec, out: str | Path, n: int) -> Path | None:
    """Record the trajectories of chosen_scenarios(DIR/results.parquet, n) into DIR/trajectories.mcap.

    Its Foxglove layout, for the log's first scenario, goes beside it.

    Parameters
    ----------
    spec : StudySpec
        The simulation study that ran into ``out``.
    out : path-like
        Its study directory.
    n : int
        How many stabilized and how many fallen scenarios, >= 1.

    Returns
    -------
    Path or None
        The log's path, or None when no scenario qualifies.
    """
    if n < 1:
        raise InputError(f"--record {n}: must be at least 1")
    out = Path(out)
    wanted = set(chosen_scenarios(pd.read_parquet(out / RESULTS), n))
    if not wanted:
        return None
    frames, bodies = {}, set()
    for chunk in plan_chunks(spec):
        ids = tuple(i for i in chunk.scenarios if i in wanted)
        if not ids:
            continue
        sub = Chunk(index=chunk.index, scenarios=ids, batch_size=max(MIN_BATCH_SIZE, len(ids)))
        inputs = scenario_inputs(spec, sub)
        sim, lock = simulator_for(inputs.parameters, sub.batch_size, spec.max_kicks)
        with lock:
            run = sim.run(inputs.x0, inputs.kicks, record=range(len(ids)), record_period=spec.record.period)
        for k, scenario in enumerate(ids):
            run.trajectories[k].attrs["scenario"] = scenario
            frames[scenario] = run.trajectories[k]
        bodies.add(inputs.parameters.body)
    if len(bodies) > 1:
        raise InputError(
            "--record: the chosen scenarios ran with different bodies; one MCAP log holds one body"
        )
    (body,) = bodies
    path = out / TRAJECTORIES
    if path.is_file():  # keep what the spec recorded
        for frame in read_mcap(path):
            frames.setdefault(int(frame.attrs["scenario"]), frame)
    write_mcap(path, [frames[i] for i in sorted(frames)], body)
    write_layout(path, min(frames))
    return path
