"""`c3dfix repair` and `c3dfix convert`: exit codes, atomic output, refusals, --in-place backups.

Both commands read tolerantly, write the canonical form and verify it with the diff harness; they write
the output only when nothing would be lost (exit 0), refuse with exit 3 and no output when something would
be lost or cannot be stored, and exit 2 for unreadable input, bad usage, or OUT == IN without --in-place.
Every test checks that no temporary file (``.c3dfix-*.tmp``) is left beside the output.

The commands run in-process through ``c3dfix.cli.main`` and, where the process boundary matters (exit
status, no traceback), as ``python -m c3dfix`` subprocesses.  Every real and synthetic corpus file is
repaired; ``c3dfix check`` of each output may only report the warnings in ``PRESERVED``: they describe
content the repair keeps on purpose.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import c3dfix
from c3dfix import builder
from c3dfix.canonical import canonical
from c3dfix.cli import main
from c3dfix.codecs import Processor
from c3dfix.records import TYPE_FLOAT, TYPE_INT16
from conftest import CORPUS_PRESENT, SKIP_NO_CORPUS, corpus_files, corpus_id

REPO = Path(__file__).resolve().parents[1]
CORPUS = REPO / "corpus"
CLEAN = CORPUS / "clean_intel_float.c3d"
QUIRK = CORPUS / "point_count_mismatch.c3d"
NAN = CORPUS / "nan_coordinates.c3d"
DEC_INT = CORPUS / "clean_dec_int.c3d"
EXIT_OK, EXIT_UNREADABLE, EXIT_REFUSED = 0, 2, 3

# Warnings `c3dfix check` may still report on a repaired file, because the repair keeps on purpose the content
# they describe (CANONICAL.md "Nothing dropped", spec C5, C9, C10, D-08, D-11).
PRESERVED = {
    "DUPLICATE_PARAMETER": "every record of a repeated parameter name is kept (nothing dropped)",
    "DUPLICATE_GROUP_NAME": "both groups of a repeated name (Vicon's two PROCESSING) are kept",
    "PARAMETER_TYPE_UNEXPECTED": "types are copied verbatim (C5): real ANALOG:OFFSET, int16 ANALOG:SCALE, ...",
    "ANALOG_OFFSET_UNSIGNED": "ANALOG:OFFSET bits are kept; 0x8000 offsets are read unsigned from the data (D-11)",
    "ANALOG_GEN_SCALE_UNUSUAL": "ANALOG:GEN_SCALE -1 is a value, kept",
    "ANALOG_RATE_NOT_MULTIPLE": "ANALOG:RATE is kept when it is not S x POINT:RATE (D-08)",
    "SAMPLES_PER_FRAME_MISMATCH": "ANALOG:RATE is kept; header word 10 holds the samples per frame the data have",
    "WORD4_AS_HALVES": "frames are copied verbatim (C10): word 4 written as two int16 halves (D-06)",
    "WORD4_NOT_A_WORD": "frames are copied verbatim (C10): a non-integral word 4 (D-05)",
    "TRAILING_BYTES": "bytes after the data (partial frame, ROTATION block, undeclared data) are kept after the "
                      "frames at the same offset modulo 512 (CANONICAL.md §6)",
    "EVENT_COUNT_INVALID": "the header event area is copied verbatim (C9)",
    "NAME_NON_ASCII": "names are copied verbatim (C5)",
    "NAME_TRAILING_BLANKS": "names are copied verbatim (C5)",
    "SCALE_ZERO": "a point scale of 0 is kept (the coordinates it gives are 0 either way)",
}


def leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in Path(directory).iterdir() if p.name.startswith(".c3dfix-"))


def run(args, capsys) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def run_process(args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "c3dfix", *map(str, args)], capture_output=True, text=True,
                          timeout=120)


def one_line_error(result: subprocess.CompletedProcess) -> None:
    assert "Traceback" not in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) >= 1


def _copy(src: Path, tmp_path: Path, name: str = "in.c3d") -> Path:
    target = tmp_path / name
    shutil.copyfile(src, target)
    return target


# === success ================================================================================================
@pytest.mark.parametrize("command", ["repair", "convert"])
def test_success_writes_the_verified_canonical_file(tmp_path, capsys, command):
    source = _copy(QUIRK, tmp_path)
    out = tmp_path / "out.c3d"
    code, stdout, err = run([command, source, "-o", out], capsys)
    assert (code, err) == (EXIT_OK, "")
    assert out.read_bytes() == canonical(c3dfix.read(source), Processor.INTEL if command == "repair" else None).data
    assert f"{source} -> {out}" in stdout and "EQUIVALENT" in stdout
    assert source.read_bytes() == QUIRK.read_bytes()
    assert leftovers(tmp_path) == []
    assert main(["diff", str(source), str(out)]) == 0


def test_verbose_lists_findings_and_rewrites(tmp_path, capsys):
    code, stdout, _ = run(["repair", QUIRK, "-o", tmp_path / "out.c3d", "-v"], capsys)
    assert code == EXIT_OK
    assert "POINT_COUNT_MISMATCH" in stdout and "PARAMETER_SYNCED" in stdout


def test_repair_defaults_to_intel_convert_keeps_the_processor(tmp_path, capsys):
    for command, processor in (("repair", Processor.INTEL), ("convert", Processor.DEC)):
        out = tmp_path / f"{command}.c3d"
        assert run([command, DEC_INT, "-o", out], capsys)[0] == EXIT_OK
        assert c3dfix.read(out).processor is processor
    for name in ("dec", "mips", "intel"):
        out = tmp_path / f"to_{name}.c3d"
        assert run(["convert", DEC_INT, "-o", out, "--processor", name], capsys)[0] == EXIT_OK
        assert c3dfix.read(out).processor is Processor.from_name(name)
        assert c3dfix.read(out).data_digest() == c3dfix.read(DEC_INT).data_digest()
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("source,storage", [(CORPUS / "clean_intel_int.c3d", "float"),
                                            (CORPUS / "clean_intel_float.c3d", "int"),
                                            (CORPUS / "clean_mips_int.c3d", "float")])
def test_convert_storage(tmp_path, capsys, source, storage):
    out = tmp_path / "out.c3d"
    code, stdout, _ = run(["convert", source, "-o", out, "--storage", storage, "-v"], capsys)
    assert code == EXIT_OK and "STORAGE_CONVERTED" in stdout
    converted = c3dfix.read(out)
    assert converted.geometry.float_storage == (storage == "float")
    assert converted.processor is c3dfix.read(source).processor


def test_ids_standard(tmp_path, capsys):
    out = tmp_path / "out.c3d"
    assert run(["repair", CORPUS / "groups_out_of_order.c3d", "-o", out, "--ids", "standard"], capsys)[0] == 0
    assert {g.name: g.id for g in c3dfix.read(out).groups} == {"POINT": 1, "ANALOG": 2, "FORCE_PLATFORM": 3}


def test_subprocess_success(tmp_path):
    out = tmp_path / "out.c3d"
    result = run_process(["repair", QUIRK, "-o", out])
    assert result.returncode == EXIT_OK and result.stderr == ""
    assert out.read_bytes() == canonical(c3dfix.read(QUIRK)).data
    assert leftovers(tmp_path) == []


# === refusing OUT == IN, --in-place =========================================================================
def test_refuses_to_overwrite_the_input(tmp_path, capsys, monkeypatch):
    source = _copy(QUIRK, tmp_path)
    original = source.read_bytes()
    os.link(source, tmp_path / "hardlink.c3d")
    os.symlink(source, tmp_path / "symlink.c3d")
    monkeypatch.chdir(tmp_path)
    for output in (source, "./in.c3d", tmp_path / "sub" / ".." / "in.c3d", tmp_path / "hardlink.c3d",
                   tmp_path / "symlink.c3d"):
        (tmp_path / "sub").mkdir(exist_ok=True)
        for command in ("repair", "convert"):
            code, stdout, err = run([command, source, "-o", output], capsys)
            assert code == EXIT_UNREADABLE, output
            assert "refusing to overwrite" in err and "--in-place" in err and stdout == ""
    assert source.read_bytes() == original
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hardlink.c3d", "in.c3d", "sub", "symlink.c3d"]
    result = run_process(["repair", source, "-o", source])
    assert result.returncode == EXIT_UNREADABLE
    one_line_error(result)
    assert source.read_bytes() == original


def test_in_place_keeps_a_backup(tmp_path, capsys):
    source = _copy(QUIRK, tmp_path)
    original = source.read_bytes()
    code, stdout, _ = run(["repair", source, "-o", source, "--in-place"], capsys)
    assert code == EXIT_OK and f"backup: {source}.bak" in stdout
    assert (tmp_path / "in.c3d.bak").read_bytes() == original
    first = source.read_bytes()
    assert first == canonical(c3dfix.read(original)).data
    # a second run keeps the first backup and adds .bak1
    code, stdout, _ = run(["repair", source, "-o", source, "--in-place"], capsys)
    assert code == EXIT_OK and f"backup: {source}.bak1" in stdout
    assert (tmp_path / "in.c3d.bak").read_bytes() == original
    assert (tmp_path / "in.c3d.bak1").read_bytes() == first
    assert source.read_bytes() == first                        # idempotent
    assert leftovers(tmp_path) == []


def test_in_place_with_another_output_makes_no_backup(tmp_path, capsys):
    source = _copy(QUIRK, tmp_path)
    assert run(["repair", source, "-o", tmp_path / "out.c3d", "--in-place"], capsys)[0] == EXIT_OK
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.c3d", "out.c3d"]


def test_in_place_refused_leaves_input_and_no_backup(tmp_path, capsys):
    source = _copy(NAN, tmp_path)
    original = source.read_bytes()
    code, _, err = run(["convert", source, "-o", source, "--in-place", "--processor", "dec"], capsys)
    assert code == EXIT_REFUSED and "not written" in err
    assert source.read_bytes() == original
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.c3d"]


# === refusals: exit 3, nothing written ======================================================================
def test_convert_nan_to_dec_is_refused(tmp_path, capsys):
    """DEC has no NaN (spec §2.1): exit 3, no output, an existing OUT is left untouched."""
    out = tmp_path / "out.c3d"
    code, stdout, err = run(["convert", NAN, "-o", out, "--processor", "dec"], capsys)
    assert code == EXIT_REFUSED and not out.exists()
    assert "not written" in err and "dec" in err.lower() and stdout == ""
    out.write_bytes(b"previous contents")
    assert run(["repair", NAN, "-o", out, "--processor", "dec"], capsys)[0] == EXIT_REFUSED
    assert out.read_bytes() == b"previous contents"
    assert leftovers(tmp_path) == []
    result = run_process(["convert", NAN, "-o", tmp_path / "p.c3d", "--processor", "dec"])
    assert result.returncode == EXIT_REFUSED and not (tmp_path / "p.c3d").exists()
    one_line_error(result)
    assert "not written" in result.stderr


def _negative_zero_file(tmp_path: Path, in_frames: bool) -> Path:
    groups = builder.standard_groups(2, 0, 3)
    force = groups[2]
    force.params = []
    force.add("USED", TYPE_INT16, (), np.array(1))
    force.add("ORIGIN", TYPE_FLOAT, (3,), np.array([0.0, 0.0 if in_frames else -0.0, -6.0]))
    coordinates = np.ones((3, 2, 3))
    if in_frames:
        coordinates[1, 0, 2] = -0.0
    path = tmp_path / ("frames_negzero.c3d" if in_frames else "param_negzero.c3d")
    path.write_bytes(bytes(builder.compose(groups, coordinates=coordinates, word4=np.zeros((3, 2)))))
    return path


def test_dec_negative_zero_alike_in_parameters_and_frames(tmp_path, capsys):
    """DEC has no -0.0 (spec §2.1): a -0.0 parameter (FORCE_PLATFORM:ORIGIN of 11 real files) and a -0.0 frame
    value (26 real files) are treated alike by `repair --processor dec`.  The committed diff harness refused the
    parameter (exit 3) but accepted the frames (exit 0, written as +0.0): the same loss judged two ways.  The
    working-tree diff.py accepts both as re-encoded; then the output holds +0.0 and nothing else changed."""
    codes = {}
    for in_frames in (False, True):
        source = _negative_zero_file(tmp_path, in_frames)
        out = tmp_path / f"out_{in_frames}.c3d"
        codes[in_frames], _, err = run(["repair", source, "-o", out, "--processor", "dec"], capsys)
        if codes[in_frames] == EXIT_OK:
            before, after = c3dfix.read(source), c3dfix.read(out)
            assert np.array_equal(before.points, after.points) and not np.signbit(after.points[..., :3]).any()
            assert not np.signbit(after["FORCE_PLATFORM:ORIGIN"].floats()[:2]).any()
        else:
            assert codes[in_frames] == EXIT_REFUSED and not out.exists()
    assert codes[False] == codes[True], codes
    assert leftovers(tmp_path) == []


def _rotation_file(tmp_path: Path) -> Path:
    groups = builder.standard_groups(2, 0, 2)
    rotation = builder.GroupSpec("ROTATION", 4, "rotations")
    rotation.add("USED", TYPE_INT16, (), np.array(1))
    rotation.add("DATA_START", TYPE_INT16, (), np.array(0))
    groups.append(rotation)
    raw = bytearray(bytes(builder.compose(groups, coordinates=np.ones((2, 2, 3)), word4=np.zeros((2, 2)))))
    block = len(raw) // 512 + 1
    matrices = np.tile(np.eye(4, dtype="<f4").reshape(-1), 2).astype("<f4").tobytes()
    raw += matrices + bytes(512 - len(matrices) % 512)
    at = c3dfix.read(bytes(raw))["ROTATION:DATA_START"].record.data_offset
    raw[at:at + 2] = struct.pack("<H", block)
    path = tmp_path / "rotation.c3d"
    path.write_bytes(bytes(raw))
    return path


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "BUG: `repair --processor dec` (or mips) of a file with a ROTATION block after the frames exits 0, but the "
    "block is copied in the source's number format (tail span, not converted) and the diff harness counts tail "
    "bytes as kept: the DEC file's rotation matrices read as 0 / 2.3e-41 (C3DRotationExample.c3d)"))
def test_rotation_block_converted_or_refused(tmp_path, capsys):
    source = _rotation_file(tmp_path)
    out = tmp_path / "out.c3d"
    code, _, _ = run(["repair", source, "-o", out, "--processor", "dec"], capsys)
    if code == EXIT_REFUSED:
        return
    assert code == EXIT_OK
    repaired = c3dfix.read(out)
    start = (repaired["ROTATION:DATA_START"].int_value() - 1) * 512
    words = np.frombuffer(out.read_bytes()[start:start + 128], "<u2").reshape(-1, 2).astype(np.uint32)
    exponent = (words[:, 0] >> 7) & 0xFF                  # VAX F: 1.0 is 80 40 00 00 (exponent 129)
    assert list(exponent[:5]) == [129, 0, 0, 0, 0], "rotation block not converted to DEC"


def _many_groups(tmp_path: Path) -> Path:
    groups = builder.standard_groups(2, 0, 3)[:1]
    for index in range(126):
        group = builder.GroupSpec(f"G{index}", 2 + index, "")
        group.add("X", TYPE_INT16, (), np.array(index))
        groups.append(group)
    path = tmp_path / "groups.c3d"
    path.write_bytes(bytes(builder.compose(groups, coordinates=np.ones((3, 2, 3)), word4=np.zeros((3, 2)))))
    return path


def _warning_codes(path: Path) -> set[str]:
    return {f.code for f in c3dfix.read(path).findings if f.severity != "info"}


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "BUG: 127 groups without ANALOG / FORCE_PLATFORM: repair adds both as groups 128 and 129, whose IDs do not "
    "fit the signed id byte; it exits 0 and writes a file where ANALOG:USED and FORCE_PLATFORM:USED read as "
    "group records (new DUPLICATE_GROUP_ID, NEXT_OFFSET_BAD) -- the diff harness does not notice because the "
    "broken records were additions"))
def test_too_many_groups_refused_or_clean(tmp_path, capsys):
    source = _many_groups(tmp_path)
    out = tmp_path / "out.c3d"
    code, _, _ = run(["repair", source, "-o", out], capsys)
    if code == EXIT_REFUSED:
        assert not out.exists()
        return
    assert code == EXIT_OK
    assert _warning_codes(out) <= set(PRESERVED), _warning_codes(out)


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "BUG: the same file with --ids standard: assign_ids raises StopIteration (no spare ID), which the CLI does "
    "not catch: a traceback and exit 1 instead of one line and exit 3"))
def test_too_many_groups_standard_ids_no_traceback(tmp_path):
    result = run_process(["repair", _many_groups(tmp_path), "-o", tmp_path / "out.c3d", "--ids", "standard"])
    assert result.returncode in (EXIT_OK, EXIT_REFUSED), result.stderr[-300:]
    assert "Traceback" not in result.stderr


# === unreadable input, bad usage: exit 2 ====================================================================
def test_unreadable_input(tmp_path, capsys):
    junk = tmp_path / "notes.c3d"
    junk.write_bytes(b"this is a CAD file, not motion capture" * 40)
    for source in (junk, tmp_path / "missing.c3d"):
        for command in ("repair", "convert"):
            out = tmp_path / "out.c3d"
            code, stdout, err = run([command, source, "-o", out], capsys)
            assert code == EXIT_UNREADABLE and not out.exists() and str(source) in err
            result = run_process([command, source, "-o", out])
            assert result.returncode == EXIT_UNREADABLE and not out.exists()
            one_line_error(result)
            assert len(result.stderr.strip().splitlines()) == 1
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("args", [["repair", CLEAN], ["repair", CLEAN, "-o", "x.c3d", "--processor", "vax"],
                                  ["convert", CLEAN, "-o", "x.c3d", "--storage", "double"],
                                  ["repair", CLEAN, "-o", "x.c3d", "--storage", "int"],
                                  ["repair", CLEAN, "-o", "x.c3d", "--ids", "random"], ["convert"]])
def test_bad_usage(tmp_path, monkeypatch, args):
    monkeypatch.chdir(tmp_path)
    assert main([str(a) for a in args]) == EXIT_UNREADABLE
    result = run_process(args)
    assert result.returncode == EXIT_UNREADABLE and "Traceback" not in result.stderr
    assert not (tmp_path / "x.c3d").exists()


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "BUG: an output path in a missing directory (or an existing directory) makes write_atomic raise "
    "FileNotFoundError / IsADirectoryError, which the CLI does not catch: a traceback and exit 1, where the CLI "
    "promises one line on stderr and exit 2"))
@pytest.mark.parametrize("where", ["missing-directory", "directory"])
def test_unwritable_output_is_one_line(tmp_path, where):
    out = tmp_path / "nowhere" / "out.c3d" if where == "missing-directory" else tmp_path
    result = run_process(["repair", CLEAN, "-o", out])
    assert leftovers(tmp_path) == [] and leftovers(tmp_path.parent) == []
    assert "Traceback" not in result.stderr and result.returncode == EXIT_UNREADABLE, result.stderr[-200:]


# === atomic writes ==========================================================================================
@pytest.mark.parametrize("failing", ["fsync", "replace"])
def test_interrupted_write_leaves_old_output_and_no_temporary(tmp_path, capsys, monkeypatch, failing):
    """A crash or Ctrl-C while writing leaves the previous OUT (or none) and no temporary file."""
    out = tmp_path / "out.c3d"
    out.write_bytes(b"previous contents")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, failing, interrupted)
    with pytest.raises(KeyboardInterrupt):
        main(["repair", str(QUIRK), "-o", str(out)])
    monkeypatch.undo()
    assert out.read_bytes() == b"previous contents"
    assert leftovers(tmp_path) == []
    fresh = tmp_path / "fresh.c3d"
    monkeypatch.setattr(os, failing, interrupted)
    with pytest.raises(KeyboardInterrupt):
        main(["repair", str(QUIRK), "-o", str(fresh)])
    monkeypatch.undo()
    assert not fresh.exists() and leftovers(tmp_path) == []


def test_in_place_interrupted_keeps_the_input(tmp_path, monkeypatch):
    source = _copy(QUIRK, tmp_path)
    original = source.read_bytes()

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        main(["repair", str(source), "-o", str(source), "--in-place"])
    monkeypatch.undo()
    assert source.read_bytes() == original
    assert (tmp_path / "in.c3d.bak").read_bytes() == original
    assert leftovers(tmp_path) == []


# === every corpus file =======================================================================================
def _corpus_cases():
    cases = [pytest.param(p, id=corpus_id(p)) for p in corpus_files()]
    if not CORPUS_PRESENT:
        cases.append(pytest.param(None, id="no-real-corpus", marks=pytest.mark.skip(reason=SKIP_NO_CORPUS)))
    return cases + [pytest.param(p, id=f"corpus/{p.name}") for p in sorted(CORPUS.glob("*.c3d"))]


def _check_json(path: Path, capsys) -> dict:
    main(["check", "--json", str(path)])
    return json.loads(capsys.readouterr().out)["files"][0]


@pytest.mark.parametrize("source", _corpus_cases())
def test_repair_every_file(tmp_path, capsys, source):
    """Repair succeeds (exit 0) and writes the canonical bytes; `c3dfix check` of the output reports no warning
    except those in PRESERVED (content kept on purpose), and no warning the source did not have except
    TRAILING_BYTES for bytes the source had after (or instead of) its frames."""
    out = tmp_path / "out.c3d"
    code, stdout, err = run(["repair", source, "-o", out], capsys)
    assert code == EXIT_OK, err
    assert leftovers(tmp_path) == []
    f = c3dfix.read(source)
    assert out.read_bytes() == canonical(f).data
    report = _check_json(out, capsys)
    assert report["status"] in ("clean", "recovered")
    warnings = {x["code"] for x in report["findings"] if x["severity"] != "info"}
    assert warnings <= set(PRESERVED), warnings - set(PRESERVED)
    before = {x.code for x in f.findings if x.severity != "info"}
    new = warnings - before
    assert new <= {"TRAILING_BYTES"}, new
    if new:
        assert before & {"DATA_TRUNCATED", "NO_DATA_SECTION"}, before
