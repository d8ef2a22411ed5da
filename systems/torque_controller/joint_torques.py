"""Assemble [tau1, tau2] per instance for the plant, saturating at the torque limits.

Without limits the output is the commands. With ``TorqueLimits`` each torque
is clamped to [lower, upper]; with a finite rate bound as well, the output may
move at most rate_max h per control period h from the torque applied over the
previous period:

    tau[k] = clip(tau[k-1] + clip(tau_cmd[k] - tau[k-1], -rate_max h, rate_max h), lower, upper)

tau[k-1] is discrete state, initialised to the equilibrium torques (the body
starts at rest, so its muscles start from the torque that held it last).
The ankle PID's anti-windup knows the magnitude bounds, not the rate bound:
a rate-limited output lags its command, and that lag is the limit's point.
"""

from __future__ import annotations

import numpy as np

from logbalance.plants.human_limits import TorqueLimits
from logbalance.systems.batched import BatchedSystem, interleave


def torque_bounds(
    limits: TorqueLimits | None, contact_floor: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) [N m] on [tau1, tau2]: the torque limits (+-inf without), the ankle's lower
    bound raised to ``contact_floor`` when one is given (the ankle PID's and the range filter's)."""
    lower = np.full(2, -np.inf) if limits is None else np.array(limits.lower, dtype=float)
    upper = np.full(2, np.inf) if limits is None else np.array(limits.upper, dtype=float)
    if contact_floor is not None:
        lower[0] = max(lower[0], contact_floor)
    return lower, upper


class JointTorques(BatchedSystem):
    """Inputs ``tau1``, ``tau2`` [N m]; output ``tau`` = [tau1, tau2] per instance, within the limits.

    Parameters
    ----------
    limits : TorqueLimits or None
        Magnitude and (optional) rate bounds; None passes the commands through.
    batch_size : int
        Instances N.
    period : float or None
        Control period h [s]; required when ``limits`` bounds a rate.
    tau_eq : array-like (2,), optional
        The torque [N m] held before t = 0; required with a rate bound.
    """

    def __init__(
        self,
        limits: TorqueLimits | None = None,
        batch_size: int = 1,
        *,
        period: float | None = None,
        tau_eq: np.ndarray | None = None,
    ):
        super().__init__(batch_size)
        lo, hi = torque_bounds(limits)
        rate = np.full(2, np.inf) if limits is None else limits.rate_max
        self.declare_input("tau1", 1)
        self.declare_input("tau2", 1)

        def command(context):
            return interleave(self.read(context, "tau1"), self.read(context, "tau2"))

        if not np.isfinite(rate).any():
            self.declare_direct_output("tau", 2, lambda c: np.clip(command(c), lo, hi), ("tau1", "tau2"))
            return
        if period is None or not period > 0:
            raise ValueError(f"JointTorques: a torque-rate limit needs the control period, not {period!r}")
        if tau_eq is None:
            raise ValueError("JointTorques: a torque-rate limit needs tau_eq, the torque held before t = 0")
        step = rate * period
        held = np.tile(np.clip(np.asarray(tau_eq, dtype=float).reshape(2), lo, hi), self.batch_size)
        self._previous = self.DeclareDiscreteState(held)

        def limited(context):
            previous = context.get_discrete_state(self._previous).get_value().reshape(self.batch_size, 2)
            return np.clip(previous + np.clip(command(context) - previous, -step, step), lo, hi)

        def update(context, discrete_state):
            discrete_state.get_mutable_vector(self._previous).SetFromVector(limited(context).reshape(-1))

        tickets = {self._inputs["tau1"][0].ticket(), self._inputs["tau2"][0].ticket(), self.xd_ticket()}
        self.DeclareVectorOutputPort(
            "tau",
            2 * self.batch_size,
            lambda c, out: out.SetFromVector(limited(c).reshape(-1)),
            prerequisites_of_calc=tickets,
        )
        # First update at t = h, not 0: it stores what was applied over [0, h), so the first
        # period moves one step from tau_eq, not two.
        self.DeclarePeriodicDiscreteUpdateEvent(period, period, update)
