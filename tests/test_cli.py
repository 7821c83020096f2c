"""The command line: output shapes and exit codes are part of the interface."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from c3dfix.cli import main

CORPUS = Path(__file__).resolve().parents[1] / "corpus"
CLEAN = str(CORPUS / "clean_intel_float.c3d")
QUIRK = str(CORPUS / "point_count_mismatch.c3d")
INFO_ONLY = str(CORPUS / "groups_out_of_order.c3d")


@pytest.fixture
def not_c3d(tmp_path):
    path = tmp_path / "notes.c3d"
    path.write_bytes(b"this is a CAD file, not motion capture" * 40)
    return str(path)


def test_inspect_text_and_json(capsys):
    assert main(["inspect", CLEAN]) == 0
    text = capsys.readouterr().out
    assert "POINT (id 1, @516)" in text and "RATE" in text and "data: 20 frames" in text
    assert main(["inspect", "--json", CLEAN]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["processor"] == "intel"
    assert info["header"]["data_start"]["offset"] == 16
    rate = next(p for g in info["groups"] if g["name"] == "POINT" for p in g["parameters"] if p["name"] == "RATE")
    assert rate["locked"] and rate["type"] == "float" and rate["value"] == [50.0]
    assert sum(s["length"] for s in info["spans"]) == info["size"]


def test_roundtrip_exit_codes(capsys, not_c3d):
    assert main(["roundtrip", CLEAN, QUIRK]) == 0
    assert capsys.readouterr().out.count("IDENTICAL") == 2
    assert main(["roundtrip", CLEAN, not_c3d]) == 2
    assert "UNREADABLE" in capsys.readouterr().out


def test_check_exit_codes(capsys, not_c3d):
    assert main(["check", CLEAN]) == 0
    assert main(["check", INFO_ONLY]) == 0
    assert main(["check", QUIRK]) == 1
    out = capsys.readouterr().out
    assert "POINT_COUNT_MISMATCH           0x000002         2" in out
    assert main(["check", QUIRK, not_c3d]) == 2
    assert main(["check", "--strict", QUIRK]) == 2
    assert main(["check", "--strict", INFO_ONLY]) == 0


def test_check_json_shape(capsys):
    assert main(["check", "--json", CLEAN, QUIRK]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["exit"] == 1
    clean, quirk = report["files"]
    assert (clean["status"], quirk["status"]) == ("clean", "recovered")
    finding = quirk["findings"][0]
    assert set(finding) == {"code", "severity", "offset", "message", "action", "span"}


def test_errors_are_one_line_without_traceback(not_c3d, tmp_path):
    for args in (["inspect", not_c3d], ["inspect", str(tmp_path / "missing.c3d")], ["check", not_c3d], ["inspect"]):
        result = subprocess.run([sys.executable, "-m", "c3dfix", *args], capture_output=True, text=True)
        assert result.returncode == 2
        assert "Traceback" not in result.stderr
        if args[0] == "inspect" and len(args) > 1:
            assert len(result.stderr.strip().splitlines()) == 1
        if args[0] == "check":  # per-file report on stdout: one line for the unreadable file
            assert "UNREADABLE" in result.stdout and len(result.stdout.strip().splitlines()) == 1


def test_hostile_header_does_not_allocate(tmp_path):
    """A header and POINT:FRAMES claiming far more frames than the file holds cost nothing."""
    data = bytearray((CORPUS / "clean_intel_int.c3d").read_bytes())
    data[8:10] = b"\xff\xff"  # header last frame 65535
    path = tmp_path / "hostile.c3d"
    path.write_bytes(bytes(data))
    result = subprocess.run([sys.executable, "-m", "c3dfix", "check", str(path)], capture_output=True, text=True)
    assert result.returncode in (0, 1) and "Traceback" not in result.stderr
