"""The human on the log as 3-D geometry: SceneGraph frames for Meshcat, points for Foxglove.

Frames. The paper's plane (x to the right, y up) is drawn as the world's x-z
plane, because Drake, Meshcat and Foxglove all take z as up: the paper's point
(x, y) is the world point (x, 0, y), and the log's axis lies along the world y
axis. The paper's out-of-page axis is then world -y, so a paper angle phi
(counter-clockwise positive) is the rotation RotY(-phi), and the figure is seen
as in the paper from a camera on the -y side.

Bodies (one SceneGraph frame each, poses from ``logbalance.plants.dynamics``):

    frame   origin       axis along the body     geometry
    foot    ankle p0     x: heel to toe          box from -heel to +toe, sole on the log
    leg     ankle p0     z: ankle to hip         cylinder of length l1, sphere m0 at origin
    torso   hip p1       z: hip to head          cylinder of length l2, spheres m1, m2

The log is anchored geometry: a cylinder of radius r about the world y axis.

.. pydrake_system::
    name: HumanOnLogGeometry
    input_ports:
    - state    [theta, alpha, beta, theta_dot, alpha_dot, beta_dot]  rad, rad/s
    output_ports:
    - geometry_pose   FramePoseVector of the foot, leg and torso frames
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    Box,
    Cylinder,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    MakePhongIllustrationProperties,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder, LeafSystem, OutputPort

from logbalance.plants import dynamics
from logbalance.plants import rolling_contact as rc
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_on_log import NUM_STATES

#: Length of the drawn log along its axis [m]; the model's log is infinitely long.
LOG_LENGTH = 0.6
#: Width across the foot (along world y) and thickness of the drawn foot [m].
FOOT_WIDTH = 0.10
FOOT_THICKNESS = 0.012
#: Radii of the drawn leg and torso [m].
LEG_RADIUS = 0.018
TORSO_RADIUS = 0.025
#: Sphere radius per cube root of mass [m / kg^(1/3)]: a ball of uniform density
#: grows as m^(1/3); 0.016 keeps the ankle ball (15 kg: 0.039 m) off the log.
MASS_RADIUS_SCALE = 0.016

#: RGBA colours [0-1] shared by the Meshcat and Foxglove scenes.
COLORS = {
    "log": (0.55, 0.36, 0.18, 1.0),
    "foot": (0.25, 0.25, 0.25, 1.0),
    "leg": (0.20, 0.40, 0.75, 1.0),
    "torso": (0.20, 0.40, 0.75, 1.0),
    "m0": (0.85, 0.30, 0.25, 1.0),
    "m1": (0.85, 0.30, 0.25, 1.0),
    "m2": (0.85, 0.30, 0.25, 1.0),
}


def mass_radius(mass: float) -> float:
    """Radius [m] of the sphere drawn for a point mass of ``mass`` kg."""
    return MASS_RADIUS_SCALE * mass ** (1.0 / 3.0)


def to_world(x: Any, y: Any) -> np.ndarray:
    """The paper's plane point(s) (x, y) [m] as world points (x, 0, y), shape (..., 3)."""
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    return np.stack([x, np.zeros_like(x), y], axis=-1)


def plane_rotation(phi: float) -> RotationMatrix:
    """World rotation of a paper angle phi [rad] (counter-clockwise): RotY(-phi)."""
    return RotationMatrix.MakeYRotation(-phi)


def log_rotation() -> RotationMatrix:
    """Rotation taking a cylinder's own z axis onto the log's axis (world y)."""
    return RotationMatrix.MakeXRotation(math.pi / 2)


def stick_figure(q: Any, body: BodyParams) -> dict[str, np.ndarray]:
    """World points [m] of the heel, toe, ankle, hip, head and contact for q = (theta, alpha, beta).

    q may carry a leading batch axis, shape (..., 3); each point has shape (..., 3).

    Parameters
    ----------
    body : BodyParams
        The body.
    """
    q = np.asarray(q, float)
    theta = q[..., 0]
    ankle, hip, head = dynamics.positions(q, body)
    return {
        "heel": to_world(*rc.foot_point(theta, -body.heel, body)),
        "toe": to_world(*rc.foot_point(theta, body.toe, body)),
        "ankle": to_world(*ankle),
        "hip": to_world(*hip),
        "head": to_world(*head),
        "contact": to_world(*rc.contact_point(theta, body)),
    }


