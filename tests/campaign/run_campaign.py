#!/usr/bin/env python3
"""The hostile-input campaign: a few hundred bad inputs against every ``fwctl`` command.

Run it with the Python of the environment ``fwctl`` is installed in::

    python tests/campaign/run_campaign.py --out DIR [--jobs 1] [--only CATEGORY] [--limit N]

It drives the installed ``fwctl`` console script by subprocess, exactly as a user would. At the
start it makes the valid inputs it damages with fwctl itself (a plan, a short flight exported as
ULog and tlog, the shipped aircraft file) or writes them (a DataFlash log, a sweep grid, a PX4
``.params`` file, an NMPC config, waypoint files). Every case runs in its own folder under
``DIR/cases``; all randomness is seeded (``--seed``), so the same command makes the same cases.

Each run is classified by the command line's contract (docs/campaign.md):

- ``success``: exit 0 and every output valid (MCAP readable with its CRCs and without
  non-finite numbers, flights readable by ``fwctl score``, TOML parseable, JSON on stdout strict);
- ``refusal``: a clean refusal: non-zero exit, exactly one ``fwctl: error:`` line on stderr (any
  other line a ``fwctl: warning:``) naming the file or option, no traceback, no output written and
  every existing output untouched; after SIGINT/SIGTERM: ``fwctl: interrupted`` with nothing flown
  and nothing written;
- ``defect``: anything else: a traceback, a hang (timeout), exit 0 with an invalid output or a
  non-finite number, a multi-line error, an error that names neither the file nor the option, a
  replaced good file, a temporary file left behind, an unreadable MCAP after a signal, or a
  success where the contract asks for a refusal (a NaN or negative mass accepted).

It writes ``DIR/campaign.json`` (every case: id, command, category, outcome, reason, exit code,
stderr's first line, seconds) and prints the counts table (category x outcome) in Markdown.
Exit code: 0 without defects, 1 with.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import pty
import random
import re
import select
import shutil
import signal
import socket
import struct
import subprocess
import sys
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

OUTCOMES = ("success", "refusal", "defect")
CATEGORIES = ("damaged-file", "toml-edit", "absurd-option", "usage", "signal", "existing-output",
              "concurrent")
DEFAULT_TIMEOUT_S = 120.0
ERROR_PREFIX = "fwctl: error:"
WARNING_PREFIX = "fwctl: warning:"
INTERRUPTED_LINE = "fwctl: interrupted"
TRACEBACK_MARKERS = ("Traceback (most recent call last)", "Error: ", "Exception: ")
SIGNAL_FLIGHT_S = 30.0
CASES_PER_CATEGORY = {"damaged-file": 65, "toml-edit": 40, "absurd-option": 48, "usage": 22, "signal": 12,
                      "existing-output": 12, "concurrent": 7}
"""The default run: a seeded sample of this many cases of each category (about 15 minutes on
two cores); ``--all`` runs every case the generators make."""


def fwctl_exe() -> str:
    """The ``fwctl`` script beside this interpreter (the environment it is installed in), else
    the first on PATH."""
    here = Path(sys.executable).parent / "fwctl"
    if here.is_file():
        return str(here)
    found = shutil.which("fwctl")
    if not found:
        sys.exit("run_campaign: no 'fwctl' command: install fwctl (pip install -e .) in this environment")
    return found


FWCTL = fwctl_exe()


# --- a case -----------------------------------------------------------------------------------

@dataclass
class Case:
    """One run (or, with ``concurrent`` > 1, several identical runs at once) of ``fwctl ARGV``.

    ``names``: fragments of which the error line must contain one (the file or option blamed).
    ``outputs``: what the command may write (``path: kind``; kinds: plan, flight, toml, ulog,
    tlog, sweep, dir). ``guard``: existing good files (copied in before the run) that a failure
    must leave untouched. ``must_refuse``: a success is a defect (the input is invalid).
    ``signal``: (name, seconds after the start) sent to the process."""

    id: str
    category: str
    argv: list[str]
    names: tuple[str, ...] = ()
    outputs: dict[str, str] = field(default_factory=dict)
    guard: dict[str, Path] = field(default_factory=dict)
    files: dict[str, bytes] = field(default_factory=dict)
    must_refuse: bool = False
    timeout_s: float = DEFAULT_TIMEOUT_S
    signal: tuple[str, float | str] | None = None
    concurrent: int = 1
    env: dict[str, str] = field(default_factory=dict)

    @property
    def command(self) -> str:
        words = [a for a in self.argv[:2] if not a.startswith("-")]
        if words and words[0] != "aircraft":
            words = words[:1]
        return "fwctl " + " ".join(words)


@dataclass
class Result:
    id: str
    command: str
    category: str
    outcome: str
    reason: str
    exit_code: int | None
    stderr_first_line: str
    seconds: float
    argv: list[str]


# --- valid inputs, made with fwctl --------------------------------------------------------------

def run_fwctl(argv: list[str], cwd: Path, timeout_s: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run([FWCTL, *argv], cwd=cwd, capture_output=True, text=True, timeout=timeout_s,
                          env=child_env())


def child_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env.pop("FWCTL_SIGNING_KEY", None)
    env.update(extra or {})
    return env


def _checked(proc: subprocess.CompletedProcess, what: str) -> None:
    if proc.returncode != 0:
        sys.exit(f"run_campaign: making the valid inputs failed ({what}):\n{proc.stderr}")


GRID_TOML = """# a one-case sweep grid
[grid]
winds_m_s = [4.0]
samplings = ["time"]
directions = 1
seeds = [0]
"""

PARAMS = ("# Onboard parameters for Vehicle 1\n#\n# Vehicle-Id Component-Id Name Value Type\n"
          "1\t1\tFW_AIRSPD_TRIM\t22.0\t9\n1\t1\tFW_R_LIM\t45.0\t9\n1\t1\tNPFG_PERIOD\t10.0\t9\n"
          "1\t1\tFW_ARSP_SCALE_EN\t1\t6\n")

CONFIG_TOML = """mode = "sqp"
max_sqp_iterations = 20

[weights]
position = 2.0
attitude = 20.0
"""

WAYPOINTS_TOML = """closed = false
[[waypoint]]
north_m = 0.0
east_m = 0.0
down_m = -100.0

[[waypoint]]
north_m = 500.0
east_m = 0.0
down_m = -100.0

