"""The human on the log as a Drake MultibodyPlant: the reduced model checked by contact physics.

The paper's plant (``plants.dynamics``) is a reduced model: a massless foot
rolling on a rigid log without slipping or lifting. The twin is the same body
as rigid bodies in a MultibodyPlant, the foot free in the plane and held on
the log by frictional, compliant contact only, so it can slip, lift off and
bounce. N copies share one plant (one Simulator for a batch), each on its own
log, spaced ``TwinParams.copy_spacing`` apart along the logs' axis, with
collision filters so that a foot touches its own log and nothing else.

Frames (as ``plants.geometry``): the paper's plane (x forward, y up) is the
world's x-z plane, the logs' axes lie along world y, copy i's at
y_i = i copy_spacing. Every body frame has its x-y plane in the paper's plane
and its z axis out of the page (world -y), so a paper angle phi
(counter-clockwise) is a rotation about the frames' z.

    body   origin     carries                          joint to its parent
    foot   ankle p0   TwinParams.foot_mass, foot_inertia  planar (x, y, theta) on the world
    leg    ankle p0   m0 at the ankle, m1 at the hip      revolute "ankle", q = alpha - theta
    torso  hip p1     m2 at the head                      revolute "hip",   q = beta - alpha

The planar joint's coordinates are the ankle's paper position (x, y) and the
foot's tilt theta; the leg's and torso's paper angles are alpha = theta +
q_ankle and beta = alpha + q_hip. Point masses have no inertia about
themselves: the leg's two masses on its axis give it an inertia about the
ankle of m1 l1^2 and none about its own length; the torso's single mass gives
m2 l2^2 about the hip. Neither is singular, because in the plane only the
inertia about the out-of-page axis moves; only the foot, massless in the
paper, needs mass and inertia of its own (``TwinParams``).

Actuators: "ankle" (tau1, on the leg and reversed on the foot) and "hip"
(tau2, on the torso and reversed on the leg), in that order per copy, so the
plant's actuation input is [tau1, tau2] stacked N times as the reduced
model's ``tau``. The joints carry the anatomical ranges of
``JointRanges`` as position limits (dorsiflexion 20 deg, plantarflexion
50 deg, hip extension 30 deg, flexion 120 deg).

Contact: point contact under SAP between the log, a rigid Drake ``Cylinder``
of radius r, and the sole, a compliant ``Capsule`` of radius
``TwinParams.sole_radius`` lying along the foot from heel to toe with its
lowest line on the sole (so in the paper's plane it is the flat sole, with
rounded ends). The log's axis and the capsule's cross, so the two touch at
one point whatever the foot's tilt: the foot point over the log's axis, as
the reduced model's rolling contact, and Drake's penetration query between
these two smooth convex shapes is unique. A box sole would meet the cylinder
along a line across the foot (a contact point that is not unique); a line of
spheres costs one geometry per sphere, and SceneGraph's collision filter
state holds every pair of geometries, so its memory and build time grow with
the square of the batch's sphere count (docs/multibody_twin.md); a
hydroelastic pair would need a tessellated cylinder, on whose facets the foot
would roll.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import (
    AddContactMaterial,
    Capsule,
    CollisionFilterDeclaration,
    Cylinder,
    GeometrySet,
    ProximityProperties,
    SceneGraph,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    PlanarJoint,
    RevoluteJoint,
    RotationalInertia,
    SpatialInertia,
)
from pydrake.systems.framework import DiagramBuilder

from logbalance.plants import rolling_contact as rc
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import JointRanges
from logbalance.plants.human_on_log import check_batch_size
from logbalance.plants.twin_params import TwinParams

#: The paper's plane in every frame of the twin: x forward, y up, z out of the page (world -y).
R_WORLD_PLANE = RotationMatrix.MakeXRotation(math.pi / 2)
#: The log's point stiffness as a multiple of the sole's: in series with the sole (Drake combines
#: k_log k_sole / (k_log + k_sole)), the pair is the sole's stiffness within 1e-6. (An infinite
#: stiffness, Drake's rigid point contact, makes SAP's step NaN in Drake 1.51.)
RIGID_STIFFNESS_FACTOR = 1e6
#: Generalized positions (and velocities) per copy: planar x, y, theta; ankle; hip.
NQ = 5


@dataclass(frozen=True)
class TwinCopy:
    """Indices of one copy's bodies and coordinates in the plant.

    Attributes
    ----------
    foot, leg, torso : BodyIndex
        The copy's bodies.
    q : tuple of int
        Indices of the copy's generalized positions x, y, theta, q_ankle,
        q_hip in the plant's positions.
    v : tuple of int
        Indices of their rates in the plant's velocities.
    """

    foot: object
    leg: object
    torso: object
    q: tuple[int, ...]
    v: tuple[int, ...]


@dataclass(frozen=True)
class Twin:
    """A built twin: the plant, its scene graph and each copy's indices.

    Attributes
    ----------
    plant : MultibodyPlant
        The finalized, discrete plant holding every copy.
    scene_graph : SceneGraph
        Its scene graph.
    copies : tuple of TwinCopy
        Per copy, in batch order.
    body : BodyParams
        The body each copy is.
    params : TwinParams
        The twin's foot, sole, friction and time step.
    """

    plant: MultibodyPlant
    scene_graph: SceneGraph
    copies: tuple[TwinCopy, ...]
    body: BodyParams
    params: TwinParams

    @property
    def batch_size(self) -> int:
        """Copies N."""
        return len(self.copies)

    def q_indices(self) -> np.ndarray:
        """(N, 5) indices into the plant's positions: x, y, theta, q_ankle, q_hip per copy."""
        return np.array([c.q for c in self.copies], dtype=int)

    def v_indices(self) -> np.ndarray:
        """(N, 5) indices into the plant's velocities, in the same order."""
        return np.array([c.v for c in self.copies], dtype=int)


