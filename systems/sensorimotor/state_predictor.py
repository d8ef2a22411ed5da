"""The internal model: the present state predicted from a delayed measurement and the torques sent.

With a sensory delay of d_s periods and a motor delay of d_m, the measurement
at sample k is y[k] = x[k - d_s], and the torque computed now acts from
sample k + d_m on. The predictor integrates Eq. (1) (``dynamics.forward_dynamics``,
no hip force) from y[k] at sample max(k - d_s, 0) to sample k + d_m with the
torques the plant receives over those periods, v[j] = u[j - d_m] (tau_eq
before t = 0), which it keeps in its own buffer of the last d_s + d_m
commands. The controller then acts on x_hat[k] ~ x[k + d_m] as the undelayed
controller would at that sample: finite-spectrum assignment (Manitius &
Olbrot 1979) in its sampled-data form, a Smith predictor in state space.

Integration: Kutta's third-order Runge-Kutta (Drake's runge_kutta3 in fixed
steps, the closed loop's default) with ``predictor_substeps`` steps per period, the
torque held over each period. With the plant's own integrator and no noise
or disturbance the prediction is the plant's trajectory to rounding. With
``predictor_stride`` s > 1 the rollout takes one step per s periods (the last
one shorter), its torque the mean of those periods' torques: about D / s model
evaluations per period instead of D, with a step error of the order of (s h)^4
over the model's time scales.

.. pydrake_system::
    name: StatePredictor
    input_ports:
    - measurement  y[k + 1] at the sample instant (SensoryDelay's ``next``)
    - tau          commanded [tau1, tau2] N m per instance (u, before the motor delay)
    - state        the plant's state, read only at initialization (x_hat = x(0) before t = 0)
    output_ports:
    - state        x_hat[k], held over [k h, (k + 1) h)
    - next         x_hat[k + 1] from the present inputs (for systems updating at the same instant)
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.validation import InputError
from logbalance.systems.batched import BatchedSystem
from logbalance.systems.sensorimotor.sensorimotor_params import SensorimotorParams


def rk3_step(x: np.ndarray, tau: np.ndarray, dt: float, body: BodyParams) -> np.ndarray:
    """One step of Kutta's third-order Runge-Kutta of Eq. (1), torque held, no hip force.

    Parameters
    ----------
    x : array (N, 6)
        The state [theta, alpha, beta, rates] [rad, rad/s].
    tau : array (N, 2)
        The torques [N m] held over the step.
    dt : float
        The step [s].
    body : BodyParams
        The model's body.
    """
    hip = np.zeros((len(x), 2))

    def f(state: np.ndarray) -> np.ndarray:
        q, v = state[:, :3], state[:, 3:]
        return np.concatenate([v, dynamics.forward_dynamics(q, v, tau, hip, body)], axis=1)

    k1 = f(x)
    k2 = f(x + (dt / 2) * k1)
    k3 = f(x + dt * (2 * k2 - k1))
    return x + (dt / 6) * (k1 + 4 * k2 + k3)


def uniform_delays(params: SensorimotorParams, period: float) -> tuple[int, int]:
    """(d_s, d_m) periods; InputError unless every channel has the same delay (the predictor's need).

    Parameters
    ----------
    params : SensorimotorParams
        The delays.
    period : float
        The control period h [s].
    """
    sensory, motor = params.delay_steps(period)
    for name, steps in (("sensory_delay", sensory), ("motor_delay", motor)):
        if len(set(steps.tolist())) != 1:
            raise InputError(
                f"SensorimotorParams.{name} = {getattr(params, name)!r}: the predictor needs one delay "
                "for every channel"
            )
    return int(sensory[0]), int(motor[0])


class StatePredictor(BatchedSystem):
    """The module docstring's system for N instances.

    Parameters
    ----------
    params : SensorimotorParams
        Delays (one per direction) and ``predictor_substeps``.
    period : float
        The control period h [s].
    model : BodyParams
        The body of the internal model (the plant's for a perfect model).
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
        span = ds + dm
        dt = period / params.predictor_substeps
        stride = params.predictor_stride
        self.declare_input("measurement", 6)
        self.declare_input("tau", 2)
        self.declare_input("state", 6)
        held = np.tile(np.asarray(tau_eq, float).reshape(1, 1, 2), (n, span, 1))
        self._torques = self.DeclareDiscreteState(held.reshape(-1)) if span else None
        self._estimate = self.DeclareDiscreteState(np.zeros(n * 6))
        self._count = self.DeclareDiscreteState(np.zeros(1))

        def sent_after(context: Context) -> np.ndarray:
            """The torque buffer after the sample at this instant, newest first."""
            k = int(context.get_discrete_state(self._count).get_value()[0])
            sent = context.get_discrete_state(self._torques).get_value().reshape(n, span, 2)
            if k > 0:  # the command held over the period that ends now
                sent = np.concatenate([self.read(context, "tau")[:, None, :], sent[:, :-1]], axis=1)
            return sent

        def predicted(context: Context) -> np.ndarray:
            """x_hat after the sample at this instant; the measurement where the rollout overflows
            (an instance far from any posture the model holds, such as one that has fallen)."""
            measured = self.read(context, "measurement")
            if not span:
                return measured
            with np.errstate(over="ignore", invalid="ignore"):
                x = rollout(context, measured)
            lost = ~np.isfinite(x).all(axis=1)
            x[lost] = measured[lost]
            return x

        def rollout(context: Context, x: np.ndarray) -> np.ndarray:
            k = int(context.get_discrete_state(self._count).get_value()[0])
            sent = sent_after(context)
            periods = list(range(max(k - ds, 0), k + dm))
            if stride == 1:
                for j in periods:
                    tau = sent[:, k - j + dm - 1, :]
                    for _ in range(params.predictor_substeps):
                        x = rk3_step(x, tau, dt, model)
                return x
            for start in range(0, len(periods), stride):
                group = [k - j + dm - 1 for j in periods[start : start + stride]]
                x = rk3_step(x, sent[:, group, :].mean(axis=1), len(group) * period, model)
            return x

        tickets = {self.xd_ticket(), self._inputs["measurement"][0].ticket(), self._inputs["tau"][0].ticket()}
        self.DeclareVectorOutputPort(
            "state",
            6 * n,
            lambda c, o: o.SetFromVector(c.get_discrete_state(self._estimate).get_value()),
            {self.xd_ticket()},
        )
        following = self.DeclareVectorOutputPort(
            "next", 6 * n, lambda c, o: o.SetFromVector(predicted(c).reshape(-1)), tickets
        )

        def update(context: Context, state: DiscreteValues) -> None:
            # The port's cached value: the systems updating at this instant read the same one.
            state.get_mutable_vector(self._estimate).SetFromVector(following.Eval(context))
            if span:
                state.get_mutable_vector(self._torques).SetFromVector(sent_after(context).reshape(-1))
            k = context.get_discrete_state(self._count).get_value()[0]
            state.get_mutable_vector(self._count).SetFromVector([k + 1.0])

        def initialize(context: Context, state: DiscreteValues) -> None:
            state.get_mutable_vector(self._estimate).SetFromVector(self.read(context, "state").reshape(-1))
            state.get_mutable_vector(self._count).SetZero()

        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, update)
        self.DeclareInitializationDiscreteUpdateEvent(initialize)
