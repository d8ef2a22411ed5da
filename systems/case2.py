"""Case 2 layer: the aggressive hip LQR on COM_x'' = C1 tau2.

Its closed-loop model, run forward from the present state for a preview time,
gives the paper's "closed-loop optimal state" COM_x_des for the ankle.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from logbalance.systems.batched import BatchedSystem, interleave
from logbalance.systems.body_features import F


class Case2Planner(BatchedSystem):
    """[tau2, COM_x_des] from [COM_x, COM_x_dot]. Input ``features``; outputs ``tau2``, ``com_x_des``.

    tau2 = tau2_eq - K [COM_x, COM_x_dot] [N m];
    COM_x_des = first row of expm((A - B K) preview) [COM_x, COM_x_dot] [m].
    """

    def __init__(
        self, gain: np.ndarray, closed_loop: np.ndarray, preview: float, tau2_eq: float, batch_size=1
    ):
        super().__init__(batch_size)
        k = np.asarray(gain, dtype=float).reshape(2)
        row = expm(np.asarray(closed_loop) * preview)[0]
        self.declare_input("features", len(F))

        def com_state(context):
            f = self.read(context, "features")
            return f[:, F["COM_x"]], f[:, F["COM_x_dot"]]

        def tau2(context):
            c, cd = com_state(context)
            return tau2_eq - (k[0] * c + k[1] * cd)

        def com_x_des(context):
            c, cd = com_state(context)
            return interleave(row[0] * c + row[1] * cd)

        self.declare_direct_output("tau2", 1, tau2, ("features",))
        self.declare_direct_output("com_x_des", 1, com_x_des, ("features",))
