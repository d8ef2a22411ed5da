"""The controllers' designs of a study's parameter sets, built when the spec is checked, not in a chunk.

What a closed-loop simulator of one parameter set computes before its first
step can fail for the whole set: the switched controller's LQR gains
(``systems.torque_controller.design_models.lqr_gains``: the reduced models'
continuous Riccati equations, and for Case 1's "inner_loop" design the
zero-order-hold discretization of the linearized loop and its discrete
Riccati equation) and, where muscles drive the plant, the muscle
controller's (its hip LQR on the linearized hip with muscles, and the Case 1
planner's pendulum design). A Riccati equation without a stabilizing
solution aborts inside Drake (``SystemExit`` from a failed condition, or a
``RuntimeError``); a gain may also come out non-finite. Built here, once per
distinct design (body, controller, muscles), such a failure is one line of
the spec's report, naming the set by the keys where it differs from the
defaults (a failing Riccati solve cannot point at one key), before any chunk
runs. Only the gains are computed, not the diagram.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any

import numpy as np

from logbalance.studies.spec_tables import PRESETS, SECTIONS, ParameterSet
from logbalance.systems.loop.muscle_closed_loop import muscle_controller_gains
from logbalance.systems.torque_controller.design_models import lqr_gains

#: The parameter-set tables a controller's design reads.
DESIGN_TABLES = ("body", "controller", "muscles")
#: The most distinct designs built per spec (about 15 ms each); beyond, an evenly spaced subset
#: (first and last included), and a set left out fails as the error rows of its chunks.
MAX_DESIGNS_CHECKED = 100
#: What a failed design raises: Drake's failed conditions (SystemExit), its RuntimeErrors, and
#: numpy's and scipy's errors on non-finite or singular matrices.
DESIGN_FAILURES = (SystemExit, RuntimeError, ArithmeticError, ValueError)


def design_gains(p: ParameterSet) -> list[np.ndarray]:
    """Every gain the closed loop of ``p`` is built with (the switched or the muscle controller's).

    Raises what the design raises (``DESIGN_FAILURES``).

    Parameters
    ----------
    p : ParameterSet
        The parameter set.
    """
    if not p.muscles.enabled or p.muscles.layers == "switched":
        gains = lqr_gains(p.body, p.controller)
        return [gains.case1, gains.case2, gains.case3]
    return muscle_controller_gains(p.body, p.controller, p.muscles)


def _drake_reason(err: BaseException) -> str:
    """The first line of a design's failure, without Drake's "Failure at <file>:<line> in " prefix."""
    lines = str(err).strip().splitlines() or [type(err).__name__]
    return re.sub(r"^Failure at \S+ in ", "", lines[0])


def design_problem(p: ParameterSet) -> str | None:
    """Why the controller of ``p`` cannot be designed (one line, no file or key), or None.

    Parameters
    ----------
    p : ParameterSet
        The parameter set.
    """
    try:
        gains = design_gains(p)
    except DESIGN_FAILURES as err:
        return f"{type(err).__name__}: {_drake_reason(err)}"
    if not all(np.all(np.isfinite(k)) for k in gains):
        return "a gain is not finite"
    return None


def _label(value: Any) -> str:
    for presets in PRESETS.values():
        for name, preset in presets.items():
            if preset is value or (type(preset) is type(value) and preset == value):
                return f'"{name}"'
    return repr(value)


def _differences(value: Any, default: Any, path: str) -> list[str]:
    """Key paths (with values) where ``value`` differs from ``default``, through nested dataclasses."""
    if is_dataclass(value) and type(value) is type(default):
        out = []
        for f in fields(value):
            out += _differences(getattr(value, f.name), getattr(default, f.name), f"{path}.{f.name}")
        return out
    try:
        same = bool(np.all(value == default)) and np.shape(value) == np.shape(default)
    except (TypeError, ValueError):
        same = value is default
    return [] if same else [f"{path} = {_label(value)}"]


def differing_keys(p: ParameterSet) -> list[str]:
    """The keys of the design's tables where ``p`` differs from the defaults, as "path = value".

    Parameters
    ----------
    p : ParameterSet
        The parameter set.
    """
    out = []
    for name in DESIGN_TABLES:
        value = getattr(p, name)
        if name == "muscles" and not value.enabled:
            continue
        out += _differences(value, SECTIONS[name](), name)
    return out


def _spaced(items: list[Any], most: int) -> list[Any]:
    """At most ``most`` of ``items``, evenly spaced, the first and the last included."""
    if len(items) <= most:
        return items
    picks = np.unique(np.linspace(0, len(items) - 1, most).round().astype(int))
    return [items[i] for i in picks]


@dataclass
class DesignCheck:
    """The designs of one spec's parameter sets, each distinct design built once.

    Attributes
    ----------
    source : str
        The spec's file name in messages.
    built : dict
        Each design tried so far, by (body, controller, muscles): its problem, or None.
    """

    source: str
    built: dict[tuple, str | None] = field(default_factory=dict)

    def problems(self, parameter_sets: list[ParameterSet]) -> list[str]:
        """One line per parameter set whose controller cannot be designed, each naming the file and keys.

        At most MAX_DESIGNS_CHECKED distinct designs are built.

        Parameters
        ----------
        parameter_sets : list of ParameterSet
            The study's parameter sets.
        """
        distinct: dict[tuple, ParameterSet] = {}
        for p in parameter_sets:
            distinct.setdefault((p.body, p.controller, p.muscles if p.muscles.enabled else None), p)
        lines = []
        for key, p in _spaced(list(distinct.items()), MAX_DESIGNS_CHECKED):
            if key not in self.built:
                self.built[key] = design_problem(p)
            reason = self.built[key]
            if reason is None:
                continue
            keys = ", ".join(differing_keys(p)) or "the defaults"
            lines.append(
                f"{self.source}: {keys}: the controller's gains cannot be designed for this parameter set "
                f"(named by its keys that differ from the defaults): {reason}"
            )
        return lines
