"""A steady-state Kalman filter of the delayed, noisy measurement, on the sampled-data model.

On the measurement's own timeline (sample j = k - d_s at controller sample k):

    x_prior[j] = RK3 step of Eq. (1) from x_hat[j-1] with the torque v[j-1] = u[j-1-d_m]
    x_hat[j]   = x_prior[j] + L (y[k] - x_prior[j])

L is the steady-state gain of the model linearized at the equilibrium and
held over h (Phi = expm(A h), Gamma as for a zero-order hold), every state
measured: L = P (P + R)^-1 with P the prior covariance of the discrete Riccati
equation for Q = Gamma diag(s_a^2) Gamma^T + s_F^2 g_F g_F^T (the additive motor
noise, and a horizontal hip force of standard deviation s_F =
``estimator_force_std`` per period, g_F its zero-order-hold input: the pushes the
model does not know) and R the sensory noise's covariance in state coordinates
(SensorimotorParams). The
prior itself uses the nonlinear model (an extended filter with a fixed gain).
Before the first real measurement (k <= d_s) the estimate is x(0). The
filter keeps its own buffer of the last d_s + d_m + 1 commands.

.. pydrake_system::
    name: KalmanEstimator
    input_ports:
    - measurement  y[k + 1] at the sample instant (SensoryDelay's ``next``)
    - tau          commanded [tau1, tau2] N m per instance
    - state        the plant's state, read only at initialization
    output_ports:
    - state        x_hat of the newest measured sample, held over the period
    - next         its value after the sample at the present instant
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues
from scipy.linalg import expm, solve_discrete_are

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_on_log import linearize_at_equilibrium
from logbalance.systems.batched import BatchedSystem, apply_gain
from logbalance.systems.sensorimotor.sensorimotor_params import SensorimotorParams
from logbalance.systems.sensorimotor.sensory_delay import sensor_to_state
from logbalance.systems.sensorimotor.state_predictor import rk3_step, uniform_delays


def hip_force_input(body: BodyParams, step: float = 1.0) -> np.ndarray:
    """(6,) d x'/d F_x at the equilibrium: how a horizontal hip force [N] drives the state.

    Central differences of ``dynamics.forward_dynamics`` (exact to rounding: q'' is affine in the
    hip force).

    Parameters
    ----------
    body : BodyParams
        The model's body.
    step : float
        The difference step [N].
    """
    eq = dynamics.equilibrium(body)
    q, v, tau = eq.state[None, :3], eq.state[None, 3:], eq.tau[None, :]
    push = np.array([[step, 0.0]])
    rates = dynamics.forward_dynamics(q, v, tau, push, body) - dynamics.forward_dynamics(
        q, v, tau, -push, body
    )
    return np.concatenate([np.zeros(3), rates[0] / (2 * step)])


def kalman_gain(params: SensorimotorParams, body: BodyParams, period: float) -> np.ndarray:
    """The (6, 6) steady-state gain L of the module docstring.

    Parameters
    ----------
    params : SensorimotorParams
        The noise levels the filter is designed for (used whether or not the noise is on).
    body : BodyParams
        The model's body.
    period : float
        The control period h [s].
    """
    lin = linearize_at_equilibrium(body, output="state")
    a, b = lin.A(), np.column_stack([lin.B(), hip_force_input(body)])
    big = expm(np.block([[a, b], [np.zeros((3, 9))]]) * period)
    phi, gamma, push = big[:6, :6], big[:6, 6:8], big[:6, 8:]
    additive, _ = params.motor_std()
    force = params.estimator_force_std
    q = gamma @ gamma.T * additive**2 + push @ push.T * force**2 + 1e-12 * np.eye(6)
    spread = sensor_to_state(np.diag(params.sensory_std()))  # row i: sensor i's
    r = spread.T @ spread + 1e-12 * np.eye(6)
    p = solve_discrete_are(phi.T, np.eye(6), q, r)
    return p @ np.linalg.inv(p + r)


class KalmanEstimator(BatchedSystem):
    """The module docstring's system for N instances.

    Parameters
    ----------
    params : SensorimotorParams
        Delays (one per direction) and the design noise levels.
    period : float
        The control period h [s].
    model : BodyParams
        The model's body.
    tau_eq : array (2,)
        The torques [N m] held before t = 0.
    batch_size : int
        Instances N.
    """

    def __init__(
        self,
        params: SensorimotorParams,
        period: float,
        model: BodyParams,
        tau_eq: np.ndarray,
        batch_size: int = 1,
    ):
        super().__init__(batch_size)
        n = self.batch_size
        ds, dm = uniform_delays(params, period)
        span = ds + dm + 1
        gain = kalman_gain(params, model, period)
        self.gain = gain
        self.declare_input("measurement", 6)
        self.declare_input("tau", 2)
        self.declare_input("state", 6)
        held = np.tile(np.asarray(tau_eq, float).reshape(1, 1, 2), (n, span, 1))
        self._torques = self.DeclareDiscreteState(held.reshape(-1))
        self._estimate = self.DeclareDiscreteState(np.zeros(n * 6))
        self._count = self.DeclareDiscreteState(np.zeros(1))

        def count(context: Context) -> int:
            return int(context.get_discrete_state(self._count).get_value()[0])

        def sent_after(context: Context) -> np.ndarray:
            sent = context.get_discrete_state(self._torques).get_value().reshape(n, span, 2)
            if count(context) > 0:
                sent = np.concatenate([self.read(context, "tau")[:, None, :], sent[:, :-1]], axis=1)
            return sent

        def estimated(context: Context) -> np.ndarray:
            x = context.get_discrete_state(self._estimate).get_value().reshape(n, 6)
            if count(context) - ds <= 0:  # no measurement taken after t = 0 has arrived yet
                return x
            measured = self.read(context, "measurement")
            with np.errstate(over="ignore", invalid="ignore"):
                prior = rk3_step(x, sent_after(context)[:, span - 1, :], period, model)
                out = prior + apply_gain(gain, measured - prior)
            lost = ~np.isfinite(out).all(axis=1)  # an instance the model cannot follow (fallen)
            out[lost] = measured[lost]
            return out

        tickets = {self.xd_ticket(), self._inputs["measurement"][0].ticket(), self._inputs["tau"][0].ticket()}
        self.DeclareVectorOutputPort(
            "state",
            6 * n,
            lambda c, o: o.SetFromVector(c.get_discrete_state(self._estimate).get_value()),
            {self.xd_ticket()},
        )
        following = self.DeclareVectorOutputPort(
            "next", 6 * n, lambda c, o: o.SetFromVector(estimated(c).reshape(-1)), tickets
        )

        def update(context: Context, state: DiscreteValues) -> None:
            state.get_mutable_vector(self._estimate).SetFromVector(following.Eval(context))
            state.get_mutable_vector(self._torques).SetFromVector(sent_after(context).reshape(-1))
            state.get_mutable_vector(self._count).SetFromVector([count(context) + 1.0])

        def initialize(context: Context, state: DiscreteValues) -> None:
            state.get_mutable_vector(self._estimate).SetFromVector(self.read(context, "state").reshape(-1))
            state.get_mutable_vector(self._count).SetZero()

        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, update)
        self.DeclareInitializationDiscreteUpdateEvent(initialize)
