"""`c3dfix batch SRC DST`: batch repair of an archive (c3dfix/batch.py and its CLI).

What is checked, against expectations computed independently of the batch runner (the
single-file :func:`c3dfix.repair.repair` pipeline, hashes and ``os.stat`` of the files):

* the walk (recursive, ``.c3d`` in any case, other files ignored) and the mirrored tree;
* every option: -j/--jobs, --processor, --ids, --report, --resume, --dry-run, --fail-fast,
  --executor dask --scheduler (against a ``dask.distributed.LocalCluster``);
* sources opened read-only and never modified (sha256 and mtime before/after);
* atomic writes (temporary file in DST, fsynced, renamed) and what an interrupted batch leaves:
  Ctrl-C, an exception in the middle of a write, SIGKILL before and after a rename, SIGKILL of
  a running ``python -m c3dfix batch`` followed by ``--resume`` (every file processed exactly
  once, outputs byte-identical to a batch that was never killed, no ``.c3dfix-*.tmp`` left);
* unreadable and refused inputs are reported and the batch goes on;
* the JSON-lines report (one line per file, every field) and the summary table;
* progress bar only on a terminal;
* the real corpus (../shared/corpus/real, skipped when absent) repairs completely with -j 2;
* throughput (``-m slow``): 2 workers >= 1.7x one worker on the real corpus, and 10,000 tiny
  files at several hundred files per second per core.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import json
import os
import re
import select
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from conftest import CORPUS_DIR, REPO, corpus_files, requires_corpus

from c3dfix import batch as batch_module
from c3dfix.cli import main
from c3dfix.codecs import Processor
from c3dfix.diff import diff
from c3dfix.options import WriteOptions
from c3dfix.reading import read
from c3dfix.repair import repair

SYNTHETIC = REPO / "corpus"
PYTHON = sys.executable
REPORT = "c3dfix-report.jsonl"
LINE_KEYS = {
    "path",
    "size",
    "sha256",
    "output_sha256",
    "status",
    "findings",
    "verdict",
    "seconds",
    "error",
    "options",
    "detail",
}

# A small archive: nested folders, every case of the extension, files that are not C3D.
SMALL_TREE = {
    "clean_intel_int.c3d": "clean_intel_int.c3d",
    "a/clean_dec_float.c3d": "clean_dec_float.c3d",
    "a/HEADER_FIRST_FRAME_ZERO.C3D": "header_first_frame_zero.c3d",
    "a/b/frames_off_by_one.c3D": "frames_off_by_one.c3d",
    "a/b/c/duplicate_group_name_out_of_order.C3d": "duplicate_group_name_out_of_order.c3d",
    "a/b/c/trailing_bytes.c3d": "trailing_bytes.c3d",
    "nan/nan_coordinates.c3d": "nan_coordinates.c3d",
    "nan/point_count_mismatch.c3d": "point_count_mismatch.c3d",
    "z/groups_out_of_order.c3d": "groups_out_of_order.c3d",
    "z/clean_mips_float.c3d": "clean_mips_float.c3d",
    "sujet é/essai 01 (gauche).c3d": "analog_format_unsigned.c3d",
}
# the real files that hold less than they declare (SOURCE_TRUNCATED): batch calls them salvaged
INCOMPLETE_REAL = {
    "pyomeca__ezc3d-testFiles/Optotrak.c3d",
    "ggustin93__emg-c3d-analyzer/Ghostly_Emg_20240304_10-05-56-0883.c3d",
}
NOT_C3D = {
    "notes.txt": b"not a c3d",
    "a/archive.c3d.bak": b"backup",
    "a/b/c3d": b"no extension",
    "z/readme.c3dx": b"other extension",
}


# --- helpers -------------------------------------------------------------------------------


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def make_tree(root: Path, tree: dict[str, str] = SMALL_TREE, extra: bool = True) -> Path:
    for relative, name in tree.items():
        (root / relative).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(SYNTHETIC / name, root / relative)
    if extra:
        for relative, data in NOT_C3D.items():
            (root / relative).parent.mkdir(parents=True, exist_ok=True)
            (root / relative).write_bytes(data)
    return root


def add_bad_inputs(root: Path) -> dict[str, str]:
    """Inputs that cannot be read; the names sort first so a batch meets them before good files."""
    header_zero = bytearray((SYNTHETIC / "clean_intel_int.c3d").read_bytes())
    header_zero[1] = 0x00  # key byte not 0x50
    (root / "000_key_byte.c3d").write_bytes(bytes(header_zero))
    (root / "001_short.C3D").write_bytes(b"\x02\x50" + b"\0" * 98)
    (root / "002_empty.c3d").write_bytes(b"")
    return {
        "000_key_byte.c3d": "key byte",
        "001_short.C3D": "shorter than the 512-byte header",
        "002_empty.c3d": "shorter than the 512-byte header",
    }


def tree_state(root: Path) -> dict[str, tuple]:
    """(sha256, mtime_ns, size, mode) of every file under root (symlinks by their own stat)."""
    state = {}
    for path in sorted(root.rglob("*")):
        info = path.lstat()
        if path.is_symlink():
            state[path.relative_to(root).as_posix()] = ("symlink", os.readlink(path), info.st_mtime_ns)
        elif path.is_file():
            state[path.relative_to(root).as_posix()] = (
                sha256(path.read_bytes()),
                info.st_mtime_ns,
                info.st_size,
                info.st_mode,
            )
    return state


def c3d_inputs(root: Path) -> list[str]:
    return sorted(
        p.relative_to(root).as_posix()
        for p in root.rglob("*")
        if p.suffix.lower() == ".c3d" and (p.is_file() or p.is_symlink())
    )


def output_files(destination: Path) -> set[str]:
    return {
        p.relative_to(destination).as_posix()
        for p in destination.rglob("*")
        if p.is_file() and p.name != REPORT and not p.name.startswith(".c3dfix-")
    }


def temporaries(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob(".c3dfix-*.tmp"))


def expected_output(path: Path, processor: str = "intel", ids: str = "sequential") -> bytes:
    outcome = repair(read(path), WriteOptions(Processor.from_name(processor), ids=ids))
    assert outcome.output is not None, outcome.reason
    return outcome.output


def report_lines(path: Path) -> list[dict]:
    return [json.loads(text) for text in path.read_text(encoding="utf-8").splitlines()]


def comparable(lines: list[dict]) -> dict[str, dict]:
    """Report lines by path, without the timing (the only field that may differ between runs)."""
    out = {}
    for line in lines:
        assert line["path"] not in out, f"two report lines for {line['path']}"
        out[line["path"]] = {k: v for k, v in line.items() if k != "seconds"}
    return out


def cli(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def cli_subprocess(*argv, timeout: float = 120, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(
        [PYTHON, "-m", "c3dfix", *map(str, argv)], capture_output=True, text=True, timeout=timeout, cwd=REPO, **kwargs
    )


def summary_counts(stdout: str) -> dict[str, int]:
    match = re.search(r"clean (\d+)\s+repaired (\d+)\s+salvaged (\d+)\s+refused (\d+)\s+unreadable (\d+)", stdout)
    assert match, stdout
    return dict(zip(("clean", "repaired", "salvaged", "refused", "unreadable"), map(int, match.groups())))


def processed_skipped(stdout: str) -> tuple[int, int]:
    match = re.search(r"(\d+) files? processed, (\d+) skipped as already done", stdout)
    assert match, stdout
    return int(match.group(1)), int(match.group(2))


def complete_lines(report: Path) -> list[dict]:
    """Lines of a report that may end in a line cut by a kill."""
    out = []
    for text in report.read_text(encoding="utf-8").splitlines():
        with contextlib.suppress(json.JSONDecodeError):
            out.append(json.loads(text))
    return out


@pytest.fixture(scope="module")
def small_src(tmp_path_factory) -> Path:
    return make_tree(tmp_path_factory.mktemp("small") / "src")


@pytest.fixture(scope="module")
def small_expected(small_src) -> dict[str, bytes]:
    return {relative: expected_output(small_src / relative) for relative in SMALL_TREE}


@pytest.fixture(scope="module")
def reference(tmp_path_factory, small_src) -> tuple[Path, dict[str, dict]]:
    """A plain -j 1 batch of the small tree, never interrupted."""
    destination = tmp_path_factory.mktemp("reference") / "dst"
    assert main(["batch", str(small_src), str(destination), "-j", "1"]) == 0
    return destination, comparable(report_lines(destination / REPORT))


# --- the walk, the outputs, the report -----------------------------------------------------


def test_batch_mirrors_tree_with_repaired_files(tmp_path, capsys, small_src, small_expected):
    before = tree_state(small_src)
    destination = tmp_path / "out"
    code, out, err = cli(capsys, "batch", small_src, destination, "-j", "1")
    assert code == 0, out + err
    assert err == ""
    # recursive, every case of the extension, nothing else, same relative paths
    assert output_files(destination) == set(SMALL_TREE)
    for relative, data in small_expected.items():
        assert (destination / relative).read_bytes() == data, relative
        # what `c3dfix repair` would write, and the diff harness accepts it
        assert diff(read(small_src / relative), data).equivalent
    assert tree_state(small_src) == before, "a source was modified"
    assert temporaries(destination) == []


def test_report_has_one_complete_line_per_file(small_src, reference):
    destination, lines = reference
    assert sorted(lines) == sorted(SMALL_TREE)
    for relative, line in lines.items():
        source = (small_src / relative).read_bytes()
        c3d = read(small_src / relative)
        assert set(line) | {"seconds"} >= LINE_KEYS, line
        assert line["size"] == len(source)
        assert line["sha256"] == sha256(source)
        assert line["output_sha256"] == sha256((destination / relative).read_bytes())
        assert line["findings"] == dict(Counter(f.code for f in c3d.findings))
        assert all(isinstance(v, int) and v > 0 for v in line["findings"].values())
        assert line["verdict"] == "equivalent"
        assert line["status"] == repair(c3d).status
        assert line["error"] is None
    assert {line["status"] for line in lines.values()} == {"clean", "repaired"}
    raw = report_lines(destination / REPORT)
    assert all(isinstance(line["seconds"], float) and 0 <= line["seconds"] < 60 for line in raw)


def test_summary_table(small_src, tmp_path, capsys):
    src = make_tree(tmp_path / "src")
    bad = add_bad_inputs(src)
    code, out, _ = cli(capsys, "batch", src, tmp_path / "out", "-j", "1")
    assert code == 1  # unreadable inputs make the batch fail ...
    lines = report_lines(tmp_path / "out" / REPORT)
    statuses = Counter(line["status"] for line in lines)
    assert summary_counts(out) == {
        s: statuses.get(s, 0) for s in ("clean", "repaired", "salvaged", "refused", "unreadable")
    }
    assert statuses["unreadable"] == len(bad)
    codes = Counter()
    for line in lines:
        codes.update(line["findings"])
    assert codes
    for code_name, count in codes.items():
        assert re.search(rf"^\s+{code_name}\s+{count}$", out, re.M), (code_name, count, out)
    total = sum(line["size"] or 0 for line in lines)
    assert f"{total / 1e6:.1f} MB" in out
    assert re.search(r"\d+(\.\d+)? files/s", out) and re.search(r"\d+(\.\d+)? MB/s", out)
    assert f"{len(lines)} files processed" in out
    for relative in bad:
        assert f"UNREADABLE {relative}:" in out


def test_unreadable_inputs_are_reported_and_the_batch_goes_on(tmp_path, capsys, small_expected):
    src = make_tree(tmp_path / "src")
    bad = add_bad_inputs(src)
    before = tree_state(src)
    destination = tmp_path / "out"
    code, out, err = cli(capsys, "batch", src, destination, "-j", "1")
    assert code == 1
    assert "Traceback" not in out + err
    lines = comparable(report_lines(destination / REPORT))
    assert sorted(lines) == c3d_inputs(src) == sorted([*SMALL_TREE, *bad])
    for relative, message in bad.items():
        line = lines[relative]
        assert line["status"] == "unreadable"
        assert message in line["error"], line
        assert line["output_sha256"] is None and line["verdict"] is None
        assert not (destination / relative).exists()
    # the files after the bad ones (in walk order) were all repaired
    assert output_files(destination) == set(SMALL_TREE)
    for relative, data in small_expected.items():
        assert (destination / relative).read_bytes() == data
    assert tree_state(src) == before


def test_an_input_that_cannot_be_opened_is_reported_and_the_batch_goes_on(tmp_path, capsys):
    src = make_tree(tmp_path / "src", extra=False)
    (src / "003_dangling.c3d").symlink_to(src / "does-not-exist")
    destination = tmp_path / "out"
    code, _out, err = cli(capsys, "batch", src, destination, "-j", "1")
    assert code == 1, (code, err)
    lines = comparable(report_lines(destination / REPORT))
    assert sorted(lines) == c3d_inputs(src)
    assert lines["003_dangling.c3d"]["status"] == "unreadable"
    assert output_files(destination) == set(SMALL_TREE)


def test_refused_file_is_reported_not_written(tmp_path, capsys, small_src):
    # NaN coordinates cannot be stored as VAX floats: with --processor dec the file is refused
    destination = tmp_path / "out"
    code, out, _ = cli(capsys, "batch", small_src, destination, "-j", "1", "--processor", "dec")
    assert code == 1
    lines = comparable(report_lines(destination / REPORT))
    refused = {p for p, line in lines.items() if line["status"] == "refused"}
    assert refused == {"nan/nan_coordinates.c3d"}
    line = lines["nan/nan_coordinates.c3d"]
    assert line["output_sha256"] is None and "VAX" in line["error"]
    assert line["sha256"] == sha256((small_src / "nan/nan_coordinates.c3d").read_bytes())
    assert not (destination / "nan/nan_coordinates.c3d").exists()
    assert output_files(destination) == set(SMALL_TREE) - refused
    assert summary_counts(out)["refused"] == 1
    assert "REFUSED nan/nan_coordinates.c3d:" in out


def test_an_internal_error_on_one_file_does_not_stop_the_batch(
    tmp_path, capsys, small_src, small_expected, monkeypatch
):
    real_repair = batch_module.repair

    def flaky_repair(source, *args, **kwargs):
        if source.source.endswith("frames_off_by_one.c3D"):
            raise IndexError("simulated bug")
        return real_repair(source, *args, **kwargs)

    real_read = batch_module.read

    def denied_read(path, *args, **kwargs):
        if str(path).endswith("trailing_bytes.c3d"):
            raise PermissionError(13, "Permission denied", str(path))
        return real_read(path, *args, **kwargs)

    monkeypatch.setattr(batch_module, "repair", flaky_repair)
    monkeypatch.setattr(batch_module, "read", denied_read)
    code, out, err = cli(capsys, "batch", small_src, tmp_path / "out", "-j", "1")
    assert code == 1 and "Traceback" not in out + err
    lines = comparable(report_lines(tmp_path / "out" / REPORT))
    assert lines["a/b/frames_off_by_one.c3D"]["status"] == "unreadable"
    assert lines["a/b/frames_off_by_one.c3D"]["error"] == "internal error IndexError: simulated bug"
    assert lines["a/b/c/trailing_bytes.c3d"]["status"] == "unreadable"
    assert lines["a/b/c/trailing_bytes.c3d"]["error"].startswith("PermissionError: ")
    good = set(SMALL_TREE) - {"a/b/frames_off_by_one.c3D", "a/b/c/trailing_bytes.c3d"}
    assert output_files(tmp_path / "out") == good
    for relative in good:
        assert (tmp_path / "out" / relative).read_bytes() == small_expected[relative]


def test_a_file_the_diff_harness_rejects_is_refused_with_its_verdict(tmp_path, capsys, small_src, monkeypatch):
    repair_module = importlib.import_module("c3dfix.repair")  # the module: c3dfix.repair is the function

    real_diff = repair_module.diff

    def strict_diff(source, data, **kwargs):
        report = real_diff(source, data, **kwargs)
        if source.source.endswith("point_count_mismatch.c3d"):
            data = Path(data).read_bytes() if isinstance(data, str) else data  # the staged output's path
            report = real_diff(source, data[:-512] if len(data) > 1024 else data[:600], **kwargs)
            assert not report.equivalent
        return report

    monkeypatch.setattr(repair_module, "diff", strict_diff)
    code, out, _ = cli(capsys, "batch", small_src, tmp_path / "out", "-j", "1")
    assert code == 1
    line = comparable(report_lines(tmp_path / "out" / REPORT))["nan/point_count_mismatch.c3d"]
    assert line["status"] == "refused" and line["verdict"] == "not equivalent"
    assert line["output_sha256"] is None and line["error"].startswith("the output would lose information")
    assert not (tmp_path / "out" / "nan/point_count_mismatch.c3d").exists()
    assert "REFUSED nan/point_count_mismatch.c3d:" in out


def test_bad_usage_is_one_line_and_exit_2(tmp_path, capsys):
    code, _out, err = cli(capsys, "batch", tmp_path / "missing", tmp_path / "out")
    assert code == 2 and "is not a directory" in err and len(err.splitlines()) == 1
    (tmp_path / "file.c3d").write_bytes(b"")
    code, _out, err = cli(capsys, "batch", tmp_path / "file.c3d", tmp_path / "out")
    assert code == 2 and "is not a directory" in err
    code, _out, err = cli(capsys, "batch", tmp_path, tmp_path / "out", "--processor", "vax")
    assert code == 2


def test_fail_fast_stops_at_the_first_failure_and_is_off_by_default(tmp_path, capsys):
    src = make_tree(tmp_path / "src")
    (src / "000_key_byte.c3d").write_bytes(b"\x02\x00" + b"\0" * 1022)
    code, _out, _ = cli(capsys, "batch", src, tmp_path / "fast", "-j", "1", "--fail-fast")
    assert code == 1
    lines = report_lines(tmp_path / "fast" / REPORT)
    assert [line["path"] for line in lines] == ["000_key_byte.c3d"]
    assert output_files(tmp_path / "fast") == set()
    # with workers running ahead of the failure (issue 14: 4 outputs, 1 report line): outputs and lines agree
    code, _out, _ = cli(capsys, "batch", src, tmp_path / "fast2", "-j", "2", "--fail-fast")
    assert code == 1
    lines = report_lines(tmp_path / "fast2" / REPORT)
    assert "000_key_byte.c3d" in {line["path"] for line in lines} and len(lines) < len(SMALL_TREE) + 1
    assert output_files(tmp_path / "fast2") == {line["path"] for line in lines if line["output_sha256"]}
    assert temporaries(tmp_path / "fast2") == []
    code, _out, _ = cli(capsys, "batch", src, tmp_path / "all", "-j", "1")
    assert code == 1
    assert len(report_lines(tmp_path / "all" / REPORT)) == len(SMALL_TREE) + 1
    assert output_files(tmp_path / "all") == set(SMALL_TREE)


def _as_dry_run(line: dict) -> dict:
    """What a dry run records of a file a real run wrote: the same verdicts, no output, never done."""
    dry = {k: v for k, v in line.items() if k != "done"}
    return {**dry, "output_sha256": None, "dry_run": True}


def test_dry_run_checks_everything_and_writes_nothing_into_dst(tmp_path, capsys, small_src, reference):
    before = tree_state(small_src)
    destination = tmp_path / "dry"
    code, out, _ = cli(capsys, "batch", small_src, destination, "-j", "1", "--dry-run")
    assert code == 0
    assert not destination.exists()
    assert out.startswith(f"DRY RUN: {len(SMALL_TREE)} files would be processed")
    for relative in SMALL_TREE:
        assert f"  {relative} -> {destination.resolve() / relative}" in out
    assert "DRY RUN, nothing written:" in out and "report: none written (dry run)" in out
    assert tree_state(small_src) == before
    # with --report outside DST: the same verdicts as a real run, no output hash, never "done"
    elsewhere = tmp_path / "reports" / "dry.jsonl"
    code, _, _ = cli(capsys, "batch", small_src, tmp_path / "dry2", "-j", "1", "--dry-run", "--report", elsewhere)
    assert code == 0
    assert not (tmp_path / "dry2").exists()
    lines = comparable(report_lines(elsewhere))
    assert lines == {path: _as_dry_run(line) for path, line in reference[1].items()}


def test_dry_run_into_a_finished_batch_leaves_its_report_and_outputs_alone(tmp_path, capsys, small_src, reference):
    """Issue 14: a dry run into a DST holding a finished batch replaced its report with lines saying
    "done" and an output_sha256 for files it never wrote."""
    destination = tmp_path / "out"
    shutil.copytree(reference[0], destination)
    before = tree_state(destination)
    code, out, _ = cli(capsys, "batch", small_src, destination, "-j", "1", "--dry-run")
    assert code == 0 and "DRY RUN" in out
    assert tree_state(destination) == before
    # --report naming the report in DST is not written either
    code, out, _ = cli(
        capsys, "batch", small_src, destination, "-j", "1", "--dry-run", "--report", destination / REPORT
    )
    assert code == 0 and tree_state(destination) == before


def test_report_option_writes_the_report_elsewhere(tmp_path, capsys, small_src, reference):
    report = tmp_path / "logs" / "run.jsonl"
    code, _, _ = cli(capsys, "batch", small_src, tmp_path / "out", "-j", "1", "--report", report)
    assert code == 0
    assert not (tmp_path / "out" / REPORT).exists()
    assert comparable(report_lines(report)) == reference[1]


@pytest.mark.parametrize("processor,byte", [("dec", 85), ("mips", 86), ("intel", 84)])
def test_processor_option(tmp_path, capsys, processor, byte):
    tree = {k: v for k, v in SMALL_TREE.items() if not k.startswith("nan/")}
    src = make_tree(tmp_path / "src", tree, extra=False)
    code, _, _ = cli(capsys, "batch", src, tmp_path / "out", "-j", "1", "--processor", processor)
    assert code == 0
    for relative in tree:
        data = (tmp_path / "out" / relative).read_bytes()
        assert data == expected_output(src / relative, processor), relative
        assert data[(data[0] - 1) * 512 + 3] == byte
        assert read(data).processor == Processor.from_name(processor)


def test_ids_option(tmp_path, capsys, small_src, small_expected):
    code, _, _ = cli(capsys, "batch", small_src, tmp_path / "out", "-j", "1", "--ids", "standard")
    assert code == 0
    differs = 0
    for relative in SMALL_TREE:
        data = (tmp_path / "out" / relative).read_bytes()
        assert data == expected_output(small_src / relative, ids="standard"), relative
        differs += data != small_expected[relative]
    assert differs, "--ids standard changed no output: the option is not passed through"


def test_jobs_2_gives_the_same_outputs_and_report(tmp_path, small_src, reference):
    result = cli_subprocess("batch", small_src, tmp_path / "out", "-j", "2")
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""  # no progress bar and no warnings when stderr is not a terminal
    destination, lines = reference
    assert comparable(report_lines(tmp_path / "out" / REPORT)) == lines
    assert output_files(tmp_path / "out") == output_files(destination)
    for relative in SMALL_TREE:
        assert (tmp_path / "out" / relative).read_bytes() == (destination / relative).read_bytes()


def test_destination_inside_source_is_not_walked(tmp_path, capsys, small_expected):
    src = make_tree(tmp_path / "src")
    before = tree_state(src)
    destination = src / "repaired"
    for _ in range(2):  # the second run must not pick up the outputs of the first as inputs
        code, _, _ = cli(capsys, "batch", src, destination, "-j", "1")
        assert code == 0
        assert sorted(line["path"] for line in report_lines(destination / REPORT)) == sorted(SMALL_TREE)
    assert {k: v for k, v in tree_state(src).items() if not k.startswith("repaired/")} == before
    for relative, data in small_expected.items():
        assert (destination / relative).read_bytes() == data


@pytest.mark.parametrize("layout", ["same", "parent"])
def test_sources_are_never_overwritten_when_dst_overlaps_src(tmp_path, capsys, layout):
    if layout == "same":
        src = make_tree(tmp_path / "archive", extra=False)
        destination = src
    else:  # with SRC = DST/a, the output of SRC/a/x.c3d is DST/a/x.c3d = SRC/x.c3d
        destination = tmp_path / "archive"
        src = make_tree(
            destination / "a", {"x.c3d": "header_first_frame_zero.c3d", "a/x.c3d": "clean_dec_int.c3d"}, extra=False
        )
    before = tree_state(src)
    cli(capsys, "batch", src, destination, "-j", "1")  # an error (exit 2) would be fine too
    after = {k: v for k, v in tree_state(src).items() if k in before}
    assert after == before, "batch overwrote source files"


def test_sources_are_opened_read_only(tmp_path, capsys, small_src, monkeypatch):
    """Every open of a file under SRC is read-only (open(), os.open and the memory map)."""
    import builtins
    import mmap as mmap_module

    import c3dfix.reading as reader_module

    prefix = str(small_src.resolve())
    opened: list[tuple[str, object]] = []
    real_open, real_os_open, real_mmap = builtins.open, os.open, mmap_module.mmap

    def spy_open(file, mode="r", *args, **kwargs):
        if isinstance(file, (str, os.PathLike)) and os.path.abspath(os.fspath(file)).startswith(prefix):
            opened.append((os.fspath(file), mode))
        return real_open(file, mode, *args, **kwargs)

    def spy_os_open(path, flags, *args, **kwargs):
        if os.path.abspath(os.fspath(path)).startswith(prefix):
            opened.append((os.fspath(path), flags))
        return real_os_open(path, flags, *args, **kwargs)

    maps = []

    def spy_mmap(fileno, length, *args, **kwargs):
        maps.append(kwargs.get("access", args[2] if len(args) > 2 else None))
        return real_mmap(fileno, length, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", spy_open)
    monkeypatch.setattr(os, "open", spy_os_open)
    monkeypatch.setattr(reader_module.mmap, "mmap", spy_mmap)
    monkeypatch.setattr(reader_module, "WHOLE_READ_BYTES", 0)  # every file mapped, as a big one is
    code, _, _ = cli(capsys, "batch", small_src, tmp_path / "out", "-j", "1")
    monkeypatch.undo()
    assert code == 0
    assert len({path for path, _ in opened}) >= len(SMALL_TREE)
    write_flags = os.O_WRONLY | os.O_RDWR | os.O_APPEND | os.O_CREAT | os.O_TRUNC
    for path, mode in opened:
        if isinstance(mode, str):
            assert not set(mode) & set("wax+"), (path, mode)
        else:
            assert not mode & write_flags, (path, mode)
    assert maps and all(access == mmap_module.ACCESS_READ for access in maps), maps


# --- atomic writes and interruptions -------------------------------------------------------


def test_outputs_go_through_an_fsynced_temporary_in_dst(tmp_path, capsys, small_src, monkeypatch):
    events = []
    real_fsync, real_replace = os.fsync, os.replace

    def spy_fsync(fd):
        events.append(("fsync", os.readlink(f"/proc/self/fd/{fd}") if os.path.exists("/proc/self/fd") else fd))
        return real_fsync(fd)

    def spy_replace(src, dst):
        assert os.path.exists(src)
        events.append(("replace", os.fspath(src), os.fspath(dst)))
        return real_replace(src, dst)

    monkeypatch.setattr(os, "fsync", spy_fsync)
    monkeypatch.setattr(os, "replace", spy_replace)
    destination = (tmp_path / "out").resolve()
    code, _, _ = cli(capsys, "batch", small_src, destination, "-j", "1")
    monkeypatch.undo()
    assert code == 0
    renames = {
        Path(e[2]).relative_to(destination).as_posix(): (i, e[1])
        for i, e in enumerate(events)
        if e[0] == "replace" and Path(e[2]).name != REPORT and not Path(e[2]).name.startswith(".c3dfix-")
    }
    assert set(renames) == set(SMALL_TREE)
    report_syncs = [i for i, e in enumerate(events) if e[0] == "fsync" and Path(e[1]).name == REPORT]
    for relative, (index, temporary) in renames.items():
        target = destination / relative
        assert Path(temporary).parent == target.parent, "temporary not beside its output"
        assert re.fullmatch(r"\.c3dfix-.+\.tmp", Path(temporary).name), temporary
        if os.path.exists("/proc/self/fd"):
            # the staged output was fsynced (by the main process, with its group) ...
            synced = [i for i, e in enumerate(events[:index]) if e == ("fsync", temporary)]
            assert synced, f"{relative}: renamed without fsync"
            # ... and becomes visible only after the report, holding its line, was fsynced after it
            assert any(synced[-1] < i < index for i in report_syncs), f"{relative}: visible before its report line"


def test_files_that_finish_together_share_one_fsync_of_the_report(tmp_path, capsys, small_src, monkeypatch):
    """With two workers, the lines of the files a wait() returns are written and fsynced as one
    group (a report fsync per file capped batches of tiny files at about 800 files/s), and still
    no output becomes visible before the report holding its line was fsynced."""
    destination = (tmp_path / "out").resolve()
    destination.mkdir()  # as run_batch makes it: workers stream their outputs into DST
    synced: list[set[str]] = []  # the paths in the report at each of its fsyncs
    real_fsync, real_replace = os.fsync, os.replace

    def spy_fsync(fd):
        real_fsync(fd)
        if Path(os.readlink(f"/proc/self/fd/{fd}")).name == REPORT:
            synced.append({json.loads(text)["path"] for text in (destination / REPORT).read_text().splitlines()})

    def spy_replace(src, dst):
        relative = Path(dst).relative_to(destination).as_posix() if destination in Path(dst).parents else ""
        if relative in SMALL_TREE:
            assert synced and relative in synced[-1], f"{relative} visible before its line was fsynced"
        return real_replace(src, dst)

    monkeypatch.setattr(os, "fsync", spy_fsync)
    monkeypatch.setattr(os, "replace", spy_replace)
    tasks = [batch_module.Task(str(small_src / r), str(destination / r), r, batch_module.Options()) for r in SMALL_TREE]
    groups = list(batch_module.run_local(tasks, 2))
    assert sorted(line.path for group in groups for line in group) == sorted(SMALL_TREE)
    with open(destination / REPORT, "w", encoding="utf-8") as out:
        batch_module._commit(out, [line for group in groups for line in group], {t.relative: t for t in tasks})
    monkeypatch.undo()
    assert len(synced) == 1, "one fsync for the whole group"
    written = {line.path for group in groups for line in group if line.output_sha256}
    assert written and output_files(destination) == written


def test_one_job_records_the_files_of_a_short_while_as_one_group(tmp_path, capsys, small_src, monkeypatch):
    """With one job, the small files processed within GROUP_SECONDS share one report fsync and
    their outputs are fsynced together before it; a failure still ends its group (--fail-fast)."""
    monkeypatch.setattr(batch_module, "GROUP_SECONDS", 60.0)
    destination = (tmp_path / "out").resolve()
    destination.mkdir()
    tasks = [batch_module.Task(str(small_src / r), str(destination / r), r, batch_module.Options()) for r in SMALL_TREE]
    groups = list(batch_module.run_local(tasks, 1))
    failed = [line.status.failed for group in groups for line in group]
    assert len(groups) == 1 + sum(failed[:-1]), "a group ends only at a failure"
    assert all(group[-1].status.failed for group in groups[:-1])
    synced: list[str] = []
    real_fsync = os.fsync

    def spy_fsync(fd):
        real_fsync(fd)
        synced.append(Path(os.readlink(f"/proc/self/fd/{fd}")).name)

    monkeypatch.setattr(os, "fsync", spy_fsync)
    with open(destination / REPORT, "w", encoding="utf-8") as out:
        batch_module._commit(out, [line for group in groups for line in group], {t.relative: t for t in tasks})
    monkeypatch.undo()
    written = {line.path for group in groups for line in group if line.output_sha256}
    assert synced[-1] == REPORT and synced.count(REPORT) == 1
    assert sorted(synced[:-1]) == sorted(Path(task.staged).name for task in tasks if task.relative in written)
    assert output_files(destination) == written


def _collector_state() -> tuple[int, int]:
    import gc

    return gc.get_threshold()[0], gc.get_freeze_count()


def test_workers_collect_garbage_less_often():
    """A pool worker's modules are frozen out of the cyclic collector and generation 0 waits for
    COLLECT_AFTER new objects (the collector took about a fifth of a tiny file's CPU)."""
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1, initializer=batch_module._set_up_worker) as pool:
        threshold, frozen = pool.submit(_collector_state).result()
    assert threshold == batch_module.COLLECT_AFTER and frozen > 0


