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


def _required_keys(data: dict) -> list[tuple[str, str]]:
    """(table, key) of every key of a shipped file that the loader must require."""
    from fwctl.aircraft import _OPTIONAL_KEYS

    out = []
    for sec, table in data.items():
        if not isinstance(table, dict):
            continue
        for sub, sub_table in ([(f"{sec}.{k}", v) for k, v in table.items()] if sec == "actuator_map"
                               else [(sec, table)]):
            out += [(sub, k) for k in sub_table if k not in _OPTIONAL_KEYS.get(sub, ())
                    and not (sub == "stall" and not sub_table["enabled"] and k != "enabled")]
    return out


@pytest.mark.parametrize("name", ["aerosonde", "aerosonde_simple", "x8"])
def test_every_missing_key_is_an_error(tmp_path, name):
    """Deleting any key the model uses (C_m_alpha, C_L_alpha, C_T0..2, elevator_max_deg, ...) is an
    error naming the file and the key; it used to be taken as 0 (or a 30 deg default)."""
    data = tomllib.loads((AIRCRAFT_DIR / f"{name}.toml").read_text())
    required = _required_keys(data)
    names = {k for _, k in required}
    assert {"C_m_alpha", "C_L_alpha", "elevator_max_deg", "Jxz_kg_m2", "rho_kg_m3",
            "cruise_airspeed_m_s", "aileron_sign", "model"} <= names
    if name == "aerosonde":
        assert {"C_T0", "C_T1", "C_T2", "torque_on_roll"} <= names
    for sec, key in required:
        d = tomllib.loads((AIRCRAFT_DIR / f"{name}.toml").read_text())
        table = d
        for part in sec.split("."):
            table = table[part]
        del table[key]
        p = _write(tmp_path, d)
        with pytest.raises(AircraftFileError) as err:
            load_aircraft(p)
        assert str(err.value) == f"{p}: missing key '{sec}.{key}'"


@pytest.mark.parametrize("table", ["environment", "stall", "actuators", "actuator_map"])
def test_missing_tables_are_errors(tmp_path, table):
    d = _base()
    d.pop(table)
    with pytest.raises(AircraftFileError, match=rf"missing table \[{table}\]"):
        load_aircraft(_write(tmp_path, d))
    d = _base()
    d["actuator_map"].pop("ardupilot")
    with pytest.raises(AircraftFileError, match=r"missing table \[actuator_map.ardupilot\]"):
        load_aircraft(_write(tmp_path, d))


def test_optional_keys_are_only_those_with_a_documented_meaning(tmp_path):
    # a disabled stall blend needs no blend parameters; ArduPilot channels may be unknown (0)
    d = tomllib.loads((AIRCRAFT_DIR / "aerosonde_simple.toml").read_text())
    del d["stall"]["blend_rate"], d["stall"]["alpha0_rad"]
    del d["actuator_map"]["ardupilot"]["rudder_channel"]
    ac = load_aircraft(_write(tmp_path, d))
    assert ac.actuator_map.ardupilot.rudder_channel == 0
    d["stall"]["enabled"] = True
    with pytest.raises(AircraftFileError, match="missing key 'stall.blend_rate'"):
        load_aircraft(_write(tmp_path, d))


def test_propulsion_keys_follow_the_model(tmp_path):
    # another model's key would be silently ignored: refused
    d = tomllib.loads((AIRCRAFT_DIR / "aerosonde_simple.toml").read_text())
    d["propulsion"]["C_T0"] = 0.09
    with pytest.raises(AircraftFileError, match="'propulsion.C_T0' is not a key of model = 'linear'"):
        load_aircraft(_write(tmp_path, d))
    d = _base()
    d["propulsion"]["max_thrust_N"] = 20.0
    with pytest.raises(AircraftFileError, match="'propulsion.max_thrust_N' is not a key of model = 'beard_mclain'"):
        load_aircraft(_write(tmp_path, d))
    # ... but zeros of another model's keys are what files and plan artifacts written by earlier
    # fwctl versions hold (every model's keys, unused ones 0): they still load
    d = _base()
    d["propulsion"].update(max_thrust_N=0.0, T_t1v0_N=0.0)
    assert load_aircraft(_write(tmp_path, d)).propulsion.model == "beard_mclain"
    d = _base()
    del d["propulsion"]["model"]
    with pytest.raises(AircraftFileError, match="missing key 'propulsion.model'"):
        load_aircraft(_write(tmp_path, d))
    # what the loader writes back states exactly the model's keys
    text = aircraft_to_toml(load_aircraft("aerosonde_simple"))
    assert "max_thrust_N" in text and "C_T0" not in text


