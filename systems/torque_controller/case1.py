"""Case 1 layers: the stiff hip PD, and the LQR on the single inverted pendulum.

With the hip stiff the body is one inverted pendulum of length L on a moving
contact, COM_x'' = g (COM_x - x_contact) / L (paper Eq. (eom_case1_1)); its
LQR gives the desired contact point x_contact_des.
"""

from __future__ import annotations

import numpy as np

from logbalance.systems.batched import BatchedSystem, apply_gain
from logbalance.systems.body_features import F


class HipPD(BatchedSystem):
    """tau2 = tau2_eq - kp eta_tilde - kd eta_tilde_dot [N m]: the paper's tau2 = -Kp eta - Kd eta'.

    Input ``features``; output ``tau2``. tau2_eq holds the torso against
    gravity at the equilibrium, so eta is stiff about its equilibrium value.
    """

    def __init__(self, kp: float, kd: float, tau2_eq: float, batch_size: int = 1):
        super().__init__(batch_size)
        self.declare_input("features", len(F))

        def law(context):
            f = self.read(context, "features")
            return tau2_eq - kp * f[:, F["eta_tilde"]] - kd * f[:, F["eta_tilde_dot"]]

        self.declare_direct_output("tau2", 1, law, ("features",))


class Case1Planner(BatchedSystem):
    """x_contact_des = -K s [m]. Input ``features``; output ``x_contact_des``.

    s = [COM_x, COM_x_dot] for a (1, 2) gain (the pendulum model), or every
    feature (FEATURES) for a (1, 8) gain (the "inner_loop" design).
    """

    def __init__(self, gain: np.ndarray, batch_size: int = 1):
        super().__init__(batch_size)
        k = np.asarray(gain, dtype=float).reshape(-1)
        if k.size == 2:
            cols = [F["COM_x"], F["COM_x_dot"]]
        elif k.size == len(F):
            cols = list(range(len(F)))
        else:
            raise ValueError(f"Case 1 gain of {k.size} columns: expected 2 or {len(F)}")
        self.declare_input("features", len(F))

        def law(context):
            return -apply_gain(k[None], self.read(context, "features")[:, cols])

        self.declare_direct_output("x_contact_des", 1, law, ("features",))
