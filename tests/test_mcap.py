"""MCAP logs: trajectories survive the round trip, Foxglove's scene is right, replay plots.

The trajectories come from the real plant under an LQR on Drake's own
linearization (a stand-in until the paper's controller exists); the columns
the plant cannot give (case, theta_des, hip force) are filled with simple
stand-ins so that every channel carries something that could come out wrong.
"""

from __future__ import annotations

import os
from dataclasses import asdict

import matplotlib.colors
import matplotlib.image
import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import LinearQuadraticRegulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_on_log import COM_NAMES, CONTACT_NAMES, STATE_NAMES, HumanOnLog
from logbalance.reports.replay import replay
from logbalance.reports.trajectory_figure import CASE_COLORS, case_spans, plot_trajectory
from logbalance.results import mcap_log
from logbalance.results.mcap_log import (
    CHANNELS,
    SCENE_ENTITIES,
    TRAJECTORY_COLUMNS,
    read_mcap,
    topic,
    write_mcap,
)

BODY = BodyParams()
DURATION = 1.0  # s
SAMPLE_PERIOD = 0.01  # s


def simulate_lqr(body: BodyParams, offset: np.ndarray, *, scenario: int) -> pd.DataFrame:
    """A trajectory in the simulator's contract from the plant under LQR, started at equilibrium + offset."""
    eq = dynamics.equilibrium(body)
    builder = DiagramBuilder()
    plant = builder.AddSystem(HumanOnLog(body))
    context = plant.CreateDefaultContext()
    context.SetContinuousState(eq.state)
    plant.get_tau_input_port().FixValue(context, eq.tau)
    plant.get_hip_force_input_port().FixValue(context, np.zeros(2))
    plant.get_frozen_input_port().FixValue(context, np.zeros(1))
    lqr = builder.AddSystem(
        LinearQuadraticRegulator(
            plant,
            context,
            np.diag([1.0, 100.0, 100.0, 1.0, 10.0, 10.0]),
            np.eye(2),
            input_port_index=plant.get_tau_input_port().get_index(),
        )
    )
    builder.Connect(plant.GetOutputPort("state"), lqr.get_input_port())
    builder.Connect(lqr.get_output_port(), plant.get_tau_input_port())
    ports = {
        STATE_NAMES: plant.GetOutputPort("state"),
        COM_NAMES: plant.GetOutputPort("com"),
        CONTACT_NAMES: plant.GetOutputPort("contact"),
        ("tau1", "tau2"): lqr.get_output_port(),
    }
    loggers = {
        names: LogVectorOutput(port, builder, publish_period=SAMPLE_PERIOD) for names, port in ports.items()
    }
    diagram = builder.Build()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    diagram.GetMutableSubsystemContext(plant, root).SetContinuousState(eq.state + offset)
    simulator.AdvanceTo(DURATION)
    columns = {"t": loggers[STATE_NAMES].FindLog(root).sample_times()}
    for names, logger in loggers.items():
        data = logger.FindLog(root).data()
        columns |= {name: data[k] for k, name in enumerate(names)}
    df = pd.DataFrame(columns)
    t = df["t"].to_numpy()
    # Stand-ins for the controller's outputs: one Case 2 and one Case 3 interval,
    # a smooth desired foot angle, and a hip push of 50 N over 0.1 s.
    df["case"] = np.select([t < 0.3, t < 0.55], [1, 2], 3).astype(np.int64)
    df["theta_des"] = 0.1 * np.sin(2 * np.pi * t)
    df["hip_force_x"] = np.where((t >= 0.2) & (t < 0.3), 50.0, 0.0)
    df["hip_force_y"] = 0.0
    df = df[list(TRAJECTORY_COLUMNS)]
    df.attrs["scenario"] = scenario
    return df


@pytest.fixture(scope="module")
def trajectories() -> list[pd.DataFrame]:
    return [
        simulate_lqr(BODY, np.array([0.0, 0.02, 0.05, 0.0, 0.0, 0.0]), scenario=3),
        simulate_lqr(BODY, np.array([0.0, -0.02, 0.0, 0.0, 0.1, 0.0]), scenario=7),
    ]


