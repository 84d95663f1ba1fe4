"""Aircraft files: the shipped files load; each kind of bad input gives a named, clear error."""

import dataclasses
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from fwctl.aircraft import (AIRCRAFT_DIR, PARAM_NAMES, aircraft_from_dict, aircraft_to_toml, list_aircraft,
                            load_aircraft)
from fwctl.errors import AircraftFileError

def test_shipped_aircraft_load_and_cite_sources(shipped_aircraft):
    assert shipped_aircraft in list_aircraft()
    ac = load_aircraft(shipped_aircraft)
    assert ac.name == shipped_aircraft
    assert ac.provenance.source
    assert ac.param_vector().shape == (len(PARAM_NAMES),)
    assert np.all(np.isfinite(ac.param_vector()))


def test_numbers_from_design_reference():
    a = load_aircraft("aerosonde")
    assert a.mass.mass_kg == 11.0 and a.aero.C_m_delta_e == -0.99 and a.aero.C_n_p == 0.069
    assert a.propulsion.model == "beard_mclain" and a.propulsion.C_T0 == 0.09357
    s = load_aircraft("aerosonde_simple")
    assert s.propulsion.model == "linear" and s.propulsion.max_thrust_N == 15.57 and not s.stall.enabled
    x8 = load_aircraft("x8")
    assert not x8.has_rudder and x8.input_upper[3] == 0.0 and x8.aero.C_D_delta_e2 == 0.0633474
    ap = load_aircraft("advanced_plane")
    # per-degree plugin derivatives converted to per radian
    assert ap.aero.C_m_delta_e == pytest.approx(-0.025798 * 180 / math.pi, rel=1e-5)
    assert ap.aero.C_L_delta_e == pytest.approx(0.010696 * 180 / math.pi, rel=1e-5)


def test_toml_round_trip_is_exact(shipped_aircraft):
    ac = load_aircraft(shipped_aircraft)
    back = aircraft_from_dict(tomllib.loads(aircraft_to_toml(ac, header="round trip")))
    assert back == dataclasses.replace(ac, path=None)


def _base() -> dict:
    return tomllib.loads((AIRCRAFT_DIR / "aerosonde.toml").read_text())


def _write(tmp_path: Path, data: dict, name="bad.toml") -> Path:
    from fwctl.aircraft import _toml_value

    lines = []
    for k, v in data.items():
        if not isinstance(v, dict):
            lines.append(f"{k} = {_toml_value(v)}")

    def table(prefix, d):
        lines.append(f"[{prefix}]")
        subs = []
        for k, v in d.items():
            if isinstance(v, dict):
                subs.append((k, v))
            else:
                lines.append(f"{k} = {v if isinstance(v, str) and v in ('inf', 'nan') else _toml_value(v)}")
        for k, v in subs:
            table(f"{prefix}.{k}", v)

    for k, v in data.items():
        if isinstance(v, dict):
            table(k, v)
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


@pytest.mark.parametrize("mutate, needle", [
    (lambda d: d["aero"].__setitem__("C_L_alfa", 1.0), "unknown key 'aero.C_L_alfa'"),
    (lambda d: d.__setitem__("colour", "red"), "unknown key 'colour'"),
    (lambda d: d["mass"].pop("mass_kg"), "missing key 'mass.mass_kg'"),
    (lambda d: d.pop("envelope"), "missing table [envelope]"),
    (lambda d: d["mass"].__setitem__("mass_kg", "heavy"), "'mass.mass_kg' must be a number"),
    (lambda d: d["stall"].__setitem__("enabled", 1), "'stall.enabled' must be true or false"),
    (lambda d: d["aero"].__setitem__("C_m_q", "nan"), "'aero.C_m_q' must be finite"),
    (lambda d: d["geometry"].__setitem__("span_m", "inf"), "'geometry.span_m' must be finite"),
    (lambda d: d["mass"].__setitem__("mass_kg", 0.0), "'mass.mass_kg' must be positive"),
    (lambda d: d["mass"].__setitem__("Jxz_kg_m2", 2.0), "inertia is not positive definite"),
    (lambda d: d["envelope"].__setitem__("airspeed_min_m_s", 40.0), "limits out of order"),
    (lambda d: d["actuators"].__setitem__("throttle_min", 1.0), "limits out of order"),
    (lambda d: d.__setitem__("schema_version", 7), "schema_version = 7 is not supported"),
    (lambda d: d["propulsion"].__setitem__("model", "jet"), "'propulsion.model'"),
])
def test_bad_files_name_file_and_key(tmp_path, mutate, needle):
    d = _base()
    mutate(d)
    p = _write(tmp_path, d)
    with pytest.raises(AircraftFileError) as err:
        load_aircraft(p)
    msg = str(err.value)
    assert needle in msg
    assert str(p) in msg
    assert "\n" not in msg


def test_not_toml_and_missing_file(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text("mass = [1, 2\n")
    with pytest.raises(AircraftFileError, match="not valid TOML"):
        load_aircraft(p)
    with pytest.raises(AircraftFileError, match="no such aircraft file"):
        load_aircraft(tmp_path / "absent.toml")
    with pytest.raises(AircraftFileError, match="unknown aircraft 'boeing'"):
        load_aircraft("boeing")


def test_scaled_copy_changes_coefficients_and_mass():
    ac = load_aircraft("aerosonde")
    sc = ac.scaled(aero=1.2, mass=0.9, coefficients=["C_m_alpha"])
    assert sc.aero.C_m_alpha == pytest.approx(1.2 * ac.aero.C_m_alpha)
    assert sc.aero.C_L_alpha == ac.aero.C_L_alpha
    assert sc.mass.mass_kg == pytest.approx(9.9)
