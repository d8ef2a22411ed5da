"""The distribution: every subpackage in the wheel, the command line answering."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = {
    "cli": "logbalance",
    "plants": "logbalance/plants",
    "systems": "logbalance/systems",
    "studies": "logbalance/studies",
    "reports": "logbalance/reports",
    "analysis": "logbalance/analysis",
}


def test_every_subpackage_and_module_is_in_the_built_wheel(tmp_path):
    pytest.importorskip("build")
    subprocess.run(
        [sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(tmp_path), str(ROOT)],
        check=True,
        capture_output=True,
    )
    (wheel,) = tmp_path.glob("logbalance-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for folder, package in FOLDERS.items():
        for source in (ROOT / folder).glob("*.py"):
            assert f"{package}/{source.name}" in names, f"{folder}/{source.name} missing from the wheel"
    for spec in (ROOT / "studies").glob("*.toml"):
        assert f"logbalance/studies/{spec.name}" in names


def test_every_source_folder_is_mapped_in_pyproject():
    text = (ROOT / "pyproject.toml").read_text()
    for folder, package in FOLDERS.items():
        assert f'"{package.replace("/", ".")}" = "{folder}"' in text


def test_command_line_help_and_version():
    import logbalance

    out = subprocess.run([sys.executable, "-m", "logbalance", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == f"logbalance {logbalance.__version__}"
    out = subprocess.run([sys.executable, "-m", "logbalance", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "usage: logbalance" in out.stdout
