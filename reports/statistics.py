"""Statistics of a study's results table: success rates with intervals, fits, ranges, checks.

Pure functions on the results DataFrame of a study (one row per scenario; the
metric columns of ``logbalance.systems.loop.simulation.BatchSimulator.run`` and
the swept columns named by dotted spec path). Nothing here simulates or
recomputes physics: every number is read or counted from the table.

Conventions: a success is a row whose success column is true. By default
that column is ``success`` (stabilized by the paper's criterion and valid:
within the contact's and the body's limits at every control sample, as the
simulator judged it) where the table has one, and ``stabilized`` (the
paper's criterion alone) for tables from before the validity verdict
(``success_column``). Rows the harness could not run (``fall_reason ==
"error"``) are outcomes of no physics and are left out of every rate
(``usable``). Intervals are Wilson score intervals, 95 % by default. Lengths
in m, torques in N m, forces in N, times in s.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import special, stats

from logbalance.plants.human_limits import HUMAN, TorqueLimits
from logbalance.plants.validity import LIMIT_NAMES, MARGIN_UNITS

#: The harness's fall_reason for a scenario that raised instead of running.
ERROR_REASON = "error"
#: The simulator's verdict: stabilized by the paper's criterion and valid (within every limit).
VALID_SUCCESS = "success"
#: The paper's criterion alone: no contact or torque limit checked.
PAPER_CRITERION = "stabilized"
#: The limits of the validity verdict, as the results' first_violation names them (plants.validity,
#: which also gives MARGIN_UNITS, the unit of each margin_<limit> column).
LIMITS = LIMIT_NAMES
_KICK_FORCE = re.compile(r"^kick(\d+)_F_x$")
#: The raw columns criterion_sensitivity re-applies the criterion from.
CRITERION_COLUMNS = (
    "stabilized",
    "fallen",
    "final_case",
    "window_max_com_x",
    "window_max_beta_tilde",
    "early_max_com_x",
    "late_max_com_x",
)
#: The columns assumption_checks reads.
ASSUMPTION_COLUMNS = (
    "stabilized",
    "fall_reason",
    "peak_friction_demand",
    "min_F_n",
    "peak_tau1",
    "peak_tau2",
)


@dataclass(frozen=True)
class Proportion:
    """A success count with its Wilson score interval.

    Attributes
    ----------
    successes, trials : int
        Counts; trials >= successes >= 0.
    rate : float
        successes / trials [1]; NaN when trials = 0.
    low, high : float
        The interval's bounds [1] at ``confidence``; [0, 1] when trials = 0.
    confidence : float
        Coverage of the interval, e.g. 0.95.
    """

    successes: int
    trials: int
    rate: float
    low: float
    high: float
    confidence: float = 0.95

    def contains(self, p: float) -> bool:
        """Whether the rate p [1] lies inside [low, high]."""
        return bool(self.low <= p <= self.high)


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> Proportion:
    """Wilson score interval of a binomial proportion.

    The bounds are scipy's ``binomtest(k, n).proportion_ci(method="wilson")``:
    the p where the score test (k/n - p)^2 = z^2 p (1 - p) / n is at its
    critical value, z the normal quantile of (1 + confidence)/2. Unlike
    p +- z sqrt(p(1-p)/n) it stays inside [0, 1] and keeps its coverage near
    0 and n successes, which is where a stabilizable range's edges and strong
    kicks put a study.

    Parameters
    ----------
    successes, trials : int
        0 <= successes <= trials.
    confidence : float
        In (0, 1).

    Returns
    -------
    Proportion
        [0, 1] as the interval when trials = 0.
    """
    k, n = int(successes), int(trials)
    if n < 0 or not 0 <= k <= n:
        raise ValueError(f"wilson_interval: need 0 <= successes <= trials, got {k} of {n}")
    if not 0 < confidence < 1:
        raise ValueError(f"wilson_interval: confidence = {confidence!r} must lie in (0, 1)")
    if n == 0:
        return Proportion(0, 0, float("nan"), 0.0, 1.0, confidence)
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    p = k / n
    # Clip rounding only: the exact interval contains p, and is [0, .] at k = 0 and [., 1] at k = n.
    return Proportion(k, n, p, min(p, max(0.0, float(ci.low))), max(p, min(1.0, float(ci.high))), confidence)


def usable(df: pd.DataFrame) -> pd.DataFrame:
    """The rows of df that ran: all but the harness's ``fall_reason == "error"`` rows."""
    if "fall_reason" not in df:
        return df
    return df[df["fall_reason"].astype(str) != ERROR_REASON]


