"""The twin as a plant with the reduced model's ports: paper coordinates in, paper coordinates out.

``TwinPlant`` is a Diagram of the twin's MultibodyPlant (``plants.multibody_twin``),
``TwinOutputs`` (its state and contact results in the paper's coordinates)
and ``HipKicks`` (the hip force as an externally applied force on each torso at
the hip), with the port names of ``HumanOnLog`` where they mean the same, so a
closed loop takes either plant.

.. pydrake_system::
    name: TwinPlant
    input_ports:
    - tau        [tau1, tau2] N m            (the plant's actuation)
    - hip_force  [F_x, F_y] N, world frame, on the hip
    - frozen     1 makes an instance passive (zero if unconnected)
    output_ports:
    - state      [theta, alpha, beta, theta_dot, alpha_dot, beta_dot]   rad, rad/s
    - com        [COM_x, COM_y, COM_x_dot, COM_y_dot]                    m, m/s
    - contact    [F_n, F_t, |F_t|/F_n, s_contact]                        N, N, 1, m
    - positions  [ankle xy, hip xy, head xy, contact xy]                 m
    - slip       [slip distance, slip velocity]                          m, m/s
    - lift       [gap, in_contact]                                       m, 1

Every port is per instance, stacked N times. Measured, not inferred:

- theta, alpha, beta and rates from the joints (theta the planar joint's
  angle, alpha = theta + q_ankle, beta = alpha + q_hip); COM of the paper's
  three masses (the foot's own small mass is not in it).
- ``contact``: the sum of the log's point-contact forces on the foot, split
  along the foot's normal n(theta) (F_n) and along the foot toward the toe
  (F_t), as ``rolling_contact.split_contact_force``; the demand |F_t| / F_n
  (0 with no contact); s_contact the force-weighted contact point's distance
  ahead of the ankle along the foot, or with no contact the foot point
  closest to the log's axis.
- ``slip``: slip distance (l0 - r theta) - s*, with s* = -p0 . t the foot
  point over the log's axis: how far the foot has slid toward the toe
  relative to rolling without slip (0 for the reduced model); the slip
  velocity p0_dot . t, the velocity along the foot of its material points
  (zero when rolling).
- ``lift``: gap p0 . n - r, the sole's distance from the log (negative: the
  penetration of the compliant contact), and in_contact, 1 while the sole touches
  the log.

``frozen`` exists for batches, as HumanOnLog's: a contact simulation cannot
hold a copy still, so a frozen copy gets zero joint torques (a kick still acts)
and falls passively (joint limits hold its joints, and once its foot is off
its log it adds nothing to the contact solver), instead of being driven by a
controller that has lost it.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem, ValueProducer

from logbalance.plants import rolling_contact as rc
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import JointRanges
from logbalance.plants.multibody_twin import Twin, add_twin, set_paper_state
from logbalance.plants.twin_params import TwinParams

#: Per-instance widths of the twin's outputs beyond HumanOnLog's.
SLIP_NAMES = ("slip_distance", "slip_velocity")
LIFT_NAMES = ("gap", "in_contact")


def paper_kinematics(q: np.ndarray, v: np.ndarray, body: BodyParams) -> dict[str, np.ndarray]:
    """Paper state, points and the foot's frame from the twin's (N, 5) positions and velocities.

    q = (x0, y0, theta, q_ankle, q_hip) [m, m, rad, rad, rad], v their rates.
    Returns "state" (N, 6), "points" (N, 3, 2) ankle, hip, head [m],
    "velocities" (N, 3, 2) [m/s], "t" and "n" (N, 2) the foot's tangent and
    normal.

    Parameters
    ----------
    q, v : arrays (N, 5)
        The twin's coordinates and rates of each copy.
    body : BodyParams
        The body.
    """
    theta = q[:, 2]
    alpha = theta + q[:, 3]
    beta = alpha + q[:, 4]
    td = v[:, 2]
    ad = td + v[:, 3]
    bd = ad + v[:, 4]
    u_a = np.stack([-np.sin(alpha), np.cos(alpha)], axis=1)
    u_b = np.stack([-np.sin(beta), np.cos(beta)], axis=1)
    w_a = np.stack([-np.cos(alpha), -np.sin(alpha)], axis=1)
    w_b = np.stack([-np.cos(beta), -np.sin(beta)], axis=1)
    p0 = q[:, :2]
    p1 = p0 + body.l1 * u_a
    p2 = p1 + body.l2 * u_b
    v0 = v[:, :2]
    v1 = v0 + body.l1 * w_a * ad[:, None]
    v2 = v1 + body.l2 * w_b * bd[:, None]
    (tx, ty), (nx, ny) = rc.contact_frame(theta)
    return {
        "state": np.stack([theta, alpha, beta, td, ad, bd], axis=1),
        "points": np.stack([p0, p1, p2], axis=1),
        "velocities": np.stack([v0, v1, v2], axis=1),
        "t": np.stack([tx, ty], axis=1),
        "n": np.stack([nx, ny], axis=1),
    }


class TwinOutputs(LeafSystem):
    """The twin's plant state and contact results as the paper's outputs (module docstring).

    Parameters
    ----------
    twin : Twin
        The built twin whose plant feeds the inputs ``plant_state`` and
        ``contact_results``.
    """

    def __init__(self, twin: Twin):
        super().__init__()
        self._twin, self._body = twin, twin.body
        plant = twin.plant
        n = twin.batch_size
        self._nq = plant.num_positions()
        self._qi, self._vi = twin.q_indices(), twin.v_indices()
        self._copy_of = {int(c.foot): i for i, c in enumerate(twin.copies)}
        self._state_in = self.DeclareVectorInputPort("plant_state", plant.num_multibody_states())
        self._contact_in = self.DeclareAbstractInputPort(
            "contact_results", plant.get_contact_results_output_port().Allocate()
        )
        tickets = {self._state_in.ticket(), self._contact_in.ticket()}
        self._cache = self.DeclareCacheEntry(
            "paper_outputs",
            ValueProducer(allocate=AbstractValue.Make({}).Clone, calc=self._calc_all),
            tickets,
        )
        widths = {"state": 6, "com": 4, "contact": 4, "positions": 8, "slip": 2, "lift": 2}
        for name, width in widths.items():
            self.DeclareVectorOutputPort(
                name,
                width * n,
                lambda context, out, name=name: out.SetFromVector(
                    self._cache.Eval(context)[name].reshape(-1)
                ),
                prerequisites_of_calc={self._cache.ticket()},
            )

    def _forces(self, results) -> tuple[np.ndarray, np.ndarray]:
        """Per copy: the log's total force on the foot (N, 2) [N] and its force-weighted point (N, 2) [m]."""
        n = self._twin.batch_size
        force, moment_point, weight = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n)
        for k in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(k)
            a, b = int(info.bodyA_index()), int(info.bodyB_index())
            sign, i = (1.0, self._copy_of.get(b)) if b in self._copy_of else (-1.0, self._copy_of.get(a))
            if i is None:
                continue
            f = sign * info.contact_force()
            p = info.contact_point()
            f_plane, p_plane = np.array([f[0], f[2]]), np.array([p[0], p[2]])
            force[i] += f_plane
            w = float(np.hypot(*f_plane))
            moment_point[i] += w * p_plane
            weight[i] += w
        with np.errstate(invalid="ignore", divide="ignore"):
            point = moment_point / weight[:, None]
        point[weight <= 0] = np.nan
        return force, point

    def _calc_all(self, context, value) -> None:
        body = self._body
        x = self._state_in.Eval(context)
        q, v = x[: self._nq][self._qi], x[self._nq :][self._vi]
        k = paper_kinematics(q, v, body)
        force, point = self._forces(self._contact_in.Eval(context))
        theta, t, n_hat = k["state"][:, 0], k["t"], k["n"]
        p0, v0 = k["points"][:, 0], k["velocities"][:, 0]
        f_n = np.sum(force * n_hat, axis=1)
        f_t = np.sum(force * t, axis=1)
        touching = np.isfinite(point[:, 0])
        with np.errstate(invalid="ignore", divide="ignore"):
            demand = np.where(f_n > 0, rc.friction_demand(f_n, f_t), 0.0)
        over_axis = -np.sum(p0 * t, axis=1)  # s*, the foot point closest to the log's axis
        s_measured = np.sum((np.nan_to_num(point) - p0) * t, axis=1)
        s_contact = np.where(touching, s_measured, over_axis)
        nearest = body.r * n_hat  # the log's point under the foot, with no contact
        contact_xy = np.where(touching[:, None], np.nan_to_num(point), nearest)
        masses = np.array([body.m0, body.m1, body.m2])
        com = np.einsum("j,njc->nc", masses, k["points"]) / body.total_mass
        com_dot = np.einsum("j,njc->nc", masses, k["velocities"]) / body.total_mass
        value.set_value(
            {
                "state": k["state"],
                "com": np.concatenate([com, com_dot], axis=1),
                "contact": np.stack([f_n, f_t, demand, s_contact], axis=1),
                "positions": np.concatenate([k["points"].reshape(-1, 6), contact_xy], axis=1),
                "slip": np.stack(
                    [rc.contact_distance(theta, body) - over_axis, np.sum(v0 * t, axis=1)], axis=1
                ),
                "lift": np.stack([np.sum(p0 * n_hat, axis=1) - body.r, touching.astype(float)], axis=1),
            }
        )


