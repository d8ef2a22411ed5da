"""Case 2 layer: the aggressive hip LQR driving the COM, on the paper's model COM_x'' = C1 tau2.

Its second output is the COM_x that Eq. (ankle_nl) maps to the foot angle
(foot_angle.ComToFootAngle): the present COM_x.
"""

from __future__ import annotations

import numpy as np

from logbalance.systems.batched import BatchedSystem, apply_gain
from logbalance.systems.body_features import F


class Case2Planner(BatchedSystem):
    """tau2 = tau2_eq - K [COM_x, COM_x_dot] [N m] and COM_x_des = COM_x [m].

    K is ``forward_gain`` while COM_x > 0 when one is given, else ``gain``.

    Input ``features`` (body_features.FEATURES); outputs ``tau2``, ``com_x_des``.

    Parameters
    ----------
    gain : (1, 2) array
        The LQR gain K on [COM_x, COM_x_dot] [N m/m, N m s/m] (design_models.LqrGains.case2).
    tau2_eq : float
        The hip torque at the equilibrium [N m].
    batch_size : int
        Instances N.
    forward_gain : (1, 2) array or None
        The gain K while COM_x > 0 (design_models.LqrGains.case2_forward); None: ``gain`` there too.
    """

    def __init__(
        self, gain: np.ndarray, tau2_eq: float, batch_size: int = 1, forward_gain: np.ndarray | None = None
    ):
        super().__init__(batch_size)
        k = np.asarray(gain, dtype=float).reshape(-1)
        kf = None if forward_gain is None else np.asarray(forward_gain, dtype=float).reshape(-1)
        for g in (k, kf):
            if g is not None and g.size != 2:
                raise ValueError(f"Case 2 gain of {g.size} columns: expected 2")
        cols = [F["COM_x"], F["COM_x_dot"]]
        self.declare_input("features", len(F))

        def tau2(context):
            s = self.read(context, "features")[:, cols]
            out = tau2_eq - apply_gain(k[None], s)[:, 0]
            if kf is not None:
                out = np.where(s[:, 0] > 0, tau2_eq - apply_gain(kf[None], s)[:, 0], out)
            return out

        def com_x_des(context):
            return self.read(context, "features")[:, F["COM_x"] : F["COM_x"] + 1]

        self.declare_direct_output("tau2", 1, tau2, ("features",))
        self.declare_direct_output("com_x_des", 1, com_x_des, ("features",))
