"""The lower-layer ankle PID that tracks theta_des (every case).

    e = theta_des - theta
    tau1 = tau1_eq - (kp e + ki I - kd theta_dot),     I[k+1] = I[k] + h e[k]

tau1 turns the foot clockwise (B's theta row is -tau1), so a foot below its
target needs less ankle torque. The derivative acts on the measurement, not
on e, so a jump of theta_des (a case switch) gives no derivative kick.
tau1_eq is the equilibrium torque, the integral's natural starting value.
The output is clamped below at the contact floor (F_n = tau1 / (l0 - r theta)
must stay positive) and, with torque limits, to them; the integral is frozen
while a clamp holds against it (conditional integration, an anti-windup).
"""

from __future__ import annotations

import numpy as np

from logbalance.plants.human_limits import TorqueLimits
from logbalance.systems.batched import BatchedSystem, interleave
from logbalance.systems.body_features import F
from logbalance.systems.torque_controller.controller_params import AnklePIDParams
from logbalance.systems.torque_controller.joint_torques import torque_bounds


class AnklePID(BatchedSystem):
    """Inputs ``theta_des`` [rad], ``features`` (body_features.FEATURES); output ``tau1`` [N m].

    Discrete state: the integral of e [rad s], updated every ``period``.

    Parameters
    ----------
    params : AnklePIDParams
        Gains, the integral's bound and the contact floor.
    tau1_eq : float
        The ankle torque at the equilibrium [N m].
    period : float
        The control period h [s].
    limits : TorqueLimits or None
        The controller's torque limits (the output is clamped to them); None: none.
    batch_size : int
        Instances N.
    """

    def __init__(
        self,
        params: AnklePIDParams,
        tau1_eq: float,
        period: float,
        limits: TorqueLimits | None = None,
        batch_size: int = 1,
    ):
        super().__init__(batch_size)
        self.params = params
        lower, upper = torque_bounds(limits, params.contact_floor)
        lo, hi = lower[0], upper[0]
        self.declare_input("theta_des", 1)
        self.declare_input("features", len(F))
        self._integral = self.DeclareDiscreteState(np.zeros(self.batch_size))

        def unclamped(context):
            e = self.read(context, "theta_des")[:, 0] - self.read(context, "features")[:, F["theta"]]
            theta_dot = self.read(context, "features")[:, F["theta_dot"]]
            integral = context.get_discrete_state(self._integral).get_value()
            return e, tau1_eq - (params.kp * e + params.ki * integral - params.kd * theta_dot)

        def output(context):
            return interleave(np.clip(unclamped(context)[1], lo, hi))

        def update(context, discrete_state):
            e, tau1 = unclamped(context)
            # Integrating e lowers tau1, so hold the integral where that would deepen a clamp.
            held = ((tau1 <= lo) & (e > 0)) | ((tau1 >= hi) & (e < 0))
            integral = context.get_discrete_state(self._integral).get_value()
            new = np.clip(
                integral + np.where(held, 0.0, period * e), -params.integral_limit, params.integral_limit
            )
            discrete_state.get_mutable_vector(self._integral).SetFromVector(new)

        tickets = {
            self._inputs["theta_des"][0].ticket(),
            self._inputs["features"][0].ticket(),
            self.xd_ticket(),
        }
        self.DeclareVectorOutputPort(
            "tau1",
            self.batch_size,
            lambda c, out: out.SetFromVector(output(c).reshape(-1)),
            prerequisites_of_calc=tickets,
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, update)