def has_verdict(df: pd.DataFrame) -> bool:
    """Whether the results table df carries the validity verdict (a ``success`` column)."""
    return VALID_SUCCESS in df


def success_column(df: pd.DataFrame, column: str | None = None) -> str:
    """The success column to judge df by: ``column`` if given, else "success" where df has it, else
    "stabilized" (a table from before the validity verdict)."""
    if column is not None:
        return column
    return VALID_SUCCESS if has_verdict(df) else PAPER_CRITERION


def success_mask(df: pd.DataFrame, column: str | None = None) -> pd.Series:
    """Boolean success per row of df from its ``column`` (default ``success_column(df)``).

    A missing value counts as no success.
    """
    column = success_column(df, column)
    if column not in df:
        raise KeyError(f"the results table has no column {column!r}")
    return df[column].astype("boolean").fillna(False).astype(bool)


def success_rate(df: pd.DataFrame, column: str | None = None, confidence: float = 0.95) -> Proportion:
    """Wilson interval at ``confidence`` of the success rate over df's usable rows.

    ``column`` is the boolean success column, default ``success_column(df)``.
    """
    rows = usable(df)
    return wilson_interval(int(success_mask(rows, column).sum()), len(rows), confidence)


def peak_torques(df: pd.DataFrame, quantile: float = 0.95) -> dict[str, float]:
    """Median and ``quantile`` of peak_tau1 and peak_tau2 [N m] over df's rows (NaN if none).

    Keys: tau1_median, tau1_q, tau2_median, tau2_q.
    """
    out = {}
    for name in ("tau1", "tau2"):
        column = f"peak_{name}"
        values = df[column].to_numpy(float) if column in df else np.array([])
        values = values[np.isfinite(values)]
        out[f"{name}_median"] = float(np.median(values)) if values.size else float("nan")
        out[f"{name}_q"] = float(np.quantile(values, quantile)) if values.size else float("nan")
    return out


def binned_success(
    df: pd.DataFrame,
    column: str | pd.Series,
    bins: int | np.ndarray = 8,
    success: str | None = None,
    confidence: float = 0.95,
) -> pd.DataFrame:
    """Success rate against a scalar, in bins, each with its Wilson interval.

    Parameters
    ----------
    df : DataFrame
        The results (usable rows are taken).
    column : str or Series
        The scalar, a column name or a Series aligned with df (e.g. the peak kick force).
    bins : int or array
        Number of equal-width bins over the finite values, or the bin edges.
    success : str, optional
        The boolean success column; default ``success_column(df)``.
    confidence : float
        Of the Wilson intervals.

    Returns
    -------
    DataFrame
        One row per bin: low, high (edges), center, n, successes, rate, rate_low,
        rate_high, and the median peak torques tau1_median, tau2_median [N m].
        Rows with a NaN scalar are left out.
    """
    rows = usable(df)
    x = (rows[column] if isinstance(column, str) else column.loc[rows.index]).astype(float)
    keep = np.isfinite(x.to_numpy())
    rows, x = rows[keep], x[keep]
    if isinstance(bins, int | np.integer):
        lo, hi = (float(x.min()), float(x.max())) if len(x) else (0.0, 1.0)
        edges = np.linspace(lo, hi if hi > lo else lo + 1.0, int(bins) + 1)
    else:
        edges = np.asarray(bins, dtype=float)
    which = pd.cut(x, edges, include_lowest=True, labels=False)
    ok = success_mask(rows, success)
    records = []
    for b in range(len(edges) - 1):
        inside = (which == b).to_numpy()
        p = wilson_interval(int(ok[inside].sum()), int(inside.sum()), confidence)
        t = peak_torques(rows[inside])
        records.append(
            {
                "low": edges[b],
                "high": edges[b + 1],
                "center": 0.5 * (edges[b] + edges[b + 1]),
                "n": p.trials,
                "successes": p.successes,
                "rate": p.rate,
                "rate_low": p.low,
                "rate_high": p.high,
                "tau1_median": t["tau1_median"],
                "tau2_median": t["tau2_median"],
            }
        )
    return pd.DataFrame.from_records(records)


