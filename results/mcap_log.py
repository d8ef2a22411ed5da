"""Trajectories as MCAP logs with protobuf channels, readable by Foxglove and by ``read_mcap``.

One log holds several scenarios. Every row of a trajectory DataFrame (the
simulator's contract: ``TRAJECTORY_COLUMNS``) becomes one message on each
scalar channel, all stamped with the row's time (log_time = publish_time =
round(t * 1e9) ns) and with the row index as the message sequence number, so a
reader aligns the channels by sequence even where two rows share a time:

    topic                      schema (protobuf)     fields
    /scenario_<id>/state       logbalance.State      t [s], theta, alpha, beta [rad], *_dot [rad/s]
    /scenario_<id>/com         logbalance.Com        COM_x, COM_y [m], COM_x_dot, COM_y_dot [m/s]
    /scenario_<id>/case        logbalance.Case       case (1, 2 or 3)
    /scenario_<id>/torques     logbalance.Torques    tau1, tau2 [N m]
    /scenario_<id>/theta_des   logbalance.ThetaDes   theta_des [rad]
    /scenario_<id>/contact     logbalance.Contact    F_n, F_t [N], friction_demand [1], s_contact [m]
    /scenario_<id>/hip_force   logbalance.HipForce   hip_force_x, hip_force_y [N], world frame
    /scenario_<id>/scene       foxglove.SceneUpdate  the stick figure on the log, world frame "world"

Field names are the DataFrame's column names, so Foxglove's plot panel reads
``/scenario_3/com.COM_x``. The ``logbalance.*`` messages are built at run time
from ``descriptor_pb2`` (no generated code to keep in step) and every message
embeds its schema, so the log decodes without this module. ``State.t`` keeps
the exact simulation time, which integer nanoseconds would round.

The scene channel's SceneUpdates (the stick figure, its COM and the forces on it) are
``results.foxglove_scene``'s, sampled every ``scene_period`` seconds, as a viewer
needs no more than its frame rate (a kick shorter than that may fall between
two samples). ``results.foxglove_layout`` writes a Foxglove layout for a log.

A metadata record "logbalance" holds the body parameters (JSON) and the
scenario ids in their order, which ``read_mcap`` restores into
``DataFrame.attrs``.
"""

from __future__ import annotations

import json
import os
import re
import struct
from collections.abc import Iterator, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.message import DecodeError
from mcap.exceptions import EndOfFile, InvalidMagic, McapError
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from mcap_protobuf.writer import Writer

from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_on_log import COM_NAMES, CONTACT_NAMES, STATE_NAMES
from logbalance.plants.validation import InputError
from logbalance.results.atomic import atomic_output
from logbalance.results.foxglove_scene import SCENE_ENTITIES as SCENE_ENTITIES  # re-exported
from logbalance.results.foxglove_scene import scene_points, scene_update
from logbalance.systems.loop.simulation import TRAJECTORY_COLUMNS  # the producer owns the contract

#: channel name -> (protobuf message name, the DataFrame columns it carries, in order).
CHANNELS: dict[str, tuple[str, tuple[str, ...]]] = {
    "state": ("State", ("t", *STATE_NAMES)),
    "com": ("Com", COM_NAMES),
    "case": ("Case", ("case",)),
    "torques": ("Torques", ("tau1", "tau2")),
    "theta_des": ("ThetaDes", ("theta_des",)),
    "contact": ("Contact", CONTACT_NAMES),
    "hip_force": ("HipForce", ("hip_force_x", "hip_force_y")),
}
#: Columns stored as integers; all others are doubles.
INTEGER_COLUMNS = frozenset({"case"})
SCENE_CHANNEL = "scene"
METADATA_NAME = "logbalance"
PROTO_PACKAGE = "logbalance"
_TOPIC = re.compile(r"^/scenario_(\d+)/(\w+)$")
#: What the mcap and protobuf readers raise on a file that is not a whole MCAP log.
_READ_ERRORS = (McapError, DecodeError, struct.error, EOFError, KeyError, IndexError, TypeError, ValueError)


class TrajectoryLogError(InputError):
    """A file is not a readable trajectory log (not MCAP, truncated or corrupt); the message names it."""


def _build_message_classes() -> dict[str, type]:
    """The ``logbalance.*`` messages of ``CHANNELS``, from a descriptor built here."""
    proto = descriptor_pb2.FileDescriptorProto(name="logbalance/trajectory.proto", package=PROTO_PACKAGE)
    proto.syntax = "proto3"
    for message_name, columns in CHANNELS.values():
        message = proto.message_type.add(name=message_name)
        for number, column in enumerate(columns, start=1):
            field_type = (
                descriptor_pb2.FieldDescriptorProto.TYPE_INT32
                if column in INTEGER_COLUMNS
                else descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE
            )
            message.field.add(
                name=column,
                number=number,
                type=field_type,
                label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL,
            )
    # A private pool: the default one is process-wide and would refuse a second,
    # different definition of the same file from another version of this module.
    pool = descriptor_pool.DescriptorPool()
    pool.Add(proto)
    return {
        channel: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"{PROTO_PACKAGE}.{name}"))
        for channel, (name, _) in CHANNELS.items()
    }


