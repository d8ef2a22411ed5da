"""What every layer reads: the held state turned into the paper's quantities.

The paper's controller sees (theta, alpha, beta_tilde), their rates, and COM_x.
"""

from __future__ import annotations

import numpy as np

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.systems.batched import BatchedSystem, interleave

#: Per-instance layout of the ``features`` port.
FEATURES = (
    "COM_x",
    "COM_x_dot",
    "beta_tilde",
    "beta_tilde_dot",
    "eta_tilde",
    "eta_tilde_dot",
    "theta",
    "theta_dot",
)
F = {name: i for i, name in enumerate(FEATURES)}


def body_features(x: np.ndarray, p: BodyParams) -> np.ndarray:
    """(N, 6) plant states -> (N, 8) features [m, m/s, rad, rad/s, ...] in the order of FEATURES.

    beta_tilde = beta - beta0; eta_tilde = (beta - alpha) - eta0, with eta0 the
    hip angle at the equilibrium.

    Parameters
    ----------
    x : array (N, 6)
        Plant states [theta, alpha, beta, rates] [rad, rad/s].
    p : BodyParams
        The body.
    """
    eq = dynamics.equilibrium(p).state
    com = dynamics.com(x[:, :3], x[:, 3:], p)
    eta0 = eq[2] - eq[1]
    return interleave(
        com[:, 0],
        com[:, 2],
        x[:, 2] - p.beta0,
        x[:, 5],
        x[:, 2] - x[:, 1] - eta0,
        x[:, 5] - x[:, 4],
        x[:, 0],
        x[:, 3],
    )


class BodyFeatures(BatchedSystem):
    """state [theta, alpha, beta, rates] -> features (see FEATURES); direct feedthrough."""

    def __init__(self, body: BodyParams, batch_size: int = 1):
        super().__init__(batch_size)
        self.body = body
        self.declare_input("state", 6)
        self.declare_direct_output(
            "features", len(FEATURES), lambda c: body_features(self.read(c, "state"), body), ("state",)
        )
