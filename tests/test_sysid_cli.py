import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from fwctl.aircraft import aircraft_to_toml, load_aircraft
from fwctl.cli.main import cli
from fwctl.io.mcap import read_artifact
from fwctl.model.trim import trim
from fwctl.sim.excitation import default_excitation
from sysid.synthetic import fly
from test_sysid import perturbed_base

LOGS = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "logs"


@pytest.fixture(scope="module")
def sim_mcap(tmp_path_factory):
    ac = load_aircraft("advanced_plane")
    f = fly(ac, duration_s=45.0, seed=2, excitation=default_excitation(ac, 45.0, amplitude_scale=2.0))
    p = tmp_path_factory.mktemp("cli") / "flight.mcap"
    f.write_mcap(p)
    return p


@pytest.fixture(scope="module")
def wrong_base(tmp_path_factory):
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
    assert "5.0" in load_aircraft(tmp_path / "a.toml").provenance.segments_s.__repr__()


def test_cli_missing_file_and_multicopter_exit_2(tmp_path):
    r = CliRunner().invoke(cli, ["sysid", str(tmp_path / "nope.ulg"), "--base", "aerosonde", "-o", str(tmp_path / "x.toml")])
    assert r.exit_code == 2 and "not found" in r.output
    p = LOGS / "px4_sitl_events.ulg"
    if not p.exists():
        pytest.skip("real logs not present")
    r = CliRunner().invoke(cli, ["sysid", str(p), "--base", "aerosonde", "-o", str(tmp_path / "x.toml")])
    assert r.exit_code == 2 and "multicopter" in r.output
    assert len([ln for ln in r.output.splitlines() if ln.startswith("fwctl: error")]) == 1