MESSAGE_CLASSES = _build_message_classes()


def topic(scenario: int, channel: str) -> str:
    """The MCAP topic of one channel of one scenario, e.g. ``/scenario_3/com``."""
    return f"/scenario_{scenario}/{channel}"


def _scenario_ids(trajectories: Sequence[pd.DataFrame]) -> list[int]:
    ids = []
    for i, df in enumerate(trajectories):
        sid = df.attrs.get("scenario", i)
        if isinstance(sid, bool) or not isinstance(sid, (int, np.integer)) or sid < 0:
            raise ValueError(f"trajectory {i}: attrs['scenario'] = {sid!r} must be an int >= 0")
        ids.append(int(sid))
    if len(set(ids)) != len(ids):
        raise ValueError(f"scenario ids {ids} are not unique; a log holds each scenario once")
    return ids


def _check_trajectory(df: pd.DataFrame, sid: int, body: BodyParams) -> None:
    missing = [c for c in TRAJECTORY_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"scenario {sid}: trajectory lacks the columns {missing}")
    t = df["t"].to_numpy(float)
    if t.size and (not np.all(np.isfinite(t)) or t[0] < 0 or np.any(np.diff(t) < 0)):
        raise ValueError(f"scenario {sid}: column t must be finite, >= 0 and non-decreasing")
    case = df["case"].to_numpy()
    if not np.all(np.isfinite(case.astype(float))) or np.any(case != np.round(case)):
        raise ValueError(f"scenario {sid}: column case must hold whole numbers (1, 2, 3)")
    # The scene is drawn with ``body``; a trajectory simulated with another body
    # would be shown with the wrong geometry.
    attrs_body = df.attrs.get("body")
    if attrs_body is not None and dict(attrs_body) != asdict(body):
        raise ValueError(f"scenario {sid}: attrs['body'] differs from the body given to write_mcap")


def _scene_rows(t: np.ndarray, period: float) -> np.ndarray:
    """Indices of the first row in each ``period``-long bin of t (every row if period <= 0)."""
    if period <= 0 or t.size == 0:
        return np.arange(t.size)
    bins = np.floor((t - t[0]) / period + 1e-9)  # the 1e-9 keeps t = k * period in bin k
    return np.flatnonzero(np.r_[True, np.diff(bins) > 0])


class _Scenario(NamedTuple):
    """One trajectory ready to write: its columns as Python lists, stamps [ns], scene points."""

    sid: int
    values: dict[str, list]
    stamps: list[int]
    scene: dict[int, dict[str, np.ndarray]]  # row -> stick-figure points [m]


def _prepare(sid: int, df: pd.DataFrame, body: BodyParams, scene_period: float) -> _Scenario:
    t = df["t"].to_numpy(float)
    values = {
        c: df[c].to_numpy(np.int64 if c in INTEGER_COLUMNS else float).tolist() for c in TRAJECTORY_COLUMNS
    }
    rows = _scene_rows(t, scene_period)
    figure = scene_points(df.iloc[rows], body)
    points = {int(i): {name: xyz[k] for name, xyz in figure.items()} for k, i in enumerate(rows)}
    return _Scenario(sid, values, np.round(t * 1e9).astype(np.int64).tolist(), points)


def _rows_by_time(scenarios: Sequence[_Scenario]) -> Iterator[tuple[_Scenario, int]]:
    """Every (scenario, row) in time order, ties in scenario order.

    Written so, the log's chunks cover disjoint time ranges, which lets a
    viewer such as Foxglove read it as a stream instead of seeking back and forth.
    """
    if not scenarios:
        return
    owner = np.concatenate([np.full(len(s.stamps), k) for k, s in enumerate(scenarios)])
    row = np.concatenate([np.arange(len(s.stamps)) for s in scenarios])
    order = np.argsort(np.concatenate([np.asarray(s.stamps, np.int64) for s in scenarios]), kind="stable")
    for k, i in zip(owner[order].tolist(), row[order].tolist(), strict=True):
        yield scenarios[k], i


def _write_row(writer: Writer, s: _Scenario, i: int, body: BodyParams) -> None:
    ns = s.stamps[i]
    for channel, (_, columns) in CHANNELS.items():
        message = MESSAGE_CLASSES[channel](**{c: s.values[c][i] for c in columns})
        writer.write_message(topic(s.sid, channel), message, log_time=ns, publish_time=ns, sequence=i)
    if i in s.scene:
        update = scene_update(s.scene[i], body, ns)
        writer.write_message(topic(s.sid, SCENE_CHANNEL), update, log_time=ns, publish_time=ns, sequence=i)


