"""The sweep's actuation, wind-estimate, u_ref and start axes: validation, names and labels, keys
(resumption), the grid file round trip, the command line, and an interrupted flight."""

from __future__ import annotations

from dataclasses import replace

import pytest

from fwctl.errors import ConfigError
from fwctl.io.sweep_index import read_sweep_record
from fwctl.sim.closed_loop import Scenario
from fwctl.sim.sweep import SweepGrid, case_key, fly_case, plan_jobs, run_sweep

SHORT = Scenario(duration_s=0.1)
PAPER = {"actuations": ("rates",), "wind_estimates": ("horizontal",), "u_refs": ("trim",),
         "starts": ("trim-on-plan",)}


def _grid(**kw) -> SweepGrid:
    return SweepGrid(**{"winds_m_s": (2.0,), "samplings": ("time", "wind-aware"), "directions": 1, **kw})


@pytest.mark.parametrize("kwargs, words", [
    ({"actuations": ("servos",)}, "unknown actuation 'servos'"),
    ({"u_refs": ("nominal",)}, "unknown u-ref 'nominal'"),
    ({"starts": ("trim",)}, "unknown start 'trim'"),
    ({"wind_estimates": ("perfect",)}, "cannot read 'perfect'"),
    ({"wind_estimates": ("lagged(2",)}, "parenthesis"),
    ({"wind_estimates": (2.0,)}, "not text"),
    ({"actuations": ("rates", "rates")}, "twice"),
    ({"wind_estimates": ("lagged(2)", "lagged(2,)")}, "the same flight name"),
])
def test_bad_axis_values_are_one_line_errors(kwargs, words):
    with pytest.raises(ConfigError, match=words.replace("(", r"\(").replace("[", r"\[")):
        _grid(**kwargs)


def test_the_axes_nest_and_name_and_label_what_they_set():
    grid = _grid(controllers=("nmpc", "px4"), actuations=("surfaces", "rates"),
                 wind_estimates=("truth", "horizontal+lagged(2)"), u_refs=("reference", "trim"),
                 starts=("reference", "trim-on-plan"))
    cases = grid.cases()
    nmpc = [c for c in cases if c.controller == "nmpc"]
    px4 = [c for c in cases if c.controller == "px4"]
    assert len(nmpc) == 2 * 2 * 2 * 2 * 2  # samplings × actuations × estimates × u_refs × starts
    assert len(px4) == 2 * 2  # the baseline: once per wind estimate and start
    assert all(c.actuation is None and c.u_ref is None for c in px4)
    names = [c.name for c in cases]
    assert len(set(names)) == len(names)
    assert "w2_d0_time_s0" in names  # the defaults add nothing to a name
    assert "w2_d0_wind-aware_s0_rates_we-horizontal-lagged-2_uref-trim_start-trim-on-plan" in names
    lab = next(c for c in nmpc if c.actuation == "rates" and c.u_ref == "trim").labels()
    assert lab["actuation"] == "rates" and lab["u_ref"] == "trim" and "wind_estimate" in lab and "start" in lab


def test_keys_differ_when_an_option_differs_and_defaults_resolve_to_the_same_key():
    base = _grid().cases()[0]
    keys = {}
    for field, value in (("actuation", "rates"), ("wind_estimate", "horizontal"), ("u_ref", "trim"),
                         ("start", "trim-on-plan"), (None, None)):
        case = replace(base, **{field: value}) if field else base
        (job,) = plan_jobs([case], base=SHORT)
        keys[field] = case_key(job)
    assert len(set(keys.values())) == len(keys)
    # an empty axis means the base scenario's / NMPC config's value: the same case, the same key
    (implicit,) = plan_jobs([base], base=SHORT)
    (explicit,) = plan_jobs([_grid(actuations=("surfaces",), wind_estimates=("truth",), u_refs=("reference",),
                                   starts=("reference",)).cases()[0]], base=SHORT)
    assert implicit.case == explicit.case and case_key(implicit) == case_key(explicit)
    assert implicit.case.actuation == "surfaces" and implicit.case.u_ref == "reference"
    # the base scenario's value is the one filled in
    (rates,) = plan_jobs([base], base=replace(SHORT, actuation="rates"))
    assert rates.case.actuation == "rates" and rates.case.name.endswith("_rates")


