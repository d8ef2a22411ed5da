"""The human on the log drawn in Meshcat, added to your own diagram with ``add_scene``.

    python examples/meshcat_scene.py [--lean 0.02] [--duration 2.0] [--hold 0] [--meshcat-optional]

``logbalance.plants.geometry.add_scene`` adds a SceneGraph and a geometry
system fed by the plant's ``state`` output; Drake's MeshcatVisualizer then
draws that SceneGraph. The paper's plane (x forward, y up) is the world's
x-z plane (z up), so the paper's point (x, y) [m] is the world point
(x, 0, y). The plant runs under the switched controller from a rigid lean
of ``--lean`` m for ``--duration`` s of simulated time, recorded so that the
browser can replay it.

Meshcat listens on 127.0.0.1 only, on the first free port from 7000. It
serves while the script runs: ``--hold`` keeps it up that many seconds
after the simulation (to look at it), and the server stops when the script
ends. ``--meshcat-optional`` goes on without a viewer when Meshcat cannot
start (no free port, no network): the SceneGraph is built and checked all
the same. The script prints where the SceneGraph puts the head mass m2 and
where the plant's ``positions`` output puts the head [m]; they agree when
the scene is wired to the plant.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams, MeshcatVisualizer, SceneGraph
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder

from logbalance.plants import BodyParams, HumanOnLog, rigid_lean
from logbalance.plants.geometry import add_scene
from logbalance.systems.torque_controller.switched_controller import build_switched_controller


def build_diagram(body: BodyParams, meshcat: Meshcat | None) -> tuple[Diagram, SceneGraph]:
    """Plant, switched controller, the scene and (with ``meshcat``) a MeshcatVisualizer."""
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", HumanOnLog(body))
    controller = builder.AddNamedSystem("controller", build_switched_controller(body=body))
    builder.Connect(plant.get_state_output_port(), controller.get_state_input_port())
    builder.Connect(controller.get_tau_output_port(), plant.get_tau_input_port())
    scene_graph = add_scene(builder, plant.get_state_output_port(), body)
    if meshcat is not None:
        MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)
    return builder.Build(), scene_graph


def open_meshcat(optional: bool) -> Meshcat | None:
    """A Meshcat on 127.0.0.1; None if it cannot start and ``optional``."""
    try:
        return Meshcat(MeshcatParams(host="127.0.0.1"))
    except RuntimeError as err:
        if not optional:
            raise
        print(f"Meshcat could not start ({err}); going on without a viewer")
        return None


def main() -> None:
    """Parse the arguments, draw a simulated run in Meshcat, print the scene's head against the plant's."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lean", type=float, default=0.02, help="initial COM_x [m] (default 0.02)")
    parser.add_argument("--duration", type=float, default=2.0, help="simulated time [s] (default 2)")
    parser.add_argument("--hold", type=float, default=0.0, help="seconds to keep Meshcat up after the run")
    parser.add_argument("--meshcat-optional", action="store_true", help="go on if Meshcat cannot start")
    args = parser.parse_args()

    body = BodyParams()
    meshcat = open_meshcat(args.meshcat_optional)
    if meshcat is not None:
        print(f"Meshcat at {meshcat.web_url()}")
    diagram, scene_graph = build_diagram(body, meshcat)
    context = diagram.CreateDefaultContext()
    x0 = rigid_lean(args.lean, body)
    plant = diagram.GetSubsystemByName("plant")
    plant.GetMyMutableContextFromRoot(context).SetContinuousState(x0)
    controller = diagram.GetSubsystemByName("controller")
    controller.GetSubsystemByName("sample").GetMyMutableContextFromRoot(context).SetDiscreteState(x0)

    if meshcat is not None:
        meshcat.StartRecording()
    Simulator(diagram, context).AdvanceTo(args.duration)
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()

    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
    inspector = query.inspector()
    names = {inspector.GetName(g): g for g in inspector.GetAllGeometryIds()}
    print(f"SceneGraph geometries: {', '.join(sorted(names))}")
    head_scene = query.GetPoseInWorld(names["m2"]).translation()
    head_plant = plant.get_positions_output_port().Eval(plant.GetMyContextFromRoot(context))[4:6]
    print(f"t = {context.get_time():.3f} s")
    print(f"head m2 in the SceneGraph, world (x, y, z): {np.array2string(head_scene, precision=9)} m")
    print(f"head from the plant's positions, paper (x, y): {np.array2string(head_plant, precision=9)} m")

    if meshcat is not None:
        time.sleep(args.hold)
        meshcat.Delete()  # the scene goes; the server stops as the script ends


if __name__ == "__main__":
    main()
