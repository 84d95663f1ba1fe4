"""Fixtures shared by the test modules.

- ``repo_root``, ``shared_dir``: the checkout, and the project's shared folder beside it
  (``../shared``; ``FWCTL_SHARED_DIR`` points elsewhere) that holds third-party logs and the
  acados anchor. Tests that need it skip, naming what is missing, when it is absent.
- ``shared_log(name)``: a third-party log of ``shared/data/logs`` (skips when absent).
- ``fixture_log(name)``: a small real log committed in ``tests/data`` (see its README).
- ``shipped_aircraft``: a test argument parametrised over every aircraft file shipped with fwctl.
- ``synthetic_flight(name, duration_s, seed, amplitude_scale=None)``: an identification flight
  of ``sysid.synthetic.fly`` written as MCAP, flown once per session and arguments.
- ``nmpc_flight``: a short NMPC flight of the built-in mission (8 s in 8 m/s wind, home
  ``NMPC_FLIGHT_HOME``) written by ``fwctl.sim.runner.simulate``, flown once per session:
  (aircraft, path of its flight.mcap).
- ``perturbed_base(aircraft, factor=1.2)``: the base aircraft of identification tests, wrong in
  every aerodynamic coefficient.
- ``default_plan``: the built-in mission (Aerosonde, 150 m circle at 22 m/s, 100 m up), planned
  once per session.
- ``fwctl_cli(*args)``: runs the ``fwctl`` command in-process and returns its exit code,
  stdout and stderr (:class:`CliResult`).
- ``fwctl_env``: the environment for running the installed ``fwctl`` script in a subprocess
  (this interpreter's scripts folder first on ``PATH``).
- ``assert_png(path)``: the file is a non-empty PNG image.
- ``score_rows(text)``: the metric rows of a ``fwctl score`` text table.
"""

from __future__ import annotations

import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from fwctl.aircraft import Aircraft
    from sysid.synthetic import SyntheticFlight

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DIR = Path(os.environ.get("FWCTL_SHARED_DIR") or REPO_ROOT.parent / "shared")
SHIPPED_AIRCRAFT = ("aerosonde", "aerosonde_simple", "advanced_plane", "c172p", "j3cub", "x8")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    if "shipped_aircraft" in metafunc.fixturenames:
        metafunc.parametrize("shipped_aircraft", SHIPPED_AIRCRAFT)


