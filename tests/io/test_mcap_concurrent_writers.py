"""Two runs writing the same output at the same time (found by the hostile-input campaign,
tests/campaign): both wrote ``<out>.partial``, the first renamed it onto ``<out>`` and the second
failed with a traceback (FileNotFoundError) when it tried to. Now the ``.partial`` is locked by
the run writing it: a second writer gets one ArtifactError line, the first one's file is whole; the
``.partial`` of a killed run is no obstacle; the TOML writers of sysid and from-jsbsim use
temporary names of their own."""

from __future__ import annotations

import pytest

from fwctl.errors import ArtifactError
from fwctl.io.mcap import ArtifactWriter, read_artifact


def _write(path, value: float) -> ArtifactWriter:
    w = ArtifactWriter(path, kind="plan")
    w.write_row("/t", "T", ("x",), [value], 0.0)
    return w


def test_a_second_writer_of_the_same_output_is_refused_and_the_first_finishes(tmp_path):
    out = tmp_path / "out.mcap"
    first = _write(out, 1.0)
    with pytest.raises(ArtifactError, match="another run is writing this file") as caught:
        ArtifactWriter(out, kind="plan")
    assert str(out) in str(caught.value) and "\n" not in str(caught.value)
    assert first.close() == out
    assert read_artifact(out).table("/t")["x"].tolist() == [1.0]
    assert not (tmp_path / "out.mcap.partial").exists()


def test_after_the_first_writer_closed_the_next_one_writes(tmp_path):
    out = tmp_path / "out.mcap"
    _write(out, 1.0).close()
    _write(out, 2.0).close()
    assert read_artifact(out).table("/t")["x"].tolist() == [2.0]


def test_the_partial_of_a_killed_run_is_overwritten(tmp_path):
    out = tmp_path / "out.mcap"
    (tmp_path / "out.mcap.partial").write_bytes(b"\x89MCAP0\r\n left by a killed run")
    _write(out, 3.0).close()
    assert read_artifact(out).table("/t")["x"].tolist() == [3.0]