def test_outputs_get_the_usual_permissions(tmp_path, capsys, small_src):
    old = os.umask(0o022)
    try:
        code, _, _ = cli(capsys, "batch", small_src, tmp_path / "out", "-j", "1")
        (tmp_path / "plain").write_bytes(b"")  # what any other new file gets
    finally:
        os.umask(old)
    assert code == 0
    usual = (tmp_path / "plain").stat().st_mode & 0o777
    assert usual == 0o644
    modes = {p: (tmp_path / "out" / p).stat().st_mode & 0o777 for p in [*SMALL_TREE, REPORT]}
    assert modes == {p: usual for p in modes}, modes


def test_exception_during_a_write_leaves_no_partial_output(tmp_path, capsys, small_src, small_expected, monkeypatch):
    """Ctrl-C arriving while an output is being written (here: inside the fsync of the 3rd
    output): no temporary, no partial file, exit 130, and --resume finishes the batch."""
    calls = {"n": 0}
    real_fsync = os.fsync

    def interrupted_fsync(fd):
        calls["n"] += 1
        if calls["n"] == 6:  # 1 = the report, then output 1, its line, output 2, its line, 6 = output 3
            raise KeyboardInterrupt
        return real_fsync(fd)

    monkeypatch.setattr(os, "fsync", interrupted_fsync)
    monkeypatch.setattr(batch_module, "GROUP_SECONDS", 0)  # one file per group, so the count above holds
    destination = tmp_path / "out"
    code, out, err = cli(capsys, "batch", small_src, destination, "-j", "1")
    monkeypatch.undo()
    assert code == 130
    assert "--resume" in err and "Traceback" not in err
    assert temporaries(destination) == []
    written = output_files(destination)
    assert len(written) == 2
    for relative in written:
        assert (destination / relative).read_bytes() == small_expected[relative]
    assert len(report_lines(destination / REPORT)) == 2
    code, out, _ = cli(capsys, "batch", small_src, destination, "-j", "1", "--resume")
    assert code == 0
    assert processed_skipped(out) == (len(SMALL_TREE) - 2, 2)
    assert sorted(line["path"] for line in report_lines(destination / REPORT)) == sorted(SMALL_TREE)
    for relative, data in small_expected.items():
        assert (destination / relative).read_bytes() == data


