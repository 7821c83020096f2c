"""Which readers open which files: before repair, after plain repair, after ``--compat all``.

    python tools/compat_survey.py [DIR] [--readers ezc3d,py-c3d] [-j 2]

For every ``*.c3d`` file under DIR (default ../shared/corpus/real) and every reader, this runs
the reader on the source, on the plain canonical form (``c3dfix.repair(c3dfix.read(path))``)
and on that form with every compatibility profile applied; the last is compared value by value
with c3dfix's reading of the source (:mod:`c3dfix.compat.verify`).  It prints a table per reader
and every residual failure after compat with its reason, and the rewrites that could not be
made.  ezc3d runs in capped child processes (it aborts or allocates gigabytes on some sources).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import c3dfix
from c3dfix.compat import apply_profiles, restore
from c3dfix.compat.profiles import Reader
from c3dfix.compat.verify import ReaderFailed, ReaderMissing, compare, load, require

DEFAULT = Path(__file__).resolve().parents[1].parent / "shared" / "corpus" / "real"
STAGES = ("before", "plain", "compat")


@dataclass
class FileResult:
    rel: str
    read: dict[tuple[str, str], str] = field(default_factory=dict)  # (reader, stage) -> "" or the error
    equal: dict[str, str] = field(default_factory=dict)  # reader -> "" or the first difference after compat
    not_made: list[str] = field(default_factory=list)
    restored: bool = True


def survey_file(path: Path, rel: str, readers: list[str], work: Path) -> FileResult:
    result = FileResult(rel)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        source = c3dfix.read(path)
        outcome = c3dfix.repair(source)
    stages: dict[str, Path | None] = {"before": path, "plain": None, "compat": None}
    if outcome.output is not None:
        compat = apply_profiles(outcome.output, "all")
        result.not_made = [item.line() for item in compat.not_made]
        result.restored = restore(compat.data) == outcome.output
        for stage, data in (("plain", outcome.output), ("compat", compat.data)):
            stages[stage] = work / f"{abs(hash(rel))}.{stage}.c3d"
            stages[stage].write_bytes(data)  # type: ignore[union-attr]
    for reader in readers:
        for stage, target in stages.items():
            if target is None:
                result.read[reader, stage] = f"not written: {outcome.reason.splitlines()[0]}"
                continue
            data = load(reader, target, isolated=reader == Reader.EZC3D)
            result.read[reader, stage] = data.error if isinstance(data, ReaderFailed) else ""
            if stage == "compat":
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    difference = compare(reader, source, c3dfix.read(target), data)
                result.equal[reader] = difference.line() if difference else ""
    for target in (stages["plain"], stages["compat"]):
        if target is not None:
            target.unlink()
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("directory", nargs="?", type=Path, default=DEFAULT)
    parser.add_argument("--readers", default="ezc3d,py-c3d")
    parser.add_argument("-j", "--jobs", type=int, default=2)
    args = parser.parse_args(argv)
    readers = [name.strip() for name in args.readers.split(",")]
    try:
        for reader in readers:
            require(reader)
    except ReaderMissing as error:
        print(error, file=sys.stderr)
        return 2
    files = sorted(p for p in args.directory.rglob("*") if p.suffix.lower() == ".c3d")
    with tempfile.TemporaryDirectory(prefix="c3dfix-survey-") as work, ThreadPoolExecutor(args.jobs) as pool:
        results = list(
            pool.map(lambda p: survey_file(p, str(p.relative_to(args.directory)), readers, Path(work)), files)
        )
    print(f"{len(files)} files in {args.directory}\n")
    print("| reader | read before repair | after plain repair | after --compat all | equal to c3dfix after compat |")
    print("|---|---|---|---|---|")
    for reader in readers:
        counts = [sum(not r.read[reader, stage] for r in results) for stage in STAGES]
        equal = sum(not r.equal.get(reader, "x") for r in results)
        print(f"| {reader} | {counts[0]} | {counts[1]} | {counts[2]} | {equal} |")
    print(f"\nrestore gives the plain canonical bytes back: {sum(r.restored for r in results)} / {len(results)}")
    for reader in readers:
        print(f"\n{reader}: residual after compat")
        for r in results:
            if r.equal.get(reader, "x"):
                print(f"  {r.rel}: {r.equal.get(reader) or r.read[reader, 'compat']}")
        fixed = Counter(
            r.read[reader, "plain"].split(":")[0]
            for r in results
            if r.read[reader, "plain"] and not r.equal.get(reader, "x")
        )
        print(f"  failures after plain repair that compat fixed, by exception: {dict(fixed)}")
    print("\nrewrites not made")
    for r in results:
        for line in r.not_made:
            print(f"  {r.rel}: {line[:300]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