@pytest.mark.parametrize("mutate, needle", [
    (lambda d: d["actuator_map"]["px4"].__setitem__("aileron_sign", 0.0), "'actuator_map.px4.aileron_sign' must be 1 or -1"),
    (lambda d: d["actuator_map"]["ardupilot"].__setitem__("elevator_sign", 0.5),
     "'actuator_map.ardupilot.elevator_sign' must be 1 or -1"),
    (lambda d: d["actuator_map"]["ardupilot"].__setitem__("rudder_channel", 1),
     "'actuator_map.ardupilot.rudder_channel' = 1 is also aileron_channel"),
    (lambda d: d["actuator_map"]["ardupilot"].__setitem__("throttle_channel", -3),
     "'actuator_map.ardupilot.throttle_channel' must lie in [1, 32]"),
    # Jx + Jy < Jz with Jxz = 0: the triangle inequality
    (lambda d: d["mass"].update(Jx_kg_m2=0.5, Jy_kg_m2=0.5, Jxz_kg_m2=0.0, Jz_kg_m2=1.2), "triangle inequality"),
    (lambda d: d["mass"].update(Jx_kg_m2=1.0, Jz_kg_m2=1.0, Jxz_kg_m2=1.0),
     "mass.Jx_kg_m2 * Jz_kg_m2 (1) must exceed Jxz_kg_m2^2 (1)"),
    (lambda d: d["mass"].__setitem__("Jy_kg_m2", -1.0), "'mass.Jy_kg_m2' must be positive"),
    (lambda d: d["actuators"].__setitem__("surface_time_constant_s", -0.02),
     "'actuators.surface_time_constant_s' must be positive"),
    (lambda d: d["actuators"].__setitem__("throttle_time_constant_s", 0.0),
     "'actuators.throttle_time_constant_s' must be positive"),
    (lambda d: d["actuators"].__setitem__("surface_rate_max_deg_s", 0.0), "'actuators.surface_rate_max_deg_s'"),
    (lambda d: d["mass"].__setitem__("mass_kg", 1e300), "'mass.mass_kg' = 1e+300 is implausible"),
    (lambda d: d["mass"].__setitem__("Jy_kg_m2", 1e6), "'mass.Jy_kg_m2' = 1e+06 is implausible"),
    (lambda d: d["geometry"].__setitem__("span_m", 1e4), "'geometry.span_m' = 10000 is implausible"),
    (lambda d: d["geometry"].__setitem__("chord_m", 19.0), "'geometry.chord_m' = 19 is implausible"),
    (lambda d: d["environment"].__setitem__("rho_kg_m3", 12.0), "'environment.rho_kg_m3' = 12 is implausible"),
    (lambda d: d["environment"].__setitem__("gravity_m_s2", 98.1), "'environment.gravity_m_s2'"),
    (lambda d: d["aero"].__setitem__("C_m_q", -3.8e5), "'aero.C_m_q' = -380000 is implausible"),
    (lambda d: d["envelope"].__setitem__("airspeed_min_m_s", 30.0), "limits out of order"),
    (lambda d: d["envelope"].__setitem__("cruise_airspeed_m_s", 40.0), "'envelope.cruise_airspeed_m_s' (40.0)"),
    (lambda d: d["envelope"].__setitem__("cruise_airspeed_m_s", 0.0), "'envelope.cruise_airspeed_m_s' (0.0)"),
    (lambda d: d["envelope"].__setitem__("airspeed_max_m_s", 1e5), "'envelope.airspeed_max_m_s'"),
    (lambda d: d["envelope"].__setitem__("load_factor_max", 1.2), "below the load factor of a level turn"),
    (lambda d: d["envelope"].__setitem__("climb_rate_max_m_s", 35.0), "'envelope.climb_rate_max_m_s' (35.0)"),
    (lambda d: d["propulsion"].__setitem__("prop_diameter_m", 50.0), "'propulsion.prop_diameter_m' = 50"),
])
def test_implausible_aircraft_are_refused(tmp_path, mutate, needle):
    d = _base()
    mutate(d)
    p = _write(tmp_path, d)
    with pytest.raises(AircraftFileError) as err:
        load_aircraft(p)
    msg = str(err.value)
    assert needle in msg and msg.startswith(f"{p}: ") and "\n" not in msg


def test_a_stated_reason_keeps_a_published_nonphysical_inertia(tmp_path):
    d = tomllib.loads((AIRCRAFT_DIR / "x8.toml").read_text())
    assert load_aircraft("x8").mass.accept_nonphysical_inertia
    del d["mass"]["accept_nonphysical_inertia"]
    with pytest.raises(AircraftFileError, match="triangle inequality"):
        load_aircraft(_write(tmp_path, d))


def test_a_light_aircraft_loads(tmp_path):
    """A Cessna 172 (about 1100 kg, 11 m span) is a plausible aircraft; the ranges are not UAV-only."""
    d = tomllib.loads((AIRCRAFT_DIR / "aerosonde_simple.toml").read_text())
    d["mass"].update(mass_kg=1111.0, Jx_kg_m2=1285.0, Jy_kg_m2=1825.0, Jz_kg_m2=2667.0, Jxz_kg_m2=0.0)
    d["geometry"].update(wing_area_m2=16.2, span_m=11.0, chord_m=1.49)
    d["propulsion"]["max_thrust_N"] = 3000.0
    d["envelope"].update(airspeed_min_m_s=25.0, airspeed_max_m_s=82.0, cruise_airspeed_m_s=55.0)
    assert load_aircraft(_write(tmp_path, d)).mass.mass_kg == 1111.0


def test_cli_refuses_a_deleted_coefficient(tmp_path, fwctl_cli, one_error_line):
    """`aircraft show` and `aircraft trim` used to accept a file without C_m_alpha (trim: "feasible yes")."""
    d = _base()
    del d["aero"]["C_m_alpha"]
    p = _write(tmp_path, d)
    for cmd in ("show", "trim"):
        code, _, err = fwctl_cli("aircraft", cmd, "--aircraft", p)
        assert code == 2
        one_error_line(err, str(p), "missing key 'aero.C_m_alpha'")