def _point_masses_inertia(masses: list[tuple[float, float]]) -> SpatialInertia:
    """Spatial inertia of point masses (m [kg], y [m]) on a body frame's y axis, about its origin."""
    total = sum(m for m, _ in masses)
    y_com = sum(m * y for m, y in masses) / total
    central = sum(m * (y - y_com) ** 2 for m, y in masses)
    return SpatialInertia.MakeFromCentralInertia(
        total, [0.0, y_com, 0.0], RotationalInertia(central, 0.0, central)
    )


def _contact_properties(twin: TwinParams, *, rigid: bool) -> ProximityProperties:
    """The log (rigid: RIGID_STIFFNESS_FACTOR times the sole's stiffness, no dissipation) or the sole."""
    props = ProximityProperties()
    AddContactMaterial(
        properties=props,
        point_stiffness=RIGID_STIFFNESS_FACTOR * twin.contact_stiffness if rigid else twin.contact_stiffness,
        friction=CoulombFriction(twin.mu_static, twin.mu_dynamic),
    )
    props.AddProperty("material", "relaxation_time", 0.0 if rigid else twin.relaxation_time)
    return props


def joint_limits(ranges: JointRanges) -> dict[str, tuple[float, float]]:
    """The ankle's and hip's relative-angle limits [rad] from the anatomical ranges.

    q_ankle = alpha - theta lies in [-dorsiflexion, plantarflexion];
    q_hip = beta - alpha in [-flexion, extension] (``plants.human_limits``).

    Parameters
    ----------
    ranges : JointRanges
        The anatomical ranges.
    """
    return {
        "ankle": (-ranges.ankle_dorsiflexion_max, ranges.ankle_plantarflexion_max),
        "hip": (-ranges.hip_flexion_max, ranges.hip_extension_max),
    }


