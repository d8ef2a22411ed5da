"""A Drake user's first hour, continued: the manifest's commit of a non-editable install, progress within a
chunk, one replay figure per scenario, and Foxglove's force arrows, COM marker and layout."""

from __future__ import annotations

import base64
import hashlib
import io
import json
import shutil
import subprocess
import sys
import sysconfig
from importlib.metadata import PathDistribution
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix

from logbalance import cli
from logbalance.plants import BodyParams, rigid_lean
from logbalance.plants.rolling_contact import contact_frame
from logbalance.reports.replay import figure_path
from logbalance.results import provenance
from logbalance.results.foxglove_layout import write_layout
from logbalance.results.foxglove_scene import FORCE_SCALE
from logbalance.results.mcap_log import read_mcap, write_mcap
from logbalance.studies.executors import LocalExecutor, SerialExecutor
from logbalance.studies.progress import Progress
from logbalance.studies.recording import record_outcomes
from logbalance.studies.runner import plan_chunks, run_study
from logbalance.studies.simulation_study import run_chunk
from logbalance.studies.spec import StudySpec, load_spec
from logbalance.systems.loop.simulation import PROGRESS_PERIOD, BatchSimulator, simulated_time

BODY = BodyParams()

REPO = Path(__file__).resolve().parents[1]


def _git(directory: Path, *args: str) -> str:
    return subprocess.run(
        ["git", "-C", str(directory), "-c", "user.name=t", "-c", "user.email=t@t", *args],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()


def _source_checkout(tmp_path: Path) -> tuple[Path, str]:
    """A copy of this working tree (tracked and untracked, not ignored files) committed into a fresh repo."""
    if not (REPO / ".git").exists():
        pytest.skip("the tests do not run from a git checkout")
    names = _git(REPO, "ls-files", "-co", "--exclude-standard").splitlines()
    source = tmp_path / "src"
    for name in names:
        if (REPO / name).is_file():
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, source / name)
    _git(source, "init", "-q")
    _git(source, "add", "-A")
    _git(source, "commit", "-qm", "test")
    return source, _git(source, "rev-parse", "HEAD")


# -- (a) the commit of a non-editable install ---------------------------------------------------------


def _fake_install(tmp_path: Path, source: Path, direct_url: dict | None, module: bytes) -> PathDistribution:
    """A dist-info listing one module of hash sha256(module), installed from ``direct_url``."""
    info = tmp_path / "site" / "logbalance-0.1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: logbalance\nVersion: 0.1.0\n")
    digest = base64.urlsafe_b64encode(hashlib.sha256(module).digest()).rstrip(b"=").decode()
    (info / "RECORD").write_text(f"logbalance/results/provenance.py,sha256={digest},{len(module)}\n")
    # The installed file itself, as an install has it (Python 3.12's Distribution.files lists only
    # the files that exist).
    installed = tmp_path / "site" / "logbalance" / "results" / "provenance.py"
    installed.parent.mkdir(parents=True)
    installed.write_bytes(module)
    if direct_url is not None:
        (info / "direct_url.json").write_text(json.dumps(direct_url))
    return PathDistribution(info)


def test_a_local_directory_install_takes_the_checkouts_commit_while_its_files_are_unchanged(tmp_path):
    source, head = _source_checkout(tmp_path)
    module = (source / "results" / "provenance.py").read_bytes()
    dist = _fake_install(tmp_path, source, {"url": source.as_uri(), "dir_info": {}}, module)
    found = provenance.installed_source(dist)
    assert found["commit"] == head and found["dirty"] is False and str(source) in found["source"]
    # The checkout moved on after the install: its commit is no longer the installed code's.
    (source / "results" / "provenance.py").write_bytes(module + b"# changed\n")
    moved = provenance.installed_source(dist)
    assert moved["commit"] is None and "logbalance/results/provenance.py" in moved["reason"]


@pytest.mark.parametrize(
    ("direct_url", "commit", "reason"),
    [
        ({"url": "https://example.org/x.git", "vcs_info": {"vcs": "git", "commit_id": "ab12"}}, "ab12", None),
        ({"url": "file:///w/x.whl", "archive_info": {"hash": "sha256=00"}}, None, "archive"),
        (None, None, "package index"),
        ({"url": "file:///nonexistent/dir", "dir_info": {}}, None, "not a git checkout"),
    ],
)
def test_an_install_without_a_checkout_says_where_its_commit_came_from_or_why_there_is_none(
    tmp_path, direct_url, commit, reason
):
    dist = _fake_install(tmp_path, tmp_path, direct_url, b"x = 1\n")
    found = provenance.installed_source(dist)
    assert found["commit"] == commit
    if reason is None:
        assert "reason" not in found and "example.org" in found["source"]
    else:
        assert reason in found["reason"] and found["dirty"] is None