#: Methods of logistic_fit: maximum likelihood, Firth's penalized likelihood, or Firth only under separation.
FIT_METHODS = ("ml", "firth", "auto")


@dataclass(frozen=True)
class LogisticFit:
    """P(success | x) = 1 / (1 + exp(-(intercept + slope x))), fitted to observed outcomes.

    Attributes
    ----------
    intercept : float
        [1].
    slope : float
        [1 / unit of x].
    intercept_se, slope_se : float
        Standard errors from the inverse Fisher information at the estimate;
        inf for a maximum-likelihood fit of separated data (the maximum lies at
        infinity).
    x50 : float
        -intercept / slope: where the fitted success rate is 50 % [unit of x].
        NaN where the outcomes are all equal, where a maximum-likelihood fit
        has separated data, and where the crossing lies outside the observed
        range of x (an extrapolation the data do not support).
    n : int
        Observations used.
    log_likelihood : float
        The Bernoulli log-likelihood at the estimate (without the penalty).
    separated : bool
        True where one value of x splits successes from failures (or all
        outcomes are equal): the likelihood has no finite maximum.
    method : str
        "ml" (maximum likelihood) or "firth" (Firth's penalized likelihood,
        finite under separation).
    successes : int
        Observations with y true.
    """

    intercept: float
    slope: float
    intercept_se: float
    slope_se: float
    x50: float
    n: int
    log_likelihood: float
    separated: bool
    method: str = "ml"
    successes: int = -1

    @property
    def all_equal(self) -> bool:
        """Whether every observation had the same outcome (no 50 % point to find)."""
        return self.successes in (0, self.n)

    def predict(self, x: np.ndarray) -> np.ndarray:
        """Fitted success probability [1] at x."""
        return special.expit(self.intercept + self.slope * np.asarray(x, dtype=float))


def _separated(x: np.ndarray, y: np.ndarray) -> bool:
    if y.all() or not y.any():
        return True
    ones, zeros = x[y], x[~y]
    return bool(ones.max() <= zeros.min() or zeros.max() <= ones.min())