class HumanOnLogGeometry(LeafSystem):
    """Poses the foot, leg and torso frames from the plant's state (one instance).

    Parameters
    ----------
    scene_graph : SceneGraph
        Where the log, foot, leg, torso and the three masses are registered,
        with illustration properties, under the source "human_on_log".
    body : BodyParams
        Geometry and masses of the drawn body [m, kg].
    """

    def __init__(self, scene_graph: SceneGraph, body: BodyParams = BodyParams()):
        super().__init__()
        self.body = body
        self._state = self.DeclareVectorInputPort("state", NUM_STATES)
        self._source_id = scene_graph.RegisterSource("human_on_log")
        self._frames = {
            name: scene_graph.RegisterFrame(self._source_id, GeometryFrame(name))
            for name in ("foot", "leg", "torso")
        }
        self._register_geometry(scene_graph)
        self.DeclareAbstractOutputPort(
            "geometry_pose",
            lambda: AbstractValue.Make(FramePoseVector()),
            self._calc_poses,
            prerequisites_of_calc={self._state.ticket()},
        )

    def _register_geometry(self, scene_graph: SceneGraph) -> None:
        p = self.body
        # (frame, or None for geometry fixed in the world; name; pose X_FG in the frame; shape)
        parts = [
            (None, "log", RigidTransform(log_rotation(), [0, 0, 0]), Cylinder(p.r, LOG_LENGTH)),
            # The foot frame's x-y plane is the sole (it passes through the ankle and
            # touches the log), so the box sits half its thickness above it.
            (
                "foot",
                "foot",
                RigidTransform([(p.toe - p.heel) / 2, 0.0, FOOT_THICKNESS / 2]),
                Box(p.heel + p.toe, FOOT_WIDTH, FOOT_THICKNESS),
            ),
            ("leg", "leg", RigidTransform([0, 0, p.l1 / 2]), Cylinder(LEG_RADIUS, p.l1)),
            ("torso", "torso", RigidTransform([0, 0, p.l2 / 2]), Cylinder(TORSO_RADIUS, p.l2)),
            ("leg", "m0", RigidTransform(), Sphere(mass_radius(p.m0))),
            ("torso", "m1", RigidTransform(), Sphere(mass_radius(p.m1))),
            ("torso", "m2", RigidTransform([0, 0, p.l2]), Sphere(mass_radius(p.m2))),
        ]
        for frame, name, X_FG, shape in parts:
            instance = GeometryInstance(X_FG, shape, name)
            if frame is None:
                geometry_id = scene_graph.RegisterAnchoredGeometry(self._source_id, instance)
            else:
                geometry_id = scene_graph.RegisterGeometry(self._source_id, self._frames[frame], instance)
            properties = MakePhongIllustrationProperties(np.array(COLORS[name]))
            scene_graph.AssignRole(self._source_id, geometry_id, properties)

    def frame_poses(self, state: np.ndarray) -> dict[str, RigidTransform]:
        """World poses X_WF of the foot, leg and torso frames for one plant state."""
        theta, alpha, beta = (float(v) for v in state[:3])
        points = stick_figure(np.array([theta, alpha, beta]), self.body)
        return {
            "foot": RigidTransform(plane_rotation(theta), points["ankle"]),
            "leg": RigidTransform(plane_rotation(alpha), points["ankle"]),
            "torso": RigidTransform(plane_rotation(beta), points["hip"]),
        }

    def _calc_poses(self, context, output) -> None:
        poses = output.get_mutable_value()
        for name, X_WF in self.frame_poses(self._state.Eval(context)).items():
            poses.set_value(self._frames[name], X_WF)

    def get_source_id(self):
        """The SceneGraph source id under which the geometry is registered."""
        return self._source_id


def add_scene(
    builder: DiagramBuilder,
    state_port: OutputPort,
    body: BodyParams = BodyParams(),
    *,
    scene_graph: SceneGraph | None = None,
) -> SceneGraph:
    """Draw the plant whose state leaves ``state_port`` in a SceneGraph of ``builder``.

    Parameters
    ----------
    builder : DiagramBuilder
        The diagram under construction; gains a system named "human_on_log_geometry".
    state_port : OutputPort
        A 6-vector output [theta, alpha, beta, rates] [rad, rad/s], e.g. the
        plant's ``state`` port (batch size 1).
    body : BodyParams
        Geometry and masses of the drawn body.
    scene_graph : SceneGraph, optional
        An existing SceneGraph in ``builder``; a new one named "scene_graph" is
        added if omitted.

    Returns
    -------
    SceneGraph
        The scene graph holding the geometry, to connect a MeshcatVisualizer to.
    """
    if scene_graph is None:
        scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    geometry = builder.AddNamedSystem("human_on_log_geometry", HumanOnLogGeometry(scene_graph, body))
    builder.Connect(state_port, geometry.get_input_port())
    builder.Connect(geometry.get_output_port(), scene_graph.get_source_pose_port(geometry.get_source_id()))
    return scene_graph
