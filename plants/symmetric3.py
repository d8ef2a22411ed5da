"""The solve of a symmetric 3x3 system by its adjugate, on any numeric type.

Written once for both paths of the equations of motion: ``dynamics.solve_symmetric3`` (floats,
batched arrays, AutoDiffXd and Expression object arrays) and the fused float path
(``dynamics_float``), so that both do the same operations in the same order.
"""

from __future__ import annotations

from typing import Any


def adjugate_solve(m: tuple[Any, ...], r: tuple[Any, Any, Any]) -> tuple[Any, Any, Any]:
    """(x0, x1, x2) with M x = r, M symmetric with upper triangle m = (M00, M01, M02, M11, M12, M22).

    Parameters
    ----------
    m : 6-tuple
        M's entries (M00, M01, M02, M11, M12, M22), scalars or arrays of one shape.
    r : 3-tuple
        The right-hand side's entries, of the same shape.
    """
    a, bb, c, d, e, f = m
    co_a = d * f - e * e
    co_b = c * e - bb * f
    co_c = bb * e - c * d
    co_d = a * f - c * c
    co_e = bb * c - a * e
    co_f = a * d - bb * bb
    det = a * co_a + bb * co_b + c * co_c
    r0, r1, r2 = r
    return (
        (co_a * r0 + co_b * r1 + co_c * r2) / det,
        (co_b * r0 + co_d * r1 + co_e * r2) / det,
        (co_c * r0 + co_e * r1 + co_f * r2) / det,
    )
