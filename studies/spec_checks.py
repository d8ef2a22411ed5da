"""The checks of a whole study spec before anything runs, every problem gathered into one report.

The size of the study (``spec_bounds``) first, from the grid sizes alone;
then every parameter set and initial state the spec can produce (or each
axis on its own when there are too many combinations), with the checks that
tie fields of several tables together: the horizon a whole number of control
periods, the stabilization window inside the horizon; and what the study's
kind checks itself (``studies.kinds``: for a simulation the initial states,
the kicks and the recorded scenarios; for the recoverable set every edge
search and the joint ranges). For a kind that simulates (``StudyKind.simulates``)
each distinct controller design is built (``spec_design``) and the initial
states are checked against the joint ranges (``spec_ranges``).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

from logbalance.plants import dynamics
from logbalance.studies.kinds import KIND_TABLES, study_kind
from logbalance.studies.scenarios import Distribution, Grid
from logbalance.studies.spec_bounds import control_periods_problem, scenarios_problem
from logbalance.studies.spec_design import DesignCheck
from logbalance.studies.spec_errors import Problems
from logbalance.studies.spec_ranges import check_initial_ranges, checks_every_scenario
from logbalance.studies.spec_tables import PARAMETER_SET_KEYS, ParameterSet, section
from logbalance.studies.study_spec import StudySpec
from logbalance.systems.torque_controller.controller_params import ControllerParams

#: Validate every combination of grid values up to this many; beyond, each axis on its own.
MAX_COMBINATIONS_CHECKED = 4096
#: Relative tolerance of "the horizon is a whole number of control periods".
PERIOD_TOLERANCE = 1e-9


def combinations(axes: list[Grid | Distribution]) -> list[dict[str, Any]]:
    """Values to validate: every combination of the axes, or each axis alone when there are too many.

    Parameters
    ----------
    axes : list of Grid or Distribution
        Grid axes (all their values) and distributions (their typical value).
    """
    choices = [s.values if isinstance(s, Grid) else (s.typical(),) for s in axes]
    if math.prod(len(c) for c in choices) <= MAX_COMBINATIONS_CHECKED:
        return [
            dict(zip((s.path for s in axes), combo, strict=True)) for combo in itertools.product(*choices)
        ]
    base = {s.path: c[0] for s, c in zip(axes, choices, strict=True)}
    return [{**base, s.path: v} for s, c in zip(axes, choices, strict=True) for v in c]


def check_kind(spec: StudySpec, problems: Problems) -> None:
    """Refuse a table the study's kind would silently ignore (``studies.kinds``: what each kind reads).

    Parameters
    ----------
    spec : StudySpec
        The study.
    problems : Problems
        Where each problem is recorded.
    """
    kind = spec.settings.kind
    for other, names in KIND_TABLES.items():
        for name in names:
            if other != kind and name in spec.data and name not in study_kind(kind).reads:
                problems.add(f'{spec.source}: [{name}]: only a kind = "{other}" study reads it, not "{kind}"')
    for name, reason in study_kind(kind).refuses.items():
        if name in spec.data:
            problems.add(f'{spec.source}: [{name}]: a kind = "{kind}" study {reason}')


def check_size(spec: StudySpec, problems: Problems) -> bool:
    """Refuse a study over MAX_SCENARIOS scenarios or MAX_CONTROL_PERIODS control periods; True if refused.

    Parameters
    ----------
    spec : StudySpec
        The study (its grids already within the size of one axis).
    problems : Problems
        Where each problem is recorded.
    """
    too_many = scenarios_problem([len(g.values) for g in spec.grids], spec.settings.runs)
    if too_many:
        problems.add(f"{spec.source}: {too_many}")
        return True
    if not study_kind(spec.settings.kind).simulates:
        return False
    horizons = _values_of(spec, "horizon", spec.settings.horizon)
    periods = _values_of(spec, "controller.control_period", ControllerParams.control_period)
    positive = [p for p in periods if isinstance(p, float) and p > 0]
    if positive and all(isinstance(h, float) and math.isfinite(h) for h in horizons):
        too_costly = control_periods_problem(spec.n_scenarios, max(horizons), min(positive))
        if too_costly:
            problems.add(f"{spec.source}: {too_costly}")
            return True
    return False


def _values_of(spec: StudySpec, path: str, default: Any) -> list[Any]:
    """Every value a key path takes in the study (a grid's values, a fixed value, a typical draw)."""
    for s in spec.swept:
        if s.path == path:
            return list(s.values) if isinstance(s, Grid) else [s.typical()]
    return [spec.fixed.get(path, default)]


def check_parameter_set(spec: StudySpec, p: ParameterSet, problems: Problems) -> bool:
    """The checks that tie a parameter set's tables to its horizon; False if its body has no equilibrium.

    Parameters
    ----------
    spec : StudySpec
        The study (its file names the messages).
    p : ParameterSet
        One parameter set it produces.
    problems : Problems
        Where each problem is recorded.
    """
    source = spec.source
    balanced = True
    try:
        dynamics.equilibrium(p.body)
    except ValueError as err:
        problems.add(f"{source}: body: {err}")
        balanced = False
    check_twin(spec, p, problems)
    if not study_kind(spec.settings.kind).simulates:
        return balanced
    period = p.controller.control_period
    periods = p.horizon / period
    if abs(periods - round(periods)) > PERIOD_TOLERANCE * periods:
        problems.add(
            f"{source}: controller.control_period = {period!r}: must divide horizon = {p.horizon!r} "
            f"into whole periods (it gives {periods:.6g})"
        )
    if p.stabilization.window > p.horizon:
        problems.add(
            f"{source}: stabilization.window = {p.stabilization.window!r}: must be <= horizon = "
            f"{p.horizon!r} (the final window lies inside the simulated time)"
        )
    return balanced


def check_twin(spec: StudySpec, p: ParameterSet, problems: Problems) -> None:
    """Refuse the twin where it cannot run: a kind that does not simulate, the muscle loop, or a control
    period that is not a whole number of the twin's time steps.

    Parameters
    ----------
    spec : StudySpec
        The study (its file names the messages).
    p : ParameterSet
        One parameter set it produces.
    problems : Problems
        Where each problem is recorded.
    """
    if p.twin is None:
        return
    source, kind = spec.source, spec.settings.kind
    if not study_kind(kind).simulates:
        problems.add(f'{source}: plant.model = "multibody": a kind = "{kind}" study runs no closed loop')
        return
    if p.muscles.enabled:
        problems.add(f'{source}: plant.model = "multibody": cannot be combined with muscles.enabled = true')
    period, step = p.controller.control_period, p.twin.time_step
    steps = period / step
    if abs(steps - round(steps)) > PERIOD_TOLERANCE * steps or round(steps) < 1:
        problems.add(
            f"{source}: twin.time_step = {step!r}: must divide controller.control_period = {period!r} "
            f"into whole steps (it gives {steps:.6g})"
        )


def validate(spec: StudySpec, problems: Problems, *, allow_large: bool = False) -> list[str]:
    """Check the study's size, then build every parameter set, controller design and initial state.

    Returns the warnings, one line each: what lets the study run but spoils
    some of its scenarios (initial states outside the joint ranges).

    Parameters
    ----------
    spec : StudySpec
        The study.
    problems : Problems
        Where each problem is recorded.
    allow_large : bool
        Skip the size limits (``check_size``).
    """
    check_kind(spec, problems)
    if not allow_large and check_size(spec, problems):
        return []  # a study too large is not worth building point by point
    kind = study_kind(spec.settings.kind)
    pset_axes = [s for s in spec.swept if section(s.path) in PARAMETER_SET_KEYS]
    scenario_axes = [s for s in spec.swept if section(s.path) not in PARAMETER_SET_KEYS]
    psets, balanced = [], []
    for values in combinations(pset_axes):
        p = spec.parameter_set(values, problems)
        if p is not None:
            if check_parameter_set(spec, p, problems):
                balanced.append(p)
            psets.append(p)
    if kind.simulates:
        for line in DesignCheck(spec.source).problems(balanced):
            problems.add(line)
    scenario_values = combinations(scenario_axes)
    if len(psets) * len(scenario_values) > MAX_COMBINATIONS_CHECKED:
        psets = psets[:1]
    for line in kind.validate(spec, psets, scenario_values):
        problems.add(line)
    if not kind.simulates:
        return []
    exhaustive = checks_every_scenario(spec, MAX_COMBINATIONS_CHECKED)
    ranges = check_initial_ranges(spec, psets, scenario_values, exhaustive=exhaustive)
    for line in ranges.problems:
        problems.add(line)
    return ranges.warnings
