import json

import pytest
from click.testing import CliRunner

from fwctl.aircraft import aircraft_to_toml, load_aircraft
from fwctl.cli.main import cli
from fwctl.io.mcap import read_artifact
from fwctl.model.trim import trim

MULTICOPTER_REFUSED = ("multicopter log: fwctl sysid identifies fixed-wing aerodynamics and this vehicle never "
                       "flew as a fixed wing")


@pytest.fixture(scope="module")
def sim_mcap(synthetic_flight):
    return synthetic_flight("advanced_plane", 45.0, seed=2, amplitude_scale=2.0).path


@pytest.fixture(scope="module")
def wrong_base(tmp_path_factory, perturbed_base):
    """A base aircraft file 20 % off in every aerodynamic coefficient (the truth must not leak in)."""
    p = tmp_path_factory.mktemp("base") / "advanced_plane_wrong.toml"
    p.write_text(aircraft_to_toml(perturbed_base(load_aircraft("advanced_plane"))))
    return p


def test_cli_writes_toml_report_and_plots(sim_mcap, wrong_base, tmp_path):
    out = tmp_path / "my_plane.toml"
    rep = tmp_path / "sysid.mcap"
    r = CliRunner().invoke(cli, ["sysid", str(sim_mcap), "--base", str(wrong_base), "-o", str(out),
                                 "--report", str(rep), "--plot", str(tmp_path / "plots"), "--format", "json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout[r.stdout.index("{"):])
    names = {c["name"] for c in summary["coefficients"]}
    assert {"C_l_p", "C_m_alpha", "C_D_0"} <= names
    ac = load_aircraft(out)
    assert ac.name == "my_plane" and ac.provenance.method.startswith("equation error")
    assert trim(ac, 16.0).feasible
    art = read_artifact(rep)
    assert art.kind == "sysid" and art.count("/sysid/fit") > 1000
    assert len(list((tmp_path / "plots").glob("*.png"))) == 6


def test_cli_text_table_and_window(sim_mcap, wrong_base, tmp_path):
    r = CliRunner().invoke(cli, ["sysid", str(sim_mcap), "--base", str(wrong_base), "-o", str(tmp_path / "a.toml"),
                                 "--from", "5", "--to", "40"])
    assert r.exit_code == 0, r.output
    assert "C_l_p" in r.output and "2σ interval" in r.output
    segments = load_aircraft(tmp_path / "a.toml").provenance.segments_s
    assert segments and segments[0][0] == pytest.approx(5.0, abs=0.01)  # the --from/--to window
    assert all(5.0 - 0.01 <= t0 < t1 <= 40.0 + 0.01 for t0, t1 in segments), segments


def test_cli_missing_file_and_multicopter_exit_2(tmp_path, shared_log):
    missing = tmp_path / "nope.ulg"
    r = CliRunner().invoke(cli, ["sysid", str(missing), "--base", "aerosonde", "-o", str(tmp_path / "x.toml")])
    assert r.exit_code == 2 and r.output == f"fwctl: error: {missing}: file not found\n"
    p = shared_log("px4_sitl_events.ulg")
    r = CliRunner().invoke(cli, ["sysid", str(p), "--base", "aerosonde", "-o", str(tmp_path / "x.toml")])
    assert r.exit_code == 2
    errors = [ln for ln in r.output.splitlines() if ln.startswith("fwctl: error")]
    assert errors == [f"fwctl: error: {p}: {MULTICOPTER_REFUSED}"]
    assert not (tmp_path / "x.toml").exists()


def test_cli_refuses_the_committed_multicopter_log(tmp_path, fixture_log):
    p = fixture_log("px4_fmuv4pro_quad_appended.ulg")
    out = tmp_path / "x.toml"
    r = CliRunner().invoke(cli, ["sysid", str(p), "--base", "aerosonde", "-o", str(out)])
    assert r.exit_code == 2
    assert r.output == f"fwctl: error: {p}: {MULTICOPTER_REFUSED}\n"
    assert not out.exists()


@pytest.fixture(scope="module")
def reversed_elevator_mcap(synthetic_flight, tmp_path_factory):
    """The good flight with the elevator recorded reversed (a mis-wired servo channel): the C_m fit
    then claims C_m_delta_e > 0, a control that pitches the wrong way."""
    import dataclasses

    flown = synthetic_flight("advanced_plane", 45.0, seed=2, amplitude_scale=2.0).flight
    u = flown.u.copy()
    u[:, 1] = -u[:, 1]
    sensors = dict(flown.sensors, delta_e_rad=-flown.sensors["delta_e_rad"])
    p = tmp_path_factory.mktemp("bad") / "reversed_elevator.mcap"
    dataclasses.replace(flown, u=u, sensors=sensors).write_mcap(p)
    return p


def test_strict_refuses_an_unphysical_identification(reversed_elevator_mcap, wrong_base, tmp_path, fwctl_cli,
                                                     one_error_line):
    """It used to write an aircraft with exit 0 whatever the fit claimed (C_D0 < 0, C_mq > 0, ...)."""
    out = tmp_path / "y.toml"
    code, _, err = fwctl_cli("sysid", reversed_elevator_mcap, "--base", wrong_base, "-o", out, "--strict")
    assert code == 3 and not out.exists()
    one_error_line(err, str(reversed_elevator_mcap), "fails the physical checks", "C_m_delta_e")
    code, text, err = fwctl_cli("sysid", reversed_elevator_mcap, "--base", wrong_base, "-o", out, "--format", "json")
    assert code == 0 and out.exists()
    assert err.splitlines()[0].startswith(f"fwctl: warning: {out}: the identified aircraft fails the physical checks")
    row = {c["name"]: c for c in json.loads(text[text.index("{"):])["coefficients"]}["C_m_delta_e"]
    assert not row["identified"] and "refused" in row["reason"]
    assert load_aircraft(out).aero.C_m_delta_e == load_aircraft(wrong_base).aero.C_m_delta_e  # kept from the base


def test_a_good_flight_passes_the_physical_checks(sim_mcap, wrong_base, tmp_path, fwctl_cli):
    """The physical checks do not refuse a sound identification (whether --strict accepts this
    45 s flight is the trust verdict's business: tests/sysid/test_domain_priors.py)."""
    out = tmp_path / "good.toml"
    code, _, err = fwctl_cli("sysid", sim_mcap, "--base", wrong_base, "-o", out)
    assert code == 0 and out.exists(), err
    assert "physical checks" not in err


def test_cli_text_results_on_stdout_warnings_on_stderr(sim_mcap, wrong_base, tmp_path):
    r = CliRunner().invoke(cli, ["sysid", str(sim_mcap), "--base", str(wrong_base), "-o", str(tmp_path / "w.toml"),
                                 "--to", "20"])
    assert r.exit_code == 0, r.output
    assert r.stdout.splitlines()[-1] == f"wrote {tmp_path / 'w.toml'}"
    assert "warning" not in r.stdout.lower() and "UNTRUSTWORTHY" not in r.stdout
    assert all(ln.startswith("fwctl: ") for ln in r.stderr.splitlines()), r.stderr
    summary = json.loads(CliRunner().invoke(cli, ["sysid", str(sim_mcap), "--base", str(wrong_base), "-o",
                                                  str(tmp_path / "j.toml"), "--to", "20", "--format", "json"]).stdout)
    verdict = summary["verdict"]
    if verdict.startswith("sysid: UNTRUSTWORTHY"):  # a warning: on stderr, never among the results
        assert f"{sim_mcap}: {verdict}" in r.stderr
    else:
        assert r.stdout.splitlines()[0] == verdict
