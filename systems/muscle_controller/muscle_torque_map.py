"""Joint torques to activations: the switched torque controller driving muscles.

The paper's future work, "the muscle controller in all three cases", taken
the way its Remark calls very likely to succeed: the switched controller's
(tau1, tau2) are carried by the muscles. At the held posture q, with r_i(q)
the signed lever of muscle i (``muscle_geometry.lever_arms``: the torque of
unit tension about its joint j(i), counter-clockwise positive),

    tau_p(q) = tau of the muscles at zero activation (all at F_i^0)
    F_i_des  = (tau_j(i) - tau_p,j(i)) / r_i                [N]
    a_i      = min{ softplus_k(F_i_des) / F_i^max, 1 }       (Eq. (lqr_filter))

so each joint's torque beyond the passive one is carried by its agonist (the
muscle whose lever has the deviation's sign, F_i_des > 0), the antagonist's
desired force is negative and filtered to about zero. Unsaturated, the
muscles reproduce the commanded torque to within the softplus corner.
"""

from __future__ import annotations

import numpy as np

from logbalance.plants import muscle_geometry as mg
from logbalance.plants.body_params import BodyParams
from logbalance.plants.muscle_params import MuscleParams
from logbalance.systems.batched import BatchedSystem
from logbalance.systems.muscle_controller.muscle_filters import lqr_filter


def torque_to_activation(
    tau: np.ndarray, q: np.ndarray, body: BodyParams, muscle: MuscleParams, sharpness: float
) -> np.ndarray:
    """(N, 4) activations [1] from (N, 2) torques [N m] at (N, 3) postures [rad]; see the module docstring.

    Parameters
    ----------
    tau : array (N, 2)
        Torques [tau1, tau2] [N m].
    q : array (N, 3)
        Postures (theta, alpha, beta) [rad].
    body : BodyParams
        The body.
    muscle : MuscleParams
        The muscles' geometry and strengths.
    sharpness : float
        The softplus's k [1/N] (muscle_filters.lqr_filter).
    """
    f0 = mg.equilibrium_forces(body, muscle)
    r = np.asarray(mg.lever_arms(q, body, muscle), dtype=float)
    h = r * np.asarray(mg.PAPER_SIGNS)
    tau_p = np.asarray(mg.joint_torques(np.broadcast_to(f0, r.shape), h), dtype=float)
    deviation = (np.asarray(tau, dtype=float) - tau_p)[:, list(mg.JOINT_OF_MUSCLE)]
    return lqr_filter(deviation / r, np.asarray(muscle.F_max), sharpness)


class TorqueToActivation(BatchedSystem):
    """Inputs ``tau`` [N m] and ``state`` (the held sample); output ``activation`` [a1..a4]."""

    def __init__(self, body: BodyParams, muscle: MuscleParams, sharpness: float, batch_size: int = 1):
        super().__init__(batch_size)
        self.declare_input("tau", 2)
        self.declare_input("state", 6)
        self.declare_direct_output(
            "activation",
            4,
            lambda c: torque_to_activation(
                self.read(c, "tau"), self.read(c, "state")[:, :3], body, muscle, sharpness
            ),
            ("tau", "state"),
        )
