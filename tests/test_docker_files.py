"""The Docker files: what the build context holds, how the Dockerfile is layered, the CI lane's comparison.

Static checks of ``Dockerfile``, ``.dockerignore``, ``.ci/docker_lane.sh`` and the README's Docker
section (no daemon needed), and the lane's ``compare`` step run on small synthetic study directories.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
from fnmatch import fnmatchcase
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCKERFILE = ROOT / "Dockerfile"
LANE = ROOT / ".ci" / "docker_lane.sh"


def _instructions() -> list[tuple[str, str]]:
    """The Dockerfile's instructions as (KEYWORD, arguments), continuation lines joined, comments dropped."""
    out: list[tuple[str, str]] = []
    pending = ""
    for line in DOCKERFILE.read_text().splitlines():
        if line.lstrip().startswith("#"):
            continue  # a comment (or a directive), also between continuation lines
        pending += line.rstrip()
        if pending.endswith("\\"):
            pending = pending[:-1] + " "
            continue
        if pending.strip():
            keyword, _, args = pending.strip().partition(" ")
            out.append((keyword.upper(), " ".join(args.split())))
        pending = ""
    return out


def _ignore_patterns() -> list[str]:
    lines = (ROOT / ".dockerignore").read_text().splitlines()
    return [s.strip() for s in lines if s.strip() and not s.strip().startswith("#")]


def _pattern_matches(pattern: str, path: str) -> bool:
    """Docker's rule: a pattern matches a path or any of its parent folders; ``**`` spans folders."""
    pattern = pattern.strip("/")
    parts = path.split("/")
    for n in range(1, len(parts) + 1):
        prefix = "/".join(parts[:n])
        if fnmatchcase(prefix, pattern):
            return True
        if pattern.startswith("**/") and (
            fnmatchcase(prefix, pattern[3:]) or fnmatchcase(parts[n - 1], pattern[3:])
        ):
            return True
    return False


def excluded(path: str) -> bool:
    """Whether ``.dockerignore`` keeps ``path`` (relative to the repository) out of the build context."""
    result = False
    for pattern in _ignore_patterns():
        negate = pattern.startswith("!")
        if _pattern_matches(pattern.lstrip("!"), path):
            result = not negate
    return result


def test_the_matcher_follows_dockers_rules():
    assert _pattern_matches("build", "build/lib/x.py")
    assert not _pattern_matches("build", "plants/build.py")
    assert _pattern_matches("**/__pycache__", "plants/__pycache__/x.pyc")
    assert _pattern_matches("**/*.egg-info", "logbalance.egg-info/PKG-INFO")


@pytest.mark.parametrize(
    "path",
    [
        ".git/HEAD",
        ".ci-venv/bin/python",
        ".venv/bin/python",
        "venv/bin/python",
        "runs/quickstart/results.parquet",
        "ci-artifacts/ci_kicks/report.md",
        "out/x/results.parquet",
        "reports/reproduction/paper_kicks/results.parquet",
        "build/lib/logbalance/cli.py",
        "logbalance.egg-info/PKG-INFO",
        "plants/__pycache__/dynamics.cpython-311.pyc",
        ".pytest_cache/v/cache/lastfailed",
        "tests/test_plant.py",
    ],
)
def test_dockerignore_keeps_out_version_control_venvs_outputs_and_caches(path):
    assert excluded(path), f"{path} would be sent to the build (and copied into the image)"


