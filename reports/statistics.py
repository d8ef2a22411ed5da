"""Statistics of a study's results table, gathered in one namespace: rates, fits, ranges, kicks, validity.

Each name lives in the module that holds its kind of statistic; this module
only re-exports them, so a caller imports one namespace:

- ``reports.rates``: success columns, Wilson intervals, rates, binned rates, summaries;
- ``reports.fits``: logistic fits of success against a scalar;
- ``reports.ranges``: the stabilizable range of an initial-condition sweep;
- ``reports.validity_tables``: invalid runs by the limit broken first, margins, assumption checks;
- ``reports.kicks``: kick columns, each run's largest kick, the paper's case order.

Nothing here simulates, recomputes physics or re-judges a run: stabilized,
valid and success are the columns the simulator wrote.
"""

from __future__ import annotations

from logbalance.reports.fits import FIT_METHODS, LogisticFit, logistic_fit
from logbalance.reports.kicks import (
    IN_ORDER_SWITCHES,
    OUT_OF_ORDER_SWITCHES,
    in_paper_case_order,
    kick_force_columns,
    peak_kick,
)
from logbalance.reports.ranges import StabilizableRange, stabilizable_range
from logbalance.reports.rates import (
    ERROR_REASON,
    PAPER_CRITERION,
    VALID_SUCCESS,
    Proportion,
    binned_success,
    has_verdict,
    peak_torques,
    success_column,
    success_mask,
    success_rate,
    summary,
    usable,
    wilson_interval,
)
from logbalance.reports.validity_tables import (
    ASSUMPTION_COLUMNS,
    LIMITS,
    assumption_checks,
    margin_summary,
    violation_counts,
)

__all__ = [
    "ASSUMPTION_COLUMNS",
    "ERROR_REASON",
    "FIT_METHODS",
    "IN_ORDER_SWITCHES",
    "LIMITS",
    "OUT_OF_ORDER_SWITCHES",
    "PAPER_CRITERION",
    "VALID_SUCCESS",
    "LogisticFit",
    "Proportion",
    "StabilizableRange",
    "assumption_checks",
    "binned_success",
    "has_verdict",
    "in_paper_case_order",
    "kick_force_columns",
    "logistic_fit",
    "margin_summary",
    "peak_kick",
    "peak_torques",
    "stabilizable_range",
    "success_column",
    "success_mask",
    "success_rate",
    "summary",
    "usable",
    "violation_counts",
    "wilson_interval",
]
