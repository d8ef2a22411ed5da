"""The ankle layer of the muscle controller: a PID on theta_des giving F_ankle_des.

    e = theta_des - theta
    F_ankle_des = kp e + ki I - kd theta_dot     [N],   I[k+1] = I[k] + h e[k]

F_ankle_des is the force of an idealized bidirectional actuator along muscle
1 (paper Sec. "Muscle controller"): positive pulls the foot clockwise
(tau1 down, muscle 1), negative the other way (muscle 2). It has the torque
PID's signs (``ankle_pid``: tau1 = tau1_eq - (kp e + ki I - kd theta_dot)),
since tau1 - tau1_eq = -h1 F_ankle_des for muscle 1 and h2 (-F_ankle_des) for
muscle 2 (h1 = h2 at the upright posture). Eq. (pid_filter)
(``muscle_filters.AnkleForceFilter``) then gives a1, a2. The derivative acts
on the measurement. The integral is frozen while the demand lies beyond the
muscle's strength in the direction e would push it (conditional integration),
and bounded by ``integral_limit``.
"""

from __future__ import annotations

import numpy as np

from logbalance.systems.batched import BatchedSystem, interleave
from logbalance.systems.body_features import F
from logbalance.systems.muscle_controller.muscle_controller_params import MuscleAnkleParams


class MuscleAnklePID(BatchedSystem):
    """Inputs ``theta_des`` [rad], ``features``; output ``F_ankle_des`` [N]. Discrete state: I [rad s]."""

    def __init__(
        self, params: MuscleAnkleParams, f1_max: float, f2_max: float, period: float, batch_size: int = 1
    ):
        super().__init__(batch_size)
        self.declare_input("theta_des", 1)
        self.declare_input("features", len(F))
        self._integral = self.DeclareDiscreteState(np.zeros(self.batch_size))

        def raw(context):
            f = self.read(context, "features")
            e = self.read(context, "theta_des")[:, 0] - f[:, F["theta"]]
            integral = context.get_discrete_state(self._integral).get_value()
            return e, params.kp * e + params.ki * integral - params.kd * f[:, F["theta_dot"]]

        def update(context, discrete_state) -> None:
            e, force = raw(context)
            # Integrating e > 0 raises F_ankle_des: hold it while muscle 1 is already at its maximum.
            held = ((force >= f1_max) & (e > 0)) | ((force <= -f2_max) & (e < 0))
            integral = context.get_discrete_state(self._integral).get_value()
            new = np.clip(
                integral + np.where(held, 0.0, period * e), -params.integral_limit, params.integral_limit
            )
            discrete_state.get_mutable_vector(self._integral).SetFromVector(new)

        tickets = {self._inputs[n][0].ticket() for n in ("theta_des", "features")} | {self.xd_ticket()}
        self.DeclareVectorOutputPort(
            "F_ankle_des",
            self.batch_size,
            lambda c, out: out.SetFromVector(interleave(raw(c)[1]).reshape(-1)),
            prerequisites_of_calc=tickets,
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, update)
