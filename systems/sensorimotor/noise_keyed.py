"""A batched system whose instances draw noise by key: the (seed, draw index) of each instance.

The keys are a numeric parameter of the context, so one diagram serves chunk after chunk: a run sets
its scenarios' keys (``set_noise_keys``) and the noise of scenario i is the same whatever batch,
chunk or worker it lands in (``noise_streams``).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context

from logbalance.systems.batched import BatchedSystem


class NoiseKeyed(BatchedSystem):
    """A BatchedSystem with a numeric parameter holding its instances' noise keys, (N, 2) ints.

    Parameters
    ----------
    batch_size : int
        Instances N.
    noise_keys : int array (N, 2) or None
        Per instance (the study's seed, the scenario's draw index); None: (0, i) for instance i.
    """

    def __init__(self, batch_size: int = 1, noise_keys: np.ndarray | None = None):
        super().__init__(batch_size)
        n = self.batch_size
        keys = np.column_stack([np.zeros(n), np.arange(n)]) if noise_keys is None else noise_keys
        self._keys = self.DeclareNumericParameter(BasicVector(np.asarray(keys, float).reshape(-1)))

    def noise_keys(self, context: Context) -> np.ndarray:
        """(N, 2) int keys (seed, draw index) of the instances' noise in ``context``.

        Parameters
        ----------
        context : Context
            This system's context.
        """
        return np.rint(context.get_numeric_parameter(self._keys).get_value()).astype(np.int64).reshape(-1, 2)

    def set_noise_keys(self, context: Context, keys: np.ndarray) -> None:
        """Set the (N, 2) keys (seed, draw index) of the instances' noise in ``context``.

        Parameters
        ----------
        context : Context
            This system's context.
        keys : int array (N, 2)
            Per instance (the study's seed, the scenario's draw index).
        """
        values = np.asarray(keys, dtype=np.int64).reshape(self.batch_size, 2).astype(float)
        context.get_mutable_numeric_parameter(self._keys).SetFromVector(values.reshape(-1))
