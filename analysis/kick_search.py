"""The search space of a kick falsification: points of the unit cube as kick schedules, and their impulse.

A search over K kicks moves a point x of the unit cube [0, 1]^(3K), three
coordinates per kick k, ``x[3k : 3k + 3] = (v, u, w)``:

    v  where the kick lies among the others (its place in the window)
    u  its duration, between the box's shortest and longest
    w  its force: F_x = force_low + w (force_high - force_low) for the
       smallest-impulse search; for a given impulse, its direction
       (w >= 1/2 forward, +x; below, backward), its size being the given
       impulse over K and its duration

The kicks never overlap and lie in [0, window): with durations d_k and the
free time T = window - sum d_k, the kicks in the order of their v start at
round(v T / h) h plus the durations of the kicks before them. Every start
and duration is a whole number of control periods h, the grid on which the
simulator applies a kick (``systems.loop.disturbances``), so a schedule's
impulse is the one the plant receives. A kick's impulse is |F_x| d [N s];
a schedule's is the sum over its kicks (``impulse``), the one measure the
search, its trace and the report use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Coordinates of the unit cube per kick: place, duration, force (or direction).
PER_KICK = 3


@dataclass(frozen=True)
class KickBox:
    """The bounds of a searched kick schedule.

    Attributes
    ----------
    count : int
        Kicks per schedule K, >= 1.
    window : float
        Every kick lies in [0, window) [s], a whole number of periods.
    duration_low, duration_high : float
        Shortest and longest kick [s], whole numbers of periods,
        period <= duration_low <= duration_high, count * duration_high <= window.
    force_low, force_high : float
        Bounds of F_x [N], force_low < force_high (signed: negative is backward, -x).
    period : float
        The control period h [s], > 0: the grid of starts and durations.
    """

    count: int
    window: float
    duration_low: float
    duration_high: float
    force_low: float
    force_high: float
    period: float

    def __post_init__(self) -> None:
        if self.count < 1:
            raise ValueError(f"KickBox.count = {self.count!r}: must be >= 1")
        if not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"KickBox.period = {self.period!r}: must be > 0")
        if not self.period - 1e-12 <= self.duration_low <= self.duration_high:
            raise ValueError(
                f"KickBox.duration_low = {self.duration_low!r}: must be in [period = {self.period!r}, "
                f"duration_high = {self.duration_high!r}]"
            )
        if self.count * self.duration_high > self.window + 1e-12:
            raise ValueError(
                f"KickBox.window = {self.window!r}: must hold {self.count} kicks of {self.duration_high} s"
            )
        if not (math.isfinite(self.force_low) and math.isfinite(self.force_high)):
            raise ValueError("KickBox.force_low, force_high: must be finite")
        if not self.force_low < self.force_high:
            raise ValueError(
                f"KickBox.force_low = {self.force_low!r}: must be < force_high = {self.force_high!r}"
            )

    @property
    def dimension(self) -> int:
        """Coordinates of the unit cube, PER_KICK per kick."""
        return PER_KICK * self.count

    def periods(self, seconds: np.ndarray | float) -> np.ndarray:
        """Whole control periods nearest ``seconds`` [s], as float counts.

        Parameters
        ----------
        seconds : array-like
            Times [s].
        """
        return np.rint(np.asarray(seconds, dtype=float) / self.period)

    def strongest(self, sign: float) -> float:
        """Largest |F_x| [N] the box allows in direction ``sign`` (+1 forward, -1 backward); 0 if none.

        Parameters
        ----------
        sign : float
            +1 or -1.
        """
        return max(0.0, self.force_high if sign > 0 else -self.force_low)


def place(box: KickBox, v: np.ndarray, durations: np.ndarray) -> np.ndarray:
    """(n, K) starts [s] of non-overlapping kicks of ``durations`` ordered by ``v``, inside [0, window).

    Parameters
    ----------
    box : KickBox
        The bounds.
    v : array (n, K)
        Places in [0, 1].
    durations : array (n, K)
        Durations [s], whole periods.
    """
    d = box.periods(durations)
    free = box.periods(box.window) - d.sum(axis=1, keepdims=True)
    order = np.argsort(v, axis=1, kind="stable")
    ranked_d = np.take_along_axis(d, order, axis=1)
    before = np.cumsum(ranked_d, axis=1) - ranked_d
    starts = np.empty_like(d)
    rows = np.arange(len(v))[:, None]
    starts[rows, order] = np.rint(np.take_along_axis(v, order, axis=1) * free) + before
    return starts * box.period


def smallest_impulse_kicks(box: KickBox, x: np.ndarray) -> np.ndarray:
    """(n, K, 4) kicks [t_start, t_end [s], F_x, F_y [N]] of (n, 3K) points of the unit cube.

    The duration is ``duration_low + u (duration_high - duration_low)`` on the
    period grid, the force ``force_low + w (force_high - force_low)``.

    Parameters
    ----------
    box : KickBox
        The bounds.
    x : array (n, 3K)
        Points of [0, 1]^(3K) (clipped into it).
    """
    v, u, w = _split(box, x)
    d = box.periods(box.duration_low + u * (box.duration_high - box.duration_low)) * box.period
    force = box.force_low + w * (box.force_high - box.force_low)
    return _kicks(box, v, d, force)


def given_impulse_kicks(box: KickBox, x: np.ndarray, impulse: float) -> np.ndarray:
    """(n, K, 4) kicks of a schedule of total impulse ``impulse`` [N s], split equally among its K kicks.

    Each kick's direction is forward where w >= 1/2 (backward where the box
    allows no forward kick of that impulse, and the other way round); its
    duration runs from the shortest that keeps |F_x| = impulse / (K d) inside
    the box, on the period grid, to duration_high.

    Parameters
    ----------
    box : KickBox
        The bounds.
    x : array (n, 3K)
        Points of [0, 1]^(3K) (clipped into it).
    impulse : float
        The schedule's impulse [N s], > 0, at most ``largest_given_impulse(box)``.
    """
    share = impulse / box.count
    lows = {s: _shortest(box, share, s) for s in (1.0, -1.0)}
    if all(math.isinf(low) for low in lows.values()):
        raise ValueError(
            f"impulse = {impulse!r} N s: above the largest the box allows, "
            f"{largest_given_impulse(box):.6g} N s"
        )
    v, u, w = _split(box, x)
    sign = np.where(w >= 0.5, 1.0, -1.0)
    sign = np.where(np.isinf(lows[1.0]), -1.0, np.where(np.isinf(lows[-1.0]), 1.0, sign))
    low = np.where(sign > 0, lows[1.0], lows[-1.0])
    d = np.maximum(box.periods(low + u * (box.duration_high - low)) * box.period, low)
    return _kicks(box, v, d, sign * share / d)


def largest_given_impulse(box: KickBox) -> float:
    """Largest schedule impulse [N s] that ``given_impulse_kicks`` can split among the box's kicks.

    Parameters
    ----------
    box : KickBox
        The bounds.
    """
    return box.count * box.duration_high * max(box.strongest(1.0), box.strongest(-1.0))


def _shortest(box: KickBox, share: float, sign: float) -> float:
    """Shortest duration [s] on the period grid carrying ``share`` N s in direction ``sign``; inf if none."""
    strongest = box.strongest(sign)
    if strongest <= 0:
        return math.inf
    low = max(box.duration_low, math.ceil(share / strongest / box.period - 1e-9) * box.period)
    return low if low <= box.duration_high + 1e-12 else math.inf


def _split(box: KickBox, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The (n, K) coordinates v, u, w of points x, clipped into the unit cube."""
    x = np.clip(np.atleast_2d(np.asarray(x, dtype=float)), 0.0, 1.0)
    if x.shape[1] != box.dimension:
        raise ValueError(f"points have {x.shape[1]} coordinates; the box has {box.dimension}")
    per = x.reshape(len(x), box.count, PER_KICK)
    return per[..., 0], per[..., 1], per[..., 2]


def _kicks(box: KickBox, v: np.ndarray, d: np.ndarray, force: np.ndarray) -> np.ndarray:
    """(n, K, 4) kicks placed by ``v`` with durations ``d`` [s] and forces ``force`` [N]."""
    starts = place(box, v, d)
    out = np.zeros((*v.shape, 4))
    out[..., 0] = starts
    out[..., 1] = starts + d
    out[..., 2] = force
    return out
