"""A fast slice of the hostile-input campaign (run_campaign.py, docs/campaign.md): the
argument errors of ``fwctl sitl`` (NaN and negative durations, delays, loss, blackouts, which
the full campaign found accepted) run through the installed ``fwctl`` exactly as the campaign runs
them, and must hold no defect. The classifier itself is checked to call a traceback, a second
error line, an error that names nothing and a replaced good file defects."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).with_name("run_campaign.py")


def _campaign_module():
    spec = importlib.util.spec_from_file_location("run_campaign", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["run_campaign"] = module  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


def test_the_sitl_argument_errors_of_the_campaign_hold_no_defect(tmp_path, fwctl_env):
    proc = subprocess.run([sys.executable, str(SCRIPT), "--out", str(tmp_path), "--only", "usage",
                           "--all", "--match", "usage-sitl", "--limit", "8", "--jobs", "2"],
                          capture_output=True, text=True, env=fwctl_env, timeout=170)
    doc = json.loads((tmp_path / "campaign.json").read_text(encoding="utf-8"))
    cases = doc["cases"]
    assert len(cases) == 8, proc.stderr[-2000:]
    assert sum("nan" in c["id"] or "=-1" in c["id"] for c in cases) >= 3  # values the fixes now refuse
    assert {c["category"] for c in cases} == {"usage"}
    defects = [(c["id"], c["reason"]) for c in cases if c["outcome"] == "defect"]
    assert not defects, defects
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "| usage |" in proc.stdout
    assert all(c["outcome"] == "refusal" and c["stderr_first_line"].startswith("fwctl: error:") for c in cases)


def test_the_classifier_calls_defects_defects(tmp_path):
    rc = _campaign_module()
    case = rc.Case(id="x", category="usage", argv=["plan", "-o", "out.mcap"], names=("--radius",),
                   outputs={"out.mcap": "plan"})
    folder = tmp_path
    one_line = "fwctl: error: --radius must be positive\n"
    assert rc.classify(case, folder, [(2, "", one_line)], {}, False) == ("refusal", "")
    outcome, reason = rc.classify(case, folder, [(2, "", "Traceback (most recent call last):\nValueError: x\n")],
                                  {}, False)
    assert outcome == "defect" and "traceback" in reason
    assert rc.classify(case, folder, [(2, "", one_line + "  more\n")], {}, False)[0] == "defect"
    assert rc.classify(case, folder, [(2, "", "fwctl: error: something is wrong\n")], {}, False)[0] == "defect"
    assert rc.classify(case, folder, [(1, "", "")], {}, True)[0] == "defect"  # a hang
    good = folder / "good.mcap"
    good.write_bytes(b"changed")
    guarded = rc.Case(id="y", category="existing-output", argv=["plan"], names=("--radius",),
                      guard={"good.mcap": Path("plan")})
    assert rc.classify(guarded, folder, [(2, "", one_line)], {"good.mcap": "0" * 64}, False) == \
        ("defect", "replaced the good file good.mcap on failure")
    must = rc.Case(id="z", category="toml-edit", argv=["aircraft", "show"], must_refuse=True)
    assert rc.classify(must, folder, [(0, "{}", "")], {}, False)[0] == "defect"