def test_dockerignore_keeps_every_installed_file_in_the_context():
    """pyproject.toml, the README it names as readme, and every file of the packages it maps."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    needed = ["pyproject.toml", project["project"]["readme"]]
    for folder in project["tool"]["setuptools"]["package-dir"].values():
        needed += [
            str(p.relative_to(ROOT))
            for p in (ROOT / folder).rglob("*")
            if p.is_file() and p.suffix in (".py", ".toml") and "__pycache__" not in p.parts
        ]
    assert len(needed) > 20
    missing = [p for p in needed if excluded(p)]
    assert not missing, f".dockerignore drops files the image installs: {missing[:10]}"


def test_dependencies_are_installed_before_the_source_is_copied():
    steps = _instructions()
    copies = [(i, args) for i, (k, args) in enumerate(steps) if k in ("COPY", "ADD")]
    source = [i for i, args in copies if args.split()[0] == "."]
    assert len(source) == 1, "the source is copied in one step, `COPY . ...`"
    before = [args for i, args in copies if i < source[0]]
    assert before == ["pyproject.toml ./"], "only pyproject.toml may come before the dependencies"
    installs = [i for i, (k, args) in enumerate(steps) if k == "RUN" and "pip install" in args]
    deps = [i for i in installs if "-r " in steps[i][1]]
    assert deps and deps[0] < source[0], "the dependencies' pip install comes before COPY ."
    after = [steps[i][1] for i in installs if i > source[0]]
    assert after and all("--no-deps" in a and "--no-build-isolation" in a for a in after), (
        "the source layer installs only the project, fetching nothing"
    )


def test_the_image_runs_as_a_non_root_user():
    steps = _instructions()
    users = [args for k, args in steps if k == "USER"]
    assert users, "no USER: the image would run as root"
    last = users[-1]
    assert last.split(":")[0] not in ("0", "root")
    uid_arg = next(args for k, args in steps if k == "ARG" and args.startswith("UID="))
    uid = uid_arg.split("=", 1)[1]
    assert uid != "0"
    assert last == "${UID}:${UID}", "USER is the uid useradd creates, derived from the one ARG"
    assert any(k == "RUN" and '--uid "$UID"' in args for k, args in steps)


def test_no_certificate_is_copied_or_kept_in_the_image():
    steps = _instructions()
    for keyword, args in steps:
        if keyword in ("COPY", "ADD"):
            assert not re.search(r"\.(crt|pem)\b|ca-cert|/etc/ssl|secret", args, re.I), args
        if keyword in ("ENV", "ARG"):
            assert not re.search(r"PIP_CERT|REQUESTS_CA_BUNDLE|SSL_CERT_FILE|CURL_CA_BUNDLE", args), args
    with_ca = [args for k, args in steps if k == "RUN" and "/run/secrets/ca" in args]
    assert with_ca and all("--mount=type=secret,id=ca" in args for args in with_ca), (
        "the CA reaches the build only as the BuildKit secret `ca`"
    )
    assert '--secret "id=ca,src=$ca"' in LANE.read_text(), "the lane hands over the secret the build mounts"


def test_the_base_is_debian_bookworm_with_debians_python_and_glib():
    steps = _instructions()
    base = next(args for k, args in steps if k == "ARG" and args.startswith("BASE="))
    assert base == "BASE=debian:bookworm-slim"
    assert [args for k, args in steps if k == "FROM"] == ["${BASE}"]
    apt = next(args for k, args in steps if k == "RUN" and "apt-get install" in args)
    packages = apt.split("--no-install-recommends", 1)[1].split("&&")[0].split()
    assert sorted(packages) == ["libglib2.0-0", "python3", "python3-venv"]
    assert "rm -rf /var/lib/apt/lists/*" in apt


def test_the_lane_script_is_strict_and_stops_only_its_own_daemon():
    text = LANE.read_text()
    assert "set -euo pipefail" in text
    assert "trap stop_daemon EXIT" in text
    assert re.search(r'dockerd --host "unix://\$SOCKET"', text)
    assert "tcp://" not in text
    assert 'kill -TERM "$DOCKERD_PID"' in text
    assert not re.search(r"\b(pkill|killall)\b", text)
    runs = [line for line in text.splitlines() if re.search(r"\bdocker run\b", line)]
    assert runs and all("--network none" in line for line in runs)
    if shutil.which("shellcheck"):
        subprocess.run(["shellcheck", str(LANE)], check=True)


def _readme_docker_section() -> str:
    text = (ROOT / "README.md").read_text()
    start = text.index("\n## Docker\n")
    end = text.find("\n## ", start + 1)
    return text[start : end if end > 0 else None]


def test_the_readme_docker_section_is_what_the_lane_runs():
    section = _readme_docker_section()
    lane = LANE.read_text()
    image = re.search(r"IMAGE=\$\{LOGBALANCE_IMAGE:-([^}]+)\}", lane).group(1)
    base = re.search(r"BASE_IMAGE=\$\{LOGBALANCE_BASE_IMAGE:-([^}]+)\}", lane).group(1)
    out = re.search(r"OUT=\$\{LOGBALANCE_DOCKER_OUT:-([^}]+)\}", lane).group(1)
    assert ".ci/docker_lane.sh build" in section and ".ci/docker_lane.sh check" in section
    assert f"BASE={base}" in section and f"-t {image} ." in section
    runs = [line for line in section.splitlines() if line.startswith("docker run")]
    assert len(runs) == 2
    for line in runs:
        assert "--network none" in line and f'-v "$PWD/{out}/runs:/runs" {image} ' in line
    assert "run quickstart --out /runs/quickstart" in runs[0]
    assert "run quickstart --out /runs/quickstart" in lane and "report /runs/quickstart" in lane


def _study_dir(path: Path, *, identity: str = "abc", value: float = 0.125, chunk: int = 0) -> Path:
    path.mkdir(parents=True)
    manifest = {"name": "quickstart", "identity": identity, "versions": {"python": "3.11", "drake": "1.51.1"}}
    (path / "manifest.json").write_text(json.dumps(manifest))
    table = pd.DataFrame(
        {"scenario": [0, 1], "chunk": [chunk, chunk], "final_COM_x": [value, -0.5], "error": ["", ""]}
    )
    table.to_parquet(path / "results.parquet")
    return path


def _compare(a: Path, b: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    return subprocess.run(
        ["bash", str(LANE), "compare", str(a), str(b)], env=env, capture_output=True, text=True
    )


def test_compare_accepts_equal_results_and_ignores_bookkeeping(tmp_path):
    a = _study_dir(tmp_path / "a", chunk=0)
    b = _study_dir(tmp_path / "b", chunk=3)
    done = _compare(a, b)
    assert done.returncode == 0, done.stderr
    assert "identical in both: 2 scenarios" in done.stdout


def test_compare_fails_on_one_number_differing_in_the_last_bit(tmp_path):
    a = _study_dir(tmp_path / "a", value=0.125)
    b = _study_dir(tmp_path / "b", value=float(np.nextafter(0.125, 1.0)))
    done = _compare(a, b)
    assert done.returncode != 0
    assert "results differ" in done.stderr


def test_compare_fails_on_different_studies(tmp_path):
    a = _study_dir(tmp_path / "a", identity="abc")
    b = _study_dir(tmp_path / "b", identity="abd")
    done = _compare(a, b)
    assert done.returncode != 0
    assert "different studies" in done.stderr