def write_mcap(
    path: str | os.PathLike,
    trajectories: Sequence[pd.DataFrame],
    body: BodyParams,
    *,
    scene_period: float = 0.02,
) -> Path:
    """Write trajectories of one body to an MCAP log, atomically.

    Parameters
    ----------
    path : path-like
        The log to write (conventionally ``*.mcap``); replaced only once complete.
    trajectories : sequence of DataFrame
        One per scenario, with every column of ``TRAJECTORY_COLUMNS`` (units in
        the module docstring) and t >= 0 [s] non-decreasing. ``attrs["scenario"]``
        (int >= 0) names the scenario; without it the list position is used.
    body : BodyParams
        The body all trajectories were simulated with; drawn in the scene and
        stored in the log's metadata.
    scene_period : float
        Sampling period [s] of the ``scene`` channel; 0 draws every row.

    Returns
    -------
    Path
        ``path``.
    """
    ids = _scenario_ids(trajectories)
    for sid, df in zip(ids, trajectories, strict=True):
        _check_trajectory(df, sid, body)
    path = Path(path)
    with atomic_output(path) as tmp, open(tmp, "wb") as stream:
        writer = Writer(stream)
        writer.add_metadata(
            METADATA_NAME,
            {"body": json.dumps(asdict(body)), "scenarios": json.dumps(ids), "format_version": "1"},
        )
        scenarios = [_prepare(sid, df, body, scene_period) for sid, df in zip(ids, trajectories, strict=True)]
        for scenario, row in _rows_by_time(scenarios):
            _write_row(writer, scenario, row, body)
        writer.finish()
    return path


def read_mcap(path: str | os.PathLike) -> list[pd.DataFrame]:
    """Rebuild the trajectories of a log written by ``write_mcap``, from the log alone.

    Columns come from the decoded messages' own fields, rows from their
    sequence numbers. The scene channel is not read back (it is derived).

    Parameters
    ----------
    path : path-like
        The log.

    Returns
    -------
    list of DataFrame
        One per scenario, in the order written, columns in
        ``TRAJECTORY_COLUMNS`` order, with ``attrs["scenario"]`` (int) and
        ``attrs["body"]`` (dict of BodyParams fields).

    Raises
    ------
    TrajectoryLogError
        If the file is not an MCAP log written by ``write_mcap``, or is truncated or corrupt.
    """
    try:
        meta, fields = _read_messages(path)
        body = json.loads(meta["body"])
        scenarios = json.loads(meta["scenarios"])
    except _READ_ERRORS as err:
        raise TrajectoryLogError(f"{path}: not a readable trajectory log, {_describe(err)}") from None
    frames = []
    for sid in scenarios:
        columns = fields.get(sid, {})
        lengths = {name: len(rows) for name, rows in columns.items()}
        if len(set(lengths.values())) > 1:
            raise TrajectoryLogError(f"{path}: scenario {sid} has channels of unequal length {lengths}")
        data = {
            name: [rows[i] for i in sorted(rows)]
            for name, rows in sorted(columns.items(), key=lambda kv: _column_order(kv[0]))
        }
        # A scenario of no rows has no messages to name its columns: use the contract's.
        df = pd.DataFrame(data) if data else pd.DataFrame({c: [] for c in TRAJECTORY_COLUMNS})
        for name in INTEGER_COLUMNS & set(df.columns):
            df[name] = df[name].astype(np.int64)
        df.attrs["scenario"] = sid
        df.attrs["body"] = dict(body)
        frames.append(df)
    return frames


def _read_messages(path: str | os.PathLike) -> tuple[dict[str, str], dict[int, dict[str, dict[int, Any]]]]:
    """The log's metadata record and its fields: scenario -> column -> sequence -> value."""
    fields: dict[int, dict[str, dict[int, Any]]] = {}
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        meta = next((m.metadata for m in reader.iter_metadata() if m.name == METADATA_NAME), None)
        if meta is None:
            raise KeyError(f"no '{METADATA_NAME}' metadata record; not written by write_mcap")
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            match = _TOPIC.match(channel.topic)
            if match is None or match.group(2) == SCENE_CHANNEL:
                continue
            columns = fields.setdefault(int(match.group(1)), {})
            for field in decoded.DESCRIPTOR.fields:
                columns.setdefault(field.name, {})[message.sequence] = getattr(decoded, field.name)
    return meta, fields


def _describe(err: BaseException) -> str:
    """What the reader's error says of the file, in a few words."""
    if isinstance(err, InvalidMagic):
        return "not an MCAP file"
    if isinstance(err, EndOfFile | struct.error | EOFError):
        return "truncated"
    text = str(err).strip().strip("'\"")
    return f"truncated or corrupt ({text.splitlines()[0] if text else type(err).__name__})"


def _column_order(name: str) -> tuple[int, str]:
    return (
        (TRAJECTORY_COLUMNS.index(name), "")
        if name in TRAJECTORY_COLUMNS
        else (len(TRAJECTORY_COLUMNS), name)
    )
