"""The fused float path of Eq. (1) equals the generic path bit for bit, and the dispatch picks it."""

from __future__ import annotations

import numpy as np
import pytest

from logbalance.plants import dynamics
from logbalance.plants import dynamics_float as fast
from logbalance.plants.body_params import BodyParams

BODY = BodyParams()


def _states(n: int, scale: float, seed: int) -> tuple[np.ndarray, ...]:
    """Random states of both signs about the equilibrium, torques and hip forces of both signs."""
    rng = np.random.default_rng(seed)
    eq = dynamics.equilibrium(BODY)
    x = eq.state + scale * rng.standard_normal((n, 6))
    tau = eq.tau + 300 * rng.standard_normal((n, 2))
    hip = 100 * rng.standard_normal((n, 2))
    return x[:, :3], x[:, 3:], tau, hip


@pytest.mark.parametrize(("scale", "seed"), [(0.01, 0), (0.3, 1), (1.5, 2)])
def test_fused_path_equals_the_generic_path_bit_for_bit(scale, seed):
    q, v, tau, hip = _states(500, scale, seed)
    generic = dynamics.generic_forward_dynamics(q, v, tau, hip, BODY)
    np.testing.assert_array_equal(fast.forward_dynamics(q, v, tau, hip, BODY), generic)
    np.testing.assert_array_equal(
        fast.contact_outputs(q, v, tau, hip, BODY), dynamics.generic_contact_outputs(q, v, tau, hip, BODY)
    )
    for got, want in zip(
        fast.affine_in_torques(q, v, BODY), dynamics.generic_affine_in_torques(q, v, BODY), strict=True
    ):
        np.testing.assert_array_equal(got, want)
    assert np.abs(generic).max() > 1.0  # the states are not trivially at rest


def test_dispatch_takes_the_fused_path_for_float_batches_only():
    q, v, tau, hip = _states(4, 0.1, 3)
    assert dynamics.uses_float_path(q, v, tau, hip)
    assert not dynamics.uses_float_path(q[0], v[0], tau[0], hip[0])  # one instance: the generic path
    assert not dynamics.uses_float_path(q.astype(object), v, tau, hip)
    np.testing.assert_array_equal(
        dynamics.forward_dynamics(q, v, tau, hip, BODY),
        dynamics.generic_forward_dynamics(q, v, tau, hip, BODY),
    )
    # A single instance still gives the same numbers through the generic path.
    one = dynamics.forward_dynamics(q[0], v[0], tau[0], hip[0], BODY)
    np.testing.assert_array_equal(one, fast.forward_dynamics(q[:1], v[:1], tau[:1], hip[:1], BODY)[0])


def test_fused_path_keeps_the_generic_paths_non_finite_values():
    q, v, tau, hip = _states(3, 0.1, 4)
    q[1, 0] = BODY.l0 / BODY.r  # the singular foot: d = 0, M singular
    v[2, 1] = np.inf
    with np.errstate(all="ignore"):
        got = fast.forward_dynamics(q, v, tau, hip, BODY)
        want = dynamics.generic_forward_dynamics(q, v, tau, hip, BODY)
    np.testing.assert_array_equal(got, want)
    assert not np.isfinite(got[1:]).all()
