"""Command-line front end: one function per subcommand.

Exit codes are part of the interface: 0 = all good, 1 = a difference or a recovered quirk,
2 = unreadable input or bad usage.  Errors are one line on stderr, never a traceback
(set C3DFIX_DEBUG=1 to see one).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from . import __version__
from .batch import REPORT_NAME, Options, run_batch
from .codecs import Processor
from .corpus import BASELINE_NAME, run_corpus
from .derivations import IdMode, StorageMode
from .describe import describe, render_text
from .diff import diff
from .errors import C3DError, StrictModeError
from .findings import Severity, needs_attention
from .reader import read
from .repair import repair
from .writer import write_atomic

EXIT_OK, EXIT_DIFFERENT, EXIT_UNREADABLE, EXIT_REFUSED, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


class _Unreadable(Exception):
    pass


def _read(path: str):
    """Read or turn every failure into one line naming the file."""
    try:
        return read(path)
    except C3DError as error:
        raise _Unreadable(f"{path}: not a readable C3D file: {error}") from error
    except OSError as error:
        raise _Unreadable(f"{path}: {error.strerror or error}") from error
    except Exception as error:  # a bug in c3dfix must still not print a traceback
        if os.environ.get("C3DFIX_DEBUG"):
            raise
        raise _Unreadable(f"{path}: internal error {type(error).__name__}: {error}") from error


def cmd_inspect(args: argparse.Namespace) -> int:
    c3d = _read(args.file)
    info = describe(c3d)
    print(json.dumps(info, indent=1) if args.json else render_text(info))
    return EXIT_OK


def cmd_roundtrip(args: argparse.Namespace) -> int:
    worst = EXIT_OK
    for path in args.files:
        try:
            c3d = _read(path)
        except _Unreadable as error:
            print(f"UNREADABLE {error}")
            worst = max(worst, EXIT_UNREADABLE)
            continue
        original = bytes(c3d.buffer)
        rewritten = c3d.to_bytes()
        if rewritten == original:
            print(f"IDENTICAL  {path} ({len(original)} bytes, {len(c3d.spans)} spans)")
            continue
        first = next(
            (i for i, (a, b) in enumerate(zip(original, rewritten)) if a != b), min(len(original), len(rewritten))
        )
        print(f"DIFFERENT  {path}: first difference at byte {first} ({len(original)} -> {len(rewritten)} bytes)")
        worst = max(worst, EXIT_DIFFERENT)
    return worst


def _check_one(path: str, strict: bool) -> dict:
    """One file's check result as plain data (the --json shape, see README)."""
    try:
        c3d = _read(path)
        if strict:
            c3d.raise_for_findings()
    except (_Unreadable, StrictModeError) as error:
        return {"file": path, "status": "unreadable", "error": str(error), "findings": []}
    findings = c3d.findings
    recovered = needs_attention(findings)
    return {
        "file": path,
        "status": "recovered" if recovered else "clean",
        "error": None,
        "findings": [f.to_dict() for f in findings],
    }


def cmd_check(args: argparse.Namespace) -> int:
    results = [_check_one(path, args.strict) for path in args.files]
    exit_code = max(
        ({"clean": EXIT_OK, "recovered": EXIT_DIFFERENT, "unreadable": EXIT_UNREADABLE}[r["status"]] for r in results),
        default=EXIT_OK,
    )
    if args.json:
        print(json.dumps({"files": results, "exit": exit_code}, indent=1))
        return exit_code
    for result in results:
        if result["status"] == "unreadable":
            print(f"{result['file']}: UNREADABLE {result['error']}")
            continue
        print(f"{result['file']}: {result['status']}, {len(result['findings'])} findings")
        for f in result["findings"]:
            print(
                f"  {f['severity']:7} {f['code']:30} 0x{f['offset']:06x} {f['offset']:>9}  {f['message']}"
                + (f" -> {f['action']}" if f["action"] else "")
            )
    return exit_code


