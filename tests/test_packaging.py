"""Packaging: pyproject.toml in the current format builds without a deprecation warning.

The sdist and the wheel are built from a copy of the project by setuptools' own build
hooks (PEP 517) in a subprocess, offline and without build isolation (the test extra
installs setuptools), with every warning shown; the build fails the test if any line
speaks of a deprecation. A copy with the old ``license = {text = ...}`` table shows that
the check sees the warning setuptools gives for it.
"""

from __future__ import annotations

import email
import shutil
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BUILD = """
import sys
import setuptools.build_meta as backend
out = sys.argv[1]
print("SDIST", backend.build_sdist(out))
print("WHEEL", backend.build_wheel(out))
"""


def project_copy(dest: Path) -> Path:
    """What the build needs: pyproject.toml, README.md, LICENSE and the package."""
    dest.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(REPO / name, dest / name)
    shutil.copytree(REPO / "coretray_cli", dest / "coretray_cli",
                    ignore=shutil.ignore_patterns("__pycache__"))
    return dest


def build(src: Path, out: Path) -> tuple[subprocess.CompletedProcess, str]:
    out.mkdir()
    proc = subprocess.run([sys.executable, "-W", "always", "-c", BUILD, str(out)], cwd=src,
                          capture_output=True, text=True, timeout=300)
    return proc, proc.stdout + proc.stderr


def deprecations(log: str) -> list[str]:
    return [line for line in log.splitlines() if "deprecat" in line.lower()]


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    base = tmp_path_factory.mktemp("packaging")
    src = project_copy(base / "src")
    proc, log = build(src, base / "dist")
    assert proc.returncode == 0, log[-3000:]
    files = dict(line.split(" ", 1) for line in proc.stdout.splitlines()
                 if line.startswith(("SDIST ", "WHEEL ")))
    return base / "dist", files, log


def test_build_prints_no_deprecation(built):
    _, _, log = built
    assert deprecations(log) == [], "\n".join(deprecations(log))


def test_metadata_has_the_spdx_license_and_its_file(built):
    dist, files, _ = built
    with zipfile.ZipFile(dist / files["WHEEL"]) as whl:
        meta_name = next(n for n in whl.namelist() if n.endswith(".dist-info/METADATA"))
        meta = email.message_from_bytes(whl.read(meta_name))
        assert meta["Metadata-Version"] >= "2.4"
        assert meta["License-Expression"] == "BSD-3-Clause"
        assert meta.get_all("License-File") == ["LICENSE"]
        assert any(n.endswith(".dist-info/licenses/LICENSE") for n in whl.namelist())
        assert "coretray_cli/io/compare.py" in whl.namelist()
        assert not any(n.startswith(("tests/", "benchmarks/")) for n in whl.namelist())
    with tarfile.open(dist / files["SDIST"]) as sd:
        names = sd.getnames()
        assert any(n.endswith("/LICENSE") for n in names)
        assert any(n.endswith("/coretray_cli/cpu_kernels.py") for n in names)


def test_check_sees_the_old_license_table(tmp_path):
    src = project_copy(tmp_path / "src")
    text = (src / "pyproject.toml").read_text()
    old = text.replace('license = "BSD-3-Clause"\nlicense-files = ["LICENSE"]',
                       'license = { text = "BSD-3-Clause" }')
    assert old != text
    (src / "pyproject.toml").write_text(old)
    _, log = build(src, tmp_path / "dist")
    assert any("license" in line.lower() for line in deprecations(log)), log[-3000:]
