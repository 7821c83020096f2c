"""Faults of the machine, not of the input (issue 24): a full disk or a failed write is never a
verdict on the input.

Made to happen here, and what each test asserts:

* **every write point of every command**: a fault-injecting wrapper of the calls that put
  c3dfix's outputs on disk (``os.write``, ``os.fsync``, ``os.replace``, ``os.mkdir`` and
  ``tempfile.mkstemp``, counted only when c3dfix makes them) fails the n-th call, for every n of
  a small run, with ENOSPC, EDQUOT, EIO, EROFS or EACCES in turn (a failing write first writes
  half its bytes, as a disk that fills up does).  Every command that writes (repair, convert,
  repair --in-place, repair --compat, restore, export --csv / --npz, report, inspect --html,
  corpus --update-baseline, batch) exits 5 with one line naming the user's path and the cause,
  no traceback, no partial or temporary file, the previous file (if any) untouched; a batch's
  report holds whole lines only, none says anything false (no input is called unreadable or
  refused for it), and after ``--resume`` its outputs are byte for byte, and its report line for
  line (apart from ``seconds``), those of an undisturbed run;
* **a real full disk**, where a small tmpfs can be mounted (root; skipped cleanly elsewhere,
  always unmounted): batch with two workers, convert and export onto it;
* **a report line cut by a kill**: ``--resume`` says so and redoes that file;
* **killed workers**: a file that kills every process that reads it is reported ``killed``, the
  batch goes on and a resume does it again; a worker killed once in the middle of a run costs
  nothing (its files are done again);
* **sources that change or disappear** while the batch reads them;
* **SIGTERM**, handled like Ctrl-C (exit 130, the same clean stop), of the batch, of its
  process group, and of a single-file command;
* a **destination that vanishes** mid-run;
* (``-m slow``) a dask worker lost on every try (``KilledWorker``), and the issue's own case:
  52 real files, 33 MB, into a 20 MB file system.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import CORPUS_DIR, REPO, corpus_files, requires_corpus
from test_batch import (
    PYTHON,
    REPORT,
    SYNTHETIC,
    _alive,
    _children,
    comparable,
    make_tree,
    output_files,
    report_lines,
    temporaries,
    wait_for_lines,
)

import c3dfix.reading as reader_module
from c3dfix import batch as batch_module
from c3dfix.cli import main
from c3dfix.report_line import ReportLine
from c3dfix.report_page import render_page
from c3dfix.status import Status

ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EROFS, errno.EACCES)
QUIRK = SYNTHETIC / "point_count_mismatch.c3d"
ANALOG = SYNTHETIC / "analog_format_unsigned.c3d"  # points and analog channels: two CSVs
# a tiny archive: nested folders, a clean, a repaired and a salvaged file
TINY_TREE = {
    "a.c3d": "clean_intel_int.c3d",
    "sub/b.c3d": "header_first_frame_zero.c3d",
    "sub/deeper/c.c3d": "truncated.c3d",
}


# --- the fault injector --------------------------------------------------------------------


def _from_c3dfix() -> bool:
    """The call is c3dfix's (made by c3dfix itself, or by the standard library for it), not the
    test's or pytest's."""
    frame = sys._getframe(2)
    for _ in range(8):
        if frame is None:
            return False
        name = frame.f_globals.get("__name__", "")
        if name == "c3dfix" or name.startswith("c3dfix."):
            return True
        if name.startswith(("test_", "_pytest", "pytest")):
            return False
        frame = frame.f_back
    return False


class Faults:
    """Counts the calls that put c3dfix's outputs on disk, and fails the ``fail_at``-th one
    (1-based) with ``error``: a failing ``os.write`` first writes half of its bytes."""

    POINTS = (("os", "write"), ("os", "fsync"), ("os", "replace"), ("os", "mkdir"), ("tempfile", "mkstemp"))

    def __init__(self, monkeypatch, fail_at: int | None = None, error: int = errno.ENOSPC):
        self.fail_at, self.error = fail_at, error
        self.calls: list[str] = []
        self.failed: str | None = None
        modules = {"os": os, "tempfile": tempfile}
        for module, name in self.POINTS:
            monkeypatch.setattr(modules[module], name, self._wrap(name, getattr(modules[module], name)))

    def _wrap(self, name, real):
        def call(*args, **kwargs):
            if not _from_c3dfix():
                return real(*args, **kwargs)
            self.calls.append(name)
            if len(self.calls) != self.fail_at:
                return real(*args, **kwargs)
            self.failed = name
            if name == "write" and len(args[1]) > 1:
                real(args[0], memoryview(args[1]).cast("B")[: len(args[1]) // 2])
            raise OSError(self.error, os.strerror(self.error))

        return call


def count_calls(monkeypatch, run) -> list[str]:
    """The write points an undisturbed run of ``run()`` goes through, in order."""
    with monkeypatch.context() as patch:
        faults = Faults(patch)
        run()
    return faults.calls


def one_line(err: str) -> str:
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and ".c3dfix-" not in err, err
    return lines[0]


def leftovers(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob(".c3dfix-*") if p.is_file())


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


# --- every write point of the single-file commands ---------------------------------------------


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, Path]:
    """What the commands read: a file written with --compat (restore), a batch report (report),
    a folder of two files (corpus)."""
    root = tmp_path_factory.mktemp("inputs")
    assert main(["repair", str(QUIRK), "-o", str(root / "compat.c3d"), "--compat", "all"]) == 0
    make_tree(root / "tree", {"x.c3d": "clean_intel_int.c3d", "y.c3d": "point_count_mismatch.c3d"}, extra=False)
    assert main(["batch", str(root / "tree"), str(root / "batch"), "-j", "1"]) == 0
    return {"compat": root / "compat.c3d", "report": root / "batch" / REPORT, "tree": root / "tree"}


def _command(name: str, inputs: dict[str, Path], work: Path) -> tuple[list, list[Path], list[Path]]:
    """argv, the outputs (each given earlier contents, which a failure must leave), and the other
    paths a failure message may name (a folder made, a backup)."""
    out = work / "out"
    if name == "repair":
        return ["repair", QUIRK, "-o", out / "x.c3d"], [out / "x.c3d"], []
    if name == "convert":
        return ["convert", QUIRK, "-o", out / "x.c3d", "--processor", "dec"], [out / "x.c3d"], []
    if name == "repair --compat":
        return ["repair", QUIRK, "-o", out / "x.c3d", "--compat", "all"], [out / "x.c3d"], []
    if name == "repair --in-place":
        shutil.copyfile(QUIRK, out / "in.c3d")
        return ["repair", out / "in.c3d", "-o", out / "in.c3d", "--in-place"], [out / "in.c3d"], [out / "in.c3d.bak"]
    if name == "restore":
        return ["restore", inputs["compat"], "-o", out / "plain.c3d"], [out / "plain.c3d"], []
    if name == "export --csv":
        stem = ANALOG.stem
        csvs = [out / "csv" / f"{stem}-points.csv", out / "csv" / f"{stem}-analog.csv"]
        return ["export", ANALOG, "--csv", out / "csv"], csvs, [out / "csv"]
    if name == "export --npz":
        return ["export", ANALOG, "--npz", out / "x.npz"], [out / "x.npz"], []
    if name == "report":
        return ["report", inputs["report"], "-o", out / "page.html"], [out / "page.html"], []
    if name == "inspect --html":
        return ["inspect", QUIRK, "--html", out / "page.html"], [out / "page.html"], []
    if name == "corpus --update-baseline":
        baseline = out / "baseline.json"
        return ["corpus", inputs["tree"], "--update-baseline", "--baseline", baseline], [baseline], []
    raise AssertionError(name)


SINGLE_FILE_COMMANDS = (
    "repair",
    "convert",
    "repair --compat",
    "repair --in-place",
    "restore",
    "export --csv",
    "export --npz",
    "report",
    "inspect --html",
    "corpus --update-baseline",
)


@pytest.mark.parametrize("name", SINGLE_FILE_COMMANDS)
def test_every_write_point_of_a_command_fails_as_exit_5_and_leaves_nothing(tmp_path, capsys, monkeypatch, inputs, name):
    def fresh(work: Path) -> tuple[list, list[Path], list[Path], dict[Path, bytes]]:
        shutil.rmtree(work, ignore_errors=True)
        (work / "out" / "csv").mkdir(parents=True)
        argv, outputs, others = _command(name, inputs, work)
        before = {}
        for path in outputs:
            if not path.exists():
                path.write_bytes(b"previous contents")
            before[path] = path.read_bytes()
        return [str(a) for a in argv], outputs, others, before

    argv, outputs, _, _ = fresh(tmp_path / "reference")
    code = main(argv)
    assert code in (0, 4), capsys.readouterr()
    capsys.readouterr()
    written = {path.name: path.read_bytes() for path in outputs}
    calls = count_calls(monkeypatch, lambda: main(fresh(tmp_path / "count")[0]))
    capsys.readouterr()
    assert {"write", "fsync", "replace", "mkstemp"} <= set(calls), calls
    failures = 0
    for n in range(1, len(calls) + 1):
        error = ERRNOS[n % len(ERRNOS)]
        argv, outputs, others, before = fresh(tmp_path / "run")
        with monkeypatch.context() as patch:
            faults = Faults(patch, n, error)
            result = main(argv)
        out, err = capsys.readouterr()
        where = f"{name}: call {n} of {len(calls)} ({faults.failed}), {errno.errorcode[error]}"
        assert leftovers(tmp_path / "run") == [], where
        if result == code:  # the failure was absorbed (a folder that exists already): the output is whole
            assert err == "" and {p.name: p.read_bytes() for p in outputs} == written, where
            continue
        failures += 1
        assert result == 5, (where, out, err)
        line = one_line(err)
        assert line.endswith(f": {os.strerror(error)}"), (where, line)
        named = line.removeprefix("c3dfix: ").split(": cannot write", 1)[0]
        assert named in {str(p) for p in [*outputs, *others]}, (where, line)
        for path in outputs:  # nothing partial: the previous file (or the previous input) is untouched
            renamed = faults.failed == "replace" and path.read_bytes() == written[path.name]  # (the CSVs: one before)
            assert path.read_bytes() == before[path] or renamed, (where, path)
        for path in others:
            assert not path.is_file(), (where, path)
    assert failures >= len(calls) // 2, f"{name}: only {failures} of {len(calls)} faults were failures"


def test_a_failed_backup_names_the_backup(tmp_path, capsys, monkeypatch):
    source = tmp_path / "in.c3d"
    shutil.copyfile(QUIRK, source)
    real_replace = os.replace

    def refused(src, dst):  # the output is staged first; the backup's rename is the first one
        if str(dst).endswith(".bak"):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS))
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", refused)
    assert main(["repair", str(source), "-o", str(source), "--in-place"]) == 5
    assert one_line(capsys.readouterr().err) == f"c3dfix: {source}.bak: cannot write the backup: Read-only file system"
    assert source.read_bytes() == QUIRK.read_bytes() and sorted(p.name for p in tmp_path.iterdir()) == ["in.c3d"]


# --- every write point of a batch ------------------------------------------------------------


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> tuple[Path, Path, dict[str, dict], int]:
    """The tiny archive and an undisturbed batch of it: its folder, report lines and exit code."""
    root = tmp_path_factory.mktemp("tiny")
    src = make_tree(root / "src", TINY_TREE, extra=False)
    code = main(["batch", str(src), str(root / "ref"), "-j", "1"])
    assert code == 1  # truncated.c3d is salvaged
    return src, root / "ref", comparable(report_lines(root / "ref" / REPORT)), code


def check_true_and_whole(destination: Path, reference: Path, ref_lines: dict[str, dict]) -> None:
    """What a faulted batch leaves: no temporary, outputs whole (each the reference's bytes, and
    recorded), report lines whole and true (a file's status is its verdict, or unwritten)."""
    assert temporaries(destination) == []
    report = destination / REPORT
    lines: dict[str, dict] = {}
    if report.exists():
        raw = report.read_bytes()
        assert raw == b"" or raw.endswith(b"\n"), "a cut report line"
        for text in raw.decode().splitlines():
            line = json.loads(text)
            lines[line["path"]] = line  # the last line of a file counts
    for path, line in lines.items():
        if line["status"] == "unwritten":
            assert not line.get("done") and line["output_sha256"] is None, line
            assert ": cannot write: " in line["error"], line
        else:
            assert {**line, "seconds": None} == {**ref_lines[path], "seconds": None}, path
    for relative in output_files(destination):
        data = (destination / relative).read_bytes()
        assert data == (reference / relative).read_bytes(), relative
        assert lines[relative].get("done") and lines[relative]["output_sha256"] == sha256(data), relative


def resume_equals_reference(capsys, src: Path, destination: Path, reference: Path, ref_lines, code: int) -> None:
    assert main(["batch", str(src), str(destination), "-j", "1", "--resume"]) == code
    capsys.readouterr()
    assert comparable(report_lines(destination / REPORT)) == ref_lines
    assert output_files(destination) == output_files(reference)
    for relative in output_files(reference):
        assert (destination / relative).read_bytes() == (reference / relative).read_bytes(), relative
    assert temporaries(destination) == []


@pytest.mark.parametrize("group_seconds", [0, 60], ids=["a group per file", "one group"])
def test_every_write_point_of_a_batch_then_resume_equals_an_undisturbed_run(
    tmp_path, capsys, monkeypatch, tiny, group_seconds
):
    src, reference, ref_lines, code = tiny
    monkeypatch.setattr(batch_module, "GROUP_SECONDS", group_seconds)
    calls = count_calls(monkeypatch, lambda: main(["batch", str(src), str(tmp_path / "count"), "-j", "1"]))
    capsys.readouterr()
    assert {"write", "fsync", "replace", "mkstemp", "mkdir"} <= set(calls), calls
    failures = 0
    for n in range(1, len(calls) + 1):
        error = ERRNOS[n % len(ERRNOS)]
        destination = tmp_path / f"run{n}"
        with monkeypatch.context() as patch:
            faults = Faults(patch, n, error)
            result = main(["batch", str(src), str(destination), "-j", "1"])
        out, err = capsys.readouterr()
        where = f"call {n} of {len(calls)} ({faults.failed}), {errno.errorcode[error]}"
        if result != code:
            failures += 1
            assert result == 5, (where, out, err)
            line = one_line(err)
            assert line.startswith(f"c3dfix: {destination.resolve()}"), (where, line)
            assert f": cannot write: {os.strerror(error)}" in line, (where, line)
            if (destination / REPORT).exists():  # (else the batch stopped before it began)
                assert "; the batch stopped with " in line and "--resume" in line, (where, line)
        check_true_and_whole(destination, reference, ref_lines)
        resume_equals_reference(capsys, src, destination, reference, ref_lines, code)
        shutil.rmtree(destination)
    assert failures >= len(calls) // 2, f"only {failures} of {len(calls)} faults were failures"


def test_a_file_whose_output_fails_is_unwritten_never_done_and_the_batch_stops(tmp_path, capsys, monkeypatch, tiny):
    src, reference, ref_lines, code = tiny
    destination = tmp_path / "dst"
    real_mkstemp = tempfile.mkstemp
    refusals = []

    def full(*args, **kwargs):  # the second file's output: the disk is full
        refusals.append(1)
        if len(refusals) == 3:  # 1 the report, 2 the first file, 3 the second
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_mkstemp(*args, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", full)
    assert main(["batch", str(src), str(destination), "-j", "1"]) == 5
    monkeypatch.undo()
    out, err = capsys.readouterr()
    target = destination.resolve() / "sub/b.c3d"
    assert one_line(err) == (
        f"c3dfix: {target}: cannot write: No space left on device; the batch stopped with 1 of 3 files done: "
        "run it again with --resume once this is fixed"
    )
    lines = comparable(report_lines(destination / REPORT))
    assert lines["sub/b.c3d"]["status"] == "unwritten" and "done" not in lines["sub/b.c3d"]
    assert lines["sub/b.c3d"]["error"] == f"{target}: cannot write: No space left on device"
    assert lines["sub/b.c3d"]["sha256"] == ref_lines["sub/b.c3d"]["sha256"]  # what was read is still said
    assert "sub/deeper/c.c3d" not in lines  # the batch stopped
    # the summary says it, under its own status, and the page shows it
    assert "unwritten 1" in out and f"UNWRITTEN sub/b.c3d: {target}: cannot write: No space left on device" in out
    assert main(["report", str(destination / REPORT), "-o", str(tmp_path / "page.html")]) == 0
    page = (tmp_path / "page.html").read_text()
    assert 'data-status="unwritten" data-count="1"' in page and 'data-status="killed" data-count="0"' in page
    assert main(["batch", str(src), str(destination), "-j", "1", "--resume"]) == code
    assert "2 files processed, 1 skipped as already done" in capsys.readouterr().out
    resume_equals_reference(capsys, src, destination, reference, ref_lines, code)


def test_a_report_line_is_written_whole_or_not_at_all(tmp_path, capsys, monkeypatch, tiny):
    """The disk fills up in the middle of a report line: the report is cut back to its last whole
    line, the file is not recorded and its output not made visible."""
    src, reference, ref_lines, code = tiny
    destination = tmp_path / "dst"
    real_write = os.write
    report_writes = []

    def full(fd, data):
        if os.readlink(f"/proc/self/fd/{fd}").endswith(REPORT):
            report_writes.append(len(data))
            if len(report_writes) == 2:  # the second file's line
                real_write(fd, memoryview(data)[: len(data) // 2])
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(fd, data)

    if not Path("/proc/self/fd").exists():
        pytest.skip("needs /proc")
    monkeypatch.setattr(batch_module, "GROUP_SECONDS", 0)
    monkeypatch.setattr(os, "write", full)
    assert main(["batch", str(src), str(destination), "-j", "1"]) == 5
    monkeypatch.undo()
    err = one_line(capsys.readouterr().err)
    assert err.startswith(f"c3dfix: {destination.resolve() / REPORT}: cannot write: No space left on device;"), err
    assert [line["path"] for line in report_lines(destination / REPORT)] == ["a.c3d"]
    assert output_files(destination) == {"a.c3d"}
    check_true_and_whole(destination, reference, ref_lines)
    resume_equals_reference(capsys, src, destination, reference, ref_lines, code)


@pytest.mark.parametrize("cut_at", ["inside its path", "after its path", "before the newline"])
def test_resume_finds_a_cut_last_line_says_so_and_redoes_that_file(tmp_path, capsys, cut_at):
    tree = {"a.c3d": "clean_intel_int.c3d", "sujet é/essai é.c3d": "header_first_frame_zero.c3d"}
    src = make_tree(tmp_path / "src", tree, extra=False)
    destination = tmp_path / "dst"
    assert main(["batch", str(src), str(destination), "-j", "1"]) == 0
    capsys.readouterr()
    reference = comparable(report_lines(destination / REPORT))
    raw = (destination / REPORT).read_bytes()
    first, last = raw.splitlines(keepends=True)
    if json.loads(first)["path"] != "a.c3d":
        first, last = last, first
    name = json.dumps("sujet é/essai é.c3d").encode()  # as the report holds it: "sujet \\u00e9/..."
    cut = {
        "inside its path": last.index(name) + 9,  # inside the escape of the first é
        "after its path": last.index(name) + len(name) + 40,
        "before the newline": len(last) - 1,
    }[cut_at]
    (destination / REPORT).write_bytes(first + last[:cut])
    assert main(["batch", str(src), str(destination), "-j", "1", "--resume"]) == 0
    out = capsys.readouterr().out
    if cut_at == "before the newline":  # a whole line that lacks only its newline still counts
        assert "0 files processed, 2 skipped" in out and "cut short" not in out, out
    else:
        assert "1 file processed, 1 skipped as already done" in out, out
        said = "the report's last line was cut short (a run stopped while writing it) and is left out"
        assert said + ("; sujet é/essai é.c3d is done again" if cut_at != "inside its path" else "") in out, out
    assert comparable(report_lines(destination / REPORT)) == reference


# --- a real full disk (a small tmpfs) -----------------------------------------------------------


@contextlib.contextmanager
def small_disk(path: Path, size: str) -> Iterator[Path]:
    """A tmpfs of ``size`` mounted at ``path``, unmounted afterwards; skips the test where none
    can be mounted (not root, no permission, no mount command)."""
    path.mkdir(parents=True)
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root and mount(8)")
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True, text=True
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")
    try:
        yield path
    finally:
        if subprocess.run(["umount", str(path)], capture_output=True).returncode != 0:
            subprocess.run(["umount", "-l", str(path)], capture_output=True)


def grow(path: Path, size: str) -> None:
    subprocess.run(["mount", "-o", f"remount,size={size}", str(path)], check=True, capture_output=True)


def fill(path: Path) -> None:
    """Take what space is left on the file system of ``path``."""
    with open(path / "filler", "wb") as out, contextlib.suppress(OSError):
        while True:
            out.write(b"\0" * 65536)
            out.flush()


def batch_process(src: Path, destination: Path, *extra: str, timeout: int) -> subprocess.CompletedProcess:
    """``c3dfix batch SRC DST -j 2`` in a process of its own (the disk fills under it, or it is
    killed), its output captured."""
    argv = [PYTHON, "-m", "c3dfix", "batch", str(src), str(destination), "-j", "2", *extra]
    return subprocess.run(argv, capture_output=True, text=True, cwd=REPO, timeout=timeout)


@pytest.fixture(scope="module")
def synthetic_reference(tmp_path_factory) -> tuple[Path, dict[str, dict]]:
    root = tmp_path_factory.mktemp("synthetic")
    assert main(["batch", str(SYNTHETIC), str(root / "ref"), "-j", "1"]) == 1  # its truncated files are salvaged
    return root / "ref", comparable(report_lines(root / "ref" / REPORT))


def test_batch_onto_a_full_disk_then_resume_with_space(tmp_path, synthetic_reference):
    """The synthetic corpus (80 files, 1 MB of outputs) into 400 KB, with two workers."""
    reference, ref_lines = synthetic_reference
    with small_disk(tmp_path / "disk", "400k") as disk:
        destination = disk / "dst"
        run = batch_process(SYNTHETIC, destination, timeout=120)
        assert run.returncode == 5, run.stdout + run.stderr
        line = one_line(run.stderr)
        assert line.startswith(f"c3dfix: {destination}") and "cannot write: No space left on device" in line, line
        assert "unwritten" in run.stdout
        check_true_and_whole(destination, reference, ref_lines)
        grow(disk, "8m")
        resumed = batch_process(SYNTHETIC, destination, "--resume", timeout=120)
        assert resumed.returncode == 1, resumed.stderr  # salvaged files
        assert comparable(report_lines(destination / REPORT)) == ref_lines
        assert output_files(destination) == output_files(reference)
        for relative in output_files(reference):
            assert (destination / relative).read_bytes() == (reference / relative).read_bytes(), relative
        assert temporaries(destination) == []


@pytest.mark.parametrize("command", ["convert", "export --csv", "export --npz", "report"])
def test_single_file_commands_onto_a_full_disk(tmp_path, capsys, command, inputs):
    with small_disk(tmp_path / "disk", "64k") as disk:
        fill(disk)
        (disk / "filler").unlink()
        (disk / "csv").mkdir()
        fill(disk)
        argv, target = {
            "convert": (["convert", ANALOG, "-o", disk / "x.c3d", "--processor", "dec"], disk / "x.c3d"),
            "export --csv": (["export", ANALOG, "--csv", disk / "csv"], disk / "csv" / f"{ANALOG.stem}-points.csv"),
            "export --npz": (["export", ANALOG, "--npz", disk / "x.npz"], disk / "x.npz"),
            "report": (["report", inputs["report"], "-o", disk / "page.html"], disk / "page.html"),
        }[command]
        assert main([str(a) for a in argv]) == 5
        assert one_line(capsys.readouterr().err) == f"c3dfix: {target}: cannot write: No space left on device"
        assert sorted(p.name for p in disk.rglob("*")) == ["csv", "filler"]


@pytest.mark.slow
@requires_corpus
def test_the_issue_52_real_files_into_20_megabytes(tmp_path):
    """Issue 24 as reported: 52 real files (every other one under 3 MB: 31.5 MB) repaired into a
    20 MB file system with two workers, then resumed once there is space."""
    files = sorted(corpus_files(), key=lambda p: p.relative_to(CORPUS_DIR).as_posix())
    chosen, size = [], 0
    for path in files[::2]:
        if len(chosen) < 52 and path.stat().st_size < 3e6 and size + path.stat().st_size < 34e6:
            chosen.append(path)
            size += path.stat().st_size
    assert len(chosen) == 52 and size > 30e6, (len(chosen), size)
    src = tmp_path / "src"
    for path in chosen:
        (src / path.relative_to(CORPUS_DIR)).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, src / path.relative_to(CORPUS_DIR))
    assert main(["batch", str(src), str(tmp_path / "ref"), "-j", "2"]) in (0, 1)
    ref_lines = comparable(report_lines(tmp_path / "ref" / REPORT))
    with small_disk(tmp_path / "disk", "20m") as disk:
        destination = disk / "dst"
        run = batch_process(src, destination, timeout=600)
        assert run.returncode == 5, run.stdout + run.stderr
        assert "cannot write: No space left on device" in one_line(run.stderr)
        assert "unwritten" in run.stdout and "unreadable 0" in run.stdout
        check_true_and_whole(destination, tmp_path / "ref", ref_lines)
        grow(disk, "200m")
        resumed = batch_process(src, destination, "--resume", timeout=600)
        assert resumed.returncode in (0, 1), resumed.stderr
        assert comparable(report_lines(destination / REPORT)) == ref_lines
        for relative in output_files(tmp_path / "ref"):
            assert (destination / relative).read_bytes() == (tmp_path / "ref" / relative).read_bytes(), relative
        assert temporaries(destination) == []


# --- killed workers ---------------------------------------------------------------------------

POISON = r"""
import os, signal, sys
MAIN = os.getpid()
import c3dfix.batch
real_read = c3dfix.batch.read
def read(path, *args, **kwargs):  # the file kills any worker that reads it, as one too big for memory does
    if os.getpid() != MAIN and str(path).endswith(os.environ["POISON"]):
        os.kill(os.getpid(), signal.SIGKILL)
    return real_read(path, *args, **kwargs)
c3dfix.batch.read = read
from c3dfix.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_a_file_that_kills_its_worker_is_reported_killed_and_the_batch_goes_on(tmp_path, capsys):
    tree = {f"{k}/{name}": name for k in range(3) for name in ("clean_intel_int.c3d", "header_first_frame_zero.c3d")}
    src = make_tree(tmp_path / "src", tree, extra=False)
    assert main(["batch", str(src), str(tmp_path / "ref"), "-j", "1"]) == 0
    ref_lines = comparable(report_lines(tmp_path / "ref" / REPORT))
    destination = tmp_path / "dst"
    poisoned = "1/header_first_frame_zero.c3d"
    run = subprocess.run(
        [PYTHON, "-c", POISON, "batch", str(src), str(destination), "-j", "2"],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
        env=dict(os.environ, POISON=poisoned),
    )
    assert run.returncode == 1 and run.stderr == "", run.stdout + run.stderr
    assert "killed 1" in run.stdout
    said = (
        "its worker process was killed by SIGKILL (as the kernel's out-of-memory killer does); a resume does it again"
    )
    assert f"KILLED {poisoned}: {said}" in run.stdout, run.stdout
    lines = comparable(report_lines(destination / REPORT))
    assert lines[poisoned]["status"] == "killed" and "done" not in lines[poisoned]
    others = {path: line for path, line in ref_lines.items() if path != poisoned}
    assert {path: line for path, line in lines.items() if path != poisoned} == others
    assert output_files(destination) == set(tree) - {poisoned} and temporaries(destination) == []
    assert main(["batch", str(src), str(destination), "-j", "2", "--resume"]) == 0
    assert "1 file processed, 5 skipped as already done" in capsys.readouterr().out
    assert comparable(report_lines(destination / REPORT)) == ref_lines
    for relative in tree:
        assert (destination / relative).read_bytes() == (tmp_path / "ref" / relative).read_bytes()


@pytest.fixture(scope="module")
def archive(tmp_path_factory) -> tuple[Path, dict[str, dict]]:
    """4 copies of the synthetic corpus (320 files) and an undisturbed batch of it."""
    root = tmp_path_factory.mktemp("archive")
    for k in range(4):
        shutil.copytree(SYNTHETIC, root / "src" / f"copy{k}", ignore=shutil.ignore_patterns("*.json"))
    assert main(["batch", str(root / "src"), str(root / "ref"), "-j", "2"]) == 1  # salvaged files
    return root / "src", comparable(report_lines(root / "ref" / REPORT))


def start(*argv: object) -> subprocess.Popen:
    return subprocess.Popen(
        [PYTHON, "-m", "c3dfix", *map(str, argv)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
        start_new_session=True,
    )


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_a_worker_killed_mid_run_costs_nothing(tmp_path, archive):
    """SIGKILL of one pool worker (the kernel's out-of-memory killer) in the middle of a run: the
    pool breaks, the files it held are done again, and the batch ends as an undisturbed one."""
    src, ref_lines = archive
    destination = tmp_path / "dst"
    process = start("batch", src, destination, "-j", "2")
    try:
        wait_for_lines(destination / REPORT, process, 20)
        command = Path(f"/proc/{process.pid}/cmdline").read_bytes()
        workers = [pid for pid in _children(process.pid) if Path(f"/proc/{pid}/cmdline").read_bytes() == command]
        assert workers, "no worker processes seen"  # (forked: the batch's command line, not a helper's)
        os.kill(workers[0], signal.SIGKILL)
        out, err = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
    assert process.returncode == 1 and err == "", out + err  # (salvaged files, as undisturbed)
    assert "killed 0" in out
    assert comparable(report_lines(destination / REPORT)) == ref_lines
    assert temporaries(destination) == []


# --- sources that change or disappear --------------------------------------------------------


def test_a_source_changed_while_it_is_read_is_read_again(tmp_path, capsys, monkeypatch):
    """Memory-mapped (as a file over WHOLE_READ_BYTES is), the reading sees a change made while
    it runs: the hashes before and after differ, and the file is read again."""
    monkeypatch.setattr(reader_module, "WHOLE_READ_BYTES", 0)
    src = make_tree(tmp_path / "src", {"a.c3d": "clean_intel_int.c3d", "b.c3d": "clean_intel_float.c3d"}, extra=False)
    new = (SYNTHETIC / "header_first_frame_zero.c3d").read_bytes()
    real_repair = batch_module.repair
    changes = []

    def rewritten_meanwhile(source, *args, **kwargs):  # another program writes the file in place
        if source.source.endswith("a.c3d") and not changes:
            changes.append(1)
            with open(src / "a.c3d", "r+b") as handle:
                handle.write(new[:512])  # (memory-mapped: the reading sees it)
        return real_repair(source, *args, **kwargs)

    monkeypatch.setattr(batch_module, "repair", rewritten_meanwhile)
    destination = tmp_path / "dst"
    assert main(["batch", str(src), str(destination), "-j", "1"]) in (0, 1)
    monkeypatch.undo()
    capsys.readouterr()
    final = (src / "a.c3d").read_bytes()
    line = comparable(report_lines(destination / REPORT))["a.c3d"]
    assert changes and line["sha256"] == sha256(final), "the recorded sha256 is not that of the bytes repaired"
    reference = tmp_path / "ref"
    main(["batch", str(src), str(reference), "-j", "1"])
    capsys.readouterr()
    assert (destination / "a.c3d").read_bytes() == (reference / "a.c3d").read_bytes()
    assert comparable(report_lines(destination / REPORT)) == comparable(report_lines(reference / REPORT))


def test_a_source_that_keeps_changing_is_never_done(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(reader_module, "WHOLE_READ_BYTES", 0)  # mapped: the reading sees every change
    src = make_tree(tmp_path / "src", {"a.c3d": "clean_intel_int.c3d", "b.c3d": "clean_intel_float.c3d"}, extra=False)
    real_repair = batch_module.repair

    changes = []

    def still_being_written(source, *args, **kwargs):
        if source.source.endswith("a.c3d"):
            changes.append(1)
            with open(src / "a.c3d", "r+b") as handle:  # another program still writing it, in place
                handle.seek(-1, os.SEEK_END)
                handle.write(bytes([len(changes)]))
        return real_repair(source, *args, **kwargs)

    monkeypatch.setattr(batch_module, "repair", still_being_written)
    destination = tmp_path / "dst"
    assert main(["batch", str(src), str(destination), "-j", "1"]) == 1
    monkeypatch.undo()
    out = capsys.readouterr().out
    said = "it changed while it was read, 3 times: is it still being written?"
    assert f"UNREADABLE a.c3d: {said}" in out
    line = comparable(report_lines(destination / REPORT))["a.c3d"]
    assert line["status"] == "unreadable" and line["sha256"] is None and "done" not in line
    assert output_files(destination) == {"b.c3d"} and temporaries(destination) == []
    assert main(["batch", str(src), str(destination), "-j", "1", "--resume"]) == 0
    assert "1 file processed, 1 skipped" in capsys.readouterr().out
    assert comparable(report_lines(destination / REPORT))["a.c3d"]["sha256"] == sha256((src / "a.c3d").read_bytes())


def test_a_source_read_in_one_call_and_changed_afterwards_records_the_bytes_repaired(tmp_path, capsys, monkeypatch):
    """Read in one call (a file up to WHOLE_READ_BYTES), the repair works on the bytes read: a
    change made while it runs does not reach it, and the line records those bytes, so that a
    resume sees the file changed and does it again."""
    src = make_tree(tmp_path / "src", {"a.c3d": "clean_intel_int.c3d"}, extra=False)
    old = (src / "a.c3d").read_bytes()
    new = (SYNTHETIC / "header_first_frame_zero.c3d").read_bytes()
    real_repair = batch_module.repair

    def rewritten_meanwhile(source, *args, **kwargs):
        with open(src / "a.c3d", "r+b") as handle:
            handle.write(new[:512])
        return real_repair(source, *args, **kwargs)

    monkeypatch.setattr(batch_module, "repair", rewritten_meanwhile)
    destination = tmp_path / "dst"
    assert main(["batch", str(src), str(destination), "-j", "1"]) in (0, 1)
    monkeypatch.undo()
    line = comparable(report_lines(destination / REPORT))["a.c3d"]
    assert line["sha256"] == sha256(old) != sha256((src / "a.c3d").read_bytes())
    reference = tmp_path / "ref"
    (tmp_path / "ref-src").mkdir()
    (tmp_path / "ref-src" / "a.c3d").write_bytes(old)
    main(["batch", str(tmp_path / "ref-src"), str(reference), "-j", "1"])
    assert (destination / "a.c3d").read_bytes() == (reference / "a.c3d").read_bytes()
    capsys.readouterr()
    assert main(["batch", str(src), str(destination), "-j", "1", "--resume"]) in (0, 1)
    assert "1 file processed, 0 skipped" in capsys.readouterr().out


def test_a_source_that_grows_while_it_is_read_records_the_bytes_repaired(tmp_path, capsys, monkeypatch):
    """Appended to (a capture still recording): the reading holds the bytes it began with (read or mapped),
    and its line their sha256 and size; a resume sees the longer file and does it again."""
    src = make_tree(tmp_path / "src", {"a.c3d": "clean_intel_int.c3d"}, extra=False)
    old = (src / "a.c3d").read_bytes()
    real_repair = batch_module.repair

    def appended_meanwhile(source, *args, **kwargs):
        with open(src / "a.c3d", "ab") as handle:
            handle.write(b"\0" * 512)
        return real_repair(source, *args, **kwargs)

    monkeypatch.setattr(batch_module, "repair", appended_meanwhile)
    destination = tmp_path / "dst"
    assert main(["batch", str(src), str(destination), "-j", "1"]) == 0
    monkeypatch.undo()
    line = comparable(report_lines(destination / REPORT))["a.c3d"]
    assert (line["sha256"], line["size"]) == (sha256(old), len(old))
    assert main(["batch", str(src), str(destination), "-j", "1", "--resume"]) == 0
    assert "1 file processed, 0 skipped" in capsys.readouterr().out
    assert comparable(report_lines(destination / REPORT))["a.c3d"]["size"] == len(old) + 512


def test_a_source_replaced_while_it_is_read_records_the_bytes_repaired(tmp_path, capsys, monkeypatch):
    """Renamed over (as most programs save): the reading keeps the old file's bytes, and its line
    says so (their sha256), so a resume sees the new bytes and does the file again."""
    src = make_tree(tmp_path / "src", {"a.c3d": "clean_intel_int.c3d"}, extra=False)
    old = (src / "a.c3d").read_bytes()
    real_repair = batch_module.repair

    def saved_meanwhile(source, *args, **kwargs):
        if not (tmp_path / "saved").exists():
            (tmp_path / "saved").write_bytes(b"")
            (tmp_path / "new.c3d").write_bytes((SYNTHETIC / "header_first_frame_zero.c3d").read_bytes())
            os.rename(tmp_path / "new.c3d", src / "a.c3d")
        return real_repair(source, *args, **kwargs)

    monkeypatch.setattr(batch_module, "repair", saved_meanwhile)
    destination = tmp_path / "dst"
    assert main(["batch", str(src), str(destination), "-j", "1"]) == 0
    monkeypatch.undo()
    assert comparable(report_lines(destination / REPORT))["a.c3d"]["sha256"] == sha256(old)
    assert main(["batch", str(src), str(destination), "-j", "1", "--resume"]) == 0
    assert "1 file processed, 0 skipped" in capsys.readouterr().out
    line = comparable(report_lines(destination / REPORT))["a.c3d"]
    assert line["sha256"] == sha256((src / "a.c3d").read_bytes()) != sha256(old)


def test_a_source_that_disappears_is_one_line_and_never_done(tmp_path, capsys, monkeypatch, tiny):
    src = make_tree(tmp_path / "src", TINY_TREE, extra=False)
    real_hash = batch_module._hash_file

    def removed_meanwhile(path):
        if str(path).endswith("sub/b.c3d") and Path(path).exists():
            os.unlink(path)
        return real_hash(path)

    monkeypatch.setattr(batch_module, "_hash_file", removed_meanwhile)
    destination = tmp_path / "dst"
    assert main(["batch", str(src), str(destination), "-j", "1"]) == 1
    monkeypatch.undo()
    out, err = capsys.readouterr()
    said = "it disappeared after the batch listed it (FileNotFoundError: No such file or directory)"
    assert f"UNREADABLE sub/b.c3d: {said}" in out and err == ""
    line = comparable(report_lines(destination / REPORT))["sub/b.c3d"]
    assert line["status"] == "unreadable" and "done" not in line and line["error"] == said
    assert output_files(destination) == {"a.c3d", "sub/deeper/c.c3d"}
    # gone for good: a resume has nothing to do and the report no longer lists it
    assert main(["batch", str(src), str(destination), "-j", "1", "--resume"]) == 1
    assert "0 files processed, 2 skipped" in capsys.readouterr().out
    assert sorted(comparable(report_lines(destination / REPORT))) == ["a.c3d", "sub/deeper/c.c3d"]
    # back again: a resume does it
    shutil.copyfile(SYNTHETIC / TINY_TREE["sub/b.c3d"], src / "sub/b.c3d")
    assert main(["batch", str(src), str(destination), "-j", "1", "--resume"]) == 1
    assert "1 file processed, 2 skipped" in capsys.readouterr().out
    assert comparable(report_lines(destination / REPORT)) == tiny[2]


TRUNCATE = r"""
import os, sys
MAIN = os.getpid()
import c3dfix.batch
import c3dfix.reading
c3dfix.reading.WHOLE_READ_BYTES = 0  # every file memory-mapped, as a big one is
real_repair = c3dfix.batch.repair
def repair(source, *args, **kwargs):  # another program cuts the file short while a worker reads it
    if os.getpid() != MAIN and source.source.endswith("big.c3d") and not os.path.exists(os.environ["ONCE"]):
        open(os.environ["ONCE"], "w").close()
        os.truncate(source.source, 4096)
    return real_repair(source, *args, **kwargs)
c3dfix.batch.repair = repair
from c3dfix.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_a_source_truncated_while_a_worker_reads_it_is_done_from_what_is_left(tmp_path, capsys):
    """The memory map of a file cut short faults (SIGBUS): the worker dies, and the file is done
    again, in a process of its own, from the bytes it still has (a file read in one call, up to
    WHOLE_READ_BYTES, has its bytes already: see the test of a source changed afterwards)."""
    src = make_tree(tmp_path / "src", {"a.c3d": "clean_intel_int.c3d", "big.c3d": "long_frames.c3d"}, extra=False)
    destination = tmp_path / "dst"
    run = subprocess.run(
        [PYTHON, "-c", TRUNCATE, "batch", str(src), str(destination), "-j", "2"],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
        env=dict(os.environ, ONCE=str(tmp_path / "once")),
    )
    assert (tmp_path / "once").exists() and run.stderr == "", run.stderr
    assert run.returncode == 1, run.stdout  # what is left is an incomplete source: salvaged
    line = comparable(report_lines(destination / REPORT))["big.c3d"]
    assert line["status"] == "salvaged" and line["size"] == 4096
    assert line["sha256"] == sha256((src / "big.c3d").read_bytes()) and line["done"]
    assert temporaries(destination) == []


# --- a destination that vanishes ---------------------------------------------------------------


def test_a_destination_removed_mid_run_stops_the_batch_with_exit_5(tmp_path, capsys, monkeypatch, tiny):
    src, reference, ref_lines, code = tiny
    destination = tmp_path / "dst"
    removed = []
    monkeypatch.setattr(batch_module, "GROUP_SECONDS", 0)  # a group per file: DST goes after the first

    def remove_destination(line: ReportLine) -> None:
        if not removed:
            removed.append(line.path)
            shutil.rmtree(destination)

    with pytest.raises(batch_module.OutputError) as stopped:
        batch_module.run_batch(src, destination, jobs=1, on_line=remove_destination, progress=False)
    message = str(stopped.value)
    # the next output cannot be staged, and the report holding its line is gone too: either is named
    assert message.startswith(str(destination.resolve())), message
    assert ": cannot write: No such file or directory;" in message or (
        message.startswith(f"{destination.resolve() / REPORT}: cannot write: it was removed while the batch ran;")
    ), message
    assert "--resume" in message and temporaries(destination) == []
    assert main(["batch", str(src), str(destination), "-j", "1", "--resume"]) == code
    capsys.readouterr()
    resume_equals_reference(capsys, src, destination, reference, ref_lines, code)


# --- SIGTERM --------------------------------------------------------------------------------


@pytest.mark.parametrize("whom", ["the batch", "its process group"])
def test_sigterm_stops_a_batch_as_ctrl_c_does(tmp_path, archive, whom):
    src, ref_lines = archive
    destination = tmp_path / "dst"
    process = start("batch", src, destination, "-j", "2")
    try:
        wait_for_lines(destination / REPORT, process, 20)
        if whom == "the batch":
            os.kill(process.pid, signal.SIGTERM)
        else:
            os.killpg(process.pid, signal.SIGTERM)
        _out, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
    if process.returncode == 1:  # it finished first
        pytest.skip("the batch ended before the signal arrived")
    assert process.returncode == 130, err
    assert err.splitlines() == ["c3dfix: batch interrupted; run again with --resume to finish it"], err
    assert temporaries(destination) == []
    lines = comparable(report_lines(destination / REPORT))
    assert set(lines) < set(ref_lines)
    assert output_files(destination) <= {p for p, line in lines.items() if line["output_sha256"]}
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and any(map(_alive, _children(process.pid))):
        time.sleep(0.05)
    resumed = batch_process(src, destination, "--resume", timeout=120)
    assert resumed.returncode == 1, resumed.stderr
    assert comparable(report_lines(destination / REPORT)) == ref_lines


def test_sigterm_stops_a_single_file_command_cleanly(tmp_path, capsys, monkeypatch):
    import c3dfix.cli as cli_module

    real_repair = cli_module.repair

    def terminated(*args, **kwargs):  # a service manager stops the job while the output is written
        outcome = real_repair(*args, **kwargs)
        os.kill(os.getpid(), signal.SIGTERM)
        return outcome

    monkeypatch.setattr(cli_module, "repair", terminated)
    out = tmp_path / "x.c3d"
    assert main(["repair", str(QUIRK), "-o", str(out)]) == 130
    assert one_line(capsys.readouterr().err) == "c3dfix repair: interrupted; nothing partial was written"
    assert list(tmp_path.iterdir()) == []
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # as it was before the command


# --- the status and where it shows ----------------------------------------------------------------


def test_the_fault_statuses_are_no_verdict_never_done_and_counted_everywhere():
    assert not Status.UNWRITTEN.judged and not Status.KILLED.judged
    assert all(status.judged for status in Status if status not in (Status.UNWRITTEN, Status.KILLED))
    assert Status.UNWRITTEN.failed and Status.KILLED.failed and not Status.UNWRITTEN.written
    lines = [
        ReportLine("a.c3d", status=Status.CLEAN, done=True),
        ReportLine("b.c3d", status=Status.UNWRITTEN, error="DST/b.c3d: cannot write: No space left on device"),
        ReportLine("c.c3d", status=Status.KILLED, error="its worker process was killed by SIGKILL"),
    ]
    summary = batch_module.Summary(lines=lines)
    table = summary.table()
    assert "clean 1  repaired 0  salvaged 0  refused 0  unreadable 0  unwritten 1  killed 1" in table
    assert "UNWRITTEN b.c3d: DST/b.c3d: cannot write" in table and "KILLED c.c3d: its worker" in table
    page = render_page(lines, "faults")
    assert 'data-status="unwritten" data-count="1"' in page and 'data-status="killed" data-count="1"' in page
    done = ReportLine("d.c3d", status=Status.UNWRITTEN, done=True)  # (no c3dfix writes this)
    assert not batch_module.still_done(done, Path("/"), Path("/"), batch_module.Options())


# --- dask -------------------------------------------------------------------------------------

DASK_POISON = """
import os, signal
import c3dfix.batch
if not getattr(c3dfix.batch, "poisoned", False):
    c3dfix.batch.poisoned = True
    real_read = c3dfix.batch.read
    def read(path, *args, **kwargs):
        if str(path).endswith(os.environ["POISON"]):
            os.kill(os.getpid(), signal.SIGKILL)
        return real_read(path, *args, **kwargs)
    c3dfix.batch.read = read
"""


@pytest.mark.slow
def test_a_dask_worker_lost_on_every_try_is_reported_killed(tmp_path, capsys, monkeypatch):
    """A LocalCluster of worker processes (their nanny restarts each one that dies): dask runs a
    task again on another worker when its worker is lost, and gives up after the scheduler's
    allowed-failures (``KilledWorker``); the file is then ``killed`` and the batch goes on."""
    distributed = pytest.importorskip("dask.distributed")
    (tmp_path / "poison_preload.py").write_text(DASK_POISON)
    monkeypatch.setenv("POISON", "b.c3d")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    src = make_tree(tmp_path / "src", {"a.c3d": "clean_intel_int.c3d", "b.c3d": "clean_intel_float.c3d"}, extra=False)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", preload=["poison_preload"]
    ) as cluster:
        code = main(
            ["batch", str(src), str(tmp_path / "dst"), "--executor", "dask", "--scheduler", cluster.scheduler_address]
        )
    out = capsys.readouterr().out
    assert code == 1 and "killed 1" in out, out
    assert "KILLED b.c3d: its dask worker was lost (KilledWorker: " in out
    lines = comparable(report_lines(tmp_path / "dst" / REPORT))
    assert lines["b.c3d"]["status"] == "killed" and "done" not in lines["b.c3d"]
    assert lines["a.c3d"]["status"] == "clean" and output_files(tmp_path / "dst") == {"a.c3d"}
