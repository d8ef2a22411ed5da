"""The human on a fixed log as a Drake LeafSystem with a batch axis.

    M(q) q'' + c(q, q') + g(q) = B tau + J1(q)^T F_hip        (paper Eq. (1))

in the coordinates and sign conventions of ``logbalance.plants.dynamics``; the
equations themselves live there, and this file only wires them to ports.

State table (per instance; with batch_size N the instances are stacked):

    index  symbol      meaning                                   unit
    0      theta       foot tilt from the x axis                  rad
    1      alpha       leg tilt from the y axis                   rad
    2      beta        torso tilt from the y axis                 rad
    3-5    *_dot       their rates                                rad/s

.. pydrake_system::
    name: HumanOnLog
    input_ports:
    - tau        [tau1, tau2] N m            (zero if unconnected)
    - hip_force  [F_x, F_y] N, world frame   (zero if unconnected)
    - frozen     1 freezes an instance       (zero if unconnected)
    output_ports:
    - state      [theta, alpha, beta, theta_dot, alpha_dot, beta_dot]
    - com        [COM_x, COM_y, COM_x_dot, COM_y_dot]          m, m/s
    - contact    [F_n, F_t, |F_t|/F_n, s_contact]              N, N, 1, m
    - positions  [ankle xy, hip xy, head xy, contact xy]        m

Every port is the per-instance vector stacked N times. ``frozen`` exists for
batches: a fallen instance gets zero time derivatives, so it neither slows
nor breaks the integration of the others. ``contact`` gives the log's force
on the foot along the log's outward normal (F_n) and along the foot toward the
toe (F_t), the friction coefficient the no-slip assumption needs, and where
the contact lies on the foot (metres ahead of the ankle; heel at -heel, toe at
+toe).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from logbalance.plants import dynamics
from logbalance.plants import rolling_contact as rc
from logbalance.plants.body_params import BodyParams

NUM_STATES = 6
NUM_INPUTS = 2
STATE_NAMES = ("theta", "alpha", "beta", "theta_dot", "alpha_dot", "beta_dot")
COM_NAMES = ("COM_x", "COM_y", "COM_x_dot", "COM_y_dot")
CONTACT_NAMES = ("F_n", "F_t", "friction_demand", "s_contact")
POSITION_NAMES = ("ankle_x", "ankle_y", "hip_x", "hip_y", "head_x", "head_y", "contact_x", "contact_y")


class SingularFootError(RuntimeError):
    """The state puts the contact at the ankle (l0 = r theta), where Eq. (1) is singular."""


def check_batch_size(batch_size: int) -> int:
    """A positive int, or a ValueError that says so.

    Parameters
    ----------
    batch_size : int
        Instances N, an int >= 1.
    """
    if isinstance(batch_size, bool) or not isinstance(batch_size, (int, np.integer)) or batch_size < 1:
        raise ValueError(f"batch_size = {batch_size!r}: must be a positive integer")
    return int(batch_size)


@TemplateSystem.define("HumanOnLog_")
def HumanOnLog_(T):
    class Impl(LeafSystem_[T]):
        """Human on a fixed log; see the module docstring for ports and state."""

        def _construct(self, params: BodyParams = BodyParams(), batch_size: int = 1, converter=None):
            LeafSystem_[T].__init__(self, converter)
            if not isinstance(params, BodyParams):
                raise TypeError(f"params must be a BodyParams, not {type(params).__name__}")
            self.params = params
            self.batch_size = n = check_batch_size(batch_size)
            self._is_double = T is float
            self.DeclareContinuousState(NUM_STATES * n)
            self._tau = self.DeclareVectorInputPort("tau", NUM_INPUTS * n)
            self._hip = self.DeclareVectorInputPort("hip_force", 2 * n)
            self._frozen = self.DeclareVectorInputPort("frozen", n)
            xc = {self.xc_ticket()}
            self._state_out = self.DeclareVectorOutputPort(
                "state", NUM_STATES * n, self._calc_state, prerequisites_of_calc=xc
            )
            self._com_out = self.DeclareVectorOutputPort(
                "com", 4 * n, self._calc_com, prerequisites_of_calc=xc
            )
            self._contact_out = self.DeclareVectorOutputPort(
                "contact",
                4 * n,
                self._calc_contact,
                prerequisites_of_calc={self.xc_ticket(), self._tau.ticket(), self._hip.ticket()},
            )
            self._positions_out = self.DeclareVectorOutputPort(
                "positions", 8 * n, self._calc_positions, prerequisites_of_calc=xc
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.params, other.batch_size, converter=converter)

        # -- inputs, reshaped to (N, k); an unconnected port reads as zeros.
        def _input(self, context, port, width):
            if port.HasValue(context):
                return port.Eval(context).reshape(self.batch_size, width)
            return np.zeros((self.batch_size, width))

        def _x(self, context):
            return context.get_continuous_state_vector().CopyToVector().reshape(self.batch_size, NUM_STATES)

        def DoCalcTimeDerivatives(self, context, derivatives):
            x = self._x(context)
            q, v = x[:, :3], x[:, 3:]
            tau = self._input(context, self._tau, NUM_INPUTS)
            hip = self._input(context, self._hip, 2)
            frozen = self._input(context, self._frozen, 1)
            if self._is_double:
                live = frozen[:, 0] <= 0.5
                bad = dynamics.singular_instances(q[:, 0], self.params)
                bad = bad[live[bad]]
                if bad.size:
                    k = int(bad[0])
                    raise SingularFootError(
                        f"HumanOnLog instance {k}: theta = {q[k, 0]:.6f} rad puts the contact at the "
                        f"ankle (l0 = r theta at {self.params.theta_singular:.6f} rad); "
                        "Eq. (1) is singular there"
                    )
                with np.errstate(all="ignore"):  # frozen instances may hold non-finite values
                    vdot = dynamics.forward_dynamics(q, v, tau, hip, self.params)
                xdot = np.where(live[:, None], np.concatenate([v, vdot], axis=1), 0.0)
            else:
                vdot = dynamics.forward_dynamics(q, v, tau, hip, self.params)
                xdot = np.concatenate([v, vdot], axis=1) * (1.0 - frozen)
            derivatives.get_mutable_vector().SetFromVector(xdot.reshape(-1))

        def _calc_state(self, context, output):
            output.SetFromVector(context.get_continuous_state_vector().CopyToVector())

        def _calc_com(self, context, output):
            x = self._x(context)
            output.SetFromVector(dynamics.com(x[:, :3], x[:, 3:], self.params).reshape(-1))

        def _calc_contact(self, context, output):
            x = self._x(context)
            tau = self._input(context, self._tau, NUM_INPUTS)
            hip = self._input(context, self._hip, 2)
            with np.errstate(all="ignore"):
                y = dynamics.contact_outputs(x[:, :3], x[:, 3:], tau, hip, self.params)
            output.SetFromVector(y.reshape(-1))

        def _calc_positions(self, context, output):
            x = self._x(context)
            pts = dynamics.positions(x[:, :3], self.params)
            cx, cy = rc.contact_point(x[:, 0], self.params)
            cols = [c for xy in pts for c in xy] + [cx, cy]
            output.SetFromVector(np.stack(cols, axis=-1).reshape(-1))

        def get_tau_input_port(self):
            """The ``tau`` input port: [tau1, tau2] [N m] per instance."""
            return self._tau

        def get_hip_force_input_port(self):
            """The ``hip_force`` input port: [F_x, F_y] [N] per instance, world frame."""
            return self._hip

        def get_frozen_input_port(self):
            """The ``frozen`` input port: 1 per instance whose state is held."""
            return self._frozen

        def get_state_output_port(self):
            """The ``state`` output port: [theta, alpha, beta, *_dot] [rad, rad/s] per instance."""
            return self._state_out

        def get_com_output_port(self):
            """The ``com`` output port: [COM_x, COM_y, COM_x_dot, COM_y_dot] [m, m/s] per instance.

            In the paper's plane: x forward, y up, the log's axis at the origin.
            """
            return self._com_out

        def get_contact_output_port(self):
            """The ``contact`` output port: [F_n, F_t, |F_t|/F_n, s_contact] [N, N, 1, m] per instance."""
            return self._contact_out

        def get_positions_output_port(self):
            """The ``positions`` output port: ankle, hip, head, contact [x, y] [m] per instance."""
            return self._positions_out

    return Impl


HumanOnLog = HumanOnLog_[None]


def linearize_at_equilibrium(params: BodyParams = BodyParams(), output: str = "state"):
    """Drake's Linearize of HumanOnLog at the equilibrium (tau = tau_eq, no hip force).

    Input: ``tau``; output: the named port. Returns a pydrake LinearSystem.

    Parameters
    ----------
    params : BodyParams
        The body.
    """
    from pydrake.systems.primitives import Linearize

    plant = HumanOnLog(params)
    eq = dynamics.equilibrium(params)
    context = plant.CreateDefaultContext()
    context.SetContinuousState(eq.state)
    plant.get_tau_input_port().FixValue(context, eq.tau)
    return Linearize(
        plant,
        context,
        input_port_index=plant.get_tau_input_port().get_index(),
        output_port_index=plant.GetOutputPort(output).get_index(),
    )