def cmd_diff(args: argparse.Namespace) -> int:
    report = diff(_read(args.a), _read(args.b), tolerance=args.tolerance)
    if args.json:
        print(json.dumps(report.to_dict(), indent=1))
    else:
        print(report.summary())
        if args.bytes:
            for r in report.ranges:
                extra = (
                    f" ({r.rule})" if r.rule else (" (zero)" if r.zero else " (non-zero)" if r.zero is False else "")
                )
                print(f"  {r.offset:>10} {r.length:>9}  {r.klass:10} {r.span}{extra}")
    return EXIT_OK if report.equivalent else EXIT_DIFFERENT


def _same_file(a: str, b: str) -> bool:
    return os.path.exists(b) and os.path.samefile(a, b)


def _rewrite(args: argparse.Namespace, storage: str | None) -> int:
    """Tolerant read, canonical write, diff against the input; write only what is proven."""
    if _same_file(args.input, args.output) and not args.in_place:
        print(f"c3dfix: refusing to overwrite {args.input} (use --in-place, which keeps a .bak copy)", file=sys.stderr)
        return EXIT_UNREADABLE
    processor = Processor.from_name(args.processor) if args.processor else None
    outcome = repair(_read(args.input), processor, ids=args.ids, storage=storage)
    if outcome.output is None:
        print(f"c3dfix: {args.input}: not written: {outcome.reason}", file=sys.stderr)
        return EXIT_REFUSED
    if args.in_place and _same_file(args.input, args.output):
        backup = _backup_name(args.input)
        shutil.copy2(args.input, backup)  # the original stays in place until the new file replaces it
        print(f"backup: {backup}")
    try:
        write_atomic(args.output, outcome.output)
    except OSError as error:
        print(f"c3dfix: {args.output}: cannot write: {error.strerror or error}", file=sys.stderr)
        return EXIT_UNREADABLE
    findings = outcome.findings
    warnings = [f for f in findings if f.severity != Severity.INFO]
    print(
        f"{args.input} -> {args.output}: {len(findings)} findings ({len(warnings)} warnings or errors), "
        f"{len(outcome.result.findings)} rewrites; {outcome.report.summary().splitlines()[0]}"
    )
    if args.verbose:
        for finding in [*findings, *outcome.result.findings]:
            print(f"  {finding.line()}")
    return EXIT_OK


def _backup_name(path: str) -> str:
    candidate, index = f"{path}.bak", 1
    while os.path.exists(candidate):
        candidate, index = f"{path}.bak{index}", index + 1
    return candidate


def cmd_repair(args: argparse.Namespace) -> int:
    return _rewrite(args, storage=None)


def cmd_convert(args: argparse.Namespace) -> int:
    return _rewrite(args, storage=args.storage)