@pytest.fixture(scope="module")
def log_path(trajectories, tmp_path_factory):
    return write_mcap(tmp_path_factory.mktemp("mcap") / "run.mcap", trajectories, BODY)


def _messages(path, topics=None):
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        return list(reader.iter_decoded_messages(topics=topics))


def test_round_trip_restores_every_column_and_the_attrs(trajectories, log_path):
    back = read_mcap(log_path)
    assert [df.attrs["scenario"] for df in back] == [3, 7]
    for original, restored in zip(trajectories, back, strict=True):
        assert list(restored.columns) == list(TRAJECTORY_COLUMNS)
        assert len(restored) == len(original) == round(DURATION / SAMPLE_PERIOD) + 1
        np.testing.assert_allclose(
            restored.to_numpy(float), original.to_numpy(float), rtol=0, atol=1e-9, err_msg=str(original.attrs)
        )
        assert restored["case"].dtype == np.int64
        assert BodyParams(**restored.attrs["body"]) == BODY


def test_every_channel_of_both_scenarios_is_present_with_its_schema(trajectories, log_path):
    with open(log_path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    schemas = {
        summary.channels[cid].topic: summary.schemas[summary.channels[cid].schema_id].name
        for cid in summary.channels
    }
    counts = {summary.channels[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()}
    expected = {}
    for df in trajectories:
        sid = df.attrs["scenario"]
        expected |= {topic(sid, ch): f"logbalance.{name}" for ch, (name, _) in CHANNELS.items()}
        expected[topic(sid, "scene")] = "foxglove.SceneUpdate"
        for channel in CHANNELS:
            assert counts[topic(sid, channel)] == len(df)
    assert schemas == expected


def test_the_file_is_in_time_order_across_scenarios(log_path):
    with open(log_path, "rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=False)]
    assert len(times) == 2 * (8 * 101 - 50)  # 7 scalar channels of 101 rows and 51 scenes, twice
    assert np.all(np.diff(times) >= 0)


def test_an_empty_list_writes_an_empty_log(tmp_path):
    assert read_mcap(write_mcap(tmp_path / "empty.mcap", [], BODY)) == []


def test_scalar_messages_carry_the_column_names_as_fields(log_path):
    _, _, message, decoded = next(iter(_messages(log_path, topics=[topic(3, "contact")])))
    assert [f.name for f in decoded.DESCRIPTOR.fields] == ["F_n", "F_t", "friction_demand", "s_contact"]
    assert message.log_time == 0 and message.sequence == 0


def test_scene_updates_draw_every_entity_where_the_plant_puts_the_masses(trajectories, log_path):
    df = trajectories[0]
    updates = _messages(log_path, topics=[topic(3, "scene")])
    # Sampled every 0.02 s over 1 s from rows every 0.01 s: rows 0, 2, ..., 100.
    assert len(updates) == 51
    for _, _, message, update in updates:
        assert [e.id for e in update.entities] == list(SCENE_ENTITIES)
        assert {e.frame_id for e in update.entities} == {"world"}
        assert all(e.timestamp.ToNanoseconds() == message.log_time for e in update.entities)
    _, _, message, update = updates[25]
    row = df.iloc[message.sequence]
    assert message.sequence == 50
    ankle, hip, head = dynamics.positions(row[["theta", "alpha", "beta"]].to_numpy(float), BODY)
    entity = {e.id: e for e in update.entities}
    for name, (x, y) in (("m0", ankle), ("m1", hip), ("m2", head)):
        position = entity[name].spheres[0].pose.position
        # The paper's plane is the world x-z plane: (x, y) -> (x, 0, y).
        np.testing.assert_allclose([position.x, position.y, position.z], [x, 0.0, y], atol=1e-12)
    log = entity["log"].cylinders[0]
    assert (log.size.x, log.size.y, log.bottom_scale, log.top_scale) == (2 * BODY.r, 2 * BODY.r, 1.0, 1.0)
    # Heel to toe spans the foot's length, heel + toe.
    heel, toe = entity["foot"].lines[0].points
    assert np.hypot(toe.x - heel.x, toe.z - heel.z) == pytest.approx(BODY.heel + BODY.toe, abs=1e-12)


def test_replay_plots_from_the_log_alone_with_case_shading(log_path, tmp_path):
    png = replay(log_path, tmp_path / "replay.png", scenario=7)
    assert png == tmp_path / "replay.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "replay.svg").read_text().lstrip().startswith("<?xml")
    pixels = matplotlib.image.imread(png)[..., :3]
    for case, color in CASE_COLORS.items():
        rgb = np.array(matplotlib.colors.to_rgb(color))
        assert np.sum(np.all(np.abs(pixels - rgb) < 0.02, axis=-1)) > 1000, f"no Case {case} shading"


def test_plot_trajectory_takes_a_reference(trajectories, tmp_path):
    png, svg = plot_trajectory(trajectories[0], tmp_path / "fig", reference=trajectories[1])
    assert png.suffix == ".png" and svg.suffix == ".svg"
    assert png.stat().st_size > 10_000 and "reference" in svg.read_text()


def test_plot_trajectory_marks_a_fall_and_greys_the_frozen_state(trajectories, tmp_path):
    df = trajectories[0]
    t_fall = float(df["t"].iloc[len(df) // 2])
    png, svg = plot_trajectory(df, tmp_path / "fell", fall=(t_fall, "hip_flexion"))
    plain, _ = plot_trajectory(df, tmp_path / "plain")
    assert "fell: hip flexion" in svg.read_text()
    grey = np.array(matplotlib.colors.to_rgb("0.85"))

    def grey_pixels(path):
        pixels = matplotlib.image.imread(path)[..., :3]
        return np.sum(np.all(np.abs(pixels - grey) < 0.03, axis=-1))

    assert grey_pixels(png) > grey_pixels(plain) + 5000


def test_case_spans_end_where_the_next_case_begins():
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    assert case_spans(t, np.array([1, 1, 2, 2, 3])) == [(0.0, 0.2, 1), (0.2, 0.4, 2), (0.4, 0.4, 3)]


def test_a_failed_write_leaves_the_old_log_and_no_temporary_file(trajectories, tmp_path, monkeypatch):
    target = tmp_path / "kept.mcap"
    write_mcap(target, trajectories[:1], BODY)
    before = target.read_bytes()
    with pytest.raises(ValueError, match="lacks the columns \\['tau1'\\]"):
        write_mcap(target, [trajectories[0].drop(columns="tau1")], BODY)
    # A failure half-way through the file (scenario 7's rows) must not leak either.
    write_row = mcap_log._write_row

    def fail_on_scenario_7(writer, scenario, row, body):
        if scenario.sid == 7:
            raise OSError("disk full")
        write_row(writer, scenario, row, body)

    monkeypatch.setattr(mcap_log, "_write_row", fail_on_scenario_7)
    with pytest.raises(OSError, match="disk full"):
        write_mcap(target, trajectories, BODY)
    assert target.read_bytes() == before
    assert os.listdir(tmp_path) == ["kept.mcap"]


def test_case_must_hold_whole_numbers(trajectories, tmp_path):
    bad = trajectories[0].astype({"case": float})
    bad.loc[3, "case"] = np.nan
    with pytest.raises(ValueError, match="case"):
        write_mcap(tmp_path / "x.mcap", [bad], BODY)


def test_duplicate_scenarios_and_a_foreign_body_are_refused(trajectories, tmp_path):
    with pytest.raises(ValueError, match="not unique"):
        write_mcap(tmp_path / "x.mcap", [trajectories[0], trajectories[0]], BODY)
    other = trajectories[0].copy()
    other.attrs = {**trajectories[0].attrs, "body": {**asdict(BODY), "m2": 25.0}}
    with pytest.raises(ValueError, match="differs"):
        write_mcap(tmp_path / "x.mcap", [other], BODY)
    assert not (tmp_path / "x.mcap").exists()


def test_the_runtime_schema_survives_a_second_build():
    # A private descriptor pool per build: rebuilding must not clash with the first.
    classes = mcap_log._build_message_classes()
    assert classes["state"].DESCRIPTOR.full_name == "logbalance.State"
