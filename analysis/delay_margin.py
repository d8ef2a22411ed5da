"""The critical feedback delay of the linearized sampled-data loop, with and without a state predictor.

The loop of ``closed_loop_stability.linear_loop`` (plant x[k+1] = Phi x[k] + Gamma v[k],
controller u[k] = K_x x_c[k] + K_I I[k], I[k+1] = I[k] + h E x_c[k], x_c the
state the controller acts on) with a total delay of D = d_s + d_m periods, as
shift-register states:

    v[k]   = u[k - d_m]                     (motor delay; the commands u[k-1..k-D] are states)
    x_c[k] = x[k - d_s]                     (no compensation; x[k-1..k-d_s] are states)
    x_c[k] = Phi_m^D x[k - d_s] + sum_{i=1..D} Phi_m^(i-1) Gamma_m u[k - i]   (the predictor)

where (Phi_m, Gamma_m) is the predictor's model, the linearization of its body.
Without compensation the spectrum depends only on D (delays commute in a linear
loop), so the sensory part is put on the motor side, which needs fewer states.
The critical delay is the smallest D at which an eigenvalue of the map leaves
the unit circle.
"""

from __future__ import annotations

import numpy as np

from logbalance.analysis.closed_loop_stability import LinearLoop
from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.systems.torque_controller.controller_params import ControllerParams
from logbalance.systems.torque_controller.switched_controller import build_switched_controller


def delayed_map(
    loop: LinearLoop, sensory: int, motor: int, model: tuple[np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """The one-period map of the loop with ``sensory`` + ``motor`` periods of delay.

    State order: x[k] (6), I[k] (1), x[k-1..k-d_s] (6 d_s), u[k-1..k-D] (2 D).

    Parameters
    ----------
    loop : LinearLoop
        The undelayed loop.
    sensory, motor : int
        The delays d_s, d_m [periods], >= 0.
    model : (Phi_m, Gamma_m) or None
        The predictor's model; None: no predictor (the controller acts on x[k - d_s]).
    """
    ds, dm = int(sensory), int(motor)
    total = ds + dm
    size = 7 + 6 * ds + 2 * total
    xs = slice(0, 6)

    def past_x(i: int) -> slice:  # x[k - i], i >= 1
        return slice(7 + 6 * (i - 1), 7 + 6 * i)

    def past_u(i: int) -> slice:  # u[k - i], i >= 1
        start = 7 + 6 * ds + 2 * (i - 1)
        return slice(start, start + 2)

    # x_c = C z, the state the controller acts on.
    c = np.zeros((6, size))
    measured = xs if ds == 0 else past_x(ds)
    if model is None:
        c[:, measured] = np.eye(6)
    else:
        phi_m, gamma_m = model
        c[:, measured] = np.linalg.matrix_power(phi_m, total)
        for i in range(1, total + 1):
            c[:, past_u(i)] = np.linalg.matrix_power(phi_m, i - 1) @ gamma_m
    u = loop.k_x @ c  # u[k] = U z
    u[:, 6] += loop.k_i
    a = np.zeros((size, size))
    a[xs, xs] = loop.phi
    if dm == 0:
        a[xs] += loop.gamma @ u
    else:
        a[xs, past_u(dm)] = loop.gamma
    a[6] = loop.period * (loop.e_x @ c)
    a[6, 6] += 1.0
    if ds:
        a[past_x(1), xs] = np.eye(6)
        for i in range(2, ds + 1):
            a[past_x(i), past_x(i - 1)] = np.eye(6)
    if total:
        a[past_u(1)] = u
        for i in range(2, total + 1):
            a[past_u(i), past_u(i - 1)] = np.eye(2)
    return a


def spectral_radius(matrix: np.ndarray) -> float:
    """max |eigenvalue| of ``matrix``.

    Parameters
    ----------
    matrix : array (n, n)
        A one-period map.
    """
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def critical_delay(
    loop: LinearLoop,
    *,
    max_periods: int,
    predictor_model: tuple[np.ndarray, np.ndarray] | None = None,
    sensory_share: float = 0.0,
) -> int | None:
    """The smallest total delay D [periods] <= max_periods at which the loop is unstable; None if none.

    Parameters
    ----------
    loop : LinearLoop
        The undelayed loop.
    max_periods : int
        The largest delay tried.
    predictor_model : (Phi_m, Gamma_m) or None
        With a predictor, its model; None: no compensation.
    sensory_share : float
        The fraction of D on the sensory side (rounded down), in [0, 1]; without a predictor
        it changes only the map's size, not its spectrum.
    """
    for total in range(max_periods + 1):
        ds = int(np.floor(sensory_share * total))
        if spectral_radius(delayed_map(loop, ds, total - ds, predictor_model)) >= 1.0:
            return total
    return None


def oscillation_growth(
    body: BodyParams,
    params: ControllerParams,
    delay: int,
    *,
    lean: float = 1e-5,
    horizon: float = 0.75,
    predictor: bool = False,
) -> float:
    """How the loop's oscillation grows in simulation: the largest second difference of the state
    over the last third of the horizon over that of the second third (> 1: unstable).

    The nonlinear closed loop (no kicks) starts from the equilibrium with the leg tilted by
    ``lean`` [rad], with a sensory delay of ``delay`` periods. The second difference over a
    period weights an oscillation at frequency f by (2 pi f h)^2, so the slow modes of the
    loop hardly count.

    Parameters
    ----------
    body : BodyParams
        The body.
    params : ControllerParams
        The controller.
    delay : int
        The sensory delay [periods].
    lean : float
        The initial tilt of the leg [rad] from the equilibrium.
    horizon : float
        The simulated time [s].
    predictor : bool
        Whether the controller predicts the state (SensorimotorParams.predictor).
    """
    from logbalance.systems.loop.simulation import BatchSimulator
    from logbalance.systems.sensorimotor.sensorimotor_params import SensorimotorParams

    h = params.control_period
    sensorimotor = SensorimotorParams(sensory_delay=delay * h, predictor=predictor)
    diagram = build_switched_controller(body=body, params=params, sensorimotor=sensorimotor)
    sim = BatchSimulator(body=body, controller=params, horizon=horizon, controller_diagram=diagram)
    x0 = dynamics.equilibrium(body).state.copy()
    x0[1] += lean
    frame = sim.run(x0[None], record=[0]).trajectories[0]
    x = frame.iloc[:, 1:7].to_numpy()
    second = np.abs(np.diff(x, n=2, axis=0)).max(axis=1)
    third = len(second) // 3
    return float(second[2 * third :].max() / second[third : 2 * third].max())