[[waypoint]]
north_m = 500.0
east_m = 500.0
down_m = -110.0
"""

WAYPOINTS_CSV = "north_m,east_m,down_m\n0,0,-100\n500,0,-100\n500,500,-110\n"


def qgc_plan() -> str:
    items = [{"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True, "doJumpId": i + 1,
              "params": [0, 0, 0, None, 47.3977 + 0.004 * i, 8.5456 + 0.004 * (i % 2), 100.0],
              "AMSLAltAboveTerrain": None, "Altitude": 100.0, "AltitudeMode": 1} for i in range(3)]
    mission = {"items": items, "plannedHomePosition": [47.397742, 8.545594, 488.0], "version": 2,
               "firmwareType": 12, "cruiseSpeed": 22.0}
    return json.dumps({"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
                       "mission": mission, "geoFence": {}, "rallyPoints": {}}, indent=1)


def dataflash_log(seconds: float = 4.0, rate_hz: float = 25.0) -> bytes:
    """A small ArduPlane DataFlash log (fwctl writes none): FMT, MSG, PARM, then attitude, IMU,
    EKF position and velocity, airspeed and rates of a plane flying north at 20 m/s."""
    sizes = {"B": 1, "b": 1, "H": 2, "h": 2, "I": 4, "i": 4, "Q": 8, "q": 8, "f": 4, "d": 8,
             "n": 4, "N": 16, "Z": 64}
    packs = {"n": "4s", "N": "16s", "Z": "64s"}

    def fmt_record(type_id: int, name: str, form: str, columns: str) -> bytes:
        length = 3 + sum(sizes[c] for c in form)
        return b"\xa3\x95\x80" + struct.pack("<BB4s16s64s", type_id, length, name.encode(),
                                              form.encode(), columns.encode())

    def record(type_id: int, form: str, *values) -> bytes:
        return b"\xa3\x95" + bytes([type_id]) + struct.pack("<" + "".join(packs.get(c, c) for c in form), *values)

    formats = {"MSG": (2, "QZ", "TimeUS,Message"), "PARM": (3, "QNf", "TimeUS,Name,Value"),
               "ATT": (4, "Qffffff", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw"),
               "IMU": (5, "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ"),
               "XKF1": (6, "QBffffff", "TimeUS,C,VN,VE,VD,PN,PE,PD"),
               "ARSP": (7, "QBf", "TimeUS,I,Airspeed"),
               "RATE": (8, "Qffffff", "TimeUS,RDes,R,PDes,P,YDes,Y")}
    out = bytearray(fmt_record(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns"))
    for name, (tid, form, cols) in formats.items():
        out += fmt_record(tid, name, form, cols)
    out += record(2, "QZ", 1_000_000, b"ArduPlane V4.3.0")
    out += record(3, "QNf", 1_000_000, b"ARSPD_FBW_MIN", 9.0)
    for k in range(int(seconds * rate_hz)):
        t_us = 1_000_000 + int(k * 1e6 / rate_hz)
        t = k / rate_hz
        out += record(4, "Qffffff", t_us, 0.0, 0.5, 2.0, 2.1, 0.0, 0.2)
        out += record(5, "QBffffff", t_us, 0, 0.001, 0.002, 0.0, 0.1, 0.0, -9.81)
        out += record(6, "QBffffff", t_us, 0, 20.0, 0.0, 0.0, 20.0 * t, 0.0, -100.0)
        out += record(7, "QBf", t_us, 0, 20.0)
        out += record(8, "Qffffff", t_us, 0.0, 0.1, 0.0, 0.1, 0.0, 0.1)
    return bytes(out)


def make_inputs(folder: Path, artifacts: bool = True) -> dict[str, Path]:
    """The valid inputs the campaign damages, made in ``folder`` (fwctl makes its own artifacts:
    the plan, the flight and its ULog and tlog exports; without ``artifacts`` only the text files
    and the aircraft file are made)."""
    names = {"plan": "plan.mcap", "flight": "flight.mcap", "ulog": "flight.ulg", "tlog": "flight.tlog",
             "aircraft": "aircraft.toml", "grid": "grid.toml", "params": "px4.params", "config": "nmpc.toml",
             "wp_toml": "waypoints.toml", "wp_csv": "waypoints.csv", "wp_plan": "mission.plan",
             "dataflash": "flight.bin"}
    if (folder / ".complete").exists():  # made by an earlier run into the same --out
        return {key: folder / name for key, name in names.items()}
    folder.mkdir(parents=True, exist_ok=True)
    made: dict[str, Path] = {}
    if artifacts:
        proc = run_fwctl(["plan", "--shape", "circle", "--radius", "150", "-o", "plan.mcap"], folder)
        _checked(proc, "fwctl plan")
        proc = run_fwctl(["sim", "--plan", "plan.mcap", "--duration", "3", "-o", "flight.mcap",
                          "--ulog", "flight.ulg", "--tlog", "flight.tlog"], folder)
        _checked(proc, "fwctl sim")
    made.update(plan=folder / "plan.mcap", flight=folder / "flight.mcap", ulog=folder / "flight.ulg",
                tlog=folder / "flight.tlog")
    proc = run_fwctl(["aircraft", "list", "--format", "json"], folder)
    _checked(proc, "fwctl aircraft list")
    shipped = {a["name"]: a["path"] for a in json.loads(proc.stdout)["aircraft"]}
    made["aircraft"] = folder / "aircraft.toml"
    shutil.copyfile(shipped["aerosonde"], made["aircraft"])
    texts = {"grid": ("grid.toml", GRID_TOML), "params": ("px4.params", PARAMS),
             "config": ("nmpc.toml", CONFIG_TOML), "wp_toml": ("waypoints.toml", WAYPOINTS_TOML),
             "wp_csv": ("waypoints.csv", WAYPOINTS_CSV), "wp_plan": ("mission.plan", qgc_plan())}
    for key, (name, text) in texts.items():
        (folder / name).write_text(text, encoding="utf-8")
        made[key] = folder / name
    made["dataflash"] = folder / "flight.bin"
    made["dataflash"].write_bytes(dataflash_log())
    assert {k: p.name for k, p in made.items()} == names
    if artifacts:
        (folder / ".complete").write_text("", encoding="utf-8")
    return made


# --- damage -------------------------------------------------------------------------------------

def flip_bytes(data: bytes, rng: random.Random, n: int) -> bytes:
    out = bytearray(data)
    for _ in range(n):
        pos = rng.randrange(len(out))
        out[pos] ^= 1 << rng.randrange(8)
    return bytes(out)


def zero_block(data: bytes, rng: random.Random) -> bytes:
    out = bytearray(data)
    pos = rng.randrange(len(out))
    n = rng.randint(16, 512)
    out[pos:pos + n] = bytes(len(out[pos:pos + n]))
    return bytes(out)


def truncate(data: bytes, rng: random.Random) -> bytes:
    return data[:rng.randrange(1, len(data))]


def text_garbage(rng: random.Random) -> bytes:
    words = ["flight", "plan", "= 3", "[mass]", "nan", "\u00e9t\u00e9", "ULog", "0xA395", "#", "{", "}"]
    return (" ".join(rng.choice(words) for _ in range(200)) + "\n").encode("utf-8")


def binary_garbage(rng: random.Random, n: int = 4096) -> bytes:
    return bytes(rng.randrange(256) for _ in range(n))


def damaged_versions(data: bytes, rng: random.Random, binary: bool, foreign: bytes) -> list[tuple[str, bytes]]:
    """(label, bytes) of ``data`` damaged every way the campaign knows: empty, text for a binary
    format (binary for a text one), another format's valid file, truncations at random offsets,
    bit flips, a zeroed block."""
    versions = [("empty", b""),
                ("text-instead-of-binary" if binary else "binary-instead-of-text",
                 text_garbage(rng) if binary else binary_garbage(rng)),
                ("wrong-format", foreign)]
    versions.append(("truncated-0", truncate(data, rng)))
    if binary:
        versions.append(("truncated-1", truncate(data, rng)))
        versions.append(("flipped-1", flip_bytes(data, rng, 1)))
    versions.append(("flipped-16", flip_bytes(data, rng, 16)))
    if binary:
        versions.append(("zeroed-block", zero_block(data, rng)))
    return versions


# --- the cases ---------------------------------------------------------------------------------

def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def value_forms(text: str) -> list[str]:
    """How an error may write the value ``text`` of an option (1e9: '1e+09', '1000000000.000'...)."""
    try:
        v = float(text)
    except ValueError:
        return [text] if len(text) > 1 else []
    return [text, f"{v:g}", f"{v:.3f}", repr(v), f"{v:.3g}"]


def option_names(opt: str) -> list[str]:
    """What an error may call option ``opt`` by: its name, or its words without a unit suffix or
    'max-' (``--latency-ms``: 'latency'; ``--max-fallbacks``: 'fallback')."""
    words = opt.lstrip("-")
    words = re.sub(r"-(ms|deg|s)$", "", words)
    words = re.sub(r"^max-", "", words)
    return [opt, words, words.rstrip("s")]


def damaged_file_cases(inputs: dict[str, Path], rng: random.Random) -> list[Case]:
    """Every input format fwctl reads, damaged, given to the commands that read it."""
    cases: list[Case] = []
    # format key -> (file name in the case folder, binary?, a valid file of another format,
    #                [(label, argv with {f} for the file, outputs)])
    fly1 = ["--duration", "1"]
    readers = {
        "plan": ("plan.mcap", True, "ulog", [
            ("sim", ["sim", "--plan", "{f}", *fly1, "-o", "out.mcap"], {"out.mcap": "flight"}),
            ("score", ["score", "{log}", "--plan", "{f}", "--format", "json"], {}),
        ]),
        "flight": ("flight.mcap", True, "plan", [
            ("score", ["score", "{f}", "--format", "json"], {}),
            ("sysid", ["sysid", "{f}", "--base", "aerosonde", "-o", "out.toml"], {"out.toml": "toml"}),
        ]),
        "ulog": ("flight.ulg", True, "tlog", [
            ("score", ["score", "{f}", "--format", "json"], {}),
            ("sysid", ["sysid", "{f}", "--base", "aerosonde", "-o", "out.toml"], {"out.toml": "toml"}),
        ]),
        "tlog": ("flight.tlog", True, "dataflash", [
            ("score", ["score", "{f}", "--format", "json"], {}),
            ("sysid", ["sysid", "{f}", "--base", "aerosonde", "-o", "out.toml"], {"out.toml": "toml"}),
        ]),
        "dataflash": ("flight.bin", True, "ulog", [
            ("score", ["score", "{f}", "--format", "json"], {}),
            ("sysid", ["sysid", "{f}", "--base", "aerosonde", "-o", "out.toml"], {"out.toml": "toml"}),
        ]),
        "aircraft": ("aircraft.toml", False, "grid", [
            ("show", ["aircraft", "show", "-a", "{f}", "--format", "json"], {}),
            ("plan", ["plan", "-a", "{f}", "--shape", "circle", "-o", "out.mcap", "--format", "json"],
             {"out.mcap": "plan"}),
        ]),
        "grid": ("grid.toml", False, "config", [
            ("sweep", ["sweep", "--grid", "{f}", "--duration", "1", "--jobs", "1", "-o", "sw", "--format", "json"],
             {"sw": "sweep"}),
        ]),
        "params": ("px4.params", False, "wp_csv", [
            ("sim", ["sim", "--controller", "px4", "--px4-params", "{f}", *fly1, "-o", "out.mcap"],
             {"out.mcap": "flight"}),
        ]),
        "config": ("nmpc.toml", False, "aircraft", [
            ("sim", ["sim", "--config", "{f}", *fly1, "-o", "out.mcap"], {"out.mcap": "flight"}),
        ]),
        "wp_toml": ("waypoints.toml", False, "wp_plan", [
            ("plan", ["plan", "--waypoints", "{f}", "-o", "out.mcap", "--format", "json"], {"out.mcap": "plan"}),
        ]),
        "wp_csv": ("waypoints.csv", False, "params", [
            ("plan", ["plan", "--waypoints", "{f}", "-o", "out.mcap", "--format", "json"], {"out.mcap": "plan"}),
        ]),
        "wp_plan": ("mission.plan", False, "wp_toml", [
            ("plan", ["plan", "--waypoints", "{f}", "-o", "out.mcap", "--format", "json"], {"out.mcap": "plan"}),
        ]),
    }
    for key, (name, binary, foreign_key, commands) in readers.items():
        data = inputs[key].read_bytes()
        versions = damaged_versions(data, rng, binary, inputs[foreign_key].read_bytes())
        for label, damaged in versions:
            for k, (cmd, argv, outputs) in enumerate(commands):
                # the secondary reader gets every other damage (the primary gets them all)
                if k > 0 and label not in ("truncated-0", "flipped-16"):
                    continue
                files = {name: damaged}
                if "{log}" in argv:
                    files["log.ulg"] = inputs["ulog"].read_bytes()
                cases.append(Case(
                    id=f"damaged-{key}-{label}-{cmd}", category="damaged-file",
                    argv=[a.format(f=name, log="log.ulg") for a in argv], names=(name,), outputs=dict(outputs),
                    files=files, must_refuse=label == "empty" and key not in ("params", "config")))
    # a valid file under another format's extension
    for key, name, argv, outputs in (
            ("ulog", "flight.mcap", ["score", "flight.mcap", "--format", "json"], {}),
            ("plan", "flight.ulg", ["score", "flight.ulg", "--format", "json"], {}),
            ("flight", "flight.tlog", ["score", "flight.tlog", "--format", "json"], {}),
            ("tlog", "flight.bin", ["score", "flight.bin", "--format", "json"], {}),
            ("flight", "plan.mcap", ["sim", "--plan", "plan.mcap", *fly1, "-o", "out.mcap"], {"out.mcap": "flight"}),
            ("aircraft", "waypoints.csv", ["plan", "--waypoints", "waypoints.csv", "-o", "out.mcap"],
             {"out.mcap": "plan"}),
            ("wp_toml", "aircraft.toml", ["aircraft", "show", "-a", "aircraft.toml"], {}),
            ("dataflash", "flight.ulg", ["sysid", "flight.ulg", "--base", "aerosonde", "-o", "out.toml"],
             {"out.toml": "toml"}),
            ("plan", "px4.params", ["sim", "--controller", "px4", "--px4-params", "px4.params", *fly1,
                                    "-o", "out.mcap"], {"out.mcap": "flight"}),
            ("ulog", "grid.toml", ["sweep", "--grid", "grid.toml", "--duration", "1", "-o", "sw"], {"sw": "sweep"}),
            ("flight", "plan.json", ["plan", "--waypoints", "plan.json", "-o", "out.mcap"], {"out.mcap": "plan"}),
    ):
        cases.append(Case(id=f"damaged-wrong-extension-{key}-as-{name}", category="damaged-file", argv=argv,
                          names=(name,), outputs=dict(outputs), files={name: inputs[key].read_bytes()}))
    # a file that is not there, and a folder given as the input
    for argv, name in ((["score", "missing.mcap"], "missing.mcap"),
                       (["sim", "--plan", "missing.mcap", *fly1, "-o", "out.mcap"], "missing.mcap"),
                       (["sysid", "missing.ulg", "--base", "aerosonde", "-o", "out.toml"], "missing.ulg"),
                       (["score", "adir"], "adir"),
                       (["sweep", "--grid", "adir", "-o", "sw"], "adir")):
        case = Case(id=f"damaged-absent-{argv[0]}-{name}-{len(cases)}", category="damaged-file", argv=argv,
                    names=(name,), outputs={"out.mcap": "flight", "out.toml": "toml", "sw": "sweep"},
                    must_refuse=True)
        if name == "adir":
            case.files = {"adir/x.txt": b"x"}
        cases.append(case)
    return cases


def _toml_lines(text: str) -> list[tuple[str, int]]:
    """(dotted key, line index) of every ``key = value`` line of a simple TOML file."""
    section, out = "", []
    for i, line in enumerate(text.splitlines()):
        s = line.strip()
        if s.startswith("["):
            section = s.strip("[]").strip()
        elif "=" in s and not s.startswith("#"):
            out.append((f"{section}.{s.split('=', 1)[0].strip()}".lstrip("."), i))
    return out


def _edit(text: str, index: int, new_line: str | None) -> str:
    lines = text.splitlines()
    if new_line is None:
        del lines[index]
    else:
        lines[index] = new_line
    return "\n".join(lines) + "\n"


POSITIVE_AIRCRAFT_KEYS = ("mass.mass_kg", "mass.Jx_kg_m2", "mass.Jy_kg_m2", "mass.Jz_kg_m2",
                          "geometry.wing_area_m2", "geometry.span_m", "geometry.chord_m",
                          "environment.rho_kg_m3", "environment.gravity_m_s2", "envelope.airspeed_max_m_s",
                          "envelope.cruise_airspeed_m_s", "envelope.alpha_stall_deg", "propulsion.prop_diameter_m",
                          "propulsion.max_voltage_V", "actuators.surface_time_constant_s")


def toml_edit_cases(inputs: dict[str, Path], rng: random.Random) -> list[Case]:
    cases: list[Case] = []
    text = inputs["aircraft"].read_text(encoding="utf-8")
    keys = _toml_lines(text)
    optional = re.compile(r"^(provenance\.|actuator_map\.[a-z]+\.(\w+_channel|pwm_\w+)$|mass\.accept_nonphysical)")
    required = [(k, i) for k, i in keys if not optional.match(k)]
    show = ["aircraft", "show", "-a", "ac.toml", "--format", "json"]

    def add(cid: str, new_text: str, must_refuse: bool, argv=show, outputs=None, names=("ac.toml",)):
        cases.append(Case(id=f"toml-aircraft-{cid}", category="toml-edit", argv=list(argv), names=names,
                          files={"ac.toml": new_text.encode("utf-8")}, must_refuse=must_refuse,
                          outputs=dict(outputs or {})))

    # each required key deleted: shown (a sample through plan, which uses every key)
    for k, (key, i) in enumerate(sorted(rng.sample(required, 12))):
        argv = show if k % 4 else ["plan", "-a", "ac.toml", "--shape", "circle", "-o", "out.mcap"]
        add(f"delete-{key}", _edit(text, i, None), True, argv=argv, outputs={"out.mcap": "plan"})
    # whole sections deleted
    sections = sorted({k.split(".")[0] for k, _ in required if "." in k})
    for sec in rng.sample(sections, 3):
        lines, keep, skip = text.splitlines(), [], False
        for line in lines:
            s = line.strip()
            if s.startswith("["):
                skip = s.strip("[]").split(".")[0] == sec
            if not skip:
                keep.append(line)
        add(f"delete-section-{sec}", "\n".join(keep) + "\n", sec not in ("actuator_map",))
    # wrong types, non-finite, negative, zero, huge values
    numeric = [(k, i) for k, i in required if re.fullmatch(r"-?[0-9.e+-]+", text.splitlines()[i].split("=", 1)[1].strip())]
    for label, value in (("string", '"twelve"'), ("array", "[1.0, 2.0]"), ("table", "{ x = 1 }"), ("bool", "true")):
        key, i = rng.choice(numeric)
        add(f"type-{key}-{label}", _edit(text, i, f"{key.split('.')[-1]} = {value}"), True)
    add("type-name-number", text.replace('name = "aerosonde"', "name = 12"), True)
    add("type-stall-enabled-string", text.replace("enabled = true", 'enabled = "yes"'), True)
    add("type-propulsion-model", text.replace('model = "beard_mclain"', 'model = "warp_drive"'), True)
    for value in ("nan", "inf", "-inf"):
        for key, i in rng.sample(numeric, 1 if value == "-inf" else 2):
            add(f"nonfinite-{key}-{value}", _edit(text, i, f"{key.split('.')[-1]} = {value}"), True)
    for key in rng.sample(POSITIVE_AIRCRAFT_KEYS, 7):
        i = dict(required)[key]
        value = rng.choice(("-1.0", "-0.001", "0.0"))
        add(f"nonpositive-{key}", _edit(text, i, f"{key.split('.')[-1]} = {value}"), True)
    for key in rng.sample([k for k, _ in numeric], 4):
        i = dict(required)[key]
        add(f"huge-{key}", _edit(text, i, f"{key.split('.')[-1]} = 1e300"), key in POSITIVE_AIRCRAFT_KEYS
            or key.startswith(("mass.", "geometry.", "environment.", "envelope.", "aero.")))
    add("unknown-key", text.replace("[mass]\n", "[mass]\nmass_lb = 24.0\n"), True)
    add("unknown-section", text + "\n[warp]\nfactor = 9\n", True)
    add("duplicate-key", text.replace("[mass]\n", "[mass]\nmass_kg = 12.0\n"), True)
    add("schema-version-99", text.replace("schema_version = 1", "schema_version = 99"), True)
    add("trim-huge-mass", _edit(text, dict(required)["mass.mass_kg"], "mass_kg = 900.0"), False,
        argv=["aircraft", "trim", "-a", "ac.toml", "--format", "json"], names=("ac.toml", "aerosonde"))

    # the sweep grid: each key deleted, wrong and absurd values
    grid = inputs["grid"].read_text(encoding="utf-8")
    sweep = ["sweep", "--grid", "g.toml", "--duration", "1", "--jobs", "1", "-o", "sw", "--format", "json"]
    edits = {"delete-winds": grid.replace("winds_m_s = [4.0]\n", ""),
             "winds-nan": grid.replace("[4.0]", "[nan]"), "winds-string": grid.replace("[4.0]", '["four"]'),
             "winds-over-airspeed": grid.replace("[4.0]", "[1e6]"),
             "directions-zero": grid.replace("directions = 1", "directions = 0"),
             "directions-huge": grid.replace("directions = 1", "directions = 1000000000"),
             "directions-float": grid.replace("directions = 1", "directions = 1.5"),
             "seeds-huge": grid.replace("seeds = [0]", "seeds = [99999999999999999999]"),
             "unknown-key": grid + "colour = 'red'\n",
             "plant-unknown": grid + 'plants = ["jsbsim:nosuchplane"]\n',
             "aircraft-missing": grid + 'aircraft = ["nosuchplane", "x8"]\n',
             "grid-not-table": "grid = 3\n"}
    for cid, new in edits.items():
        cases.append(Case(id=f"toml-grid-{cid}", category="toml-edit", argv=sweep,
                          names=("g.toml", "nosuchplane") if cid == "aircraft-missing" else ("g.toml",),
                          files={"g.toml": new.encode()}, outputs={"sw": "sweep"}, must_refuse=cid != "seeds-huge",
                          timeout_s=90.0))
    # the NMPC config
    config = inputs["config"].read_text(encoding="utf-8")
    sim_cfg = ["sim", "--config", "c.toml", "--duration", "1", "-o", "out.mcap"]
    edits = {"unknown-key": config + "colour = 1\n", "weight-negative": config.replace("position = 2.0", "position = -2.0"),
             "weight-nan": config.replace("position = 2.0", "position = nan"),
             "iterations-zero": config.replace("max_sqp_iterations = 20", "max_sqp_iterations = 0"),
             "horizon-huge": "horizon_steps = 100000000\n" + config,
             "horizon-zero": "horizon_s = 0.0\n" + config,
             "weights-not-table": config.replace("[weights]\nposition = 2.0\nattitude = 20.0\n", "weights = 3\n")}
    for cid, new in edits.items():
        cases.append(Case(id=f"toml-config-{cid}", category="toml-edit", argv=sim_cfg, names=("c.toml",),
                          files={"c.toml": new.encode()}, outputs={"out.mcap": "flight"}, must_refuse=True))
    # the PX4 .params file
    params = inputs["params"].read_text(encoding="utf-8")
    sim_px4 = ["sim", "--controller", "px4", "--px4-params", "p.params", "--duration", "1", "-o", "out.mcap"]
    edits = {"value-nan": params.replace("22.0\t9", "nan\t9"),
             "type-unknown": params.replace("22.0\t9", "22.0\t77"),
             "trim-negative": params.replace("22.0\t9", "-22.0\t9"),
             "roll-limit-huge": params.replace("FW_R_LIM\t45.0", "FW_R_LIM\t1e30"),
             "period-zero": params.replace("NPFG_PERIOD\t10.0", "NPFG_PERIOD\t0")}
    for cid, new in edits.items():
        cases.append(Case(id=f"toml-params-{cid}", category="toml-edit", argv=sim_px4, names=("p.params",),
                          files={"p.params": new.encode()}, outputs={"out.mcap": "flight"}, must_refuse=True))
    return cases


def absurd_option_cases() -> list[Case]:
    """Option values no flight can have: each must be refused naming the option (or, where a value
    is merely unusual, fly and write a valid output)."""
    cases: list[Case] = []
    plan_o = ["-o", "out.mcap", "--format", "json"]
    sim_o = ["-o", "out.mcap", "--format", "json"]

    def add(cid, argv, names, outputs=None, must_refuse=True, timeout_s=DEFAULT_TIMEOUT_S):
        cases.append(Case(id=f"option-{cid}", category="absurd-option", argv=argv, names=tuple(names),
                          outputs=dict(outputs or {}), must_refuse=must_refuse, timeout_s=timeout_s))

    plan_out = {"out.mcap": "plan"}
    for opt, values in {"--radius": ("1e9", "0", "-150", "nan", "1e-6"),
                        "--airspeed": ("0", "nan", "1e6"),
                        "--altitude": ("nan", "1e12"),
                        "--turns": ("1e9", "nan"),
                        "--climb-rate": ("1e6",),
                        "--length": ("1e12", "nan"),
                        "--legs": ("0", "1000000000"),
                        "--spacing": ("-10",),
                        "--ds": ("0", "1e-9", "nan"),
                        "--heading": ("inf",),
                        "--wind-max": ("100", "nan"),
                        "--wind": ("0,30,0", "nan,0,0", "0,0,1e9")}.items():
        for v in values:
            shape = {"--turns": "spiral", "--climb-rate": "spiral", "--length": "racetrack", "--width": "ellipse",
                     "--legs": "lawnmower", "--spacing": "lawnmower"}.get(opt, "circle")
            add(f"plan{opt}={v}", ["plan", "--shape", shape, f"{opt}={v}", *plan_o], option_names(opt),
                plan_out, must_refuse=not (opt in ("--altitude", "--length", "--width", "--spacing", "--ds")
                                           and v in ("1e12", "1e9")) and not (opt == "--radius" and v in ("1e9", "1e-6"))
                and not (opt == "--turns" and v == "1e9") and not (opt == "--legs" and v == "1000000000"),
                timeout_s=90.0)
    add("plan-jump-nan", ["plan", "--shape", "circle", "--jump", "nan", "0", "0", "0", *plan_o], ["--jump", "jump"],
        plan_out)
    add("plan-jump-huge", ["plan", "--shape", "circle", "--jump", "100", "1e12", "0", "0", *plan_o], ["--jump", "jump"],
        plan_out, must_refuse=False)
    add("plan-no-shape", ["plan", *plan_o], ["--shape", "--waypoints", "shape"], plan_out, must_refuse=False)

    sim_out = {"out.mcap": "flight"}
    for opt, values in {"--duration": ("0", "nan", "inf", "1e12", "0.001"),
                        "--plant-dt": ("0", "nan", "1", "1e-12"),
                        "--wind": ("100,0,0", "0,0,50"),
                        "--perturb": ("-1", "nan"),
                        "--excite-amplitude": ("nan", "1e9"),
                        "--seed": ("99999999999999999999999",),
                        "--home": ("nan,nan,nan",),
                        "--wind-estimate": ("lagged(-1)", "noisy(nan)", "lagged(1e12)"),
                        "--excite-airspeeds": ("-5,22", "nan"),
                        "--live-port": ("99999",)}.items():
        for v in values:
            extra = [] if opt == "--duration" else ["--duration", "1"]
            if opt in ("--excite-amplitude", "--excite-airspeeds"):
                extra += ["--excite", "doublet"] if opt == "--excite-amplitude" else []
            if opt == "--live-port":
                extra += ["--live"]
            must = not ((opt == "--seed") or (opt == "--perturb" and v == "5") or (opt == "--duration" and v == "0.001")
                        or (opt == "--excite-amplitude" and v == "1e9"))
            add(f"sim{opt}={v}", ["sim", *extra, f"{opt}={v}", *sim_o], option_names(opt), sim_out, must_refuse=must, timeout_s=120.0)
    for cid, args in {"gust-nan": ["--gust", "1", "nan", "0", "5", "0"],
                      "gust-huge": ["--gust", "0", "1", "1e9", "0", "0"],
                      "gust-negative-duration": ["--gust", "0", "-1", "5", "0", "0"],
                      "initial-offset-nan": ["--initial-offset", "nan", "0", "0"]}.items():
        add(f"sim-{cid}", ["sim", "--duration", "1", *args, *sim_o], [args[0], args[0].lstrip("-").replace("-", "_"),
                                                                      args[0].lstrip("-")], sim_out)
    add("sim-plant-jsbsim-missing", ["sim", "--duration", "1", "--plant", "jsbsim:nosuchplane", *sim_o],
        ["--plant", "nosuchplane"], sim_out)
    add("sim-ulog-folder", ["sim", "--duration", "1", "--ulog", ".", *sim_o], ["--ulog"], sim_out)

    score = ["score", "../../inputs/flight.mcap", "--format", "json"]
    for opt, v in (("--from", "nan"), ("--to", "-1"), ("--from", "100"), ("--skip", "1e9"),
                   ("--stall-margin-deg", "nan"), ("--max-alpha-deg", "nan")):
        add(f"score{opt}={v}", [*score, f"{opt}={v}"], option_names(opt))
    add("score-from-after-to", [*score, "--from", "2", "--to", "1"], ["--from", "--to", "from", "to"])
    add("score-pivot-metric-unknown", [*score, "--pivot-metric", "nometric"], ["--pivot-metric", "nometric"])

    sysid = ["sysid", "../../inputs/flight.ulg", "--base", "aerosonde", "-o", "out.toml", "--format", "json"]
    toml_out = {"out.toml": "toml"}
    for opt, v in (("--from", "5"), ("--from", "nan"), ("--highpass", "nan"), ("--prior-scale", "0"),
                   ("--prior-scale", "nan")):
        extra = ["--to", "1"] if opt == "--from" and v == "5" else []
        add(f"sysid{opt}={v}", [*sysid, f"{opt}={v}", *extra], [*option_names(opt), "flight.ulg"], toml_out)
    for cid, args in {"fix-unknown": ["--fix", "C_warp=1"], "fix-nan": ["--fix", "C_L_alpha=nan"],
                      "lever-arm-nan": ["--imu-lever-arm", "nan", "0", "0"]}.items():
        names = [args[0], args[1].split("=")[0], args[0].lstrip("-").replace("-", "_"), "flight.ulg"]
        add(f"sysid-{cid}", [*sysid, *args], names, toml_out)

    trim = ["aircraft", "trim", "--format", "json"]
    for opt, v in (("--radius", "0"), ("--radius", "1e-3"), ("--radius", "nan"), ("--radius", "inf"),
                   ("--airspeed", "-20"), ("--airspeed", "1e6"), ("--airspeed", "nan"), ("--climb-rate", "nan")):
        add(f"trim{opt}={v}", [*trim, f"{opt}={v}"], option_names(opt),
            must_refuse=not (opt == "--radius" and v == "inf"))
    for v in ("0", "nan"):
        add(f"modes--airspeed={v}", ["aircraft", "modes", "--airspeed", v, "--format", "json"],
            ["--airspeed", "airspeed"])
    add("show-unknown-aircraft", ["aircraft", "show", "-a", "nosuchplane"], ["nosuchplane"])
    jsb_out = {"out.toml": "toml"}
    add("from-jsbsim-unknown", ["aircraft", "from-jsbsim", "nosuchplane", "-o", "out.toml"], ["nosuchplane"], jsb_out)
    for opt, v in (("--airspeed", "nan"), ("--altitude", "1e9")):
        add(f"from-jsbsim{opt}={v}", ["aircraft", "from-jsbsim", "c172p", f"{opt}={v}", "-o", "out.toml"],
            option_names(opt), jsb_out)

    sweep = ["sweep", "--duration", "1", "--jobs", "1", "-o", "sw", "--format", "json",
             "--winds", "4", "--sampling", "time", "--directions", "1"]
    sweep_out = {"sw": "sweep"}
    for opt, v in (("--duration", "0"), ("--duration", "nan"), ("--duration", "1e12"),
                   ("--directions", "0"), ("--directions", "1000000000"),
                   ("--winds", "nan"), ("--winds", "1e6"), ("--seeds", "1.5"), ("--jobs", "-2"),
                   ("--plant", "perturbed:nan"), ("--plant-dt", "nan"), ("--aircraft", "nosuchplane"),
                   ("--scheduler", "tcp://127.0.0.1:1")):
        argv = list(sweep)
        if opt in argv:
            j = argv.index(opt)
            del argv[j:j + 2]
        add(f"sweep{opt}={v}", [*argv, f"{opt}={v}"], [*option_names(opt), v], sweep_out, timeout_s=90.0)
    return cases


def usage_cases() -> list[Case]:
    """Argument errors of every command, fly and sitl among them (they refuse before connecting)."""
    cases: list[Case] = []

    def add(cid, argv, names, must_refuse=True, timeout_s=60.0, outputs=None):
        cases.append(Case(id=f"usage-{cid}", category="usage", argv=argv, names=tuple(names), must_refuse=must_refuse,
                          timeout_s=timeout_s, outputs=dict(outputs or {})))

    port = "udpin:127.0.0.1:{port}"
    fly = ["fly", "--connect", port, "-o", "out.mcap"]
    fly_out = {"out.mcap": "flight"}
    add("fly-no-connect", ["fly"], ["--connect"])
    add("fly-bad-url", ["fly", "--connect", "warp:nowhere", "-o", "out.mcap"], ["--connect", "warp:nowhere"],
        outputs=fly_out)
    add("fly-bad-host", ["fly", "--connect", "udpout:no.such.host.invalid:14540", "--connect-timeout", "1",
                         "-o", "out.mcap"], ["--connect", "no.such.host.invalid"], outputs=fly_out)
    add("fly-no-vehicle", [*fly, "--connect-timeout", "1"], ["--connect", "udpin:127.0.0.1", "heartbeat"],
        outputs=fly_out)
    for opt, v in (("--rate", "0"), ("--rate", "nan"), ("--duration", "nan"), ("--max-deviation", "nan"),
                   ("--stale-state", "-1"), ("--max-fallbacks", "-1"), ("--connect-timeout", "-1"),
                   ("--connect-timeout", "nan"), ("--signing-key", "zz")):
        add(f"fly{opt}={v}", [*fly, "--connect-timeout", "1", f"{opt}={v}"],
            [opt, "heartbeat"] if opt == "--signing-key" else [opt], outputs=fly_out)
    add("fly-plan-missing", [*fly, "--plan", "missing.mcap", "--connect-timeout", "1"], ["missing.mcap"],
        outputs=fly_out)
    add("fly-output-folder", [*fly, "--connect-timeout", "1", "-o", "nofolder/out.mcap"], ["--output"])
    sitl = ["sitl", "--listen", port, "--duration", "1"]
    add("sitl-no-listen", ["sitl"], ["--listen"])
    add("sitl-bad-url", ["sitl", "--listen", "warp:nowhere", "--duration", "1"], ["--listen", "warp:nowhere"])
    for opt, v in (("--loss", "2"), ("--loss", "nan"), ("--latency-ms", "-1"), ("--latency-ms", "nan"),
                   ("--jitter-ms", "nan"), ("--offboard-loss", "nan"), ("--duration", "-1"), ("--duration", "nan"),
                   ("--blackout", "x"), ("--blackout", "nan,1"), ("--wind", "100,0,0"), ("--plant", "warp")):
        add(f"sitl{opt}={v}", [*sitl, f"{opt}={v}"], option_names(opt))
    add("sitl-plan-missing", [*sitl, "--plan", "missing.mcap"], ["missing.mcap"])
    for cmd in (["plan"], ["sim"], ["sweep"], ["aircraft", "from-jsbsim"]):
        add(f"{'-'.join(cmd)}-unknown-option", [*cmd, "--warp-drive", "9"], ["--warp-drive"])
    add("no-such-command", ["warp"], ["warp"])
    add("aircraft-no-such-subcommand", ["aircraft", "warp"], ["warp"])
    add("score-no-flight", ["score"], ["FLIGHT"])
    add("from-jsbsim-no-output", ["aircraft", "from-jsbsim", "c172p"], ["--output"])
    add("sysid-no-base", ["sysid", "x.ulg", "-o", "y.toml"], ["--base"])
    add("plan-bad-shape", ["plan", "--shape", "warp"], ["--shape"])
    add("plan-wind-two-numbers", ["plan", "--shape", "circle", "--wind", "1,2"], ["--wind"])
    add("plan-waypoints-and-shape", ["plan", "--shape", "circle", "--waypoints", "../../inputs/waypoints.csv",
                                     "-o", "out.mcap"], ["--shape", "--waypoints"], outputs={"out.mcap": "plan"})
    return cases


def signal_cases() -> list[Case]:
    """SIGINT and SIGTERM during ``fwctl sim --duration 30``: while it starts (0.3 s and 2 s after
    the process started) and at 10 %, 50 % and 80 % of the flight (read from its progress bar,
    stderr on a terminal); also over an existing good flight, with ``--ulog``, and into a sweep.
    The output must be a valid flight of what was flown, or absent (an existing file untouched)
    when nothing flew."""
    cases: list[Case] = []
    sim = ["sim", "--duration", f"{SIGNAL_FLIGHT_S:g}", "-o", "out.mcap"]
    for sig in ("SIGINT", "SIGTERM"):
        for at in (0.3, 2.0, "10%", "50%", "80%"):
            cases.append(Case(id=f"signal-sim-{sig}-at-{at}", category="signal", argv=list(sim),
                              outputs={"out.mcap": "flight"}, signal=(sig, at), timeout_s=150.0))
        for at in (2.0, "50%"):  # over an existing good flight: replaced by a valid flight, or untouched
            cases.append(Case(id=f"signal-sim-{sig}-at-{at}-over-good-file", category="signal", argv=list(sim),
                              outputs={"out.mcap": "flight"}, guard={"out.mcap": Path("flight")},
                              signal=(sig, at), timeout_s=150.0))
        cases.append(Case(id=f"signal-sim-{sig}-ulog-at-50%", category="signal", argv=[*sim, "--ulog", "out.ulg"],
                          outputs={"out.mcap": "flight", "out.ulg": "ulog"}, signal=(sig, "50%"), timeout_s=150.0))
        cases.append(Case(id=f"signal-sweep-{sig}-at-12s", category="signal",
                          argv=["sweep", "--duration", "20", "--winds", "4", "--sampling", "time", "--directions", "2",
                                "--jobs", "1", "-o", "sw"],
                          outputs={"sw": "sweep"}, signal=(sig, 12.0), timeout_s=150.0))
    return cases


def existing_output_cases() -> list[Case]:
    """A run that fails must leave the good file already at its output untouched."""
    cases: list[Case] = []

    def add(cid, argv, names, guard, outputs):
        cases.append(Case(id=f"existing-{cid}", category="existing-output", argv=argv, names=tuple(names),
                          guard=guard, outputs=outputs, must_refuse=True, files={"bad.toml": b"mass = [\n",
                                                                                   "bad.mcap": b"\x89MCAP0\r\n"}))

    plan_g = {"out.mcap": Path("plan")}
    flight_g = {"out.mcap": Path("flight")}
    toml_g = {"out.toml": Path("aircraft")}
    add("plan-bad-aircraft", ["plan", "-a", "bad.toml", "--shape", "circle", "-o", "out.mcap"], ["bad.toml"], plan_g,
        {"out.mcap": "plan"})
    add("plan-wind-over-airspeed", ["plan", "--shape", "circle", "--wind", "60,0,0", "-o", "out.mcap"], ["wind"],
        plan_g, {"out.mcap": "plan"})
    add("plan-strict-infeasible", ["plan", "--shape", "circle", "--radius", "5", "--strict", "-o", "out.mcap"],
        ["radius", "infeasible", "bank", "load factor"], plan_g, {"out.mcap": "plan"})
    add("plan-bad-waypoints", ["plan", "--waypoints", "bad.toml", "-o", "out.mcap"], ["bad.toml"], plan_g,
        {"out.mcap": "plan"})
    add("sim-bad-plan", ["sim", "--plan", "bad.mcap", "--duration", "1", "-o", "out.mcap"], ["bad.mcap"], flight_g,
        {"out.mcap": "flight"})
    add("sim-bad-config", ["sim", "--config", "bad.toml", "--duration", "1", "-o", "out.mcap"], ["bad.toml"],
        flight_g, {"out.mcap": "flight"})
    add("sim-wind-over-airspeed", ["sim", "--wind", "0,60,0", "--duration", "1", "-o", "out.mcap"], ["wind"],
        flight_g, {"out.mcap": "flight"})
    add("sim-duration-zero", ["sim", "--duration", "0", "-o", "out.mcap"], ["duration"], flight_g,
        {"out.mcap": "flight"})
    add("sim-bad-aircraft", ["sim", "-a", "bad.toml", "--duration", "1", "-o", "out.mcap"], ["bad.toml"], flight_g,
        {"out.mcap": "flight"})
    add("sim-ulog-over-good-bad-plan", ["sim", "--plan", "bad.mcap", "--duration", "1", "-o", "new.mcap",
                                        "--ulog", "out.ulg"], ["bad.mcap"], {"out.ulg": Path("ulog")},
        {"out.ulg": "ulog", "new.mcap": "flight"})
    add("sysid-bad-log", ["sysid", "bad.mcap", "--base", "aerosonde", "-o", "out.toml"], ["bad.mcap"], toml_g,
        {"out.toml": "toml"})
    add("sysid-bad-base", ["sysid", "../../inputs/flight.ulg", "--base", "bad.toml", "-o", "out.toml"],
        ["bad.toml"], toml_g, {"out.toml": "toml"})
    add("sysid-report-over-good-bad-log", ["sysid", "bad.mcap", "--base", "aerosonde", "-o", "new.toml",
                                           "--report", "out.mcap"], ["bad.mcap"], flight_g,
        {"out.mcap": "flight", "new.toml": "toml"})
    add("from-jsbsim-unknown-model", ["aircraft", "from-jsbsim", "nosuchplane", "-o", "out.toml"], ["nosuchplane"],
        toml_g, {"out.toml": "toml"})
    add("from-jsbsim-bad-airspeed", ["aircraft", "from-jsbsim", "c172p", "--airspeed", "-3", "-o", "out.toml"],
        ["airspeed"], toml_g, {"out.toml": "toml"})
    add("sweep-bad-grid", ["sweep", "--grid", "bad.toml", "-o", "sw"], ["bad.toml"], {"sw/sweep.json": Path("sweepjson")},
        {"sw": "dir"})
    add("sweep-bad-plan", ["sweep", "--plan", "bad.mcap", "--duration", "1", "--winds", "4", "--sampling", "time",
                           "--directions", "1", "--jobs", "1", "-o", "sw"], ["bad.mcap"],
        {"sw/sweep.json": Path("sweepjson")}, {"sw": "dir"})
    return cases


def concurrent_cases() -> list[Case]:
    """Two identical runs at once, writing the same output: both succeed (or one refuses
    cleanly) and the file left is one valid output, with no temporary file left behind."""
    cases = [
        Case(id="concurrent-plan-x2", category="concurrent", argv=["plan", "--shape", "figure8", "-o", "out.mcap"],
             outputs={"out.mcap": "plan"}, concurrent=2),
        Case(id="concurrent-plan-x3", category="concurrent", argv=["plan", "--shape", "circle", "-o", "out.mcap"],
             outputs={"out.mcap": "plan"}, concurrent=3),
        Case(id="concurrent-sim-x2", category="concurrent",
             argv=["sim", "--duration", "2", "-o", "out.mcap", "--ulog", "out.ulg"],
             outputs={"out.mcap": "flight", "out.ulg": "ulog"}, concurrent=2, timeout_s=180.0),
        Case(id="concurrent-sim-x2-over-good-file", category="concurrent",
             argv=["sim", "--duration", "2", "-o", "out.mcap"], outputs={"out.mcap": "flight"},
             guard={"out.mcap": Path("flight")}, concurrent=2, timeout_s=180.0),
        Case(id="concurrent-sweep-x2", category="concurrent",
             argv=["sweep", "--duration", "1", "--winds", "4", "--sampling", "time", "--directions", "2", "--jobs", "1",
                   "-o", "sw"], outputs={"sw": "sweep"}, concurrent=2, timeout_s=240.0),
        Case(id="concurrent-from-jsbsim-x2", category="concurrent",
             argv=["aircraft", "from-jsbsim", "c172p", "-o", "out.toml"], outputs={"out.toml": "toml"},
             concurrent=2, timeout_s=180.0),
        Case(id="concurrent-sysid-x2", category="concurrent",
             argv=["sysid", "../../inputs/flight.ulg", "--base", "aerosonde", "-o", "out.toml", "--report", "r.mcap"],
             outputs={"out.toml": "toml", "r.mcap": "mcap"}, concurrent=2, timeout_s=180.0),
    ]
    return cases


def all_cases(inputs: dict[str, Path], seed: int, caps: dict[str, int] | None = None,
              only: tuple[str, ...] | None = None) -> list[Case]:
    """Every case of every generator, or a seeded sample of ``caps[category]`` of each."""
    generators = {"damaged-file": lambda rng: damaged_file_cases(inputs, rng),
                  "toml-edit": lambda rng: toml_edit_cases(inputs, rng),
                  "absurd-option": lambda rng: absurd_option_cases(), "usage": lambda rng: usage_cases(),
                  "signal": lambda rng: signal_cases(), "existing-output": lambda rng: existing_output_cases(),
                  "concurrent": lambda rng: concurrent_cases()}
    cases = []
    for cat in only or CATEGORIES:  # each category its own seeded stream: --only changes no case
        cases += generators[cat](random.Random(f"{seed}-{cat}"))
    for c in cases:  # an error may name an option by the (numeric) value it was given
        for k, arg in enumerate(c.argv):
            if arg.startswith("--") and "=" in arg:
                c.names += tuple(value_forms(arg.split("=", 1)[1]))
            elif arg.startswith("--") and k + 1 < len(c.argv) and c.category in ("absurd-option", "usage"):
                try:
                    float(c.argv[k + 1])
                except ValueError:
                    continue
                c.names += tuple(value_forms(c.argv[k + 1]))
    if caps is not None:
        kept = set()
        for cat in CATEGORIES:
            sel = [id(c) for c in cases if c.category == cat]
            kept.update(random.Random(f"{seed}-{cat}-sample").sample(sel, min(caps.get(cat, len(sel)), len(sel))))
        cases = [c for c in cases if id(c) in kept]
    seen: dict[str, int] = {}
    for c in cases:  # ids are folder names: unique and plain
        c.id = re.sub(r"[^A-Za-z0-9_.=,+%-]+", "_", c.id)
        if c.id in seen:
            seen[c.id] += 1
            c.id = f"{c.id}-{seen[c.id]}"
        else:
            seen[c.id] = 0
    return cases


# --- validating outputs ---------------------------------------------------------------------------

def _non_finite(value) -> bool:
    if isinstance(value, float):
        return not math.isfinite(value)
    if isinstance(value, dict):
        return any(_non_finite(v) for v in value.values())
    if isinstance(value, list):
        return any(_non_finite(v) for v in value)
    return False


def strict_json(text: str):
    """JSON without NaN or Infinity (ValueError otherwise)."""
    def refuse(name):
        raise ValueError(f"non-finite number {name} in JSON")
    return json.loads(text, parse_constant=refuse)


def check_mcap(path: Path, topics: tuple[str, ...] = ()) -> str | None:
    """None if ``path`` is a complete MCAP (CRCs checked, every JSON message finite) holding
    ``topics``, else what is wrong."""
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            seen = set()
            if reader.get_summary() is None:
                return "MCAP without a summary"
            for _schema, channel, message in reader.iter_messages():
                seen.add(channel.topic)
                if channel.message_encoding == "json":
                    strict_json(message.data.decode("utf-8"))
    except Exception as exc:  # noqa: BLE001 - any failure is the finding
        return f"unreadable MCAP ({type(exc).__name__}: {str(exc)[:120]})"
    missing = [t for t in topics if t not in seen]
    return f"MCAP lacks {', '.join(missing)}" if missing else None


def check_flight_with_score(path: Path, cwd: Path) -> str | None:
    proc = subprocess.run([FWCTL, "score", str(path), "--format", "json"], cwd=cwd, capture_output=True, text=True,
                          timeout=120, env=child_env())
    if proc.returncode != 0:
        return f"fwctl score cannot read it: {first_line(proc.stderr)}"
    if "truncated" in proc.stderr or "damaged" in proc.stderr:
        return f"fwctl score reads it only in part: {first_line(proc.stderr)}"
    try:
        strict_json(proc.stdout)
    except ValueError as exc:
        return f"fwctl score's JSON is invalid ({exc})"
    return None


def check_output(path: Path, kind: str, cwd: Path, deep: bool = True) -> str | None:
    """None if ``path`` is a valid output of ``kind``, else what is wrong with it."""
    if not path.exists():
        return f"{path.name} was not written"
    if kind == "plan":
        return check_mcap(path, ("/plan/reference",))
    if kind == "mcap":
        return check_mcap(path)
    if kind == "flight":
        return check_mcap(path, ("/fwctl/state",)) or (check_flight_with_score(path, cwd) if deep else None)
    if kind == "toml":
        try:
            doc = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            return f"invalid TOML ({exc})"
        return "non-finite number in the TOML" if _non_finite(doc) else None
    if kind == "ulog":
        return None if path.read_bytes()[:7] == b"ULog\x01\x12\x35" else "not a ULog"
    if kind == "tlog":
        return None if path.stat().st_size > 0 else "empty tlog"
    if kind in ("sweep", "dir"):
        index = path / "sweep.json"
        if not index.exists():
            return "no sweep.json"
        try:
            doc = strict_json(index.read_text(encoding="utf-8"))
        except ValueError as exc:
            return f"invalid sweep.json ({exc})"
        if kind == "sweep":
            for flight in doc.get("flights", []):
                problem = check_mcap(path / flight["path"], ("/fwctl/state",))
                if problem:
                    return f"sweep flight {flight['path']}: {problem}"
        return None
    return None


def normalised(text: str) -> str:
    """Lower case, dashes and underscores as spaces: '--max-deviation' is named by 'max deviation'."""
    return re.sub(r"[-_\s]+", " ", text.lower()).strip()


def first_line(text: str) -> str:
    return next((ln for ln in text.splitlines() if ln.strip()), "")


def digest(path: Path) -> str | None:
    if not path.is_file():
        return None
    return hashlib.sha256(path.read_bytes()).hexdigest()


# --- running and classifying ----------------------------------------------------------------------

def prepare(case: Case, folder: Path, inputs: dict[str, Path]) -> None:
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    for name, data in case.files.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(data)
    for name, source in case.guard.items():
        target = folder / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if str(source) == "sweepjson":
            target.write_text(json.dumps({"kind": "fwctl.sweep", "version": 2, "flights": []}), encoding="utf-8")
        else:
            shutil.copyfile(inputs[str(source)], target)


def launch(case: Case, folder: Path, argv: list[str]) -> subprocess.Popen:
    return subprocess.Popen([FWCTL, *argv], cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=child_env(case.env), start_new_session=True)


def without_progress_bar(text: str) -> str:
    """A terminal's stderr without the progress bar (``\\r``-redrawn ``flying [###...]  42%``)."""
    lines = []
    for line in text.replace("\r\n", "\n").split("\n"):
        for part in line.split("\r"):
            part = part.replace("\x1b[K", "")
            if part.strip() and not re.match(r"^\w+ \[[#.]+\]", part):
                lines.append(part)
    return "".join(ln + "\n" for ln in lines)


