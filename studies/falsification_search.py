"""One CMA-ES search for failing kicks: each generation one batch of closed-loop runs, every candidate kept.

CMA-ES (the ``cma`` package) moves a population over the unit cube of
``analysis.kick_search``, bounded by cma's ``BoundTransform`` (the
``bounds`` option: every candidate it hands out lies in [0, 1]^(3K), and the
kick schedules decoded from it inside the protocol's bounds). Each
generation's candidates are decoded into kick schedules and simulated as
one batch (``evaluate``); their results give each run's survival margin
and objective (``analysis.failure_margin``), which CMA-ES is told.

Reproducible: the search's random numbers come from its own seed
(``search_seed``: the study's seed and the scenario's index), and cma,
which draws from numpy's global generator, draws inside a context that
holds that generator's state for this search alone, so nothing else in the
process moves it and the search moves nothing else.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import cma
import numpy as np
import pandas as pd

from logbalance.analysis.failure_margin import (
    failed,
    smallest_impulse_objective,
    worst_timing_objective,
)
from logbalance.analysis.kick_search import KickBox, given_impulse_kicks, smallest_impulse_kicks
from logbalance.plants.validity import MARGIN_COLUMNS
from logbalance.results.kick_impulse import impulse
from logbalance.studies.falsification_params import Falsification
from logbalance.studies.scenarios import kick_columns

#: The verdict's columns copied from a run's results into the trace, with what its survival margin reads.
VERDICT_COLUMNS = (
    "success",
    "valid",
    "stabilized",
    "fallen",
    "fall_reason",
    "first_violation",
    *MARGIN_COLUMNS,
    "window_max_com_x",
    "window_max_beta_tilde",
    "early_max_com_x",
    "late_max_com_x",
)


def search_seed(seed: int, index: int) -> int:
    """cma's seed of scenario ``index`` of a study of ``seed``: an integer in [1, 2^31 - 1).

    Parameters
    ----------
    seed : int
        The study's seed.
    index : int
        The scenario's id.
    """
    state = np.random.SeedSequence([seed, index, zlib.crc32(b"falsification")]).generate_state(1)[0]
    return int(state) % (2**31 - 2) + 1


class IsolatedRandom:
    """numpy's global generator state of one search, swapped in only while cma draws.

    Parameters
    ----------
    seed : int
        The state's seed (``search_seed``).
    """

    def __init__(self, seed: int):
        saved = np.random.get_state()  # noqa: NPY002 (cma draws from it)
        np.random.seed(seed)  # noqa: NPY002 (cma draws from it)
        self._state = np.random.get_state()  # noqa: NPY002 (cma draws from it)
        np.random.set_state(saved)  # noqa: NPY002 (cma draws from it)

    @contextmanager
    def active(self) -> Iterator[None]:
        """Within: numpy's global generator is this search's; after: the process's again."""
        saved = np.random.get_state()  # noqa: NPY002 (cma draws from it)
        np.random.set_state(self._state)  # noqa: NPY002 (cma draws from it)
        try:
            yield
        finally:
            self._state = np.random.get_state()  # noqa: NPY002 (cma draws from it)
            np.random.set_state(saved)  # noqa: NPY002 (cma draws from it)


@dataclass
class SearchOutcome:
    """A finished search: every candidate, and the best one.

    Attributes
    ----------
    trace : DataFrame
        One row per candidate: generation, candidate, simulations (runs so
        far, this one included), objective, survival_margin, impulse [N s],
        VERDICT_COLUMNS, the kick columns and the point x0.. of the unit cube.
    best : dict
        The best candidate's trace row (``best_row``).
    stop : str
        Why the search ended: "generations", "failure", or cma's stop criteria.
    """

    trace: pd.DataFrame
    best: dict[str, Any]
    stop: str


def decode(params: Falsification, box: KickBox, x: np.ndarray) -> np.ndarray:
    """(n, K, 4) kick schedules of (n, 3K) points of the unit cube for the search ``params.search``.

    Parameters
    ----------
    params : Falsification
        The search.
    box : KickBox
        Its bounds (``Falsification.box``).
    x : array (n, 3K)
        Points of the unit cube.
    """
    if params.search == "worst_timing":
        return given_impulse_kicks(box, x, float(params.impulse or 0.0))
    return smallest_impulse_kicks(box, x)


def run_search(
    params: Falsification,
    box: KickBox,
    seed: int,
    evaluate: Callable[[np.ndarray], pd.DataFrame],
    margin_of: Callable[[pd.DataFrame], np.ndarray],
) -> SearchOutcome:
    """Run one CMA-ES search of ``params.generations`` generations at most.

    Parameters
    ----------
    params : Falsification
        The search and its settings.
    box : KickBox
        Its bounds.
    seed : int
        cma's seed (``search_seed``), >= 1.
    evaluate : callable
        (population, K, 4) kicks -> results rows, one per schedule, in order
        (``success``, the verdict's columns, the margins the survival margin reads).
    margin_of : callable
        Results rows -> (n,) survival margins (``analysis.failure_margin.survival_margin``).
    """
    rng = IsolatedRandom(seed)
    options = {
        "bounds": [0.0, 1.0],
        "popsize": params.population,
        "seed": seed,
        "maxiter": params.generations,
        "verbose": -9,
    }
    with rng.active():
        es = cma.CMAEvolutionStrategy(np.full(box.dimension, 0.5), params.sigma0, options)
    parts, stop = [], "generations"
    for generation in range(params.generations):
        with rng.active():
            candidates = es.ask()
        x = np.array(candidates)
        kicks = decode(params, box, x)
        rows = evaluate(kicks).reset_index(drop=True)
        margin = margin_of(rows)
        total = impulse(kicks)
        if params.search == "worst_timing":
            objective = worst_timing_objective(margin)
        else:
            objective = smallest_impulse_objective(total, margin, params.penalty)
        with rng.active():
            es.tell(candidates, [float(f) for f in objective])
        done = generation * params.population
        part = pd.DataFrame(
            {
                "generation": generation,
                "candidate": np.arange(len(x)),
                "simulations": done + np.arange(1, len(x) + 1),
                "objective": objective,
                "survival_margin": margin,
                "impulse": total,
            }
        )
        for name in VERDICT_COLUMNS:
            part[name] = rows[name].to_numpy()
        for name, column in kick_columns(kicks, box.count).items():
            part[name] = column
        for j in range(box.dimension):
            part[f"x{j}"] = x[:, j]
        parts.append(part)
        if params.search == "worst_timing" and params.stop_on_failure and failed(rows).any():
            stop = "failure"
            break
        with rng.active():
            criteria = es.stop()
        if criteria and generation + 1 < params.generations:
            stop = ", ".join(sorted(k for k in criteria if k != "maxiter")) or "generations"
            break
    trace = pd.concat(parts, ignore_index=True)
    return SearchOutcome(trace, best_row(params, trace), stop)


def best_row(params: Falsification, trace: pd.DataFrame) -> dict[str, Any]:
    """The best candidate of a trace (``SearchOutcome.best``); the earliest among equals.

    A failing candidate if any failed: the one of smallest impulse
    ("smallest_impulse") or of lowest objective ("worst_timing"); else the
    candidate of lowest objective, the nearest to failing.

    Parameters
    ----------
    params : Falsification
        The search.
    trace : DataFrame
        Its candidates (``SearchOutcome.trace``).
    """
    failing = failed(trace)
    pool = trace[failing] if failing.any() else trace
    key = "impulse" if params.search == "smallest_impulse" and failing.any() else "objective"
    return trace.loc[pool[key].idxmin()].to_dict()
