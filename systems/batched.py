"""A base for controller layers that act on N stacked instances at once.

Every port carries the per-instance vectors stacked N times. A layer names its
ports and their per-instance widths, and writes its law once as a function of
(N, width) arrays; this base does the reshaping. Outputs of a direct layer
depend only on its inputs (prerequisites_of_calc), so Drake caches them
between the controller's samples instead of recomputing them at every
integrator stage.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, InputPort, LeafSystem, ValueProducer

from logbalance.plants.human_on_log import check_batch_size


class BatchedSystem(LeafSystem):
    """LeafSystem whose ports are per-instance vectors stacked N times."""

    def __init__(self, batch_size: int = 1):
        super().__init__()
        self.batch_size = check_batch_size(batch_size)
        self._inputs: dict[str, tuple[InputPort, int]] = {}

    def declare_input(self, name: str, width: int) -> InputPort:
        """Declare the input port ``name`` of ``width`` entries per instance (N width in all)."""
        port = self.DeclareVectorInputPort(name, width * self.batch_size)
        self._inputs[name] = (port, width)
        return port

    def read(self, context: Context, name: str) -> np.ndarray:
        """The named input as an (N, width) array.

        Parameters
        ----------
        context : Context
            The system's context.
        name : str
            A port declared by declare_input.
        """
        port, width = self._inputs[name]
        return port.Eval(context).reshape(self.batch_size, width)

    def declare_direct_output(
        self, name: str, width: int, law: Callable[[Context], np.ndarray], depends_on: tuple[str, ...]
    ) -> None:
        """An output computed by law(context) -> (N, width), cached on the named inputs only.

        Parameters
        ----------
        name : str
            The output port's name.
        width : int
            Per-instance width.
        law : callable
            law(context) -> (N, width) array.
        depends_on : tuple of str
            The inputs the law reads (its only prerequisites).
        """

        def calc(context: Context, output: BasicVector) -> None:
            output.SetFromVector(np.asarray(law(context), dtype=float).reshape(-1))

        tickets = {self._inputs[n][0].ticket() for n in depends_on}
        self.DeclareVectorOutputPort(name, width * self.batch_size, calc, prerequisites_of_calc=tickets)

    def declare_direct_outputs(
        self,
        ports: tuple[tuple[str, int], ...],
        law: Callable[[Context], np.ndarray],
        depends_on: tuple[str, ...],
    ) -> None:
        """Outputs (name, per-instance width) that slice one law(context) -> (N, sum of widths).

        The law is a Drake cache entry on the named inputs, so it is evaluated
        once per change of them, not once per port.

        Parameters
        ----------
        ports : tuple of (str, int)
            Output names and per-instance widths, in the law's column order.
        law : callable
            law(context) -> (N, sum of widths) array.
        depends_on : tuple of str
            The inputs the law reads (its only prerequisites).
        """
        tickets = {self._inputs[n][0].ticket() for n in depends_on}
        total = sum(width for _, width in ports)

        def calc(context: Context, value: AbstractValue) -> None:
            value.set_value(np.asarray(law(context), dtype=float).reshape(self.batch_size, total))

        entry = self.DeclareCacheEntry(
            "+".join(name for name, _ in ports),
            ValueProducer(allocate=AbstractValue.Make(np.zeros((self.batch_size, total))).Clone, calc=calc),
            tickets,
        )
        start = 0
        for name, width in ports:

            def output(context: Context, out: BasicVector, cols: slice = slice(start, start + width)) -> None:
                out.SetFromVector(entry.Eval(context)[:, cols].reshape(-1))

            self.DeclareVectorOutputPort(
                name, width * self.batch_size, output, prerequisites_of_calc={entry.ticket()}
            )
            start += width


def apply_gain(gain: np.ndarray, columns: np.ndarray) -> np.ndarray:
    """(N, m) = columns (N, n) times gain (m, n) transposed, summed in a fixed order.

    Not ``columns @ gain.T``: BLAS picks kernels by N, so a matrix product can
    differ in its last bit between a batch and a single instance, and scenario
    i must come out the same in any batch.

    Parameters
    ----------
    gain : array (m, n)
        The gain.
    columns : array (N, n)
        One row per instance.
    """
    gain = np.asarray(gain, dtype=float)
    out = np.zeros((columns.shape[0], gain.shape[0]))
    for i in range(gain.shape[0]):
        for j in range(gain.shape[1]):
            out[:, i] += gain[i, j] * columns[:, j]
    return out


def interleave(*columns: np.ndarray) -> np.ndarray:
    """Stack (N,) or (N, k) arrays side by side into (N, sum k).

    Parameters
    ----------
    columns : arrays (N,) or (N, k)
        The columns, in order.
    """
    return np.column_stack(columns)
