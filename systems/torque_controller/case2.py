"""Case 2 layer: the aggressive hip LQR driving the COM (design model: Case2Params.model).

Its closed-loop model, run forward from the present state for a preview time,
gives the paper's "closed-loop optimal state" COM_x_des for the ankle.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from logbalance.systems.batched import BatchedSystem, apply_gain
from logbalance.systems.body_features import F


class Case2Planner(BatchedSystem):
    """[tau2, COM_x_des] from the model's state s. Input ``features``; outputs ``tau2``, ``com_x_des``.

    s = [COM_x, COM_x_dot] for a (1, 2) gain (model "com"), or
    [beta_tilde, beta_tilde_dot, COM_x, COM_x_dot] for a (1, 4) gain (model "torso");
    tau2 = tau2_eq - K s [N m];
    COM_x_des = the COM_x row of expm((A - B K) preview) s [m].
    """

    def __init__(
        self, gain: np.ndarray, closed_loop: np.ndarray, preview: float, tau2_eq: float, batch_size=1
    ):
        super().__init__(batch_size)
        k = np.asarray(gain, dtype=float).reshape(-1)
        if k.size == 2:
            cols, com_row = [F["COM_x"], F["COM_x_dot"]], 0
        elif k.size == 4:
            cols, com_row = [F["beta_tilde"], F["beta_tilde_dot"], F["COM_x"], F["COM_x_dot"]], 2
        else:
            raise ValueError(f"Case 2 gain of {k.size} columns: expected 2 or 4")
        row = expm(np.asarray(closed_loop) * preview)[com_row]
        self.declare_input("features", len(F))

        def state(context):
            return self.read(context, "features")[:, cols]

        def tau2(context):
            return tau2_eq - apply_gain(k[None], state(context))[:, 0]

        def com_x_des(context):
            return apply_gain(row[None], state(context))

        self.declare_direct_output("tau2", 1, tau2, ("features",))
        self.declare_direct_output("com_x_des", 1, com_x_des, ("features",))
