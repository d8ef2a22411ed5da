"""How near a run came to failing, as one signed number, and the falsification objectives built on it.

A run *succeeds* when it is stabilized and valid (``plants.validity``). The
verdict is 0/1; a search needs a measure that varies continuously up to the
verdict's edge. The *survival margin* of a run is the smallest of

- the worst margin over the run of each limit of ``NEAR_LIMITS`` (the
  results' ``margin_*`` columns), divided by a scale of its unit: the body's
  weight m g for the friction and normal-force margins [N], half the sole
  (heel + toe) / 2 for the contact's place [m], one radian for the joint
  ranges (``margin_scales`` also scales the torque margins, by half each
  joint's torque range);
- the stabilization's margins, as fractions of its bands: (band - largest
  |COM_x| over the final window) / band, the same for |beta_tilde|, and how
  clearly the window's later half stays below its earlier half (or below
  ``settled``), over the COM band; -1 for a run that fell,

clipped to [-1, 1] and signed by the verdict itself: >= 0 for a success,
<= 0 for a failure, so its sign is never at odds with the ``success``
column.

The torque limits are left out by default: the torque controller's safety
filter clips its command into the same torque box (``plants.validity``), so
a torque margin reaches 0 whenever the command saturates and never goes
below it. It marks the filter at work, not the verdict's edge, and as a
nearness measure it would be 0 for many runs that are far from failing.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from logbalance.plants.body_params import BodyParams
from logbalance.plants.validity import LIMIT_NAMES, MARGIN_COLUMNS, ValidityLimits

#: The margin of the joint ranges is divided by this [rad].
JOINT_RANGE_SCALE = 1.0
#: The limits whose margins measure how near a run came to failing (module docstring: not the torques).
NEAR_LIMITS = ("friction", "normal_force", "contact_on_foot", "joint_range")


def margin_scales(body: BodyParams, limits: ValidityLimits) -> np.ndarray:
    """(6,) scale of each limit's margin in ``LIMIT_NAMES`` order, in its unit (module docstring).

    Parameters
    ----------
    body : BodyParams
        The body (its weight and sole).
    limits : ValidityLimits
        The verdict's limits (its torque limits; unchecked ones get scale 1).
    """
    weight = (body.m0 + body.m1 + body.m2) * body.g
    scales = {
        "friction": weight,
        "normal_force": weight,
        "contact_on_foot": 0.5 * (body.heel + body.toe),
        "tau1": 1.0,
        "tau2": 1.0,
        "joint_range": JOINT_RANGE_SCALE,
    }
    if limits.torque_limits is not None:
        half = 0.5 * (limits.torque_limits.upper - limits.torque_limits.lower)
        scales["tau1"], scales["tau2"] = float(half[0]), float(half[1])
    return np.array([scales[name] for name in LIMIT_NAMES])


def survival_margin(
    table: pd.DataFrame,
    scales: np.ndarray,
    *,
    com_band: float,
    beta_band: float | None,
    settled: float,
    limits: tuple[str, ...] = NEAR_LIMITS,
) -> np.ndarray:
    """(n,) signed survival margin of each run of a results table, in [-1, 1] (module docstring).

    Parameters
    ----------
    table : DataFrame
        Results rows with ``success``, ``fallen``, the ``margin_*`` columns and
        the stabilization columns (``window_max_com_x``, ``window_max_beta_tilde``,
        ``early_max_com_x``, ``late_max_com_x``).
    scales : array (6,)
        ``margin_scales`` of the study's body and limits.
    com_band : float
        The stabilization's |COM_x| band [m].
    beta_band : float or None
        Its |beta_tilde| band [rad]; None: not part of the criterion.
    settled : float
        |COM_x| [m] that counts as at rest.
    limits : tuple of str
        The limits (``LIMIT_NAMES``) whose margins count; default NEAR_LIMITS.
    """
    keep = [LIMIT_NAMES.index(name) for name in limits]
    worst = table[[MARGIN_COLUMNS[j] for j in keep]].to_numpy(float) / scales[keep]
    validity = np.min(np.where(np.isnan(worst), -np.inf, worst), axis=1)
    window = table["window_max_com_x"].to_numpy(float)
    early = table["early_max_com_x"].to_numpy(float)
    late = table["late_max_com_x"].to_numpy(float)
    parts = [(com_band - window) / com_band, np.maximum(early - late, settled - late) / com_band]
    if beta_band is not None:
        parts.append((beta_band - table["window_max_beta_tilde"].to_numpy(float)) / beta_band)
    stabilization = np.min(parts, axis=0)
    fallen = table["fallen"].fillna(True).to_numpy(bool)
    stabilization = np.where(fallen | np.isnan(stabilization), -1.0, stabilization)
    margin = np.clip(np.minimum(validity, stabilization), -1.0, 1.0)
    success = table["success"].fillna(False).to_numpy(bool)
    return np.where(success, np.maximum(margin, 0.0), np.minimum(margin, 0.0))


def smallest_impulse_objective(impulse: np.ndarray, margin: np.ndarray, penalty: float) -> np.ndarray:
    """Objective of the smallest failing impulse, to minimize: impulse + penalty * max(margin, 0) [N s].

    A failing run (margin <= 0) scores its impulse; a surviving one is pushed
    up by how clearly it survived, so the search is drawn to the verdict's
    edge from either side.

    Parameters
    ----------
    impulse : array (n,)
        Each schedule's impulse [N s] (``analysis.kick_search.impulse``).
    margin : array (n,)
        Each run's ``survival_margin``.
    penalty : float
        [N s] per unit of survival margin, > 0.
    """
    return np.asarray(impulse, float) + penalty * np.maximum(np.asarray(margin, float), 0.0)


def worst_timing_objective(margin: np.ndarray) -> np.ndarray:
    """Objective of the worst timing of a given impulse, to minimize: the survival margin itself.

    Parameters
    ----------
    margin : array (n,)
        Each run's ``survival_margin``.
    """
    return np.asarray(margin, float)


def failed(table: pd.DataFrame | Any) -> np.ndarray:
    """(n,) whether each run failed: not a success (invalid, fallen or not stabilized).

    Parameters
    ----------
    table : DataFrame
        Results rows with a ``success`` column.
    """
    return ~table["success"].fillna(False).to_numpy(bool)