def _information(design: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(p, Fisher information X^T W X) of the logistic model at coefficients b."""
    p = special.expit(design @ b)
    return p, design.T @ (design * (p * (1 - p))[:, None])


def _objective(design: np.ndarray, target: np.ndarray, b: np.ndarray, firth: bool) -> float:
    """The log-likelihood at b, plus Firth's 0.5 log det I(b) when ``firth``."""
    eta = design @ b
    # y eta - log(1 + e^eta), with logaddexp so that large |eta| does not overflow.
    value = float(np.sum(target * eta - np.logaddexp(0.0, eta)))
    if firth:
        sign, logdet = np.linalg.slogdet(_information(design, b)[1])
        value += 0.5 * logdet if sign > 0 else -np.inf
    return value


def _newton(design: np.ndarray, target: np.ndarray, firth: bool, max_iter: int = 200) -> np.ndarray:
    """Maximize the (penalized) log-likelihood by Newton steps with step halving.

    Firth's modified score is X^T (y - p + h (1/2 - p)), h the leverages
    (diagonal of W^1/2 X I^-1 X^T W^1/2); without the penalty h = 0.
    """
    b = np.zeros(design.shape[1])
    current = _objective(design, target, b, firth)
    for _ in range(max_iter):
        p, info = _information(design, b)
        try:
            inverse = np.linalg.inv(info)
        except np.linalg.LinAlgError:
            break
        residual = target - p
        if firth:
            leverage = p * (1 - p) * np.einsum("ij,jk,ik->i", design, inverse, design)
            residual = residual + leverage * (0.5 - p)
        step = inverse @ (design.T @ residual)
        # At most 5 per coefficient (on standardized x) per iteration, as logistf does.
        step *= min(1.0, 5.0 / max(float(np.max(np.abs(step))), 1e-300))
        t = 1.0
        while (trial := _objective(design, target, b + t * step, firth)) < current - 1e-12:
            t /= 2
            if t < 1e-10:  # no step improves: at the maximum to rounding
                return b
        b, current = b + t * step, trial
        if np.max(np.abs(t * step)) < 1e-10:
            break
    return b


def logistic_fit(x: np.ndarray, y: np.ndarray, *, method: str = "auto") -> LogisticFit:
    """Fit success y (bool) against a scalar x.

    Maximum likelihood has no finite estimate when the outcomes are separated
    (all equal, or split by one value of x). Firth's penalized likelihood,
    log L(b) + 0.5 log det I(b) (the Jeffreys prior), always has one and
    differs from maximum likelihood by O(1/n) otherwise. The fit runs on x
    standardized to mean 0 and unit spread, so one tolerance suits x in N or
    in m; the penalized estimate is equivariant under that change and is
    mapped back.

    Parameters
    ----------
    x : array
        The scalar (finite values only are used with their y).
    y : array of bool
        Success per observation.
    method : str
        One of FIT_METHODS: "ml", "firth", or "auto" (Firth where the data
        are separated, maximum likelihood otherwise).

    Returns
    -------
    LogisticFit
    """
    if method not in FIT_METHODS:
        raise ValueError(f"logistic_fit: method = {method!r} must be one of {FIT_METHODS}")
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=bool)
    keep = np.isfinite(x)
    x, y = x[keep], y[keep]
    if x.size < 2 or np.ptp(x) == 0:
        raise ValueError(f"logistic_fit: need at least two distinct x values, got {np.unique(x).size}")
    separated = _separated(x, y)
    firth = method == "firth" or (method == "auto" and separated)
    mean, scale = float(x.mean()), float(x.std())
    design = np.column_stack([np.ones_like(x), (x - mean) / scale])
    target = y.astype(float)
    b = _newton(design, target, firth)
    information = _information(design, b)[1]
    try:
        cov_u = np.linalg.inv(information) if (firth or not separated) else np.full((2, 2), np.inf)
    except np.linalg.LinAlgError:
        cov_u = np.full((2, 2), np.inf)
    # Back to x: eta = b0 + b1 (x - mean)/scale = (b0 - b1 mean/scale) + (b1/scale) x.
    b0, b1 = b
    slope, intercept = b1 / scale, b0 - b1 * mean / scale
    jac = np.array([[1.0, -mean / scale], [0.0, 1.0 / scale]])
    cov = jac @ cov_u @ jac.T if np.all(np.isfinite(cov_u)) else np.full((2, 2), np.inf)
    successes = int(y.sum())
    x50 = float(-intercept / slope) if slope != 0 else float("nan")
    supported = 0 < successes < x.size and (firth or not separated) and x.min() <= x50 <= x.max()
    return LogisticFit(
        intercept=float(intercept),
        slope=float(slope),
        intercept_se=float(np.sqrt(cov[0, 0])),
        slope_se=float(np.sqrt(cov[1, 1])),
        x50=x50 if supported else float("nan"),
        n=int(x.size),
        log_likelihood=_objective(design, target, b, firth=False),
        separated=separated,
        method="firth" if firth else "ml",
        successes=successes,
    )


@dataclass(frozen=True)
class StabilizableRange:
    """The contiguous stabilized interval of a sweep that contains the equilibrium value.

    Attributes
    ----------
    column : str
        The swept column (e.g. "initial.com_x", in its unit: m for COM_x).
    low, high : float or None
        Smallest and largest stabilized value of the interval; None when the
        value nearest ``zero`` is itself not stabilized.
    below, above : float or None
        The failed sweep values next to low and high: the true edges lie in
        (below, low] and [high, above). None where the interval reaches the
        end of the sweep (the edge is beyond what was swept).
    zero : float
        The equilibrium value the interval must contain.
    center : float
        The sweep value nearest ``zero`` (where the search starts).
    resolution : float
        Median spacing of the swept values.
    isolated : tuple of float
        Stabilized values outside [low, high] (beyond a failed value).
    n_values : int
        Distinct swept values.
    """

    column: str
    low: float | None
    high: float | None
    below: float | None
    above: float | None
    zero: float
    center: float
    resolution: float
    isolated: tuple[float, ...]
    n_values: int

    @property
    def found(self) -> bool:
        """Whether the value nearest zero was stabilized (so there is an interval)."""
        return self.low is not None


