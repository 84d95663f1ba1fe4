"""The wheel holds everything fwctl needs outside the checkout: every module, the aircraft files
and every C source; the version is written once."""

from __future__ import annotations

import importlib.metadata
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import fwctl
from fwctl.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("fwctl", "sysid")
# what the build reads (a copy, so no build/ folder of the checkout leaks stale files into it)
BUILD_INPUTS = ("pyproject.toml", "README.md", "aircraft_params", *PACKAGES)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> zipfile.ZipFile:
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    src.mkdir()
    for name in BUILD_INPUTS:
        item = ROOT / name
        if item.is_dir():
            shutil.copytree(item, src / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(item, src / name)
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(tmp / "dist"),
                           str(src)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    (path,) = (tmp / "dist").glob("fwctl-*.whl")
    with zipfile.ZipFile(path) as zf:
        yield zf


def _sources(pattern: str) -> set[str]:
    return {p.relative_to(ROOT).as_posix() for pkg in PACKAGES for p in (ROOT / pkg).rglob(pattern)
            if "__pycache__" not in p.parts}


def test_wheel_holds_the_shipped_aircraft(wheel, shipped_aircraft_names):
    names = set(wheel.namelist())
    for name in shipped_aircraft_names:
        assert f"fwctl/aircraft_params/{name}.toml" in names
    assert {n for n in names if n.endswith(".toml")} == {f"fwctl/aircraft_params/{a}.toml"
                                                          for a in shipped_aircraft_names}
    shipped = wheel.read("fwctl/aircraft_params/aerosonde.toml")
    assert shipped == (ROOT / "aircraft_params" / "aerosonde.toml").read_bytes()


def test_wheel_holds_every_c_source(wheel):
    c_files = _sources("*.c") | _sources("*.h")
    assert "fwctl/control/condense.c" in c_files
    assert c_files <= set(wheel.namelist())


def test_wheel_holds_every_module(wheel):
    """pyproject.toml lists the packages one by one: a new package must be added there."""
    missing = _sources("*.py") - set(wheel.namelist())
    assert not missing, f"not in the wheel (add the package to [tool.setuptools] packages): {sorted(missing)}"


def test_wheel_metadata(wheel):
    (meta,) = [n for n in wheel.namelist() if n.endswith(".dist-info/METADATA")]
    headers = dict(line.split(": ", 1) for line in wheel.read(meta).decode().split("\n\n")[0].splitlines()
                   if ": " in line)
    assert headers["Version"] == fwctl.__version__
    assert headers["License-Expression"] == "BSD-3-Clause"
    (entry,) = [n for n in wheel.namelist() if n.endswith(".dist-info/entry_points.txt")]
    assert "fwctl = fwctl.cli.main:main" in wheel.read(entry).decode().splitlines()


def test_version_has_one_source(capsys):
    assert importlib.metadata.version("fwctl") == fwctl.__version__
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"fwctl, version {fwctl.__version__}"