KILL_AT_REPLACE = r"""
import os, signal, sys
real_replace = os.replace
calls = [0]
def replace(src, dst):
    calls[0] += 1
    if calls[0] == int(os.environ["KILL_AT"]) and os.environ["WHEN"] == "before":
        os.kill(os.getpid(), signal.SIGKILL)
    real_replace(src, dst)
    if calls[0] == int(os.environ["KILL_AT"]):
        os.kill(os.getpid(), signal.SIGKILL)
os.replace = replace
import c3dfix.batch
c3dfix.batch.GROUP_SECONDS = 0  # one file per group: the replaces alternate as counted below
from c3dfix.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("when", ["before", "after"])
def test_sigkill_around_a_rename_then_resume(tmp_path, small_src, small_expected, reference, when):
    """SIGKILL after the 4th output is staged and its report line written, but before the rename
    that makes it visible (a staged temporary is left, the line's output is missing), or just
    after that rename.  Either way every output on disk has its report line (issue 14: before,
    the rename came first and a kill left an output without a line)."""
    destination = tmp_path / "out"
    # replace no. 1 is the report itself; each file then has two: temporary -> staged, staged -> output
    env = dict(os.environ, KILL_AT="9", WHEN=when)
    killed = subprocess.run(
        [PYTHON, "-c", KILL_AT_REPLACE, "batch", str(small_src), str(destination), "-j", "1"],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
        cwd=REPO,
    )
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    lines = report_lines(destination / REPORT)
    assert len(lines) == 4
    written = output_files(destination)
    assert len(written) == (3 if when == "before" else 4)
    assert written <= {line["path"] for line in lines}
    assert len(temporaries(destination)) == (1 if when == "before" else 0)
    for relative in written:  # never a partial output
        assert (destination / relative).read_bytes() == small_expected[relative]
    resumed = cli_subprocess("batch", small_src, destination, "-j", "1", "--resume")
    assert resumed.returncode == 0, resumed.stderr
    kept = len(written)  # a line whose output never became visible is redone
    assert processed_skipped(resumed.stdout) == (len(SMALL_TREE) - kept, kept)
    assert comparable(report_lines(destination / REPORT)) == reference[1]
    assert temporaries(destination) == []
    for relative, data in small_expected.items():
        assert (destination / relative).read_bytes() == data


@pytest.fixture(scope="module")
def big_archive(tmp_path_factory) -> tuple[Path, Path, dict[str, dict]]:
    """4 copies of the synthetic corpus (308 files) and a never-interrupted batch of one copy."""
    root = tmp_path_factory.mktemp("big")
    src = root / "src"
    names = sorted(p.name for p in SYNTHETIC.glob("*.c3d"))
    for k in range(4):
        (src / f"copy{k}").mkdir(parents=True)
        for name in names:
            shutil.copyfile(SYNTHETIC / name, src / f"copy{k}" / name)
    ref = root / "ref"
    assert main(["batch", str(SYNTHETIC), str(ref), "-j", "1"]) == 1  # its truncated files are salvaged
    return src, ref, comparable(report_lines(ref / REPORT))


def interruptible() -> None:
    """A child's SIGINT back to the default (Python then raises KeyboardInterrupt on it): a
    test run started in the background by a shell without job control inherits SIGINT
    ignored, and so would every batch it starts."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start_batch(*argv) -> subprocess.Popen:
    return subprocess.Popen(
        [PYTHON, "-m", "c3dfix", "batch", *map(str, argv)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
        start_new_session=True,
        preexec_fn=interruptible,
    )


def wait_for_lines(report: Path, process: subprocess.Popen, count: int, timeout: float = 60) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if report.exists() and report.read_bytes().count(b"\n") >= count:
            return
        assert process.poll() is None, "the batch ended before it could be interrupted"
        time.sleep(0.002)
    raise AssertionError("no report lines appeared")


def check_finished_archive(src: Path, destination: Path, ref: Path, ref_lines: dict[str, dict]) -> None:
    """Exactly one line per input, same content as the never-interrupted batch, outputs identical."""
    lines = comparable(report_lines(destination / REPORT))  # asserts one line per path
    inputs = c3d_inputs(src)
    assert sorted(lines) == inputs
    for relative in inputs:
        name = relative.split("/", 1)[1]
        assert {**lines[relative], "path": name} == ref_lines[name], relative
        assert (destination / relative).read_bytes() == (ref / name).read_bytes(), relative
    assert output_files(destination) == set(inputs)
    assert temporaries(destination) == []


def test_sigkill_mid_run_then_resume_processes_every_file_exactly_once(tmp_path, big_archive):
    src, ref, ref_lines = big_archive
    before = tree_state(src)
    destination = tmp_path / "out"
    process = start_batch(src, destination, "-j", "2")
    try:
        wait_for_lines(destination / REPORT, process, 5)
        os.killpg(process.pid, signal.SIGKILL)  # the batch and its workers, as a crash would
    finally:
        process.communicate(timeout=60)
    assert process.returncode == -signal.SIGKILL
    done = complete_lines(destination / REPORT)
    total = len(c3d_inputs(src))
    assert 5 <= len(done) < total, "the batch was not killed mid-run"
    written = output_files(destination)
    assert written <= {line["path"] for line in done}, "an output without its report line"
    for relative in written:  # whatever was written is complete
        assert (destination / relative).read_bytes() == (ref / relative.split("/", 1)[1]).read_bytes()
    # a line whose output was not yet visible when the kill came is redone
    kept = sum(1 for line in done if line["path"] in written or line["output_sha256"] is None)

    resumed = cli_subprocess("batch", src, destination, "-j", "2", "--resume")
    assert resumed.returncode == 1, resumed.stderr  # the synthetic corpus's truncated files are salvaged
    assert processed_skipped(resumed.stdout) == (total - kept, kept)
    check_finished_archive(src, destination, ref, ref_lines)
    assert tree_state(src) == before


def test_sigint_mid_run_exits_130_and_resume_finishes(tmp_path, big_archive):
    """SIGINT to the batch process (`kill -INT`); Ctrl-C at a terminal, which signals the
    workers too, is the next test."""
    src, ref, ref_lines = big_archive
    destination = tmp_path / "out"
    process = start_batch(src, destination, "-j", "2")
    try:
        wait_for_lines(destination / REPORT, process, 5)
        os.kill(process.pid, signal.SIGINT)
        _out, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
    assert process.returncode == 130, err
    assert "interrupted" in err and "--resume" in err and "Traceback" not in err
    assert temporaries(destination) == []
    done = report_lines(destination / REPORT)  # no cut line after Ctrl-C
    assert len(done) < len(c3d_inputs(src))
    # issue 14: 241 outputs and 236 lines; now every output has its line and every line its output
    written = {line["path"] for line in done if line["output_sha256"] is not None}
    assert output_files(destination) == written
    for relative in output_files(destination):
        assert (destination / relative).read_bytes() == (ref / relative.split("/", 1)[1]).read_bytes()
    resumed = cli_subprocess("batch", src, destination, "-j", "2", "--resume")
    assert resumed.returncode == 1, resumed.stderr  # the synthetic corpus's truncated files are salvaged
    assert processed_skipped(resumed.stdout)[1] == len(done)
    check_finished_archive(src, destination, ref, ref_lines)


CTRL_C_WHEN_IDLE = r"""
import json, os, signal, sys, time
real_dumps = json.dumps
lines = [0]
def dumps(obj, *args, **kwargs):
    if isinstance(obj, dict) and "path" in obj:
        lines[0] += 1
        if lines[0] == 2:  # both files done: the workers wait for a task
            time.sleep(0.2)
            os.killpg(0, signal.SIGINT)  # Ctrl-C: the terminal signals the whole process group
    return real_dumps(obj, *args, **kwargs)
json.dumps = dumps
from c3dfix.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_ctrl_c_at_a_terminal_prints_one_line(tmp_path):
    src = make_tree(tmp_path / "src", {"a.c3d": "clean_intel_int.c3d", "b.c3d": "clean_dec_int.c3d"}, extra=False)
    process = subprocess.Popen(
        [PYTHON, "-c", CTRL_C_WHEN_IDLE, "batch", str(src), str(tmp_path / "out"), "-j", "2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
        start_new_session=True,
        preexec_fn=interruptible,
    )
    try:
        _out, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
    assert process.returncode == 130
    assert temporaries(tmp_path / "out") == []
    assert err.splitlines() == ["c3dfix: batch interrupted; run again with --resume to finish it"], err


def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(entry.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_sigkill_of_the_main_process_leaves_no_orphan_workers(tmp_path, big_archive):
    src = big_archive[0]
    destination = tmp_path / "out"
    process = subprocess.Popen(
        [PYTHON, "-m", "c3dfix", "batch", str(src), str(destination), "-j", "2"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=REPO,
        start_new_session=True,
    )
    workers = []
    try:
        wait_for_lines(destination / REPORT, process, 3)
        workers = _children(process.pid)
        assert workers, "no worker processes seen"
        os.kill(process.pid, signal.SIGKILL)
        process.wait(timeout=30)
        deadline = time.monotonic() + 2.5
        while time.monotonic() < deadline and any(map(_alive, workers)):
            time.sleep(0.05)
        assert not [pid for pid in workers if _alive(pid)], "worker processes outlived the killed batch"
    finally:
        for pid in workers:  # processes this test started, by id
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)


# --- resume --------------------------------------------------------------------------------


def test_resume_without_a_report_processes_everything(tmp_path, capsys, small_src, reference):
    code, out, _ = cli(capsys, "batch", small_src, tmp_path / "out", "-j", "1", "--resume")
    assert code == 0
    assert processed_skipped(out) == (len(SMALL_TREE), 0)
    assert comparable(report_lines(tmp_path / "out" / REPORT)) == reference[1]


def test_resume_after_a_complete_batch_does_nothing(tmp_path, capsys, small_src, reference):
    destination = tmp_path / "out"
    shutil.copytree(reference[0], destination)
    before = tree_state(destination)
    code, out, _ = cli(capsys, "batch", small_src, destination, "-j", "1", "--resume")
    assert code == 0
    assert processed_skipped(out) == (0, len(SMALL_TREE))
    after = tree_state(destination)
    assert {k: v for k, v in after.items() if k != REPORT} == {k: v for k, v in before.items() if k != REPORT}
    assert comparable(report_lines(destination / REPORT)) == reference[1]


def test_resume_redoes_a_file_whose_input_or_options_changed(tmp_path, capsys):
    src = make_tree(
        tmp_path / "src", {"a.c3d": "clean_intel_int.c3d", "b.c3d": "point_count_mismatch.c3d"}, extra=False
    )
    destination = tmp_path / "out"
    assert cli(capsys, "batch", src, destination, "-j", "1")[0] == 0
    lines = comparable(report_lines(destination / REPORT))
    assert lines["a.c3d"]["options"] == {"processor": "intel", "ids": "sequential", "storage": None, "compat": None}
    # the same input and options: nothing to do
    assert processed_skipped(cli(capsys, "batch", src, destination, "-j", "1", "--resume")[1]) == (0, 2)
    # a changed input is processed again (its output is still the one recorded)
    shutil.copyfile(SYNTHETIC / "clean_mips_float.c3d", src / "a.c3d")
    code, out, _ = cli(capsys, "batch", src, destination, "-j", "1", "--resume")
    assert code == 0 and processed_skipped(out) == (1, 1)
    assert (destination / "a.c3d").read_bytes() == expected_output(src / "a.c3d")
    # another --processor, --ids or --storage: every file again, with the new options recorded
    for option, value, key in (
        ("--processor", "mips", "processor"),
        ("--ids", "standard", "ids"),
        ("--storage", "float", "storage"),
    ):
        code, out, _ = cli(capsys, "batch", src, destination, "-j", "1", "--resume", option, value)
        assert code == 0 and processed_skipped(out) == (2, 0), (option, out)
        assert all(line["options"][key] == value for line in report_lines(destination / REPORT))
        assert processed_skipped(cli(capsys, "batch", src, destination, "-j", "1", "--resume", option, value)[1]) == (
            0,
            2,
        )


def test_an_unwritable_destination_names_the_users_path_and_exits_5(tmp_path, capsys, small_src, monkeypatch):
    """Issue 14: `[Errno 13] Permission denied: '.../.c3dfix-s9q7y_c3.tmp'` named a temporary."""
    blocker = tmp_path / "file"
    blocker.write_text("a file where DST's parent should be")
    code, _, err = cli(capsys, "batch", small_src, blocker / "dst", "-j", "1")
    assert code == 5 and err.splitlines() == [f"c3dfix: {blocker / 'dst'}: cannot write: Not a directory"], err
    # a write that fails inside DST (here: every temporary refused, as a read-only folder does)
    import tempfile

    def denied(*args, dir=None, **kwargs):
        raise PermissionError(13, "Permission denied", os.path.join(dir or "", ".c3dfix-s9q7y_c3.tmp"))

    monkeypatch.setattr(tempfile, "mkstemp", denied)
    destination = (tmp_path / "dst").resolve()
    code, _, err = cli(capsys, "batch", small_src, destination, "-j", "1")
    monkeypatch.undo()
    assert code == 5 and len(err.splitlines()) == 1, err
    assert err.startswith(f"c3dfix: {destination}") and "Permission denied" in err and ".tmp" not in err, err


def test_resume_redoes_exactly_the_files_not_done(tmp_path, capsys, small_src, small_expected, reference):
    destination = tmp_path / "out"
    shutil.copytree(reference[0], destination)
    lines = (destination / REPORT).read_text().splitlines()
    by_path = {json.loads(text)["path"]: text for text in lines}
    deleted, corrupted = "a/clean_dec_float.c3d", "z/clean_mips_float.c3d"
    unreported, cut = "a/b/c/trailing_bytes.c3d", "a/b/frames_off_by_one.c3D"
    (destination / deleted).unlink()
    damaged = bytearray((destination / corrupted).read_bytes())
    damaged[-1] ^= 0xFF
    (destination / corrupted).write_bytes(bytes(damaged))
    untouched = {k: (destination / k).stat().st_mtime_ns for k in SMALL_TREE if k not in (deleted, corrupted)}
    kept = [by_path[p] for p in by_path if p not in (unreported, cut, deleted, corrupted)]
    not_done = json.loads(by_path[corrupted])
    not_done["done"] = False  # a line without done: true does not count
    text = "\n".join([by_path[deleted], *kept, by_path[corrupted], json.dumps(not_done)]) + "\n" + by_path[cut][:40]
    (destination / REPORT).write_text(text)
    time.sleep(0.01)

    done_lines = []
    summary = batch_module.run_batch(small_src, destination, jobs=1, resume=True, on_line=done_lines.append)
    assert sorted(line.path for line in done_lines) == sorted([deleted, corrupted, unreported, cut])
    assert summary.skipped == len(SMALL_TREE) - 4
    assert comparable(report_lines(destination / REPORT)) == reference[1]
    for relative, data in small_expected.items():
        assert (destination / relative).read_bytes() == data
    for relative, mtime in untouched.items():
        if relative not in (unreported, cut):
            assert (destination / relative).stat().st_mtime_ns == mtime, f"{relative} rewritten"


def test_resume_keeps_failures_and_dry_run_lines_do_not_count_as_written(tmp_path, capsys, small_src, small_expected):
    destination = tmp_path / "out"
    code, _, _ = cli(capsys, "batch", small_src, destination, "-j", "1", "--dry-run")
    assert code == 0
    code, out, _ = cli(capsys, "batch", small_src, destination, "-j", "1", "--resume")
    assert code == 0
    assert processed_skipped(out) == (len(SMALL_TREE), 0)  # the dry run wrote nothing to keep
    for relative, data in small_expected.items():
        assert (destination / relative).read_bytes() == data
    # a resumed batch does not try the unreadable files again, but keeps their lines
    src = make_tree(tmp_path / "src", extra=False)
    bad = add_bad_inputs(src)
    code, _, _ = cli(capsys, "batch", src, tmp_path / "out2", "-j", "1")
    assert code == 1
    code, out, _ = cli(capsys, "batch", src, tmp_path / "out2", "-j", "1", "--resume")
    assert processed_skipped(out) == (0, len(SMALL_TREE) + len(bad))
    lines = comparable(report_lines(tmp_path / "out2" / REPORT))
    assert sorted(lines) == c3d_inputs(src)
    assert all(lines[p]["status"] == "unreadable" for p in bad)


def test_a_resumed_batch_still_reports_its_failures(tmp_path, capsys):
    src = make_tree(tmp_path / "src", {"a.c3d": "clean_intel_int.c3d"}, extra=False)
    (src / "0bad.c3d").write_bytes(b"junk" * 200)
    assert cli(capsys, "batch", src, tmp_path / "out", "-j", "1")[0] == 1
    code, out, _ = cli(capsys, "batch", src, tmp_path / "out", "-j", "1", "--resume")
    assert "UNREADABLE 0bad.c3d" in out and summary_counts(out)["unreadable"] == 1, out
    assert code == 1


def test_rerun_without_resume_starts_a_new_report(tmp_path, capsys, small_src, reference):
    destination = tmp_path / "out"
    for _ in range(2):
        code, out, _ = cli(capsys, "batch", small_src, destination, "-j", "1")
        assert code == 0
        assert processed_skipped(out) == (len(SMALL_TREE), 0)
    assert comparable(report_lines(destination / REPORT)) == reference[1]


def test_stale_temporaries_are_removed(tmp_path, capsys, small_src, reference):
    destination = tmp_path / "out"
    shutil.copytree(reference[0], destination)
    for relative in (".c3dfix-abc.tmp", "a/b/.c3dfix-x1.tmp"):
        (destination / relative).write_bytes(b"partial")
    code, _out, _ = cli(capsys, "batch", small_src, destination, "-j", "1", "--resume")
    assert code == 0
    assert temporaries(destination) == []


# --- progress ------------------------------------------------------------------------------


def test_progress_bar_only_on_a_terminal(tmp_path, small_src):
    quiet = cli_subprocess("batch", small_src, tmp_path / "quiet", "-j", "1")
    assert quiet.returncode == 0
    assert quiet.stderr == ""
    pty = pytest.importorskip("pty")
    import fcntl
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 160, 0, 0))  # tqdm needs a width
    try:
        process = subprocess.Popen(
            [PYTHON, "-m", "c3dfix", "batch", str(small_src), str(tmp_path / "tty"), "-j", "1"],
            stdout=subprocess.PIPE,
            stderr=slave,
            cwd=REPO,
        )
        os.close(slave)
        chunks = []
        while True:
            ready, _, _ = select.select([master], [], [], 30)
            if not ready:
                break
            try:
                chunk = os.read(master, 65536)
            except OSError:  # EIO once the child has closed the terminal
                break
            if not chunk:
                break
            chunks.append(chunk)
        process.communicate(timeout=60)
    finally:
        os.close(master)
    assert process.returncode == 0
    shown = b"".join(chunks).decode(errors="replace")
    assert "c3dfix batch" in shown and f"{len(SMALL_TREE)}/{len(SMALL_TREE)}" in shown, shown


# --- dask ----------------------------------------------------------------------------------


@pytest.fixture
def dask_scheduler():
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        yield cluster.scheduler_address


def test_dask_executor_gives_the_same_outputs_and_report(tmp_path, capsys, small_src, reference, dask_scheduler):
    src = make_tree(tmp_path / "src")
    bad = add_bad_inputs(src)
    local = tmp_path / "local"
    assert cli(capsys, "batch", src, local, "-j", "1")[0] == 1
    distributed = tmp_path / "dask"
    code, out, err = cli(capsys, "batch", src, distributed, "--executor", "dask", "--scheduler", dask_scheduler)
    assert code == 1, out + err
    assert comparable(report_lines(distributed / REPORT)) == comparable(report_lines(local / REPORT))
    assert output_files(distributed) == output_files(local) == set(SMALL_TREE)
    for relative in SMALL_TREE:
        assert (distributed / relative).read_bytes() == (local / relative).read_bytes()
    assert summary_counts(out)["unreadable"] == len(bad)
    # and --resume over dask skips what is done
    code, out, _ = cli(
        capsys, "batch", src, distributed, "--executor", "dask", "--scheduler", dask_scheduler, "--resume"
    )
    assert processed_skipped(out) == (0, len(SMALL_TREE) + len(bad))


# --- the real corpus -----------------------------------------------------------------------


@requires_corpus
def test_real_corpus_batch_repairs_every_file(tmp_path):
    before = tree_state(CORPUS_DIR)
    destination = tmp_path / "real"
    result = cli_subprocess("batch", CORPUS_DIR, destination, "-j", "2", timeout=600)
    # Optotrak.c3d and one Ghostly recording are incomplete sources: salvaged, so the batch exits 1
    assert result.returncode == 1, result.stdout[-3000:] + result.stderr
    counts = summary_counts(result.stdout)
    assert counts["refused"] == 0 and counts["unreadable"] == 0 and counts["salvaged"] == len(INCOMPLETE_REAL)
    lines = comparable(report_lines(destination / REPORT))
    inputs = [p.relative_to(CORPUS_DIR).as_posix() for p in corpus_files()]
    assert sorted(lines) == sorted(inputs)
    bad = {
        p: (line["status"], line["error"])
        for p, line in lines.items()
        if line["status"] not in ("clean", "repaired", "salvaged")
        or line["verdict"] != "equivalent"
        or (line["status"] == "salvaged") != (p in INCOMPLETE_REAL)
    }
    assert not bad
    for relative, line in lines.items():
        assert sha256((destination / relative).read_bytes()) == line["output_sha256"], relative
    assert temporaries(destination) == []
    assert tree_state(CORPUS_DIR) == before, "the real corpus was modified"


# --- throughput (slow) ---------------------------------------------------------------------


def _rate(src: Path, destination: Path, jobs: int, dry_run: bool = False) -> tuple[float, float, int]:
    """(files per wall-clock second as the summary measures it, from the first task to the last
    line; files per CPU-second of the batch and its workers; files) of one fresh batch."""
    import resource

    def cpu() -> float:
        return sum(
            getattr(resource.getrusage(who), field)
            for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
            for field in ("ru_utime", "ru_stime")
        )

    shutil.rmtree(destination, ignore_errors=True)
    before = cpu()
    summary = batch_module.run_batch(
        src, destination, jobs=jobs, progress=False, options=batch_module.Options(dry_run=dry_run)
    )
    used = cpu() - before  # pool workers are counted once they are joined, at the end of the batch
    assert not summary.failed
    count = len(summary.lines)
    return count / summary.seconds, count / used if used else float("inf"), count


def _spin(n: int) -> int:
    total = 0
    for i in range(n):
        total += i
    return total


def _machine_speedup() -> float:
    """How much faster this machine runs 4 pure-CPU jobs with 2 processes than with 1 right now:
    ~2 when two cores are free, ~1 when another program holds one of them."""
    from concurrent.futures import ProcessPoolExecutor

    started = time.perf_counter()
    for _ in range(4):
        _spin(2_000_000)
    serial = time.perf_counter() - started
    with ProcessPoolExecutor(2) as pool:
        list(pool.map(_spin, [10, 10]))  # workers started before the clock
        started = time.perf_counter()
        list(pool.map(_spin, [2_000_000] * 4))
        parallel = time.perf_counter() - started
    return serial / parallel


FREE = 1.8  # the machine's own 2-process speed-up that shows two free cores


def _rounds(measure, rounds: int) -> tuple[list, float]:
    """``rounds`` measurements, each between two runs of the 2-process control; returns them
    and the best control seen (the machine had two free cores at some point if it is >= FREE)."""
    tries, best_control = [], 0.0
    for _ in range(rounds):
        before = _machine_speedup()
        tries.append(measure())
        best_control = max(best_control, before, _machine_speedup())
    return tries, best_control


@pytest.mark.slow
@requires_corpus
def test_two_workers_are_at_least_1_7_times_faster_on_the_real_corpus(tmp_path):
    """Best of 5 for each setting (other programs share this machine); skipped, with the numbers,
    when a 2-process pure-CPU control never showed two free cores during the measurement."""
    if (os.cpu_count() or 1) < 2:
        pytest.skip("needs 2 cores")
    tries, control = _rounds(lambda: (_rate(CORPUS_DIR, tmp_path / "j1", 1), _rate(CORPUS_DIR, tmp_path / "j2", 2)), 5)
    one = max(t[0] for t in tries)
    two = max(t[1] for t in tries)
    print(
        f"\nreal corpus ({one[2]} files): 1 worker {', '.join(f'{t[0][0]:.1f}' for t in tries)} files/s, "
        f"2 workers {', '.join(f'{t[1][0]:.1f}' for t in tries)} files/s; best {one[0]:.1f} vs {two[0]:.1f} "
        f"= {two[0] / one[0]:.2f}x (per CPU-second {one[1]:.1f} vs {two[1]:.1f}); best machine control "
        f"{control:.2f}x"
    )
    if control < FREE:
        pytest.skip(f"the machine never had 2 free cores (control {control:.2f}x); batch {two[0] / one[0]:.2f}x")
    assert two[0] >= 1.7 * one[0], (
        f"2 workers {two[0]:.1f} files/s vs 1 worker {one[0]:.1f} files/s ({two[0] / one[0]:.2f}x)"
    )


@pytest.mark.slow
def test_ten_thousand_tiny_files_at_several_hundred_per_second_per_core(tmp_path):
    """10,000 copies of a 3 KB corpus file, -j 1 and -j 2 (best of 2 each): at least 200 files/s
    per core ("several hundred"); the -j 2 figure is judged only if the machine showed two free
    cores during the measurement."""
    tiny = SYNTHETIC / "clean_intel_int.c3d"
    src = tmp_path / "tiny"
    for k in range(100):
        folder = src / f"{k:03d}"
        folder.mkdir(parents=True)
        for i in range(100):
            shutil.copyfile(tiny, folder / f"t{i:03d}.c3d")
    cores = min(2, os.cpu_count() or 1)
    tries, control = _rounds(
        lambda: (
            _rate(src, tmp_path / "out1", 1),
            _rate(src, tmp_path / "out2", 2),
            _rate(src, tmp_path / "dry", 1, dry_run=True),
        ),
        2,
    )
    assert all(t[0][2] == t[1][2] == 10_000 for t in tries)
    one, two, dry = (max(t[i] for t in tries) for i in range(3))
    print(
        f"\n10,000 tiny files: -j 1 {one[0]:.0f} files/s ({one[1]:.0f} per CPU-second), -j 2 {two[0]:.0f} files/s "
        f"= {two[0] / cores:.0f} per core ({two[1]:.0f} per CPU-second); -j 1 --dry-run (no fsynced writes) "
        f"{dry[0]:.0f} files/s; best machine control {control:.2f}x"
    )
    assert one[0] >= 200, f"{one[0]:.0f} files/s with one worker ({one[1]:.0f} per CPU-second)"
    if control >= FREE:  # per core with 2 workers only means something when both cores were free
        assert two[0] / cores >= 200, f"{two[0] / cores:.0f} files/s per core with {cores} workers"


def test_batch_with_profiles_writes_what_repair_with_them_writes(tmp_path, capsys):
    """``batch --compat all``: each output is the layered file ``repair`` makes in memory (the
    plain form went through a scratch file beside the staged output, and none is left)."""
    src = make_tree(
        tmp_path / "src", {"a/dup.c3d": "duplicate_parameter.c3d", "b.c3d": "clean_intel_int.c3d"}, extra=False
    )
    code, _out, err = cli(capsys, "batch", src, tmp_path / "dst", "-j", "1", "--compat", "all")
    assert code == 0, err
    options = WriteOptions(compat=("all",))
    for relative in ("a/dup.c3d", "b.c3d"):
        expected = repair(read(src / relative), options)
        assert expected.compat is not None and (tmp_path / "dst" / relative).read_bytes() == expected.output
    lines = {line["path"]: line for line in report_lines(tmp_path / "dst" / REPORT)}
    assert lines["a/dup.c3d"]["options"]["compat"] == "btk,ezc3d,py-c3d" and lines["a/dup.c3d"]["status"] == "repaired"
    assert temporaries(tmp_path / "dst") == []