def stabilizable_range(
    df: pd.DataFrame,
    column: str,
    *,
    success: str | None = None,
    zero: float = 0.0,
    min_rate: float = 1.0,
) -> StabilizableRange:
    """Find the stabilizable interval of an initial-condition sweep, at the sweep's resolution.

    A swept value counts as stabilized when at least ``min_rate`` of its usable
    runs stabilized (1.0: all; replicates of a deterministic start agree).
    Starting at the value nearest ``zero``, the interval grows in both
    directions while the neighbouring values are stabilized; a failed value
    ends it. Stabilized values beyond a failure are reported as isolated, not
    merged: the range the paper quotes is the connected one.

    Parameters
    ----------
    df : DataFrame
        Rows of one sweep (one other-parameter combination).
    column : str
        The swept scalar.
    success : str, optional
        The boolean success column; default ``success_column(df)``.
    zero : float
        The equilibrium value of the column (0 for COM_x).
    min_rate : float
        In (0, 1].

    Returns
    -------
    StabilizableRange
    """
    rows = usable(df)
    x = rows[column].astype(float)
    ok = success_mask(rows, success)
    keep = np.isfinite(x.to_numpy())
    rate = ok[keep].groupby(x[keep]).mean().sort_index()
    if rate.empty:
        raise ValueError(f"stabilizable_range: no finite values in column {column!r}")
    values = rate.index.to_numpy(float)
    good = rate.to_numpy() >= min_rate - 1e-12
    start = int(np.argmin(np.abs(values - zero)))
    resolution = float(np.median(np.diff(values))) if values.size > 1 else float("nan")
    if not good[start]:
        isolated = tuple(float(v) for v in values[good])
        return StabilizableRange(
            column, None, None, None, None, zero, float(values[start]), resolution, isolated, values.size
        )
    i = start
    while i > 0 and good[i - 1]:
        i -= 1
    j = start
    while j < values.size - 1 and good[j + 1]:
        j += 1
    inside = np.zeros(values.size, dtype=bool)
    inside[i : j + 1] = True
    return StabilizableRange(
        column=column,
        low=float(values[i]),
        high=float(values[j]),
        below=float(values[i - 1]) if i > 0 else None,
        above=float(values[j + 1]) if j < values.size - 1 else None,
        zero=zero,
        center=float(values[start]),
        resolution=resolution,
        isolated=tuple(float(v) for v in values[good & ~inside]),
        n_values=int(values.size),
    )


def criterion_sensitivity(
    df: pd.DataFrame,
    com_bands: tuple[float, ...] = (0.005, 0.01, 0.02, 0.05),
    *,
    beta_band: float | None = None,
    settled: float = 1e-3,
    confidence: float = 0.95,
) -> pd.DataFrame:
    """The success rate with the stabilization criterion re-applied from the raw columns.

    A run counts as stabilized under band b when it did not fall, ended in
    Case 1, kept window_max_com_x <= b (and window_max_beta_tilde <=
    beta_band if given) and, where convergence is required, either
    late_max_com_x < early_max_com_x or late_max_com_x <= ``settled`` (the
    simulator's rule; its default settled is 1e-3 m). The first row is the
    table's own ``stabilized`` column, as run; where the table has the
    validity verdict, the second is its ``success`` column (stabilized and
    valid). The re-applied rows are the paper's criterion: no limit checked.

    Parameters
    ----------
    df : DataFrame
        Results with the raw columns fallen, final_case, window_max_com_x,
        window_max_beta_tilde, early_max_com_x, late_max_com_x.
    com_bands : tuple of float
        Bands on |COM_x| over the final window [m].
    beta_band : float, optional
        Band on |beta - beta0| over the final window [rad]; None: not re-applied.
    settled : float
        |COM_x| [m] that counts as at rest.
    confidence : float
        Of the Wilson intervals.

    Returns
    -------
    DataFrame
        Columns criterion, com_band [m], converging (bool or None for as run),
        n, stabilized, rate, rate_low, rate_high, tau1_median, tau1_q,
        tau2_median, tau2_q (peak torques [N m] of the runs counted stabilized).
    """
    rows = usable(df)
    records = []

    def record(name: str, band: float | None, converging: bool | None, mask: pd.Series) -> None:
        p = wilson_interval(int(mask.sum()), len(rows), confidence)
        records.append(
            {
                "criterion": name,
                "com_band": band,
                "converging": converging,
                "n": p.trials,
                "stabilized": p.successes,
                "rate": p.rate,
                "rate_low": p.low,
                "rate_high": p.high,
                **peak_torques(rows[mask]),
            }
        )

    record("as run (stabilized column)", None, None, success_mask(rows, PAPER_CRITERION))
    if has_verdict(rows):
        record("as run, and valid (success column)", None, None, success_mask(rows, VALID_SUCCESS))
    # A fallen run's window columns hold zeros (the monitor stops accumulating at the fall),
    # so the band alone would pass it: the criterion must start from "did not fall".
    standing = ~rows["fallen"].astype("boolean").fillna(True).astype(bool) & (rows["final_case"] == 1)
    if beta_band is not None:
        standing &= rows["window_max_beta_tilde"] <= beta_band
    converged = (rows["late_max_com_x"] < rows["early_max_com_x"]) | (rows["late_max_com_x"] <= settled)
    for band in com_bands:
        in_band = standing & (rows["window_max_com_x"] <= band)
        record(f"|COM_x| <= {band * 100:g} cm, converging", band, True, in_band & converged)
        record(f"|COM_x| <= {band * 100:g} cm, any", band, False, in_band)
    return pd.DataFrame.from_records(records)


