"""Initial states outside the joint ranges, found when the spec is checked.

The fall test (``systems.loop.fall_monitor.fall_reason``) counts a run as
fallen at the first sample where a joint (``plants.human_limits.JOINT_ROWS``
of ``criteria.joint_ranges``: ankle dorsiflexion and plantarflexion, hip
extension and flexion) lies beyond its range, so a scenario that starts
there falls at t = 0. A study in which only some scenarios start outside
(a sweep reaching past the ranges) still runs, with one warning line naming
the initial-condition keys and the range; a study in which every scenario
starts outside measures nothing and is refused. "Every" is claimed only when
every scenario was checked (no distribution drawn, every grid combination
built); otherwise it is a warning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from logbalance.plants.human_limits import JOINT_LIMIT_NAMES, JOINT_ROWS, JointRanges
from logbalance.plants.validation import InputError
from logbalance.studies.scenarios import Grid
from logbalance.studies.spec_tables import ParameterSet, section
from logbalance.studies.study_spec import StudySpec

#: The names of the ``JointRanges.linear_bounds`` rows in ``JOINT_ROWS``, in order.
JOINT_NAMES = JOINT_LIMIT_NAMES[1:]


def joints_outside(q: np.ndarray, ranges: JointRanges) -> list[str]:
    """The joint limits (``JOINT_NAMES``) a posture exceeds, as the fall test judges them ([] if none).

    Parameters
    ----------
    q : array (3,)
        The posture (theta, alpha, beta) [rad].
    ranges : JointRanges
        The ranges.
    """
    a, ub = ranges.linear_bounds()
    excess = a[JOINT_ROWS] @ np.asarray(q, dtype=float) - ub[JOINT_ROWS]
    return [name for name, e in zip(JOINT_NAMES, excess, strict=True) if e > 0]


@dataclass
class RangeFindings:
    """What the check of the initial states against the joint ranges found.

    Attributes
    ----------
    problems : list of str
        The refusal (every scenario starts outside), one line, or none.
    warnings : list of str
        The warning (some scenarios start outside), one line, or none.
    """

    problems: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def _fmt(value: Any) -> str:
    return f'"{value}"' if isinstance(value, str) else f"{value!r}"


def _keys(spec: StudySpec, outside: list[dict[str, Any]]) -> str:
    """The initial-condition keys the spec gives, with the values of the scenarios outside."""
    parts = [f"{path} = {_fmt(v)}" for path, v in spec.fixed.items() if section(path) == "initial"]
    for s in spec.swept:
        if section(s.path) != "initial":
            continue
        values = sorted({v[s.path] for v in outside if s.path in v})
        if not values:
            continue
        shown = _fmt(values[0]) if len(values) == 1 else f"{values[0]!r} to {values[-1]!r}"
        parts.append(f"{s.path} = {shown}")
    return ", ".join(parts) or "initial (its defaults)"


def check_initial_ranges(
    spec: StudySpec,
    parameter_sets: list[ParameterSet],
    scenario_values: list[dict[str, Any]],
    *,
    exhaustive: bool,
) -> RangeFindings:
    """The initial states outside their parameter set's joint ranges: a refusal if all are, else a warning.

    Initial states that cannot be built are left to the study kind's own
    check, which names them.

    Parameters
    ----------
    spec : StudySpec
        The study.
    parameter_sets : list of ParameterSet
        The parameter sets to check (those with ``criteria.joint_ranges`` None are skipped).
    scenario_values : list of dict
        Values of the scenario axes to check with each.
    exhaustive : bool
        Whether these are every scenario of the study (then "all outside" is a refusal).
    """
    checked, outside, limits = 0, [], {}
    for p in parameter_sets:
        ranges = p.criteria.joint_ranges
        if ranges is None:
            continue
        for values in scenario_values:
            try:
                x0 = spec.initial_state(values, p)
            except InputError:
                continue
            checked += 1
            names = joints_outside(x0[:3], ranges)
            if names:
                outside.append(values)
                for name in names:
                    limits.setdefault(name, getattr(ranges, name))
    findings = RangeFindings()
    if not outside:
        return findings
    bounds = ", ".join(
        f"criteria.joint_ranges.{name} = {v:.4g} rad ({math.degrees(v):.4g} deg)"
        for name, v in limits.items()
    )
    keys = _keys(spec, outside)
    if exhaustive and len(outside) == checked:
        findings.problems.append(
            f"{spec.source}: {keys}: every scenario starts outside the joint range {bounds}, "
            "so every run falls at t = 0; change initial.* or criteria.joint_ranges"
        )
    else:
        findings.warnings.append(
            f"{spec.source}: warning: {keys}: {len(outside)} of the {checked} initial states checked start "
            f"outside the joint range {bounds}; those runs fall at t = 0"
        )
    return findings


def checks_every_scenario(spec: StudySpec, most: int) -> bool:
    """Whether checking every grid combination (at most ``most``) covers every scenario: no draws.

    Parameters
    ----------
    spec : StudySpec
        The study.
    most : int
        The most combinations the spec check builds.
    """
    return not spec.draws and math.prod(len(s.values) for s in spec.swept if isinstance(s, Grid)) <= most