def cmd_batch(args: argparse.Namespace) -> int:
    options = Options(processor=args.processor, ids=args.ids, dry_run=args.dry_run)
    try:
        summary = run_batch(
            Path(args.source),
            Path(args.destination),
            jobs=args.jobs,
            options=options,
            report=Path(args.report) if args.report else None,
            resume=args.resume,
            fail_fast=args.fail_fast,
            executor=args.executor,
            scheduler=args.scheduler,
        )
    except KeyboardInterrupt:
        print("c3dfix: batch interrupted; run again with --resume to finish it", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (OSError, RuntimeError, ValueError) as error:
        print(f"c3dfix: {error}", file=sys.stderr)
        return EXIT_UNREADABLE
    print(summary.table())
    return EXIT_DIFFERENT if summary.failed else EXIT_OK


def cmd_corpus(args: argparse.Namespace) -> int:
    directory = Path(args.directory)
    if not directory.is_dir():
        print(f"c3dfix: {directory} is not a directory", file=sys.stderr)
        return EXIT_UNREADABLE
    found, current = run_corpus(
        directory, Path(args.baseline) if args.baseline else None, update=args.update_baseline, jobs=args.jobs
    )
    for line in found:
        print(f"REGRESSION {line}")
    verb = "baseline written for" if args.update_baseline else "checked"
    print(f"{verb} {len(current)} files: {len(found)} regressions")
    return EXIT_DIFFERENT if found else EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="c3dfix", description="Read, repair and rewrite C3D files losslessly.")
    parser.add_argument("--version", action="version", version=f"c3dfix {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)

    inspect = commands.add_parser("inspect", help="show header, groups, parameters and data layout with offsets")
    inspect.add_argument("file")
    inspect.add_argument("--json", action="store_true", help="machine-readable output")
    inspect.set_defaults(run=cmd_inspect)

    check = commands.add_parser("check", help="list every quirk found, with its code and byte offset")
    check.add_argument("files", nargs="+")
    check.add_argument("--json", action="store_true", help="machine-readable output")
    check.add_argument("--strict", action="store_true", help="treat any warning or error finding as unreadable")
    check.set_defaults(run=cmd_check)

    difference = commands.add_parser("diff", help="prove that B (a rewrite of A) lost nothing of A")
    difference.add_argument("a")
    difference.add_argument("b")
    difference.add_argument("--json", action="store_true", help="machine-readable output")
    difference.add_argument("--bytes", action="store_true", help="list every byte range of A and its class")
    difference.add_argument(
        "--tolerance",
        type=float,
        default=0.0,
        help="largest accepted difference of coordinates and analog values (default 0: bit-exact)",
    )
    difference.set_defaults(run=cmd_diff)

    for name, help_text, run in (
        ("repair", "tolerant read, canonical write, verified by the diff harness", cmd_repair),
        ("convert", "migrate to another processor or storage, verified", cmd_convert),
    ):
        sub = commands.add_parser(name, help=help_text)
        sub.add_argument("input")
        sub.add_argument("-o", "--output", required=True)
        sub.add_argument(
            "--processor",
            choices=["intel", "dec", "mips"],
            default="intel" if name == "repair" else None,
            help="number format of the output (repair: intel; convert: keep the input's)",
        )
        sub.add_argument(
            "--ids",
            choices=[mode.value for mode in IdMode],
            default=IdMode.SEQUENTIAL.value,
            help="group IDs 1..N in order, or fixed IDs for the common groups",
        )
        sub.add_argument("--in-place", action="store_true", help="allow OUTPUT = INPUT; the input is kept as .bak")
        sub.add_argument("-v", "--verbose", action="store_true", help="list every finding and rewrite")
        if name == "convert":
            sub.add_argument(
                "--storage",
                choices=[mode.value for mode in StorageMode],
                default=None,
                help="integer or float storage of points and analog (default: keep)",
            )
        sub.set_defaults(run=run)

    batch = commands.add_parser("batch", help="repair every C3D file under SRC into the same place under DST")
    batch.add_argument("source", metavar="SRC")
    batch.add_argument("destination", metavar="DST")
    batch.add_argument("-j", "--jobs", type=int, default=0, help="worker processes (default: all cores)")
    batch.add_argument("--processor", choices=["intel", "dec", "mips"], default="intel")
    batch.add_argument("--ids", choices=[mode.value for mode in IdMode], default=IdMode.SEQUENTIAL.value)
    batch.add_argument("--report", help=f"JSON lines report (default DST/{REPORT_NAME})")
    batch.add_argument("--resume", action="store_true", help="skip files the report says are done")
    batch.add_argument("--dry-run", action="store_true", help="check and verify only, write no output")
    batch.add_argument("--fail-fast", action="store_true", help="stop at the first refused or unreadable file")
    batch.add_argument("--executor", choices=["local", "dask"], default="local")
    batch.add_argument("--scheduler", help="dask scheduler address (with --executor dask)")
    batch.set_defaults(run=cmd_batch)

    regression = commands.add_parser("corpus", help="regression-test a directory against its baseline")
    regression.add_argument("directory", metavar="DIR")
    regression.add_argument("--baseline", help=f"baseline file (default DIR/{BASELINE_NAME})")
    regression.add_argument("--update-baseline", action="store_true", help="write the baseline from this run")
    regression.add_argument("-j", "--jobs", type=int, default=1, help="worker processes")
    regression.set_defaults(run=cmd_corpus)

    roundtrip = commands.add_parser("roundtrip", help="check that files re-serialize byte for byte")
    roundtrip.add_argument("files", nargs="+")
    roundtrip.set_defaults(run=cmd_roundtrip)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:
        return EXIT_UNREADABLE if exit_.code not in (0, None) else EXIT_OK
    run: Callable[[argparse.Namespace], int] = args.run
    try:
        return run(args)
    except _Unreadable as error:
        print(f"c3dfix: {error}", file=sys.stderr)
        return EXIT_UNREADABLE
    except BrokenPipeError:
        return EXIT_OK