def assumption_checks(
    df: pd.DataFrame, *, mu: float | pd.Series = 0.6, limits: TorqueLimits = HUMAN, confidence: float = 0.95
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


def kick_force_columns(df: pd.DataFrame) -> list[str]:
    """The kick<k>_F_x columns of df, in k order."""
    found = [(int(m.group(1)), c) for c in df.columns if (m := _KICK_FORCE.match(str(c)))]
    return [c for _, c in sorted(found)]


#: The paper's order of the cases after a kick: switches only along 1 -> 2 -> 3 -> 1.
IN_ORDER_SWITCHES = ("switches_12", "switches_23", "switches_31")
OUT_OF_ORDER_SWITCHES = ("switches_13", "switches_21", "switches_32")


def in_paper_case_order(df: pd.DataFrame) -> pd.Series:
    """Per row of df: the run switched only 1 -> 2 -> 3 -> 1, entering Case 2 at most once per kick.

    False where a transition count is missing (a failed simulation). A run
    that never left Case 1 is in order.
    """
    columns = (*IN_ORDER_SWITCHES, *OUT_OF_ORDER_SWITCHES)
    if not set(columns) <= set(df.columns):
        raise KeyError(f"the results table lacks the transition counts {columns}")
    counts = df[list(columns)].astype(float)
    force_columns = kick_force_columns(df)
    kicks = df[force_columns].notna().sum(axis=1) if force_columns else 0
    ok = counts.notna().all(axis=1)
    order = (counts[list(OUT_OF_ORDER_SWITCHES)].sum(axis=1) == 0) & (counts["switches_12"] <= kicks)
    return ok & order


def peak_kick(df: pd.DataFrame) -> pd.DataFrame:
    """Per row of df, the largest kick: magnitude = max_k |kick<k>_F_x| [N], time = its kick<k>_t [s].

    Also count, the number of kicks (finite kick<k>_F_x). Magnitude and time
    are NaN for rows without a kick.
    """
    force_columns = kick_force_columns(df)
    out = pd.DataFrame(index=df.index, data={"magnitude": np.nan, "time": np.nan, "count": 0})
    if not force_columns:
        return out
    forces = np.abs(df[force_columns].to_numpy(float))
    times = np.column_stack(
        [
            df[c.replace("_F_x", "_t")].to_numpy(float)
            if c.replace("_F_x", "_t") in df
            else np.full(len(df), np.nan)
            for c in force_columns
        ]
    )
    some = np.isfinite(forces).any(axis=1)
    k = np.argmax(np.where(np.isfinite(forces), forces, -np.inf), axis=1)
    rows = np.arange(len(df))
    out["magnitude"] = np.where(some, forces[rows, k], np.nan)
    out["time"] = np.where(some, times[rows, k], np.nan)
    out["count"] = np.isfinite(forces).sum(axis=1)
    return out


def summary(values: pd.Series) -> dict[str, float]:
    """n, median, 25 %, 75 %, 95 % quantiles and max of the finite values (NaN if none)."""
    v = values.to_numpy(float)
    v = v[np.isfinite(v)]
    if not v.size:
        return {"n": 0, "median": np.nan, "q25": np.nan, "q75": np.nan, "q95": np.nan, "max": np.nan}
    q25, med, q75, q95 = np.quantile(v, [0.25, 0.5, 0.75, 0.95])
    return {"n": int(v.size), "median": med, "q25": q25, "q75": q75, "q95": q95, "max": float(v.max())}
