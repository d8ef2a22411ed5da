"""Horizontal hip kicks: a piecewise-constant force per instance on the control grid.

The schedule is a numeric parameter of the context, not of the system, so one
diagram serves every chunk of a study (a Diagram holding a Python system is
never freed, so building one per chunk would leak).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context

from logbalance.systems.batched import BatchedSystem

#: Per kick: start time [s], end time [s], F_x [N], F_y [N].
KICK_FIELDS = ("t_start", "t_end", "F_x", "F_y")


class HipForceSchedule(BatchedSystem):
    """Output ``hip_force`` [F_x, F_y] N per instance, latched at each sample k h.

    A kick acts on the samples k with t_start <= k h < t_end (times rounded to
    the grid), so its force is constant over whole control periods.
    """

    def __init__(self, max_kicks: int, period: float, batch_size: int = 1):
        super().__init__(batch_size)
        if max_kicks < 0:
            raise ValueError(f"max_kicks = {max_kicks}: must be >= 0")
        self.max_kicks = max_kicks
        self.period = period
        width = max(1, max_kicks) * len(KICK_FIELDS) * self.batch_size
        self._schedule = self.DeclareNumericParameter(BasicVector(np.zeros(width)))
        self._force = self.DeclareDiscreteState(np.zeros(2 * self.batch_size))
        self.DeclareStateOutputPort("hip_force", self._force)

        def update(context, discrete_state):
            k = round(context.get_time() / period)
            discrete_state.get_mutable_vector(self._force).SetFromVector(
                self.force_at(context, k).reshape(-1)
            )

        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, update)

    def schedule(self, context: Context) -> np.ndarray:
        """(N, K, 4) kicks; rows of zeros are no kick.

        Parameters
        ----------
        context : Context
            The system's context.
        """
        values = context.get_numeric_parameter(self._schedule).get_value()
        return values.reshape(self.batch_size, max(1, self.max_kicks), len(KICK_FIELDS))

    def set_schedule(self, context: Context, kicks: np.ndarray) -> None:
        """Set (N, K', 4) kicks with K' <= max_kicks (padded with no kick).

        Parameters
        ----------
        context : Context
            The system's context (mutable).
        """
        kicks = np.asarray(kicks, dtype=float)
        if kicks.ndim != 3 or kicks.shape[0] != self.batch_size or kicks.shape[2] != len(KICK_FIELDS):
            raise ValueError(f"kicks must have shape ({self.batch_size}, K, 4), not {kicks.shape}")
        if kicks.shape[1] > max(1, self.max_kicks):
            raise ValueError(f"{kicks.shape[1]} kicks per scenario; this diagram holds {self.max_kicks}")
        full = np.zeros((self.batch_size, max(1, self.max_kicks), len(KICK_FIELDS)))
        full[:, : kicks.shape[1]] = kicks
        context.get_mutable_numeric_parameter(self._schedule).SetFromVector(full.reshape(-1))

    def force_at(self, context: Context, k: int) -> np.ndarray:
        """(N, 2) hip force [F_x, F_y] [N] at sample k: the sum of the kicks on at k h.

        Parameters
        ----------
        context : Context
            The system's context (its schedule).
        k : int
            The sample's index.
        """
        kicks = self.schedule(context)
        start = np.rint(kicks[..., 0] / self.period)
        end = np.rint(kicks[..., 1] / self.period)
        on = (start <= k) & (k < end)
        return np.stack([(kicks[..., 2] * on).sum(axis=1), (kicks[..., 3] * on).sum(axis=1)], axis=-1)
