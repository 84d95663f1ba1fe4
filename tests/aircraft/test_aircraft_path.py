"""The aircraft search path: $FWCTL_AIRCRAFT_PATH, then the user's config directory, then the
shipped files; first match wins; ``fwctl aircraft list`` shows where each file comes from."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from fwctl.aircraft import (AIRCRAFT_DIR, AIRCRAFT_PATH_ENV, aircraft_files, aircraft_search_path, list_aircraft,
                            load_aircraft, resolve_aircraft_path, user_aircraft_dir)
from fwctl.cli.main import main
from fwctl.errors import AircraftFileError


@pytest.fixture
def dirs(tmp_path, monkeypatch):
    """Two env directories and a user config directory, all empty; the environment isolated."""
    env1, env2, config = tmp_path / "env1", tmp_path / "env2", tmp_path / "config"
    for d in (env1, env2, config / "fwctl" / "aircraft"):
        d.mkdir(parents=True)
    monkeypatch.setenv(AIRCRAFT_PATH_ENV, os.pathsep.join([str(env1), "", str(env2)]))
    monkeypatch.setenv("XDG_CONFIG_HOME", str(config))
    return env1, env2, config / "fwctl" / "aircraft"


def _put(directory: Path, name: str, source: str = "x8") -> Path:
    """A valid aircraft file ``name`` in ``directory`` (a copy of a shipped one)."""
    path = directory / f"{name}.toml"
    shutil.copyfile(AIRCRAFT_DIR / f"{source}.toml", path)
    return path


def test_shipped_directory_holds_the_shipped_files(shipped_aircraft_names):
    assert sorted(p.stem for p in AIRCRAFT_DIR.glob("*.toml")) == sorted(shipped_aircraft_names)


def test_search_order_env_then_user_then_shipped(dirs):
    env1, env2, user = dirs
    assert [(d.origin, d.path) for d in aircraft_search_path()] == [
        ("env", env1), ("env", env2), ("user", user), ("shipped", AIRCRAFT_DIR)]


def test_first_match_wins(dirs):
    env1, env2, user = dirs
    assert resolve_aircraft_path("x8") == AIRCRAFT_DIR / "x8.toml"
    in_user = _put(user, "x8")
    assert resolve_aircraft_path("x8") == in_user
    in_env2 = _put(env2, "x8")
    assert resolve_aircraft_path("x8") == in_env2
    in_env1 = _put(env1, "x8")
    assert resolve_aircraft_path("x8") == in_env1
    assert load_aircraft("x8").path == str(in_env1)


def test_user_files_are_found_by_name(dirs):
    _, _, user = dirs
    _put(user, "my_plane", source="aerosonde")
    assert "my_plane" in list_aircraft()
    ac = load_aircraft("my_plane")
    assert Path(ac.path) == user / "my_plane.toml"
    assert ac.mass.mass_kg == load_aircraft("aerosonde").mass.mass_kg


def test_user_directory_default_and_xdg(monkeypatch, tmp_path):
    monkeypatch.delenv("XDG_CONFIG_HOME", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert user_aircraft_dir() == tmp_path / ".config" / "fwctl" / "aircraft"
    monkeypatch.setenv("XDG_CONFIG_HOME", "relative/dir")  # not absolute: ignored (XDG spec)
    assert user_aircraft_dir() == tmp_path / ".config" / "fwctl" / "aircraft"
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg"))
    assert user_aircraft_dir() == tmp_path / "xdg" / "fwctl" / "aircraft"


def test_without_env_only_user_and_shipped(monkeypatch, tmp_path, shipped_aircraft_names):
    monkeypatch.delenv(AIRCRAFT_PATH_ENV, raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path))
    assert [d.origin for d in aircraft_search_path()] == ["user", "shipped"]
    assert list_aircraft() == sorted(shipped_aircraft_names)  # the user directory does not exist: skipped


def test_shadowed_files_are_marked(dirs, shipped_aircraft_names):
    env1, _, user = dirs
    in_env = _put(env1, "aerosonde", source="aerosonde")
    in_user = _put(user, "aerosonde", source="aerosonde")
    rows = [(a.origin, a.path, a.shadowed_by) for a in aircraft_files() if a.name == "aerosonde"]
    assert rows == [("env", in_env, None), ("user", in_user, in_env),
                    ("shipped", AIRCRAFT_DIR / "aerosonde.toml", in_env)]
    assert [a.name for a in aircraft_files() if a.shadowed_by is None] == sorted(shipped_aircraft_names)


def test_a_directory_twice_on_the_path_is_read_once(monkeypatch, tmp_path, shipped_aircraft_names):
    monkeypatch.setenv(AIRCRAFT_PATH_ENV, str(AIRCRAFT_DIR))
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path))
    files = aircraft_files()
    assert [(a.name, a.origin, a.shadowed_by) for a in files] == [(n, "env", None)
                                                                   for n in sorted(shipped_aircraft_names)]


def test_a_path_to_a_toml_file_still_works(dirs, tmp_path):
    p = _put(tmp_path, "elsewhere")
    assert resolve_aircraft_path(p) == p
    assert resolve_aircraft_path(str(p)) == p
    with pytest.raises(AircraftFileError, match="no such aircraft file"):
        resolve_aircraft_path(tmp_path / "absent.toml")


def test_unknown_aircraft_lists_the_searched_directories(dirs):
    env1, env2, user = dirs
    with pytest.raises(AircraftFileError) as err:
        load_aircraft("boeing")
    msg = str(err.value)
    assert msg.startswith("unknown aircraft 'boeing' (known: advanced_plane, aerosonde, aerosonde_simple, c172p, j3cub, x8;")
    for d, origin in ((env1, AIRCRAFT_PATH_ENV), (env2, AIRCRAFT_PATH_ENV), (user, "user"),
                      (AIRCRAFT_DIR, "shipped")):
        assert f"{d} ({origin})" in msg
    assert msg.index(str(env1)) < msg.index(str(env2)) < msg.index(str(user)) < msg.index(str(AIRCRAFT_DIR))


def test_list_command_json(dirs, capsys, shipped_aircraft_names):
    env1, _, user = dirs
    in_env = _put(env1, "x8")
    _put(user, "my_plane")
    assert main(["aircraft", "list", "--format", "json"]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = {(r["name"], r["origin"]): r for r in out["aircraft"]}
    assert set(rows) == {(n, "shipped") for n in shipped_aircraft_names} | {("x8", "env"), ("my_plane", "user")}
    assert rows["x8", "env"] == {"name": "x8", "origin": "env", "path": str(in_env), "used": True,
                                 "shadowed_by": None}
    assert rows["x8", "shipped"]["used"] is False and rows["x8", "shipped"]["shadowed_by"] == str(in_env)
    assert rows["my_plane", "user"]["used"] is True
    assert [(d["origin"], d["exists"]) for d in out["search_path"]] == [
        ("env", True), ("env", True), ("user", True), ("shipped", True)]


def test_list_command_text_marks_shadowed_files(dirs, capsys):
    env1, env2, _ = dirs
    in_env = _put(env1, "x8")
    shutil.rmtree(env2)
    assert main(["aircraft", "list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    x8 = [line.split() for line in lines if line.startswith("x8 ")]
    assert x8 == [["x8", "env", str(in_env)],
                  ["x8", "shipped", str(AIRCRAFT_DIR / "x8.toml"), "(shadowed", "by", f"{in_env})"]]
    assert f"  env      {env2}  (does not exist)" in lines