def test_the_u_ref_default_is_the_nmpc_config_files(tmp_path):
    cfg = tmp_path / "nmpc.toml"
    cfg.write_text('u_ref = "trim"\n')
    (job,) = plan_jobs([_grid().cases()[0]], base=SHORT, config_file=str(cfg))
    assert job.case.u_ref == "trim"
    (job,) = plan_jobs([_grid(u_refs=("reference",)).cases()[0]], base=SHORT, config_file=str(cfg))
    assert job.case.u_ref == "reference"  # the grid's axis wins


def test_grid_file_round_trip_and_unknown_keys(tmp_path):
    grid = _grid(controllers=("nmpc", "px4"), seeds=(0, 3), turbulence=("none", "light"), **PAPER)
    f = tmp_path / "sweep.toml"
    f.write_text(grid.as_toml())
    assert SweepGrid.from_toml(f) == grid
    f.write_text(_grid().as_toml())
    assert SweepGrid.from_toml(f) == _grid()  # empty axes stay empty
    assert SweepGrid.from_toml(f, starts=("trim-on-plan",)).starts == ("trim-on-plan",)
    f.write_text('[grid]\nwinds_m_s = [2]\nsamplings = ["time"]\nactuation = ["rates"]\n')
    with pytest.raises(ConfigError, match="unknown key.* actuation "):
        SweepGrid.from_toml(f)
    f.write_text('[grid]\nwinds_m_s = [2]\nsamplings = ["time"]\nstarts = ["trim"]\n')
    with pytest.raises(ConfigError, match="unknown start 'trim'") as err:
        SweepGrid.from_toml(f)
    assert str(err.value).startswith(str(f))


def test_the_command_line_flies_the_axes_into_the_index(tmp_path, fwctl_cli):
    out = tmp_path / "sw"
    args = ["sweep", "--winds", "2", "--sampling", "wind-triangle", "--directions", "1", "--duration", "0.1",
            "--workers", "1", "--actuation", "rates", "--wind-estimate", "horizontal", "--u-ref", "trim",
            "--start", "trim-on-plan", "-o", out]
    res = fwctl_cli(*args)
    assert res.code == 0, res.err
    (rec,) = read_sweep_record(out / "sweep.json")
    assert rec["name"] == "w2_d0_wind-triangle_s0_rates_we-horizontal_uref-trim_start-trim-on-plan"
    assert {k: rec["labels"][k] for k in ("actuation", "wind_estimate", "u_ref", "start")} == {
        "actuation": "rates", "wind_estimate": "horizontal", "u_ref": "trim", "start": "trim-on-plan"}
    assert "nothing to do" in fwctl_cli(*args).out  # resumes: the same options are the same case
    scored = fwctl_cli("score", out / "sweep.json")
    assert scored.code == 0 and "trim-on-plan" in scored.out and "horizontal" in scored.out  # in the table
    assert fwctl_cli(*args[:-2], "--actuation", "servos", "-o", out).code == 2


def test_an_interrupted_flight_stops_the_sweep_and_is_not_recorded_as_done(tmp_path, monkeypatch):
    import fwctl.sim.runner as runner

    real = runner.simulate

    def interrupted(*args, **kwargs):
        res = real(*args, **kwargs)
        res.stats.interrupted = True  # as a Ctrl-C or SIGTERM in the closed loop leaves it
        return res

    monkeypatch.setattr(runner, "simulate", interrupted)
    (job,) = plan_jobs(_grid(samplings=("wind-triangle",)).cases(), base=SHORT)
    with pytest.raises(KeyboardInterrupt):
        fly_case(job)
    out = tmp_path / "sw"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(out, cases=_grid(samplings=("wind-triangle",)).cases(), base=SHORT, jobs=1)
    assert not (out / "sweep.json").exists() or not read_sweep_record(out / "sweep.json")
