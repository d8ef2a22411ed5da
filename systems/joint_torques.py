"""Assemble [tau1, tau2] per instance for the plant, saturating at the torque limits."""

from __future__ import annotations

import numpy as np

from logbalance.plants.human_limits import TorqueLimits
from logbalance.systems.batched import BatchedSystem, interleave


class JointTorques(BatchedSystem):
    """Inputs ``tau1``, ``tau2`` [N m]; output ``tau`` = [tau1, tau2] per instance, clamped to limits."""

    def __init__(self, limits: TorqueLimits | None = None, batch_size: int = 1):
        super().__init__(batch_size)
        lo, hi = (np.full(2, -np.inf), np.full(2, np.inf)) if limits is None else (limits.lower, limits.upper)
        self.declare_input("tau1", 1)
        self.declare_input("tau2", 1)

        def law(context):
            tau = interleave(self.read(context, "tau1"), self.read(context, "tau2"))
            return np.clip(tau, lo, hi)

        self.declare_direct_output("tau", 2, law, ("tau1", "tau2"))
