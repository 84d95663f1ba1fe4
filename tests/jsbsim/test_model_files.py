"""Locating and loading JSBSim aircraft: bundled names, paths, and one-line errors."""

import shutil

import pytest

from fwctl.errors import AircraftFileError
from fwctl.jsbsim.fdm import FT_M, open_fdm
from fwctl.jsbsim.model_files import bundled_models, resolve_model


def test_bundled_name_and_its_folder_resolve_to_the_same_file():
    assert {"c172p", "J3Cub"} <= set(bundled_models())
    m = resolve_model("jsbsim:c172p")
    assert m.xml.name == "c172p.xml" and m.spec == "jsbsim:c172p"
    assert resolve_model(m.xml.parent) == m
    assert resolve_model(str(m.xml)) == m


def test_loaded_model_reports_its_geometry_in_english_units():
    fdm = open_fdm(resolve_model("c172p"), dt_s=1 / 150)
    assert fdm.get_delta_t() == pytest.approx(1 / 150)
    assert fdm["metrics/Sw-sqft"] == pytest.approx(174.0)  # c172p.xml <wingarea unit="FT2">
    assert fdm["metrics/bw-ft"] * FT_M == pytest.approx(10.91, abs=0.01)


@pytest.mark.parametrize("spec, words", [
    ("c172", "no JSBSim aircraft named 'c172'"),
    ("j3cub", "did you mean J3Cub?"),
    ("/no/such/aircraft/x/x.xml", "/no/such/aircraft/x/x.xml: no such JSBSim aircraft file"),
    ("jsbsim:", "empty JSBSim model name"),
])
def test_unknown_models_are_one_line_errors(spec, words):
    with pytest.raises(AircraftFileError) as err:
        resolve_model(spec)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_a_copied_aircraft_folder_loads_with_the_bundled_engines(tmp_path):
    src = resolve_model("J3Cub").xml.parent
    shutil.copytree(src, tmp_path / "aircraft" / "J3Cub")
    m = resolve_model(tmp_path / "aircraft" / "J3Cub" / "J3Cub.xml")
    assert m.root == tmp_path
    assert open_fdm(m)["inertia/mass-slugs"] > 0


def test_a_broken_aircraft_file_names_the_file_and_what_jsbsim_said(tmp_path, capfd):
    d = tmp_path / "aircraft" / "bad"
    d.mkdir(parents=True)
    (d / "bad.xml").write_text("<fdm_config name='bad'><garbage")
    with pytest.raises(AircraftFileError) as err:
        open_fdm(resolve_model(d / "bad.xml"))
    msg = str(err.value)
    assert msg.startswith(str(d / "bad.xml")) and "XML parse error" in msg and "\n" not in msg
    out, errtext = capfd.readouterr()
    assert out == "" and errtext == ""  # JSBSim's own output was captured, not printed


def test_a_wrongly_laid_out_file_is_refused(tmp_path):
    (tmp_path / "plane.xml").write_text("<fdm_config/>")
    with pytest.raises(AircraftFileError, match="NAME/NAME.xml"):
        resolve_model(tmp_path / "plane.xml")
