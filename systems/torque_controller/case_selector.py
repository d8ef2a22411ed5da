"""Route the active case's hip torque and desired foot angle to the actuators."""

from __future__ import annotations

import numpy as np

from logbalance.systems.batched import BatchedSystem, interleave


class CaseSelector(BatchedSystem):
    """Inputs ``case``, ``tau2_case{1,2,3}``, ``theta_des_case{1,2,3}``; outputs ``tau2``, ``theta_des``."""

    def __init__(self, batch_size: int = 1):
        super().__init__(batch_size)
        self.declare_input("case", 1)
        for quantity in ("tau2", "theta_des"):
            names = [f"{quantity}_case{i}" for i in (1, 2, 3)]
            for name in names:
                self.declare_input(name, 1)
            self.declare_direct_output(quantity, 1, self._selector(names), ("case", *names))

    def _selector(self, names):
        def law(context):
            index = self.read(context, "case")[:, 0].astype(int) - 1
            choices = np.hstack([self.read(context, n) for n in names])
            return interleave(choices[np.arange(self.batch_size), index])

        return law
