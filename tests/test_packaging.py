"""The distribution: every subpackage in the wheel, the command line answering."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Top-level folder -> where it lands in the wheel (pyproject.toml's package-dir).
FOLDERS = {
    "logbalance": "logbalance",
    "plants": "logbalance/plants",
    "systems": "logbalance/systems",
    "analysis": "logbalance/analysis",
    "results": "logbalance/results",
    "studies": "logbalance/studies",
    "reports": "logbalance/reports",
}


def _packages() -> dict[str, str]:
    """Every folder holding an __init__.py -> its dotted package name."""
    found = {}
    for folder, package in FOLDERS.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder).parts
            found[str(init.parent.relative_to(ROOT))] = ".".join((package.replace("/", "."), *rel))
    return found


def test_every_subpackage_and_module_is_in_the_built_wheel(tmp_path):
    pytest.importorskip("build")
    subprocess.run(
        [sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(tmp_path), str(ROOT)],
        check=True,
        capture_output=True,
    )
    (wheel,) = tmp_path.glob("logbalance-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for folder, package in _packages().items():
        for source in (ROOT / folder).glob("*.py"):
            wheel_path = f"{package.replace('.', '/')}/{source.name}"
            assert wheel_path in names, f"{folder}/{source.name} missing from the wheel"
    for spec in (ROOT / "studies").glob("*.toml"):
        assert f"logbalance/studies/{spec.name}" in names


def test_every_source_folder_is_mapped_in_pyproject():
    text = (ROOT / "pyproject.toml").read_text()
    for folder, package in FOLDERS.items():
        assert f'"{package.replace("/", ".")}" = "{folder}"' in text
    for folder, package in _packages().items():
        assert f'"{package}"' in text, f"{folder}/ is not listed in pyproject.toml's packages as {package}"


def test_command_line_help_and_version():
    import logbalance

    out = subprocess.run([sys.executable, "-m", "logbalance", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == f"logbalance {logbalance.__version__}"
    out = subprocess.run([sys.executable, "-m", "logbalance", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "usage: logbalance" in out.stdout
