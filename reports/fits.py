"""Logistic fits of success against a scalar: maximum likelihood, or Firth's penalized likelihood."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import special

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
