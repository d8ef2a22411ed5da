"""Case 3 layer: the LQR that restores the torso while keeping COM_x near zero.

Model: beta_tilde'' = C3 tau2, COM_x'' = g (COM_x - x_contact) / L + C4 tau2.
"""

from __future__ import annotations

import numpy as np

from logbalance.systems.batched import BatchedSystem, apply_gain, interleave
from logbalance.systems.body_features import F


class Case3Planner(BatchedSystem):
    """[tau2, x_contact_des] = [tau2_eq, 0] - K [beta_tilde, beta_tilde_dot, COM_x, COM_x_dot].

    Input ``features``; outputs ``tau2`` [N m] and ``x_contact_des`` [m].
    """

    def __init__(self, gain: np.ndarray, tau2_eq: float, batch_size: int = 1):
        super().__init__(batch_size)
        k = np.asarray(gain, dtype=float).reshape(2, 4)
        cols = [F["beta_tilde"], F["beta_tilde_dot"], F["COM_x"], F["COM_x_dot"]]
        self.declare_input("features", len(F))

        def law(context):
            u = -apply_gain(k, self.read(context, "features")[:, cols])
            return interleave(tau2_eq + u[:, 0], u[:, 1])

        self.declare_direct_outputs((("tau2", 1), ("x_contact_des", 1)), law, ("features",))
