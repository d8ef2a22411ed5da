"""The four muscles as a Drake LeafSystem with a batch axis: activations in, joint torques out.

    F_i = a_i F_i^max + F_i^0                    (paper Eq. (muscle_activation))
    tau1 = F2 h2 - F1 h1,  tau2 = F4 h4 - F3 h3  (paper Eq. (eom_muscle))

with a_i clipped to [0, 1] and F_i^0 >= 0, so F_i >= 0: a muscle only pulls.
The geometry (insertion points, moment arms h_i(q), the derived F_i^0) lives
in ``logbalance.plants.muscle_geometry``; the force law and the activation
dynamics are the pure functions below; this file wires them to ports.

With ``MuscleParams.activation_dynamics`` the force follows an effective
activation e_i, continuous state (per instance [e1, e2, e3, e4], unit 1,
default 0), with

    de_i/dt = (u_i - e_i) / tau,  tau = tau_act if u_i > e_i else tau_deact,

u_i the clipped input. The switch is exact for double and, by the value, for
AutoDiffXd (at u = e it takes the deactivation branch, as MuJoCo does, so
Linearize there gives -1/tau_deact); for Expression it is an if_then_else,
which Drake's symbolic Jacobian cannot differentiate. A positive
``activation_smoothing`` replaces the switch, in every scalar type alike, by
the tanh blend 1/tau = w/tau_act + (1 - w)/tau_deact, w = (1 + tanh((u - e)/
width))/2. The activation clip works the same way: exact for double, by the
value for AutoDiffXd (boundaries belong to the range, so a = 0 keeps its
derivative F^max, which Linearize at the equilibrium a = 0 needs), an
if_then_else for Expression.

.. pydrake_system::
    name: MuscleActuators
    input_ports:
    - activation   [a1, a2, a3, a4] 1                (zero if unconnected)
    - state        the plant's 6-vector [rad, rad/s]  (required)
    output_ports:
    - tau                [tau1, tau2] N m  (connect to HumanOnLog's tau)
    - muscle_force       [F1, F2, F3, F4] N
    - moment_arm         [h1, h2, h3, h4] m (the paper's signed h_i)
    - activation_excess  [a_i - clip(a_i)] 1: zero where the input is in [0, 1]

Every port is the per-instance vector stacked N times. Without activation
dynamics ``tau`` and ``muscle_force`` feed through from ``activation``; with
it they depend on the state only. Only q of the state input is used (no
force-length or force-velocity effects, as in the paper).
``activation_excess`` exists so a logger can count clipped inputs: a
controller asking for the impossible is reported, not hidden.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.symbolic import Expression, if_then_else
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from logbalance.plants import muscle_geometry as mg
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_on_log import NUM_STATES, check_batch_size
from logbalance.plants.muscle_params import MuscleParams

NUM_MUSCLES = 4
FORCE_NAMES = ("F1", "F2", "F3", "F4")
MOMENT_ARM_NAMES = ("h1", "h2", "h3", "h4")
TAU_NAMES = ("tau1", "tau2")


def _pick(d: Any, if_positive: Any, otherwise: Any) -> Any:
    """if_positive where d > 0, else otherwise, for one scalar of any Drake type."""
    if isinstance(d, Expression):
        return if_then_else(d > 0, if_positive, otherwise)
    value = d.value() if isinstance(d, AutoDiffXd) else d
    return if_positive if value > 0 else otherwise


def _select_positive(d: Any, if_positive: Any, otherwise: Any) -> Any:
    """Elementwise ``np.where(d > 0, ...)`` that also works on AutoDiffXd and Expression arrays."""
    d = np.asarray(d)
    if d.dtype != object:
        return np.where(d > 0, if_positive, otherwise)
    return np.vectorize(_pick, otypes=[object])(d, if_positive, otherwise)


def clip_activation(a: Any) -> Any:
    """a clipped to [0, 1] [1], elementwise; NaN stays NaN (it is flagged, not hidden).

    For AutoDiffXd the boundaries belong to the range, so an input at exactly
    0 or 1 keeps its derivatives.
    """
    a = np.asarray(a)
    if a.dtype != object:
        return np.clip(a, 0.0, 1.0)
    zero = 0.0 * a  # keeps each element's derivative size
    low = _select_positive(-a, zero, a)
    return _select_positive(low - 1.0, zero + 1.0, low)


def out_of_range(a: np.ndarray) -> np.ndarray:
    """Boolean mask of float activations outside [0, 1] (NaN included).

    Parameters
    ----------
    a : array
        Activations [1].
    """
    a = np.asarray(a, dtype=float)
    return ~((a >= 0.0) & (a <= 1.0))


def muscle_forces(a: Any, f_max: Any, f0: Any) -> Any:
    """F_i = clip(a_i) F_i^max + F_i^0 [N], shape (..., 4); >= 0 whenever F^0 >= 0.

    Parameters
    ----------
    a : array (..., 4)
        Activations [1], clipped to [0, 1].
    f_max : array (4,)
        Maximal forces [N].
    f0 : array (4,)
        Forces at zero activation [N].
    """
    return clip_activation(a) * np.asarray(f_max) + np.asarray(f0)


def activation_rate(u: Any, e: Any, muscle: MuscleParams) -> Any:
    """de/dt [1/s] of the effective activation e toward the (clipped) input u; see the module docstring.

    Parameters
    ----------
    u : array
        The commanded activation [1], clipped to [0, 1].
    e : array
        The effective activation [1].
    muscle : MuscleParams
        The activation and deactivation time constants and smoothing.
    """
    d = u - e
    rate_act, rate_deact = 1.0 / muscle.tau_act, 1.0 / muscle.tau_deact
    if muscle.activation_smoothing > 0:
        w = 0.5 * (1.0 + np.tanh(d / muscle.activation_smoothing))
        return d * (w * rate_act + (1.0 - w) * rate_deact)
    return d * _select_positive(d, rate_act, rate_deact)


def _values(a: np.ndarray) -> np.ndarray | None:
    """Float values of a double or AutoDiffXd array; None for Expression."""
    if a.dtype != object:
        return a
    if all(isinstance(x, AutoDiffXd) for x in a.flat):
        return np.vectorize(lambda x: x.value(), otypes=[float])(a)
    return None


@TemplateSystem.define("MuscleActuators_")
def MuscleActuators_(T):
    class Impl(LeafSystem_[T]):
        """Four muscles per instance; see the module docstring for ports and state."""

        def _construct(
            self,
            body: BodyParams = BodyParams(),
            muscle: MuscleParams = MuscleParams(),
            batch_size: int = 1,
            converter=None,
        ):
            LeafSystem_[T].__init__(self, converter)
            if not isinstance(body, BodyParams):
                raise TypeError(f"body must be a BodyParams, not {type(body).__name__}")
            if not isinstance(muscle, MuscleParams):
                raise TypeError(f"muscle must be a MuscleParams, not {type(muscle).__name__}")
            self.body, self.muscle = body, muscle
            self.batch_size = n = check_batch_size(batch_size)
            self.f_max = np.array(muscle.F_max)
            self.f0 = mg.equilibrium_forces(body, muscle)  # also checks body and muscle fit together
            self._activation = self.DeclareVectorInputPort("activation", NUM_MUSCLES * n)
            self._state = self.DeclareVectorInputPort("state", NUM_STATES * n)
            if muscle.activation_dynamics:
                self.DeclareContinuousState(NUM_MUSCLES * n)
                drive = self.xc_ticket()
            else:
                drive = self._activation.ticket()
            q_ticket = self._state.ticket()
            self.DeclareVectorOutputPort(
                "tau", 2 * n, self._calc_tau, prerequisites_of_calc={drive, q_ticket}
            )
            self.DeclareVectorOutputPort(
                "muscle_force", NUM_MUSCLES * n, self._calc_force, prerequisites_of_calc={drive}
            )
            self.DeclareVectorOutputPort(
                "moment_arm", NUM_MUSCLES * n, self._calc_moment_arm, prerequisites_of_calc={q_ticket}
            )
            self.DeclareVectorOutputPort(
                "activation_excess",
                NUM_MUSCLES * n,
                self._calc_excess,
                prerequisites_of_calc={self._activation.ticket()},
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.body, other.muscle, other.batch_size, converter=converter)

        def _raw_activation(self, context):
            port = self._activation
            if port.HasValue(context):
                return port.Eval(context).reshape(self.batch_size, NUM_MUSCLES)
            return np.zeros((self.batch_size, NUM_MUSCLES))

        def _input_activation(self, context):
            """The activation input, checked under the "raise" policy; clipped later, once."""
            a = self._raw_activation(context)
            values = _values(a) if self.muscle.activation_policy == "raise" else None
            if values is not None:
                bad = np.argwhere(out_of_range(values))
                if bad.size:
                    k, i = (int(v) for v in bad[0])
                    value = float(values[k, i])
                    raise ValueError(
                        f"MuscleActuators instance {k}: activation a{i + 1} = {value!r} is outside [0, 1] "
                        "(MuscleParams.activation_policy = 'raise')"
                    )
            return a

        def _effective_activation(self, context):
            """What drives the force law: the input, or the state e under activation dynamics."""
            if self.muscle.activation_dynamics:
                e = context.get_continuous_state_vector().CopyToVector()
                return e.reshape(self.batch_size, NUM_MUSCLES)
            return self._input_activation(context)

        def _q(self, context):
            # Eval raises a clear error if the state is unconnected: zero state is no posture.
            return self._state.Eval(context).reshape(self.batch_size, NUM_STATES)[:, :3]

        def DoCalcTimeDerivatives(self, context, derivatives):
            if not self.muscle.activation_dynamics:
                return  # a Diagram asks every subsystem, stateless or not
            e = context.get_continuous_state_vector().CopyToVector().reshape(self.batch_size, NUM_MUSCLES)
            edot = activation_rate(clip_activation(self._input_activation(context)), e, self.muscle)
            derivatives.get_mutable_vector().SetFromVector(np.asarray(edot).reshape(-1))

        def _forces(self, context):
            return muscle_forces(self._effective_activation(context), self.f_max, self.f0)

        def _calc_tau(self, context, output):
            h = mg.moment_arms(self._q(context), self.body, self.muscle)
            output.SetFromVector(mg.joint_torques(self._forces(context), h).reshape(-1))

        def _calc_force(self, context, output):
            output.SetFromVector(np.asarray(self._forces(context)).reshape(-1))

        def _calc_moment_arm(self, context, output):
            output.SetFromVector(mg.moment_arms(self._q(context), self.body, self.muscle).reshape(-1))

        def _calc_excess(self, context, output):
            a = self._raw_activation(context)
            output.SetFromVector(np.asarray(a - clip_activation(a)).reshape(-1))

        def get_activation_input_port(self):
            """The ``activation`` input port: commanded activations a1..a4 [1] per instance."""
            return self._activation

        def get_state_input_port(self):
            """The ``state`` input port: the plant's [theta, alpha, beta, rates] per instance."""
            return self._state

        def get_tau_output_port(self):
            """The ``tau`` output port: [tau1, tau2] [N m] per instance."""
            return self.GetOutputPort("tau")

    return Impl


MuscleActuators = MuscleActuators_[None]