class HipKicks(LeafSystem):
    """Input ``hip_force`` [F_x, F_y] N per instance (paper plane, world frame) -> the plant's
    ``applied_spatial_force``: the same force on each copy's torso at the hip (the torso's origin).

    Parameters
    ----------
    twin : Twin
        The built twin.
    """

    def __init__(self, twin: Twin):
        super().__init__()
        self._torsos = [c.torso for c in twin.copies]
        self._in = self.DeclareVectorInputPort("hip_force", 2 * twin.batch_size)
        self.DeclareAbstractOutputPort(
            "applied_spatial_force",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc,
            prerequisites_of_calc={self._in.ticket()},
        )

    def _calc(self, context, output) -> None:
        force = self._in.Eval(context).reshape(-1, 2)
        applied = []
        for torso, (fx, fy) in zip(self._torsos, force, strict=True):
            if fx == 0.0 and fy == 0.0:
                continue
            item = ExternallyAppliedSpatialForce()
            item.body_index = torso
            item.p_BoBq_B = np.zeros(3)
            item.F_Bq_W = SpatialForce(np.zeros(3), np.array([fx, 0.0, fy]))
            applied.append(item)
        output.set_value(applied)


class FrozenGate(LeafSystem):
    """Inputs ``tau`` (2 N) and ``frozen`` (N, zero if unconnected) -> ``actuation``: tau, zero where frozen.

    Parameters
    ----------
    batch_size : int
        Copies N.
    """

    def __init__(self, batch_size: int):
        super().__init__()
        self._n = batch_size
        self._tau = self.DeclareVectorInputPort("tau", 2 * batch_size)
        self._frozen = self.DeclareVectorInputPort("frozen", batch_size)
        self.DeclareVectorOutputPort(
            "actuation",
            2 * batch_size,
            self._calc,
            prerequisites_of_calc={self._tau.ticket(), self._frozen.ticket()},
        )

    def _calc(self, context, output) -> None:
        tau = self._tau.Eval(context).reshape(self._n, 2)
        if self._frozen.HasValue(context):
            tau = np.where(self._frozen.Eval(context)[:, None] > 0.5, 0.0, tau)
        output.SetFromVector(tau.reshape(-1))


