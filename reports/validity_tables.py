"""The validity verdict's tables: invalid runs by the limit broken first, margins, and assumption checks.

Read from the columns the simulator writes (``valid``, ``first_violation``,
``first_violation_time`` [s], ``margin_<limit>`` in MARGIN_UNITS, and the
peak columns); usable rows only (``rates.usable``). Counts carry Wilson
intervals.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from logbalance.plants.human_limits import HUMAN, TorqueLimits
from logbalance.plants.validity import LIMIT_NAMES, MARGIN_UNITS, ValidityLimits
from logbalance.reports.rates import PAPER_CRITERION, success_mask, usable, wilson_interval

#: The limits of the validity verdict, as the results' first_violation names them (plants.validity,
#: which also gives MARGIN_UNITS, the unit of each margin_<limit> column).
LIMITS = LIMIT_NAMES
#: The columns assumption_checks reads.
ASSUMPTION_COLUMNS = (
    "stabilized",
    "fall_reason",
    "peak_friction_demand",
    "min_F_n",
    "peak_tau1",
    "peak_tau2",
)


def assumption_checks(
    df: pd.DataFrame,
    *,
    mu: float | pd.Series = ValidityLimits.mu,
    limits: TorqueLimits = HUMAN,
    confidence: float = 0.95,
) -> pd.DataFrame:
    """Where the model's assumptions stop holding: share of runs per check, with intervals.

    Checks from the peak columns (each over the usable runs, and counted
    again among the runs stabilized by the paper's criterion, ``stabilized``):

    - friction: peak_friction_demand = max |F_t|/F_n > mu (the model assumes no slip);
    - lift-off: fall_reason == "lift_off" or min_F_n <= 0 [N] (the log must push);
    - contact off the foot: fall_reason == "contact_off_foot";
    - ankle torque beyond the human limit: peak_tau1 > limits.tau1_max
      (plantarflexion; 260 N m for HUMAN). The massless foot's moment balance
      gives tau1 = (l0 - r theta) F_n, so while the log pushes the ankle torque
      is plantarflexion and its peak |tau1| is a plantarflexion peak;
    - hip torque beyond the human limit: the peaks are of |tau2|, signless, so
      only a peak beyond the larger bound (300 N m extension for HUMAN) is
      certainly a violation; a second row counts peaks beyond the smaller
      bound (240 N m flexion), which may be;
    - diverged: fall_reason == "diverged" (a non-finite state, too fast a
      joint, or the contact at the ankle's singular point).

    Parameters
    ----------
    mu : float or Series
        Friction coefficient [1]: the study's validity.mu, or a Series aligned
        with df where it is swept.
    limits : TorqueLimits
        Joint-torque limits [N m]; default ``human_limits.HUMAN`` (both legs).
    confidence : float
        Of the Wilson intervals.

    Returns
    -------
    DataFrame
        Columns check, threshold, runs, share, share_low, share_high, stabilized_runs.
    """
    rows = usable(df)
    ok = success_mask(rows, PAPER_CRITERION)
    if isinstance(mu, pd.Series):
        mu, mu_text = mu.loc[rows.index].astype(float), "mu (per run)"
    else:
        mu_text = f"{mu:g}"
    reason = rows["fall_reason"].astype(str) if "fall_reason" in rows else pd.Series("", index=rows.index)
    t1 = rows["peak_tau1"].astype(float)
    t2 = rows["peak_tau2"].astype(float)
    # The ankle's peak is its plantarflexion peak: the massless foot gives tau1 = (l0 - r theta) F_n, so
    # tau1 < 0 needs F_n < 0, a lift-off, which ends the run. The hip's sign is unknown.
    ankle = float(limits.upper[0])
    hip_big, hip_small = (
        float(max(limits.upper[1], -limits.lower[1])),
        float(min(limits.upper[1], -limits.lower[1])),
    )
    checks = [
        ("friction demand above mu", f"max |F_t|/F_n > {mu_text}", rows["peak_friction_demand"] > mu),
        (
            "foot lifts off the log",
            "fall_reason lift_off or min F_n <= 0 N",
            (reason == "lift_off") | (rows["min_F_n"] <= 0),
        ),
        ("contact leaves the foot", "fall_reason contact_off_foot", reason == "contact_off_foot"),
        ("ankle torque beyond human limit", f"peak |tau1| > {ankle:g} N m (plantarflexion)", t1 > ankle),
        ("hip torque beyond human limit", f"peak |tau2| > {hip_big:g} N m (the larger bound)", t2 > hip_big),
        (
            "hip torque possibly beyond",
            f"peak |tau2| > {hip_small:g} N m (the smaller bound)",
            t2 > hip_small,
        ),
        (
            "either torque beyond human limit",
            f"peak |tau1| > {ankle:g} or peak |tau2| > {hip_big:g} N m",
            (t1 > ankle) | (t2 > hip_big),
        ),
        ("diverged", "fall_reason diverged", reason == "diverged"),
    ]
    records = []
    for name, threshold, mask in checks:
        mask = mask.fillna(False).astype(bool)
        p = wilson_interval(int(mask.sum()), len(rows), confidence)
        records.append(
            {
                "check": name,
                "threshold": threshold,
                "runs": p.successes,
                "n": p.trials,
                "share": p.rate,
                "share_low": p.low,
                "share_high": p.high,
                "stabilized_runs": int((mask & ok).sum()),
            }
        )
    return pd.DataFrame.from_records(records)


def violation_counts(df: pd.DataFrame) -> pd.DataFrame:
    """The invalid runs of df by the first limit they violated (the verdict's first_violation).

    Parameters
    ----------
    df : DataFrame
        Results with the verdict's columns valid, first_violation and
        first_violation_time [s] (usable rows are taken). A run counts as
        invalid where ``valid`` is false or missing.

    Returns
    -------
    DataFrame
        One row per limit of LIMITS, then any other name found ("unnamed" for
        an invalid run without one): limit, runs, share (of the invalid runs
        [1]), stabilized (of them, stabilized by the paper's criterion),
        time_median and time_max (first_violation_time [s]; NaN if none).
    """
    rows = usable(df)
    invalid = rows[~success_mask(rows, "valid")]
    names = (
        invalid["first_violation"].fillna("").astype(str).replace("", "unnamed")
        if "first_violation" in invalid
        else pd.Series("unnamed", index=invalid.index)
    )
    times = (
        invalid["first_violation_time"].astype(float)
        if "first_violation_time" in invalid
        else pd.Series(np.nan, index=invalid.index)
    )
    stabilized = (
        success_mask(invalid, PAPER_CRITERION)
        if PAPER_CRITERION in invalid
        else pd.Series(False, index=invalid.index)
    )
    records = []
    for name in (*LIMITS, *sorted(set(names) - set(LIMITS))):
        mine = (names == name).to_numpy()
        t = times[mine].to_numpy(float)
        t = t[np.isfinite(t)]
        records.append(
            {
                "limit": name,
                "runs": int(mine.sum()),
                "share": mine.sum() / len(invalid) if len(invalid) else float("nan"),
                "stabilized": int(stabilized[mine].sum()),
                "time_median": float(np.median(t)) if t.size else float("nan"),
                "time_max": float(t.max()) if t.size else float("nan"),
            }
        )
    return pd.DataFrame.from_records(records)


def _quantile(v: np.ndarray, q: float) -> float:
    if not v.size:
        return float("nan")
    return float(np.quantile(v, q, method="linear" if np.isfinite(v).all() else "inverted_cdf"))


def margin_summary(df: pd.DataFrame, quantile: float = 0.05) -> pd.DataFrame:
    """The distribution over runs of each limit's worst margin (columns margin_<limit>).

    A margin is positive inside its limit and negative outside; +inf marks a
    limit not checked (left out), -inf a non-finite state (counted as
    violated). Quantiles interpolate linearly, except where a -inf is among
    the values: then they are order statistics (no interpolation to NaN).

    Parameters
    ----------
    df : DataFrame
        Results (usable rows are taken); limits whose column is absent are left out.
    quantile : float
        The lower quantile to give beside the median, in (0, 1); 0.05 is the 5th percentile.

    Returns
    -------
    DataFrame
        One row per margin column present, in LIMITS order: limit, column,
        unit (MARGIN_UNITS), n (runs with a checked, non-NaN margin), median,
        q (the ``quantile``), min, violated (runs with margin < 0).
    """
    rows = usable(df)
    records = []
    for name in LIMITS:
        column = f"margin_{name}"
        if column not in rows:
            continue
        v = rows[column].to_numpy(float)
        v = v[~np.isnan(v) & (v != np.inf)]
        has = v.size > 0
        records.append(
            {
                "limit": name,
                "column": column,
                "unit": MARGIN_UNITS[name],
                "n": int(v.size),
                "median": _quantile(v, 0.5),
                "q": _quantile(v, quantile),
                "min": float(v.min()) if has else float("nan"),
                "violated": int((v < 0).sum()),
            }
        )
    return pd.DataFrame.from_records(records)
