"""The motor channel: the commanded torques delayed by whole control periods, with motor noise.

    tau_c(t) = u_c[k - d_c] + s_a w_c[k] + s_s |u_c[k - d_c]| v_c[k]     for t in [k h, (k + 1) h)

u[k] is the command held over period k (the controller's output). A ring
buffer in discrete state, updated every period (with u[k-1] from t = h on), holds the last
max(d) commands, filled with ``tau_eq`` (the torque held before t = 0) at
construction; a channel with d_c = 0 passes its command through. The
standard normals w, v (optional) are drawn at each sample from the stream
"motor" of the instance's key (noise_streams); s_a, s_s are
SensorimotorParams.motor_std() (motor_noise_additive and motor_noise_signal times noise_scale).
With ``limits`` (the body's torque capacity) the noise cannot carry a torque
past a bound the command itself respects: tau_c is clipped to
[min(lower_c, u_c), max(upper_c, u_c)] (a command outside the limits, the
safety filter's least violation, passes as it is).

.. pydrake_system::
    name: MotorDelay
    input_ports:
    - tau   commanded [tau1, tau2] N m per instance
    output_ports:
    - tau   applied [tau1, tau2] N m per instance
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues

from logbalance.plants.human_limits import TorqueLimits
from logbalance.systems.sensorimotor.noise_keyed import NoiseKeyed
from logbalance.systems.sensorimotor.noise_streams import NoiseStream
from logbalance.systems.sensorimotor.sensorimotor_params import SensorimotorParams


class MotorDelay(NoiseKeyed):
    """The module docstring's system for N instances.

    Parameters
    ----------
    params : SensorimotorParams
        Delays and noise.
    period : float
        The control period h [s].
    tau_eq : array (2,)
        The torques [N m] held before t = 0.
    batch_size : int
        Instances N.
    noise_keys : int array (N, 2) or None
        Default per-instance keys (seed, draw index) of the noise; None: (0, i).
    limits : TorqueLimits or None
        The torque capacity the noise cannot push past (module docstring); None: unbounded.
    """

    def __init__(
        self,
        params: SensorimotorParams,
        period: float,
        tau_eq: np.ndarray,
        batch_size: int = 1,
        noise_keys=None,
        limits: TorqueLimits | None = None,
    ):
        super().__init__(batch_size, noise_keys)
        n = self.batch_size
        _, delays = params.delay_steps(period)
        self.delays = delays
        slots = int(delays.max()) + 1  # slot 0: the live command
        self.declare_input("tau", 2)
        held = np.tile(np.asarray(tau_eq, float).reshape(1, 1, 2), (n, slots - 1, 1))
        self._buffer = self.DeclareDiscreteState(held.reshape(-1)) if slots > 1 else None
        self._draws = self.DeclareDiscreteState(np.zeros(n * 4))
        self._count = self.DeclareDiscreteState(np.zeros(1))
        stream = NoiseStream("motor", 4)
        additive, signal = params.motor_std()
        columns = np.arange(2)

        def stored(context: Context) -> np.ndarray:
            if self._buffer is None:
                return np.zeros((n, 0, 2))
            return context.get_discrete_state(self._buffer).get_value().reshape(n, slots - 1, 2)

        def applied(context: Context) -> np.ndarray:
            commands = np.concatenate([self.read(context, "tau")[:, None, :], stored(context)], axis=1)
            tau = commands[:, delays, columns]
            if not params.motor_noise:
                return tau
            w = context.get_discrete_state(self._draws).get_value().reshape(n, 4)
            noisy = tau + additive * w[:, :2] + signal * np.abs(tau) * w[:, 2:]
            if limits is None:
                return noisy
            return np.clip(noisy, np.minimum(limits.lower, tau), np.maximum(limits.upper, tau))

        def update(context: Context, state: DiscreteValues) -> None:
            count = context.get_discrete_state(self._count).get_value()[0]
            if self._buffer is not None and count > 0:  # the command held over the period ending now
                new = np.concatenate([self.read(context, "tau")[:, None, :], stored(context)[:, :-1]], axis=1)
                state.get_mutable_vector(self._buffer).SetFromVector(new.reshape(-1))
            if params.motor_noise:
                draws = stream.at(self.noise_keys(context), int(count))
                state.get_mutable_vector(self._draws).SetFromVector(draws.reshape(-1))
            state.get_mutable_vector(self._count).SetFromVector([count + 1.0])

        tickets = {self.xd_ticket(), self._inputs["tau"][0].ticket()}
        self.DeclareVectorOutputPort(
            "tau", 2 * n, lambda c, o: o.SetFromVector(applied(c).reshape(-1)), tickets
        )
        # One event at every sample k h from t = 0, at the same instants as the controller's: the buffer
        # takes u[k-1] from k = 1 on (the command before t = 0 is tau_eq); the draws of period k are taken.
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, update)