def add_twin(
    builder: DiagramBuilder,
    body: BodyParams = BodyParams(),
    twin: TwinParams = TwinParams(),
    batch_size: int = 1,
    ranges: JointRanges | None = JointRanges(),
) -> Twin:
    """Add the twin's MultibodyPlant and SceneGraph for N copies to ``builder``; finalized.

    Parameters
    ----------
    builder : DiagramBuilder
        Gains systems "twin_plant" and "twin_scene_graph".
    body : BodyParams
        The body of every copy.
    twin : TwinParams
        The twin's foot, sole, friction and time step.
    batch_size : int
        Copies N.
    ranges : JointRanges or None
        Anatomical ranges as joint limits; None sets none.
    """
    n = check_batch_size(batch_size)
    config = MultibodyPlantConfig(
        time_step=twin.time_step, discrete_contact_approximation="sap", contact_model="point"
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    plant.set_name("twin_plant")
    scene_graph.set_name("twin_scene_graph")
    world = plant.world_body()
    rho = twin.sole_radius
    if not 2 * rho < body.heel + body.toe:
        raise ValueError(f"TwinParams.sole_radius = {rho!r}: the capsule must be shorter than the foot")
    foot_com = [(body.toe - body.heel) / 2, 0.0, 0.0]
    foot_inertia = SpatialInertia.MakeFromCentralInertia(
        twin.foot_mass, foot_com, RotationalInertia(*(3 * [twin.foot_inertia]))
    )
    limits = None if ranges is None else joint_limits(ranges)
    copies, feet, logs = [], [], []
    for i in range(n):
        instance = plant.AddModelInstance(f"copy{i}")
        foot = plant.AddRigidBody("foot", instance, foot_inertia)
        leg = plant.AddRigidBody("leg", instance, _point_masses_inertia([(body.m0, 0.0), (body.m1, body.l1)]))
        torso = plant.AddRigidBody("torso", instance, _point_masses_inertia([(body.m2, body.l2)]))
        y_i = i * twin.copy_spacing
        plane = plant.AddFrame(
            _fixed_frame(f"plane{i}", world.body_frame(), RigidTransform(R_WORLD_PLANE, [0.0, y_i, 0.0]))
        )
        planar = plant.AddJoint(PlanarJoint("foot_planar", plane, foot.body_frame()))
        hip_frame = plant.AddFrame(_fixed_frame(f"hip{i}", leg.body_frame(), RigidTransform([0, body.l1, 0])))
        axis = np.array([0.0, 0.0, 1.0])
        ankle = plant.AddJoint(RevoluteJoint("ankle", foot.body_frame(), leg.body_frame(), axis))
        hip = plant.AddJoint(RevoluteJoint("hip", hip_frame, torso.body_frame(), axis))
        if limits is not None:
            for joint in (ankle, hip):
                lo, hi = limits[joint.name()]
                joint.set_position_limits([lo], [hi])
        plant.AddJointActuator("ankle", ankle)
        plant.AddJointActuator("hip", hip)
        logs.append(
            plant.RegisterCollisionGeometry(
                world,
                RigidTransform(R_WORLD_PLANE, [0.0, y_i, 0.0]),
                Cylinder(body.r, twin.log_length),
                f"log{i}",
                _contact_properties(twin, rigid=True),
            )
        )
        feet.append(
            plant.RegisterCollisionGeometry(
                foot,
                RigidTransform(
                    RotationMatrix.MakeYRotation(math.pi / 2), [(body.toe - body.heel) / 2, rho, 0]
                ),
                Capsule(rho, body.heel + body.toe - 2 * rho),
                "sole",
                _contact_properties(twin, rigid=False),
            )
        )
        copies.append((foot.index(), leg.index(), torso.index(), (planar, ankle, hip)))
    plant.Finalize()
    copies = [
        TwinCopy(
            foot,
            leg,
            torso,
            tuple(j.position_start() + k for j in joints for k in range(j.num_positions())),
            tuple(j.velocity_start() + k for j in joints for k in range(j.num_velocities())),
        )
        for foot, leg, torso, joints in copies
    ]
    _filter_copies(scene_graph, feet, logs)
    return Twin(plant, scene_graph, tuple(copies), body, twin)


def _fixed_frame(name: str, parent, X_PF: RigidTransform) -> FixedOffsetFrame:
    return FixedOffsetFrame(name, parent, X_PF)


def _filter_copies(scene_graph: SceneGraph, feet: list, logs: list) -> None:
    """Each foot touches its own log only: no foot with another copy's foot or log."""
    manager = scene_graph.collision_filter_manager()
    manager.Apply(CollisionFilterDeclaration().ExcludeWithin(GeometrySet(feet)))
    for i, foot in enumerate(feet):
        others = [g for j, g in enumerate(logs) if j != i]
        if others:
            manager.Apply(
                CollisionFilterDeclaration().ExcludeBetween(GeometrySet([foot]), GeometrySet(others))
            )


def static_penetration(load: float, twin: TwinParams) -> float:
    """Penetration [m] of the sole into the log that carries ``load`` [N] at rest: load / stiffness.

    The log is rigid and the dissipation carries nothing at rest.

    Parameters
    ----------
    load : float
        The normal force [N] (the body's weight: m g).
    twin : TwinParams
        The sole's contact stiffness.
    """
    return load / twin.contact_stiffness


def plant_state(x: np.ndarray, body: BodyParams, penetration: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(q, v) per copy, each (N, 5), for paper states x (N, 6) on the rolling contact.

    The ankle is put where the reduced model has it, p0(theta), moved
    ``penetration`` [m] into the log along the normal n(theta), with the
    rolling velocity -d n theta_dot; q = (x0, y0, theta, alpha - theta,
    beta - alpha).

    Parameters
    ----------
    x : array (N, 6)
        Paper states [theta, alpha, beta, rates] [rad, rad/s].
    body : BodyParams
        The body.
    penetration : float
        Depth [m] of the sole in the log (``static_penetration`` for the
        body's weight starts a copy at rest in its contact).
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    theta, alpha, beta = x[:, 0], x[:, 1], x[:, 2]
    td, ad, bd = x[:, 3], x[:, 4], x[:, 5]
    ax, ay = rc.ankle_position(theta, body)
    _, (nx, ny) = rc.contact_frame(theta)
    ex, ey = rc.ankle_jacobian(theta, body)
    q = np.stack([ax - penetration * nx, ay - penetration * ny, theta, alpha - theta, beta - alpha], axis=1)
    v = np.stack([ex * td, ey * td, td, ad - td, bd - ad], axis=1)
    return q, v


def set_paper_state(twin: Twin, plant_context, x: np.ndarray, penetration: float | None = None) -> None:
    """Set every copy of ``twin`` in ``plant_context`` to the paper states x (N, 6).

    Parameters
    ----------
    twin : Twin
        The built twin.
    plant_context : Context
        The plant's context (mutable).
    x : array (N, 6)
        Paper states [theta, alpha, beta, rates] [rad, rad/s].
    penetration : float or None
        Depth [m] of the sole in the log; None: ``static_penetration`` of the
        body's weight.
    """
    if penetration is None:
        penetration = static_penetration(twin.body.total_mass * twin.body.g, twin.params)
    q, v = plant_state(x, twin.body, penetration)
    positions = twin.plant.GetPositions(plant_context).copy()
    velocities = twin.plant.GetVelocities(plant_context).copy()
    positions[twin.q_indices()] = q
    velocities[twin.v_indices()] = v
    twin.plant.SetPositions(plant_context, positions)
    twin.plant.SetVelocities(plant_context, velocities)
