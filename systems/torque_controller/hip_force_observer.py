"""An observer of the external force on the hip, from two consecutive samples and the torque applied between.

Over one control period h the torques are held, so Eq. (1) averaged over the
period gives the force on the hip mass m1 that the model does not know:

    J1(q)^T F_hip = M(q) (v[k] - v[k-1]) / h + c(q, v) + g(q) - B tau[k-1]

with q, v at the period's midpoint (the mean of the two samples) and
tau[k-1] the torque applied over [t[k-1], t[k]). The beta row of J1^T is
zero (the hip force does not act on the torso's angle), so the theta and
alpha rows give the two components of F_hip = [F_x, F_y] [N], world frame.
The estimate lags the force by one control period and carries an error of
order h^2 times the state's third derivative (the midpoint rule); before
the second sample it is zero. The output is the estimate shrunk towards
zero by a detection threshold d [N] (F max(0, 1 - d / |F|)): below it, no
push is reported at all, so model and rounding errors do not reach the
filter, and the output is continuous in the estimate.

This is the momentum-observer idea of robot collision detection (De Luca &
Mattone 2005, "Sensorless robot collision detection and hybrid
force/motion control", ICRA) in its simplest, one-step form. The safety
filter uses it so that its contact and range rows see a push while it lasts
(a human feels a push on the body within tens of milliseconds; here within
one sample).

.. pydrake_system::
    name: HipForceObserver
    input_ports:
    - state  [theta, alpha, beta, rates] (the controller's sample)
    - tau    [tau1, tau2] applied [N m]
    output_ports:
    - hip_force  [F_x, F_y] estimated [N]
"""

from __future__ import annotations

import numpy as np

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.systems.batched import BatchedSystem


def hip_force_from_samples(
    previous: np.ndarray, present: np.ndarray, tau: np.ndarray, period: float, body: BodyParams
) -> np.ndarray:
    """F_hip [N] (N, 2) that explains the change of state over one period under the held torque.

    Parameters
    ----------
    previous, present : array (N, 6)
        The states [theta, alpha, beta, rates] sampled at the period's start and end.
    tau : array (N, 2)
        The torques [tau1, tau2] [N m] held over the period.
    period : float
        The period h [s], > 0.
    body : BodyParams
        The body.
    """
    mid = 0.5 * (previous + present)
    q, v = mid[:, :3], mid[:, 3:]
    qdd = (present[:, 3:] - previous[:, 3:]) / period
    # M q'' summed in a fixed order (no BLAS kernel chosen by N: the batch does not change a bit).
    inertial = (dynamics.mass_matrix(q, body) * qdd[:, None, :]).sum(axis=-1)
    zero = np.zeros_like(tau)
    residual = inertial + dynamics.bias(q, v, body) - dynamics.generalized_force(q, tau, zero, body)
    # J1^T's columns: the generalized force of a unit hip force along x and along y.
    unit_x = dynamics.generalized_force(q, zero, np.column_stack([np.ones(len(q)), np.zeros(len(q))]), body)
    unit_y = dynamics.generalized_force(q, zero, np.column_stack([np.zeros(len(q)), np.ones(len(q))]), body)
    # The theta and alpha rows: [[ux0, uy0], [ux1, uy1]] F = [r0, r1], solved by Cramer's rule.
    det = unit_x[:, 0] * unit_y[:, 1] - unit_y[:, 0] * unit_x[:, 1]
    f_x = (residual[:, 0] * unit_y[:, 1] - unit_y[:, 0] * residual[:, 1]) / det
    f_y = (unit_x[:, 0] * residual[:, 1] - residual[:, 0] * unit_x[:, 1]) / det
    return np.column_stack([f_x, f_y])


class HipForceObserver(BatchedSystem):
    """Input ``state`` (the held sample) and ``tau`` (applied); output ``hip_force`` [N], (N, 2).

    Discrete state: the previous sample, the torque applied since it, and
    whether there is one (before the first update the output is zero). The
    update runs at t = h, 2h, ... and stores, before the sample-and-hold's
    own update, the sample held over the period that ends and the torque
    applied over it.

    Parameters
    ----------
    body : BodyParams
        The body (the model of Eq. (1) the observer inverts).
    period : float
        Control period h [s], > 0.
    threshold : float
        The detection threshold d [N], >= 0.
    batch_size : int
        Instances N.
    """

    def __init__(self, body: BodyParams, period: float, threshold: float, batch_size: int = 1):
        super().__init__(batch_size)
        if not period > 0:
            raise ValueError(f"HipForceObserver: the control period must be > 0, not {period!r}")
        if not threshold >= 0:
            raise ValueError(f"HipForceObserver: the threshold must be >= 0, not {threshold!r}")
        n = self.batch_size
        self.declare_input("state", 6)
        self.declare_input("tau", 2)
        self._memory = self.DeclareDiscreteState(np.zeros(8 * n + 1))

        def stored(context):
            values = context.get_discrete_state(self._memory).get_value()
            return values[: 6 * n].reshape(n, 6), values[6 * n : 8 * n].reshape(n, 2), values[-1] > 0

        def estimate(context):
            previous, tau, started = stored(context)
            if not started:
                return np.zeros((n, 2))
            force = hip_force_from_samples(previous, self.read(context, "state"), tau, period, body)
            size = np.hypot(force[:, 0], force[:, 1])
            with np.errstate(divide="ignore", invalid="ignore"):
                scale = np.where(size > threshold, 1.0 - threshold / size, 0.0)
            return force * scale[:, None]

        def update(context, discrete_state):
            values = np.concatenate(
                [self.read(context, "state").reshape(-1), self.read(context, "tau").reshape(-1), [1.0]]
            )
            discrete_state.get_mutable_vector(self._memory).SetFromVector(values)

        self.DeclareVectorOutputPort(
            "hip_force",
            2 * n,
            lambda c, out: out.SetFromVector(estimate(c).reshape(-1)),
            prerequisites_of_calc={self._inputs["state"][0].ticket(), self.xd_ticket()},
        )
        # First update at t = h: the sample held over [0, h) and the torque applied over it.
        self.DeclarePeriodicDiscreteUpdateEvent(period, period, update)
