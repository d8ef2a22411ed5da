"""When a run counts as stabilized: the paper's criterion, in one place.

``StabilizationCriterion`` holds the criterion's parameters; ``stabilized``
is the rule, applied to a results table's columns. The simulator writes the
``stabilized`` column with it; a report that asks how the rate depends on the
bands applies the same function to the recorded columns with other bands.
No physics runs here: the rule reads what the fall monitor recorded.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from logbalance.plants.validation import check_fields

#: The results columns the rule reads.
STABILIZATION_COLUMNS = (
    "fallen",
    "final_case",
    "window_max_com_x",
    "window_max_beta_tilde",
    "early_max_com_x",
    "late_max_com_x",
)


@dataclass(frozen=True)
class StabilizationCriterion:
    """When a run that did not fall counts as stabilized.

    Stabilized: not fallen over the horizon, in Case 1 at the end, inside the
    band |COM_x| <= com_band, |beta_tilde| <= beta_band over the whole final
    window, and converging: over the window's later half |COM_x| stays below
    its maximum over the earlier half, or below ``settled`` (a bounded limit
    cycle inside the band is not stabilized).

    Attributes
    ----------
    window : float
        The final window's length [s], > 0.
    com_band : float or None
        Bound on |COM_x| over the window [m], > 0; None: the supervisor's com_enter_case2.
    beta_band : float or None
        Bound on |beta_tilde| over the window [rad], > 0; None: the supervisor's beta_enter_case3.
    settled : float
        |COM_x| [m], > 0, that counts as at rest.
    """

    window: float = 1.0
    com_band: float | None = None
    beta_band: float | None = None
    settled: float = 1e-3

    def __post_init__(self) -> None:
        check_fields(self, "window", "settled")
        check_fields(self, "com_band", "beta_band", optional=True)


def stabilized(
    columns: Mapping[str, Any],
    *,
    com_band: float,
    beta_band: float | None,
    settled: float,
    converging: bool = True,
) -> Any:
    """Per run: not fallen, in Case 1 at the end, inside both bands over the final window, converging.

    Parameters
    ----------
    columns : mapping of str to array-like
        The results columns of ``STABILIZATION_COLUMNS`` (a DataFrame or a
        dict of arrays): whether the run fell, its final case, and over the
        final window the largest |COM_x| [m] and |beta_tilde| [rad] and the
        largest |COM_x| over its earlier and later halves [m]. A fallen run's
        window columns are NaN.
    com_band : float
        Bound on |COM_x| over the window [m].
    beta_band : float or None
        Bound on |beta_tilde| over the window [rad]; None: not applied.
    settled : float
        |COM_x| [m] that counts as at rest (converged whatever the halves).
    converging : bool
        Whether the later half must stay below the earlier half's maximum (or
        below ``settled``); the paper's criterion requires it.

    Returns
    -------
    bool array-like (a Series for a DataFrame), one per run.
    """
    result = ~columns["fallen"] & (columns["final_case"] == 1) & (columns["window_max_com_x"] <= com_band)
    if beta_band is not None:
        result = result & (columns["window_max_beta_tilde"] <= beta_band)
    if converging:
        late, early = columns["late_max_com_x"], columns["early_max_com_x"]
        result = result & ((late < early) | (late <= settled))
    return result
