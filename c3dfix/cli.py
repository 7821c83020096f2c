"""Command-line front end: one function per subcommand.

Exit codes are part of the interface: 0 = all good, 1 = a difference or a recovered quirk,
2 = unreadable input or bad usage.  Errors are one line on stderr, never a traceback
(set C3DFIX_DEBUG=1 to see one).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Callable, Optional, Sequence

from . import __version__
from .describe import describe, render_text
from .errors import C3DError
from .reader import read

EXIT_OK, EXIT_DIFFERENT, EXIT_UNREADABLE = 0, 1, 2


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
        first = next((i for i, (a, b) in enumerate(zip(original, rewritten)) if a != b),
                     min(len(original), len(rewritten)))
        print(f"DIFFERENT  {path}: first difference at byte {first} ({len(original)} -> {len(rewritten)} bytes)")
        worst = max(worst, EXIT_DIFFERENT)
    return worst


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="c3dfix", description="Read, repair and rewrite C3D files losslessly.")
    parser.add_argument("--version", action="version", version=f"c3dfix {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)

    inspect = commands.add_parser("inspect", help="show header, groups, parameters and data layout with offsets")
    inspect.add_argument("file")
    inspect.add_argument("--json", action="store_true", help="machine-readable output")
    inspect.set_defaults(run=cmd_inspect)

    roundtrip = commands.add_parser("roundtrip", help="check that files re-serialize byte for byte")
    roundtrip.add_argument("files", nargs="+")
    roundtrip.set_defaults(run=cmd_roundtrip)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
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