def test_a_source_tree_reports_its_own_checkout():
    found = provenance.git_commit()
    if not (REPO / ".git").exists():
        pytest.skip("the tests do not run from a git checkout")
    assert found["commit"] == _git(REPO, "rev-parse", "HEAD") and "own directory" in found["source"]


def test_a_non_editable_install_into_a_fresh_venv_records_the_commit_it_was_built_from(tmp_path):
    """pip install --no-deps of a checkout into a venv that borrows this one's packages (about 6 s)."""
    source, head = _source_checkout(tmp_path)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    site = Path(
        subprocess.run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    )
    # After the venv's own packages: this environment's (Drake, pip, setuptools), but not its .pth
    # files, so the editable install of the working tree stays out.
    (site / "zz_borrowed.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    pip = [str(python), "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", "--no-index"]
    subprocess.run([*pip, str(source)], check=True, capture_output=True, cwd=tmp_path)
    probe = (
        "import json, logbalance; from logbalance.results.provenance import git_commit; "
        "print(json.dumps([logbalance.__file__, git_commit()]))"
    )
    ran = subprocess.run([str(python), "-c", probe], capture_output=True, text=True, check=True, cwd=tmp_path)
    where, found = json.loads(ran.stdout)
    assert Path(where).is_relative_to(site)  # the installed copy ran, not the working tree
    assert found["commit"] == head and found["dirty"] is False and str(source) in found["source"]


# -- (c) replay: one figure per scenario --------------------------------------------------------------


@pytest.fixture(scope="module")
def recorded() -> list[pd.DataFrame]:
    """Two real runs of 0.3 s sampled every 10 ms; the first kicked at the hip by (60, -20) N for 0.1 s."""
    sim = BatchSimulator(batch_size=2, horizon=0.3)
    x0 = np.stack([rigid_lean(0.02, BODY), rigid_lean(-0.01, BODY)])
    kicks = np.zeros((2, 1, 4))
    kicks[0, 0] = (0.1, 0.2, 60.0, -20.0)
    result = sim.run(x0, kicks, record=[0, 1], record_period=0.01)
    frames = [result.trajectories[i] for i in (0, 1)]
    for sid, frame in zip((3, 7), frames, strict=True):
        frame.attrs["scenario"] = sid
    return frames


def test_replay_draws_every_scenario_of_the_log_into_its_own_file(recorded, tmp_path, capsys):
    log = write_mcap(tmp_path / "run.mcap", recorded, BODY)
    assert cli.main(["replay", str(log)]) == 0
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == ["run_scenario_3.png", "run_scenario_7.png"]
    assert "wrote 2 figures" in capsys.readouterr().out
    for sid in (3, 7):
        assert (tmp_path / f"run_scenario_{sid}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        svg = (tmp_path / f"run_scenario_{sid}.svg").read_text()
        assert f"Scenario {sid}" in svg and f"Scenario {10 - sid}" not in svg  # each its own run
    # --scenario draws that one alone, into --out itself.
    assert cli.main(["replay", str(log), "--scenario", "7", "--out", str(tmp_path / "one" / "f.png")]) == 0
    assert sorted(p.name for p in (tmp_path / "one").iterdir()) == ["f.png", "f.svg"]
    assert figure_path(tmp_path / "x.png", 12) == tmp_path / "x_scenario_12.png"


# -- (b) progress within a chunk -------------------------------------------------------------------

TINY = """
name = "tiny"
seed = 1
runs = 1
horizon = 0.6
chunk_size = 2

[initial]
family = "rigid_lean"
com_x = [0.0, 0.02]

[stabilization]
window = 0.3
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> StudySpec:
    path = tmp_path_factory.mktemp("tiny") / "tiny.toml"
    path.write_text(TINY)
    return load_spec(path)


def test_a_run_tells_its_sink_the_simulated_time_every_half_second():
    sim = BatchSimulator(batch_size=2, horizon=1.0)
    x0 = np.stack([rigid_lean(0.02, BODY), rigid_lean(-0.01, BODY)])
    heard: list[tuple[float, float]] = []
    token = simulated_time.set(lambda t, horizon: heard.append((t, horizon)))
    try:
        sim.run(x0)
    finally:
        simulated_time.reset(token)
    # Two reports over 1000 steps of 1 ms; that the numbers stay the same is checked on a whole study below.
    assert PROGRESS_PERIOD == 0.5
    assert [h for _, h in heard] == [1.0, 1.0]
    np.testing.assert_allclose([t for t, _ in heard], [0.5, 1.0], atol=1e-9)


def test_a_local_worker_reports_a_chunks_simulated_time_while_it_runs(tiny):
    heard, finished = [], []

    def hear(index: int, t: float, horizon: float) -> None:
        heard.append((index, t, horizon, len(finished)))

    with LocalExecutor(workers=1) as executor:
        for outcome in executor.run(run_chunk, tiny, plan_chunks(tiny), progress=hear):
            assert outcome.error == ""
            finished.append(outcome.item.index)
    assert finished == [0]
    # From the worker process, across the queue: chunk 0 at 0.5 s of its 0.6 s, before it finished.
    assert heard and heard[0][0] == 0 and heard[0][2] == 0.6 and heard[0][3] == 0
    assert heard[0][1] == pytest.approx(0.5, abs=1e-9)
    assert all(b[1] - a[1] >= 0.5 - 1e-9 for a, b in zip(heard, heard[1:], strict=False))


def test_progress_lines_count_the_simulated_seconds_of_running_and_finished_chunks():
    stream = io.StringIO()
    progress = Progress(4, 0, seconds={0: 3.0, 1: 3.0}, stream=stream, interval=0.0)
    progress.advance(0, 0.75, 1.5)  # half of chunk 0's 2 runs x 1.5 s
    progress.advance(0, 0.5, 1.5)  # a late, older message does not move it back
    progress.update(2, 0)
    progress.advance(0, 1.0, 1.5)  # chunk 0 is done: ignored
    progress.advance(1, 0.3, 1.5)
    lines = stream.getvalue().splitlines()
    assert [line.split(" (")[0] for line in lines] == [
        "0/4 runs, 1.5 of 6.0 simulated s",
        "0/4 runs, 1.5 of 6.0 simulated s",
        "2/4 runs, 3.0 of 6.0 simulated s",
        "2/4 runs, 3.6 of 6.0 simulated s",
    ]
    assert "(60%)" in lines[-1]


@pytest.fixture(scope="module")
def tiny_dir(tiny, tmp_path_factory) -> Path:
    """The tiny study run quietly, in this process."""
    out = tmp_path_factory.mktemp("tiny_run") / "quiet"
    run_study(tiny, out, executor=SerialExecutor(), progress=False)
    return out


def test_a_study_shows_simulated_seconds_and_a_quiet_one_prints_nothing(tiny, tiny_dir, tmp_path, capfd):
    run_study(tiny, tmp_path / "loud", executor=SerialExecutor())
    assert "2/2 runs, 1.2 of 1.2 simulated s (100%)" in capfd.readouterr().err
    run_study(tiny, tiny_dir, executor=SerialExecutor(), progress=False)  # resumed: nothing to run
    assert capfd.readouterr() == ("", "")
    loud, quiet = (pd.read_parquet(d / "results.parquet") for d in (tmp_path / "loud", tiny_dir))
    assert list(loud.columns) == list(quiet.columns)
    same = [c for c in loud.columns if c not in ("wall_time", "elapsed", "host", "pid")]
    # Reported (a Simulator monitor on every run) or not, the numbers are the same bit for bit.
    pd.testing.assert_frame_equal(loud[same], quiet[same], check_exact=True)


def test_recording_outcomes_writes_a_foxglove_layout_beside_the_log(tiny, tiny_dir):
    log = record_outcomes(tiny, tiny_dir, 1)
    assert log == tiny_dir / "trajectories.mcap"
    layout = json.loads((tiny_dir / "trajectories.foxglove_layout.json").read_text())
    first = int(read_mcap(log)[0].attrs["scenario"])
    assert layout["configById"]["3D!scene"]["topics"] == {f"/scenario_{first}/scene": {"visible": True}}


# -- (d) Foxglove: force arrows, the COM marker, a layout ---------------------------------------------


def _scene_updates(log: Path) -> dict[int, list[tuple[int, SceneUpdate]]]:
    """Scenario -> [(log time [ns], SceneUpdate)] of a log's scene channels, in time order."""
    out: dict[int, list[tuple[int, SceneUpdate]]] = {}
    with open(log, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            if channel.topic.endswith("/scene"):
                sid = int(channel.topic.split("/")[1].removeprefix("scenario_"))
                out.setdefault(sid, []).append((message.log_time, decoded))
    return out


def _arrow_vector(arrow) -> np.ndarray:
    """The arrow's tip minus its tail [m], world frame: its pose's x axis times shaft plus head."""
    o = arrow.pose.orientation
    x_axis = RotationMatrix(Quaternion(o.w, o.x, o.y, o.z)).matrix()[:, 0]
    return (arrow.shaft_length + arrow.head_length) * x_axis


def test_the_contact_arrow_starts_at_the_contact_point_and_is_1_mm_per_newton_of_the_contact_force(
    recorded, tmp_path
):
    assert FORCE_SCALE == 1e-3  # m per N, as the scene's docstring states
    log = write_mcap(tmp_path / "run.mcap", recorded, BODY, scene_period=0.0)
    updates = _scene_updates(log)
    for df in recorded:
        rows = updates[df.attrs["scenario"]]
        assert len(rows) == len(df)
        for (_, update), (_, row) in zip(rows, df.iterrows(), strict=True):
            entity = {e.id: e for e in update.entities}
            (arrow,) = entity["contact_force"].arrows
            theta = row["theta"]
            # The contact point M = r (-sin theta, cos theta), in the world x-z plane.
            tail = [arrow.pose.position.x, arrow.pose.position.y, arrow.pose.position.z]
            np.testing.assert_allclose(
                tail, [-BODY.r * np.sin(theta), 0.0, BODY.r * np.cos(theta)], atol=1e-12
            )
            (tx, ty), (nx, ny) = contact_frame(theta)
            force = row["F_n"] * np.array([nx, 0.0, ny]) + row["F_t"] * np.array([tx, 0.0, ty])
            np.testing.assert_allclose(_arrow_vector(arrow), 1e-3 * force, atol=1e-9)
            assert 0 < arrow.head_length <= arrow.shaft_length
            (com,) = entity["com"].spheres
            np.testing.assert_allclose(
                [com.pose.position.x, com.pose.position.y, com.pose.position.z],
                [row["COM_x"], 0.0, row["COM_y"]],
                atol=1e-12,
            )
    # Nearly settled at 0.3 s, the log holds the body up: the arrow points up, about its weight long.
    weight = (BODY.m0 + BODY.m1 + BODY.m2) * BODY.g
    (arrow,) = {e.id: e for e in updates[7][-1][1].entities}["contact_force"].arrows
    up = _arrow_vector(arrow)
    assert up[2] / np.linalg.norm(up) > 0.99 and np.linalg.norm(up) == pytest.approx(1e-3 * weight, rel=0.1)


def test_the_kick_arrow_starts_at_the_hip_while_the_kick_lasts_and_nowhere_else(recorded, tmp_path):
    log = write_mcap(tmp_path / "run.mcap", recorded, BODY, scene_period=0.0)
    updates = _scene_updates(log)
    kicked = []
    for (_, update), (_, row) in zip(updates[3], recorded[0].iterrows(), strict=True):
        entity = {e.id: e for e in update.entities}
        if not entity["kick"].arrows:
            assert row["hip_force_x"] == row["hip_force_y"] == 0.0
            continue
        kicked.append(row["t"])
        (arrow,) = entity["kick"].arrows
        hip = [arrow.pose.position.x, arrow.pose.position.y, arrow.pose.position.z]
        np.testing.assert_allclose(hip, _position(entity["m1"].spheres[0]), atol=1e-12)
        np.testing.assert_allclose(_arrow_vector(arrow), 1e-3 * np.array([60.0, 0.0, -20.0]), atol=1e-9)
    # The kick is held over (t - h, t] at the row of time t: rows 0.11 s ... 0.20 s, 10 ms apart.
    np.testing.assert_allclose(kicked, np.arange(11, 21) * 0.01, atol=1e-9)
    assert all(not {e.id: e for e in u.entities}["kick"].arrows for _, u in updates[7])


def _position(primitive) -> list[float]:
    p = primitive.pose.position
    return [p.x, p.y, p.z]


def test_the_layout_beside_the_log_plots_fields_the_log_has_and_shows_its_scene(recorded, tmp_path):
    log = write_mcap(tmp_path / "run.mcap", recorded, BODY)
    path = write_layout(log)
    assert path == tmp_path / "run.foxglove_layout.json"
    layout = json.loads(path.read_text())
    config = layout["configById"]

    def leaves(node) -> list[str]:
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(config)
    (scene_panel,) = [p for p in config if p.startswith("3D!")]
    assert config[scene_panel]["topics"] == {"/scenario_3/scene": {"visible": True}}  # the log's first
    # Every plotted path is a field of a channel in the log.
    fields: dict[str, set[str]] = {}
    with open(log, "rb") as stream:
        for _, channel, _, decoded in make_reader(
            stream, decoder_factories=[DecoderFactory()]
        ).iter_decoded_messages():
            fields.setdefault(channel.topic, {f.name for f in decoded.DESCRIPTOR.fields})
    plotted = [p["value"] for panel in config.values() for p in panel.get("paths", [])]
    for value in plotted:
        topic_name, field = value.split(".")
        assert field in fields[topic_name], value
    assert {v.split(".")[1] for v in plotted} == {"theta", "alpha", "beta", "COM_x", "tau1", "tau2"}
    assert json.loads(write_layout(log, scenario=7).read_text())["configById"][scene_panel]["topics"] == {
        "/scenario_7/scene": {"visible": True}
    }