def run_signalled_at_progress(case: Case, folder: Path, argv: list[str], start: float):
    """Run ``case`` with stderr on a terminal (so that fwctl draws its progress bar), send the
    signal when the bar reaches the case's percentage; returns (exit code, stdout, stderr without
    the bar, timed out)."""
    name, at = case.signal
    target = float(at.rstrip("%"))
    master, slave = pty.openpty()
    proc = subprocess.Popen([FWCTL, *argv], cwd=folder, stdout=subprocess.PIPE, stderr=slave, text=True,
                            env=child_env(case.env), start_new_session=True)
    os.close(slave)
    raw, sent, timed_out = b"", False, False
    deadline = start + case.timeout_s
    try:
        while True:
            if time.monotonic() > deadline:
                timed_out = True
                kill_group(proc)
                break
            ready, _, _ = select.select([master], [], [], 0.2)
            if ready:
                try:
                    chunk = os.read(master, 65536)
                except OSError:  # the child closed its terminal
                    chunk = b""
                if not chunk:
                    break
                raw += chunk
                if not sent:
                    found = re.findall(rb"(\d+)%", raw[-4096:])
                    if found and int(found[-1]) >= target and proc.poll() is None:
                        proc.send_signal(getattr(signal, name))
                        sent = True
            elif proc.poll() is not None:
                break
        try:
            out, _ = proc.communicate(timeout=max(1.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            timed_out = True
            kill_group(proc)
            out, _ = proc.communicate()
    finally:
        os.close(master)
    return proc.returncode, out, without_progress_bar(raw.decode("utf-8", errors="replace")), timed_out


def kill_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def run_case(case: Case, root: Path, inputs: dict[str, Path]) -> Result:
    folder = root / "cases" / case.id
    prepare(case, folder, inputs)
    argv = [a.replace("{port}", str(free_udp_port())) for a in case.argv]
    before = {name: digest(folder / name) for name in case.guard}
    start = time.monotonic()
    timed_out = False
    outs: list[tuple[int | None, str, str]] = []
    if case.signal is not None and isinstance(case.signal[1], str):  # at a percentage of the flight
        code, out, err, timed_out = run_signalled_at_progress(case, folder, argv, start)
        outs.append((code, out, err))
        procs = []
    else:
        procs = [launch(case, folder, argv) for _ in range(case.concurrent)]
    if case.signal is not None and procs:
        name, at = case.signal
        deadline = start + at
        while time.monotonic() < deadline and procs[0].poll() is None:
            time.sleep(0.02)
        if procs[0].poll() is None:
            procs[0].send_signal(getattr(signal, name))
    for proc in procs:
        try:
            out, err = proc.communicate(timeout=max(1.0, case.timeout_s - (time.monotonic() - start)))
        except subprocess.TimeoutExpired:
            timed_out = True
            kill_group(proc)
            out, err = proc.communicate()
        outs.append((proc.returncode, out, err))
    for k, (_, out, err) in enumerate(outs, start=1):
        (folder / f".stdout{k}.txt").write_text(out, encoding="utf-8")
        (folder / f".stderr{k}.txt").write_text(err, encoding="utf-8")
    seconds = time.monotonic() - start
    for proc in procs:  # no worker left behind (a sweep's pool)
        kill_group(proc)
    outcome, reason = classify(case, folder, outs, before, timed_out)
    code, _, err = outs[0]
    return Result(case.id, case.command, case.category, outcome, reason, code, first_line(err)[:300],
                  round(seconds, 2), argv)


def stderr_problem(err: str, allowed_last: tuple[str, ...] = (ERROR_PREFIX,), allow_none: bool = False) -> str | None:
    """What is wrong with a failing run's stderr: a traceback, or not exactly one closing line
    (``fwctl: error:`` or the allowed alternative) among ``fwctl: warning:`` lines."""
    if any(m in err for m in ("Traceback (most recent call last)",)):
        return "traceback: " + traceback_tail(err)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    closing = [ln for ln in lines if ln.startswith(allowed_last)]
    other = [ln for ln in lines if not ln.startswith(allowed_last) and not ln.startswith(WARNING_PREFIX)]
    if other:
        return f"stray stderr line(s): {other[0][:160]!r}" + (f" (+{len(other) - 1})" if len(other) > 1 else "")
    if len(closing) > 1 or (not closing and not allow_none):
        return f"{len(closing)} error lines"
    return None


def traceback_tail(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    return lines[-1][:200] if lines else ""


def leftovers(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")
                  if p.name.endswith((".partial", ".tmp")) or ".partial." in p.name)


def classify(case: Case, folder: Path, outs, before: dict[str, str | None], timed_out: bool) -> tuple[str, str]:
    if timed_out:
        return "defect", f"hang: no exit within {case.timeout_s:g} s"
    guard_changed = [n for n, d in before.items() if digest(folder / n) != d]
    junk = leftovers(folder)
    if case.signal is not None:
        return classify_signal(case, folder, outs[0], guard_changed, junk)
    if case.concurrent > 1:
        return classify_concurrent(case, folder, outs, guard_changed, junk)
    code, out, err = outs[0]
    if code is not None and code < 0:
        return "defect", f"killed by signal {-code}"
    if "Traceback (most recent call last)" in err:
        return "defect", "traceback: " + traceback_tail(err)
    if code == 0:
        return classify_success(case, folder, out, err, junk)
    if is_sweep_with_failed_cases(case, code, err):
        problem = check_output(folder / "sw", "dir", folder) if (folder / "sw").exists() else None
        if problem or guard_changed or junk:
            return "defect", f"sweep with failed cases: {problem or guard_changed or junk}"
        return "refusal", "sweep: cases failed, each recorded in sweep.json (exit 1)"
    problem = stderr_problem(err)
    if problem:
        return "defect", problem
    line = next(ln for ln in err.splitlines() if ln.startswith(ERROR_PREFIX))
    if case.names and not any(normalised(n) in normalised(line) for n in case.names):
        return "defect", f"error names neither {' nor '.join(case.names[:3])}"
    if guard_changed:
        return "defect", f"replaced the good file {', '.join(guard_changed)} on failure"
    written = [n for n in case.outputs if n not in case.guard and (folder / n).exists()
               and not ((folder / n).is_dir() and all(str(p.relative_to(folder)) in case.guard
                                                      for p in (folder / n).rglob("*") if p.is_file()))]
    if written:
        return "defect", f"failed but wrote {', '.join(written)}"
    if junk:
        return "defect", f"left {', '.join(junk[:3])}"
    return "refusal", ""


def is_sweep_with_failed_cases(case: Case, code: int | None, err: str) -> bool:
    """``fwctl sweep``'s own contract: exit 1 when some cases failed, each recorded in sweep.json
    with its error (stderr: warnings only)."""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    return (case.command == "fwctl sweep" and code == 1
            and all(ln.startswith(WARNING_PREFIX) for ln in lines))


def classify_success(case: Case, folder: Path, out: str, err: str, junk: list[str]) -> tuple[str, str]:
    if case.must_refuse:
        return "defect", "accepted an invalid input (exit 0)"
    other = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith(WARNING_PREFIX)
             and not ln.startswith("fwctl: live view")]
    if other:
        return "defect", f"exit 0 with stray stderr line {other[0][:160]!r}"
    if "--format" in case.argv and case.argv[case.argv.index("--format") + 1] == "json":
        try:
            strict_json(out)
        except ValueError as exc:
            return "defect", f"exit 0 with invalid JSON on stdout ({str(exc)[:120]})"
    elif re.search(r"(?<![\w/])(nan|inf)(?![\w/])", out, re.IGNORECASE):
        return "defect", "exit 0 with a non-finite number on stdout"
    for name, kind in case.outputs.items():
        if (folder / name).exists() or kind in ("plan", "flight", "toml", "sweep"):
            if not (folder / name).exists() and name not in case.argv:
                continue  # an output this argument set does not ask for
            problem = check_output(folder / name, kind, folder)
            if problem:
                return "defect", f"exit 0 but {name}: {problem}"
    if junk:
        return "defect", f"exit 0 but left {', '.join(junk[:3])}"
    return "success", ""


def classify_signal(case: Case, folder: Path, result, guard_changed, junk) -> tuple[str, str]:
    code, out, err = result
    if "Traceback (most recent call last)" in err:
        return "defect", "traceback after the signal: " + traceback_tail(err)
    if code == 0:
        return classify_success(case, folder, out, err, junk)
    if code is not None and code < 0:  # before fwctl's handlers were in place: only if nothing is written
        written = [n for n in case.outputs if (folder / n).exists() and n not in case.guard]
        if written or guard_changed or junk:
            return "defect", f"killed by the signal (exit {code}) and left {', '.join(written + guard_changed + junk)}"
        return "refusal", f"ended by the signal (exit {code}) before it started; nothing written"
    problem = stderr_problem(err, (INTERRUPTED_LINE, ERROR_PREFIX), allow_none=True)
    if problem:
        return "defect", f"after the signal: {problem}"
    if code != 130:
        return "defect", f"exit {code} after the signal (expected 130)"
    if junk:
        return "defect", f"left {', '.join(junk[:3])} after the signal"
    flew = False
    for name, kind in case.outputs.items():
        path = folder / name
        if not path.exists():
            continue
        if name in case.guard and name not in guard_changed:
            continue  # the existing file untouched: nothing flew
        flew = True
        if kind == "flight":
            problem = check_mcap(path, ("/fwctl/state",)) or check_flight_with_score(path, folder)
        elif kind == "sweep":
            problem = check_output(path, kind, folder) if (path / "sweep.json").exists() else None
        else:
            problem = check_output(path, kind, folder)
        if problem:
            return "defect", f"after the signal {name}: {problem}"
    return ("success", "interrupted; the output holds what was done") if flew else ("refusal", "interrupted; nothing written")


def classify_concurrent(case: Case, folder: Path, outs, guard_changed, junk) -> tuple[str, str]:
    kinds = []
    for code, out, err in outs:
        if "Traceback (most recent call last)" in err:
            return "defect", "traceback in a concurrent run: " + traceback_tail(err)
        if code == 0:
            kinds.append("ok")
            continue
        if is_sweep_with_failed_cases(case, code, err):
            kinds.append("refused")
            continue
        problem = stderr_problem(err)
        if problem:
            return "defect", f"a concurrent run failed: {problem}"
        kinds.append("refused")
    if "ok" not in kinds:
        return "refusal", "every concurrent run refused cleanly"
    for name, kind in case.outputs.items():
        problem = check_output(folder / name, kind, folder)
        if problem:
            return "defect", f"after {case.concurrent} concurrent runs {name}: {problem}"
    if junk:
        return "defect", f"left {', '.join(junk[:3])}"
    return ("success", "") if all(k == "ok" for k in kinds) else ("refusal", "one run refused cleanly")


# --- the report -------------------------------------------------------------------------------------

def counts_table(results: list[Result]) -> str:
    cats = [c for c in CATEGORIES if any(r.category == c for r in results)]
    rows = ["| category | " + " | ".join(OUTCOMES) + " | total |", "|---|" + "---:|" * (len(OUTCOMES) + 1)]
    for cat in cats + ["**total**"]:
        sel = [r for r in results if cat == "**total**" or r.category == cat]
        counts = [sum(r.outcome == o for r in sel) for o in OUTCOMES]
        rows.append(f"| {cat} | " + " | ".join(str(n) for n in counts) + f" | {len(sel)} |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, type=Path, help="folder for the inputs, the cases and campaign.json")
    ap.add_argument("--jobs", type=int, default=1, help="cases run at once (default 1)")
    ap.add_argument("--only", action="append", choices=CATEGORIES, help="run only this category (repeatable)")
    ap.add_argument("--match", default=None, help="run only the cases whose id contains this text")
    ap.add_argument("--limit", type=int, default=None, help="run a seeded sample of this many cases per category")
    ap.add_argument("--seed", type=int, default=19, help="seed of the damage and of the --limit sample")
    ap.add_argument("--list", action="store_true", help="list the cases, run none")
    ap.add_argument("--all", action="store_true",
                    help="every case the generators make (default: a seeded sample per category, CASES_PER_CATEGORY)")
    args = ap.parse_args(argv)

    signal.signal(signal.SIGINT, signal.default_int_handler)  # not ignored in the children either
    t0 = time.monotonic()
    root = args.out.resolve()
    only = set(args.only or CATEGORIES)
    inputs = make_inputs(root / "inputs", artifacts=bool(only - {"usage", "toml-edit"}))
    cases = all_cases(inputs, args.seed, None if args.all else CASES_PER_CATEGORY,
                      tuple(c for c in CATEGORIES if c in only))
    if args.match:
        cases = [c for c in cases if args.match in c.id]
    if args.limit is not None:
        rng = random.Random(args.seed)
        picked = []
        for cat in CATEGORIES:
            sel = [c for c in cases if c.category == cat]
            picked += rng.sample(sel, min(args.limit, len(sel)))
        cases = picked
    if args.list:
        for c in cases:
            print(f"{c.category:16s} {c.id}")
        print(", ".join(f"{cat} {sum(c.category == cat for c in cases)}" for cat in CATEGORIES), f"total {len(cases)}")
        return 0
    print(f"run_campaign: {len(cases)} cases, {args.jobs} at a time; inputs made in {time.monotonic() - t0:.0f} s",
          file=sys.stderr)
    # the slow ones first, so that the pool ends evenly; signal cases alone in their slot
    order = sorted(cases, key=lambda c: (c.category not in ("signal", "concurrent"), c.id))
    results: list[Result] = []
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for res in pool.map(lambda c: run_case(c, root, inputs), order):
            results.append(res)
            mark = {"success": ".", "refusal": "r", "defect": "D"}[res.outcome]
            print(f"  [{len(results):3d}/{len(order)}] {mark} {res.seconds:6.1f} s  {res.id}"
                  + (f"  -- {res.reason}" if res.outcome == "defect" else ""), file=sys.stderr, flush=True)
    elapsed = time.monotonic() - t0
    results.sort(key=lambda r: (CATEGORIES.index(r.category), r.id))
    doc = {"seed": args.seed, "jobs": args.jobs, "only": args.only, "limit": args.limit, "seconds": round(elapsed, 1),
           "fwctl": FWCTL, "counts": {cat: {o: sum(r.outcome == o and r.category == cat for r in results)
                                             for o in OUTCOMES} for cat in CATEGORIES},
           "cases": [r.__dict__ for r in results]}
    (root / "campaign.json").write_text(json.dumps(doc, indent=1), encoding="utf-8")
    print(counts_table(results))
    defects = [r for r in results if r.outcome == "defect"]
    if defects:
        print("\nDefects:")
        for r in defects:
            print(f"- `{r.id}` (`fwctl {' '.join(r.argv)}`): {r.reason}")
    print(f"\n{len(results)} cases in {elapsed:.0f} s ({args.jobs} at a time); every case in {root / 'campaign.json'}")
    return 1 if defects else 0


if __name__ == "__main__":
    sys.exit(main())