@pytest.fixture(scope="session")
def shipped_aircraft_names() -> tuple[str, ...]:
    """Every aircraft file shipped with fwctl, by name (what ``shipped_aircraft`` runs over)."""
    return SHIPPED_AIRCRAFT


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The shared folder (may not exist: check before use, or use ``shared_log``)."""
    return SHARED_DIR


FIXTURE_DIR = REPO_ROOT / "tests" / "data"


@pytest.fixture(scope="session")
def fixture_log():
    """``fixture_log(name)``: path of a real log committed in ``tests/data`` (never skips)."""

    def find(name: str) -> Path:
        path = FIXTURE_DIR / name
        assert path.is_file(), f"test fixture {path} is missing"
        return path

    return find


@pytest.fixture(scope="session")
def shared_log():
    """``shared_log(name)``: path of a third-party log in ``shared/data/logs``; skips the test
    when the shared folder or that log is absent."""

    def find(name: str) -> Path:
        path = SHARED_DIR / "data" / "logs" / name
        if not path.is_file():
            pytest.skip(f"shared log {name} not available (looked in {path.parent})")
        return path

    return find


@pytest.fixture(scope="session")
def default_plan():
    """The built-in mission planned once: ``fwctl.sim.runner.default_plan`` for the Aerosonde."""
    from fwctl.aircraft import load_aircraft
    from fwctl.sim.runner import default_plan as make_default_plan

    return make_default_plan(load_aircraft("aerosonde"))


def assert_one_error_line(err: str, *fragments: str) -> str:
    """The single ``fwctl: error:`` line of a command's stderr (every other line a warning, no
    traceback), checked to contain every fragment."""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("fwctl: error:")]
    assert len(errors) == 1, err
    assert "Traceback" not in err
    assert all(ln.startswith("fwctl: warning:") for ln in lines if ln not in errors), err
    for frag in fragments:
        assert frag in errors[0], errors[0]
    return errors[0]


@pytest.fixture(scope="session")
def one_error_line():
    """``one_error_line(err, *fragments)``: :func:`assert_one_error_line`."""
    return assert_one_error_line


@dataclass(frozen=True)
class SyntheticFlightFile:
    """A flown identification flight: the true aircraft, the flight, its MCAP file."""

    aircraft: Aircraft
    flight: SyntheticFlight
    path: Path


@pytest.fixture(scope="session")
def synthetic_flight(tmp_path_factory):
    """``synthetic_flight(name, duration_s, seed, amplitude_scale=None)``: ``sysid.synthetic.fly``
    of the shipped aircraft ``name`` (with ``default_excitation`` scaled by ``amplitude_scale``,
    or fly's own default without it), written as MCAP; cached per arguments for the session."""
    cache: dict[tuple, SyntheticFlightFile] = {}

    def make(name: str, duration_s: float, seed: int, amplitude_scale: float | None = None) -> SyntheticFlightFile:
        key = (name, duration_s, seed, amplitude_scale)
        if key not in cache:
            from fwctl.aircraft import load_aircraft
            from fwctl.sim.excitation import default_excitation
            from sysid.synthetic import fly

            ac = load_aircraft(name)
            excitation = (None if amplitude_scale is None
                          else default_excitation(ac, duration_s, amplitude_scale=amplitude_scale))
            f = fly(ac, duration_s=duration_s, seed=seed, excitation=excitation)
            path = tmp_path_factory.mktemp("flight") / f"{name}.mcap"
            f.write_mcap(path)
            cache[key] = SyntheticFlightFile(ac, f, path)
        return cache[key]

    return make


NMPC_FLIGHT_HOME = (46.5, 7.25, 600.0)


@pytest.fixture(scope="session")
def nmpc_flight(tmp_path_factory, default_plan):
    """(aircraft, flight.mcap path) of an 8 s NMPC flight of the built-in mission (module docstring)."""
    from fwctl.sim.closed_loop import Scenario
    from fwctl.sim.runner import DEFAULT_WIND_NED, simulate

    path = tmp_path_factory.mktemp("nmpc_flight") / "flight.mcap"
    out = simulate(default_plan, Scenario(duration_s=8.0, wind_ned=DEFAULT_WIND_NED), path,
                   home=NMPC_FLIGHT_HOME, command_line="fwctl sim --duration 8")
    return default_plan.aircraft, out.path


def _perturbed_base(aircraft: Aircraft, factor: float = 1.2) -> Aircraft:
    return aircraft.scaled(aero=factor)


@pytest.fixture(scope="session")
def perturbed_base():
    """``perturbed_base(aircraft, factor=1.2)``: ``aircraft`` with every non-zero aerodynamic
    coefficient scaled by ``factor``. The base of every identification test: what the data cannot
    identify is kept from a base that is wrong, so that no truth leaks into the identified terms
    through the kept ones."""
    return _perturbed_base


@dataclass(frozen=True)
class CliResult:
    """What one ``fwctl`` command returned: exit code, stdout, stderr (unpacks as that triple)."""

    code: int
    out: str
    err: str

    def __iter__(self):
        return iter((self.code, self.out, self.err))


@pytest.fixture
def fwctl_cli(capsys):
    """``fwctl_cli(*args)``: ``fwctl ARGS`` run in-process (arguments converted with ``str``)."""
    from fwctl.cli.main import main

    def run(*args) -> CliResult:
        capsys.readouterr()  # drop what earlier steps of the test printed
        code = main([str(a) for a in args])
        out, err = capsys.readouterr()
        return CliResult(code, out, err)

    return run


@pytest.fixture(scope="session")
def fwctl_env() -> dict[str, str]:
    """``os.environ`` with the scripts folder of this interpreter (where ``fwctl`` is installed)
    first on ``PATH``."""
    bin_dir = str(Path(sys.executable).parent)
    return {**os.environ, "PATH": bin_dir + os.pathsep + os.environ.get("PATH", "")}


@pytest.fixture(scope="session")
def assert_png():
    """``assert_png(path, min_bytes=1000)``: the file exists, is at least that large and is a PNG."""

    def check(path: Path, min_bytes: int = 1000) -> None:
        assert Path(path).is_file(), path
        data = Path(path).read_bytes()
        assert data.startswith(PNG_MAGIC), path
        assert len(data) >= min_bytes, (path, len(data))

    return check


def parse_score_rows(text: str) -> dict[str, list[str]]:
    """Metric rows of the first ``fwctl score`` text table in ``text``: display name -> cells
    (cells are split on runs of two or more spaces; the table ends at the first blank line)."""
    lines = text.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.split()[:1] == ["metric"])
    rows = {}
    for line in lines[start + 2:]:
        if not line.strip():
            break
        cells = re.split(r"\s{2,}", line.strip())
        rows[cells[0]] = cells[1:]
    return rows


@pytest.fixture(scope="session")
def score_rows():
    """``score_rows(text)``: :func:`parse_score_rows`."""
    return parse_score_rows
