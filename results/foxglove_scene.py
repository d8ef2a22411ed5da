"""The Foxglove 3-D scene of a trajectory log: one ``foxglove.SceneUpdate`` per drawn row.

See ``logbalance.plants.geometry`` for the frames: the paper's plane is the
world x-z plane, z up, and every entity is in the frame "world". An update has
ten entities (``SCENE_ENTITIES``): the log (cylinder), the foot (line heel to
toe), the leg and torso (lines), the masses m0, m1, m2 (spheres), the
whole-body COM (a sphere, with a line down to the log's top, y = r), the log's
force on the foot (an arrow from the contact point M) and the kick (an arrow
from the hip, where ``hip_force`` acts). An arrow's length, shaft and head
together, is ``FORCE_SCALE`` m per N of its force; a force under ``MIN_FORCE``
draws no arrow (its entity is then empty, and Foxglove clears it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from foxglove_schemas_protobuf.ArrowPrimitive_pb2 import ArrowPrimitive
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.timestamp_pb2 import Timestamp

from logbalance.plants import geometry as scene
from logbalance.plants import rolling_contact as rc
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_on_log import STATE_NAMES

#: Entity ids of every SceneUpdate, in order.
SCENE_ENTITIES = ("log", "foot", "leg", "torso", "m0", "m1", "m2", "com", "contact_force", "kick")
#: Arrow length per force [m/N]: 1 mm per newton (the body's weight, about 0.8 kN, is 0.8 m).
FORCE_SCALE = 1e-3
#: Least force drawn as an arrow [N].
MIN_FORCE = 1e-6
#: Arrow head length [m] (at most half the arrow), shaft and head diameters [m].
ARROW_HEAD, ARROW_SHAFT_DIAMETER, ARROW_HEAD_DIAMETER = 0.04, 0.012, 0.03
#: Diameter of the COM marker [m] and thickness of its line down to the log's top [m].
COM_DIAMETER, COM_LINE = 0.05, 0.004
#: RGBA colours [0-1] of what only this scene draws.
OVERLAY_COLORS = {
    "com": (0.95, 0.80, 0.10, 1.0),
    "contact_force": (0.15, 0.65, 0.30, 1.0),
    "kick": (0.90, 0.45, 0.05, 1.0),
}


def _rgba(name: str) -> Color:
    r, g, b, a = scene.COLORS[name] if name in scene.COLORS else OVERLAY_COLORS[name]
    return Color(r=r, g=g, b=b, a=a)


def _point(xyz: np.ndarray) -> Point3:
    return Point3(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))


def _pose(xyz: Sequence[float] = (0.0, 0.0, 0.0), quaternion: Any = None) -> Pose:
    w, x, y, z = (1.0, 0.0, 0.0, 0.0) if quaternion is None else quaternion
    return Pose(
        position=Vector3(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2])),
        orientation=Quaternion(x=x, y=y, z=z, w=w),
    )


def _line(name: str, points: Sequence[np.ndarray], thickness: float) -> LinePrimitive:
    return LinePrimitive(
        type=LinePrimitive.LINE_STRIP,
        pose=_pose(),
        thickness=thickness,
        scale_invariant=False,
        points=[_point(p) for p in points],
        color=_rgba(name),
    )


def force_arrow(name: str, tail: np.ndarray, force: np.ndarray) -> list[ArrowPrimitive]:
    """The arrow of a force in the paper's plane: from ``tail``, ``FORCE_SCALE`` m per N long, along it.

    No arrow (an empty list) for a force under ``MIN_FORCE``.

    Parameters
    ----------
    name : str
        Its colour's name (``OVERLAY_COLORS``).
    tail : ndarray (3,)
        Where it starts [m], world frame.
    force : ndarray (3,)
        The force [N], world frame, in the paper's plane (y = 0).
    """
    size = float(np.hypot(force[0], force[2]))
    if size < MIN_FORCE:
        return []
    length = FORCE_SCALE * size
    head = min(ARROW_HEAD, length / 2)
    # An arrow points along its pose's x axis; the paper angle of the force turns x onto it.
    q = scene.plane_rotation(math.atan2(force[2], force[0])).ToQuaternion()
    return [
        ArrowPrimitive(
            pose=_pose(tail, (q.w(), q.x(), q.y(), q.z())),
            shaft_length=length - head,
            shaft_diameter=ARROW_SHAFT_DIAMETER,
            head_length=head,
            head_diameter=ARROW_HEAD_DIAMETER,
            color=_rgba(name),
        )
    ]


def scene_update(points: dict[str, np.ndarray], body: BodyParams, stamp_ns: int) -> SceneUpdate:
    """One SceneUpdate of the stick figure, its COM and the forces on it.

    Parameters
    ----------
    points : dict of str to ndarray
        The figure's points [m], world frame, as ``scene.stick_figure`` gives them for one q,
        and "com" [m], "contact_force" and "kick" [N] (world vectors; ``scene_points``).
    body : BodyParams
        The body (the log's radius, the masses' sizes).
    stamp_ns : int
        The update's time stamp [ns].
    """
    stamp = Timestamp()
    stamp.FromNanoseconds(stamp_ns)
    q_log = scene.log_rotation().ToQuaternion()
    log = CylinderPrimitive(
        pose=_pose(quaternion=(q_log.w(), q_log.x(), q_log.y(), q_log.z())),
        size=Vector3(x=2 * body.r, y=2 * body.r, z=scene.LOG_LENGTH),
        # proto3 defaults these to 0, which Foxglove draws as a cone of no radius.
        bottom_scale=1.0,
        top_scale=1.0,
        color=_rgba("log"),
    )
    primitives: dict[str, dict[str, list]] = {
        "log": {"cylinders": [log]},
        "foot": {"lines": [_line("foot", [points["heel"], points["toe"]], scene.FOOT_THICKNESS)]},
        "leg": {"lines": [_line("leg", [points["ankle"], points["hip"]], 2 * scene.LEG_RADIUS)]},
        "torso": {"lines": [_line("torso", [points["hip"], points["head"]], 2 * scene.TORSO_RADIUS)]},
    }
    for name, where, mass in (("m0", "ankle", body.m0), ("m1", "hip", body.m1), ("m2", "head", body.m2)):
        d = 2 * scene.mass_radius(mass)
        sphere = SpherePrimitive(pose=_pose(points[where]), size=Vector3(x=d, y=d, z=d), color=_rgba(name))
        primitives[name] = {"spheres": [sphere]}
    com = points["com"]
    marker = Vector3(x=COM_DIAMETER, y=COM_DIAMETER, z=COM_DIAMETER)
    primitives["com"] = {
        "spheres": [SpherePrimitive(pose=_pose(com), size=marker, color=_rgba("com"))],
        "lines": [_line("com", [com, np.array([com[0], 0.0, body.r])], COM_LINE)],
    }
    primitives["contact_force"] = {
        "arrows": force_arrow("contact_force", points["contact"], points["contact_force"])
    }
    primitives["kick"] = {"arrows": force_arrow("kick", points["hip"], points["kick"])}
    entities = [
        SceneEntity(timestamp=stamp, frame_id="world", id=name, **primitives[name]) for name in SCENE_ENTITIES
    ]
    return SceneUpdate(entities=entities)


def scene_points(df: pd.DataFrame, body: BodyParams) -> dict[str, np.ndarray]:
    """What the scene draws of each row of a trajectory, world frame, each of shape (rows, 3).

    The stick figure's points [m] (``scene.stick_figure``), "com" [m] (COM_x,
    COM_y), "contact_force" [N] (the log's force on the foot, F_n along the
    contact normal plus F_t along the foot) and "kick" [N] (hip_force_x, hip_force_y).

    Parameters
    ----------
    df : DataFrame
        Rows of a trajectory (``TRAJECTORY_COLUMNS``).
    body : BodyParams
        The body.
    """
    q = df[list(STATE_NAMES[:3])].to_numpy(float)
    (tx, ty), (nx, ny) = rc.contact_frame(q[:, 0])
    f_n, f_t = df["F_n"].to_numpy(float), df["F_t"].to_numpy(float)
    return {
        **scene.stick_figure(q, body),
        "com": scene.to_world(df["COM_x"].to_numpy(float), df["COM_y"].to_numpy(float)),
        "contact_force": scene.to_world(f_n * nx + f_t * tx, f_n * ny + f_t * ty),
        "kick": scene.to_world(df["hip_force_x"].to_numpy(float), df["hip_force_y"].to_numpy(float)),
    }