class TwinPlant(Diagram):
    """The twin with HumanOnLog's ports (module docstring), for N copies.

    Parameters
    ----------
    body : BodyParams
        The body of every copy.
    params : TwinParams
        The twin's foot, sole, friction and time step.
    batch_size : int
        Copies N.
    ranges : JointRanges or None
        Anatomical ranges as the joints' limits; None sets none.
    """

    def __init__(
        self,
        body: BodyParams = BodyParams(),
        params: TwinParams = TwinParams(),
        batch_size: int = 1,
        ranges: JointRanges | None = JointRanges(),
    ):
        super().__init__()
        builder = DiagramBuilder()
        self.twin = add_twin(builder, body, params, batch_size, ranges)
        self.batch_size = self.twin.batch_size
        plant = self.twin.plant
        outputs = builder.AddNamedSystem("twin_outputs", TwinOutputs(self.twin))
        kicks = builder.AddNamedSystem("twin_hip_kicks", HipKicks(self.twin))
        gate = builder.AddNamedSystem("twin_frozen_gate", FrozenGate(self.batch_size))
        builder.Connect(plant.get_state_output_port(), outputs.GetInputPort("plant_state"))
        builder.Connect(plant.get_contact_results_output_port(), outputs.GetInputPort("contact_results"))
        builder.Connect(kicks.get_output_port(), plant.get_applied_spatial_force_input_port())
        builder.Connect(gate.GetOutputPort("actuation"), plant.get_actuation_input_port())
        builder.ExportInput(gate.GetInputPort("tau"), "tau")
        builder.ExportInput(kicks.GetInputPort("hip_force"), "hip_force")
        builder.ExportInput(gate.GetInputPort("frozen"), "frozen")
        for name in ("state", "com", "contact", "positions", "slip", "lift"):
            builder.ExportOutput(outputs.GetOutputPort(name), name)
        builder.BuildInto(self)

    def set_paper_state(self, context, x: np.ndarray, penetration: float | None = None) -> None:
        """Set the copies to paper states x (N, 6) in this diagram's ``context``.

        Parameters
        ----------
        context : Context
            This TwinPlant's context (mutable), e.g. from GetMyMutableContextFromRoot.
        x : array (N, 6)
            Paper states [theta, alpha, beta, rates] [rad, rad/s].
        penetration : float or None
            As ``multibody_twin.set_paper_state``.
        """
        plant_context = self.GetMutableSubsystemContext(self.twin.plant, context)
        set_paper_state(self.twin, plant_context, x, penetration)
