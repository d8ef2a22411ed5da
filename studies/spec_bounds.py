"""How large a study may be before it is refused, and its size computed without building it.

A study's size is its number of scenarios (the product of its grid sizes
times ``runs``) and, for a simulation, the control periods it simulates in
all (scenarios x horizon / control period). Both are computed arithmetically
from the spec, before any grid is built; a study over either limit is refused
unless the caller allows a large study (``logbalance run --allow-large``).
"""

from __future__ import annotations

import math

#: The most scenarios a study may hold unless a large study is allowed.
MAX_SCENARIOS = 10**6
#: The most control periods a simulation study may simulate in all (scenarios x horizon / period)
#: unless a large study is allowed: 25 times the largest shipped study (paper_kicks_mu, 4e7), some
#: hours on two cores.
MAX_CONTROL_PERIODS = 10**9
#: Core-seconds one instance's control period costs in a batched simulation study, for the
#: refusal's estimate (paper_kicks' 10^7 instance-periods take about 280 core-seconds:
#: benchmarks/study_throughput.py measures it on the machine at hand).
CORE_SECONDS_PER_PERIOD = 2.8e-5
#: Relative slack of a range's last point: stop is included when it lies within this many steps.
RANGE_SLACK = 1e-9

ALLOW_LARGE_HINT = "pass --allow-large to run it anyway"


def range_size(start: float, stop: float, step: float) -> int:
    """Points of the range start, start + step, ... up to stop (included within RANGE_SLACK steps).

    Parameters
    ----------
    start, stop : float
        First and last value, finite, stop >= start.
    step : float
        Spacing, finite and > 0.
    """
    return math.floor((stop - start) / step + RANGE_SLACK) + 1


def scenarios_problem(axis_sizes: list[int], runs: int) -> str | None:
    """Why a study of these grid sizes is too large, or None.

    Parameters
    ----------
    axis_sizes : list of int
        The number of values of each grid axis.
    runs : int
        Scenarios per grid point.
    """
    n = math.prod(axis_sizes) * runs
    if n <= MAX_SCENARIOS:
        return None
    sizes = " x ".join(str(s) for s in [*axis_sizes, runs])
    return f"{n:.3g} scenarios ({sizes} runs) is over the limit of {MAX_SCENARIOS:,}; {ALLOW_LARGE_HINT}"


def control_periods_problem(scenarios: int, horizon: float, control_period: float) -> str | None:
    """Why simulating this many scenarios costs too much, or None.

    Parameters
    ----------
    scenarios : int
        Scenarios of the study.
    horizon : float
        Longest simulated time of a scenario [s].
    control_period : float
        Shortest control period [s].
    """
    n = scenarios * horizon / control_period
    if n <= MAX_CONTROL_PERIODS:
        return None
    hours = n * CORE_SECONDS_PER_PERIOD / 3600
    return (
        f"{n:.3g} control periods ({scenarios} scenarios x {horizon:g} s / {control_period:g} s, "
        f"about {hours:.3g} core-hours) is over the limit of {MAX_CONTROL_PERIODS:,}; {ALLOW_LARGE_HINT}"
    )
