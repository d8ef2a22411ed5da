"""Initial guesses of the recoverable-set program, in the order the edge search tries them."""

from __future__ import annotations

import numpy as np

from logbalance.analysis.recovery_results import RecoveryResult
from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams

#: Initial guesses ``find_edge`` tries, in order: the nearest recovered point's
#: trajectory first (it recovers leans near the edge that the straight-line
#: guesses miss), then states interpolated linearly to the equilibrium with the
#: equilibrium torques, then with zero torques.
GUESSES = ("neighbour", "linear_equilibrium_torque", "linear_zero_torque")


def guess_knots(
    guess: str | RecoveryResult, x0: np.ndarray, body: BodyParams, horizon: float, knots: int
) -> tuple[str, np.ndarray, np.ndarray, np.ndarray]:
    """(name, t (N,) [s], x (N, 6) [rad, rad/s], u (N, 2) [N m]) of an initial guess.

    Parameters
    ----------
    guess : str or RecoveryResult
        "linear_equilibrium_torque" or "linear_zero_torque" (states
        interpolated linearly from x0 to the equilibrium, torques at their
        equilibrium value or zero), or a previous result (a neighbour): its
        trajectory resampled to ``horizon``, its grid kept if the horizons agree.
    x0 : numpy.ndarray
        (6,) start state [rad, rad/s]; the guess's first knot.
    body : BodyParams
        The body (its equilibrium is the guess's end).
    horizon : float
        Duration [s].
    knots : int
        Knots N of the uniform grid of a straight-line guess (or a resampled neighbour).
    """
    eq = dynamics.equilibrium(body)
    if isinstance(guess, RecoveryResult):
        if guess.x.size == 0:
            raise ValueError("guess: a RecoveryResult without a trajectory cannot seed a solve")
        # Keep the neighbour's (refined) grid when it spans the same horizon; else resample.
        t = guess.t if guess.horizon == horizon else np.linspace(0.0, horizon, knots)
        s, s_old = t / horizon, guess.t / guess.horizon
        x = np.array([np.interp(s, s_old, guess.x[:, i]) for i in range(6)]).T
        u = np.array([np.interp(s, s_old, guess.u[:, i]) for i in range(2)]).T
        x[0] = x0
        return f"neighbour({guess.com_x0:+.5f})", t, x, u
    if guess not in GUESSES[1:]:
        raise ValueError(f"guess = {guess!r}: must be one of {GUESSES[1:]} or a RecoveryResult")
    t = np.linspace(0.0, horizon, knots)
    s = (t / horizon)[:, None]
    u = np.tile(eq.tau if guess == "linear_equilibrium_torque" else np.zeros(2), (knots, 1))
    return guess, t, (1 - s) * x0 + s * eq.state, u
