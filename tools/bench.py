"""Benchmark c3dfix's full decode against a raw read and against ezc3d and py-c3d.

Why: c3dfix promises that a full decode (``c3dfix.read(path)`` plus ``.points`` and
``.analog`` as numpy arrays) costs at most 3x a plain ``open(path, "rb").read()`` of the
same file and runs at least 10x faster than the two established Python readers, ezc3d and
py-c3d.  This script measures all four on one large file, and the diff harness on that
file and its canonical rewrite, and tells whether those targets are met.

The file is made with :func:`c3dfix.builder.standard_groups` and
:func:`c3dfix.builder.compose`: 60 points, 16 analog channels at 10 samples per frame,
float storage, Intel byte order, 60,000 frames by default (about 96 MB).  It is written
to a temporary directory that is deleted afterwards, unless ``--file`` names a path: a
file that already exists there is reused as it is, otherwise the new one is kept there.

Each reader runs ``--repeat`` times in a fresh interpreter of its own and its best time
counts.  The separate processes matter: after ezc3d has run, the process heap is left so
that later large reads skip their page faults (a raw read drops from about 45 ms to
18 ms), which would flatter whoever runs next.  The readers:

* raw: ``open(path, "rb").read()``
* c3dfix: ``f = c3dfix.read(path); f.points; f.analog`` (a fresh read every time)
* ezc3d: ``ezc3d.c3d(path)`` (header, parameters and all data)
* py-c3d: ``c3d.Reader(open(path, "rb"))`` and every frame of ``read_frames()``
* diff: ``c3dfix.diff.diff(path, copy)``, where ``copy`` is the canonical rewrite of the
  file (``c3dfix.canonical.canonical``), written to the temporary directory before the
  clock starts: the proof that a rewrite lost nothing must cost at most 3x a decode

ezc3d and py-c3d are optional; a missing one is reported as "not installed" and its
target as skipped.  The exit code is 0 unless ``--check`` is given, in which case it is 1
when a measured target is missed.

Run from the repository root, with c3dfix importable (``pip install -e .`` or
``PYTHONPATH=.``)::

    python tools/bench.py                       # full 96 MB run, best of 3
    python tools/bench.py --frames 2000         # quick smoke run (its ratios mean little:
                                                # the targets are set for the full file)
    python tools/bench.py --file /tmp/big.c3d --json --check
"""

from __future__ import annotations

import argparse
import functools
import gc
import importlib
import json
import multiprocessing
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

import c3dfix
from c3dfix.builder import compose, standard_groups
from c3dfix.canonical import canonical
from c3dfix.codecs import Processor
from c3dfix.diff import diff

POINTS = 60
CHANNELS = 16
SAMPLES_PER_FRAME = 10
FRAMES = 60_000
MAX_FRAMES = 65_535  # standard_groups stores POINT:FRAMES as one 16-bit word
POINT_RATE = 100.0
ANALOG_SCALE = 10.0 / 2048  # volts per count of a +/-10 V, 12-bit converter

RAW_TARGET = 3.0  # c3dfix may take at most this many raw reads
PEER_TARGET = 10.0  # and must be at least this many times faster than each peer
DIFF_TARGET = 3.0  # diff(file, canonical copy) may take at most this many c3dfix decodes


@dataclass(frozen=True)
class Target:
    name: str
    slower: str
    faster: str
    limit: float
    at_most: bool  # ratio <= limit passes (else ratio >= limit passes)


TARGETS = (
    Target("c3dfix/raw", "c3dfix", "raw", RAW_TARGET, at_most=True),
    Target("ezc3d/c3dfix", "ezc3d", "c3dfix", PEER_TARGET, at_most=False),
    Target("py-c3d/c3dfix", "py-c3d", "c3dfix", PEER_TARGET, at_most=False),
    Target("diff/c3dfix", "diff", "c3dfix", DIFF_TARGET, at_most=True),
)


def generate(path: Path, frames: int) -> float:
    """Write the benchmark file to ``path``; returns the seconds it took."""
    start = time.perf_counter()
    rng = np.random.default_rng(0)
    coordinates = rng.uniform(-2000.0, 2000.0, (frames, POINTS, 3)).astype(np.float32)
    residuals = rng.integers(1, 256, (frames, POINTS))
    cameras = rng.integers(1, 128, (frames, POINTS))
    word4 = (cameras << 8) | residuals
    invalid = rng.random((frames, POINTS)) < 0.02
    word4[invalid] = -1
    coordinates[invalid] = 0.0
    analog = rng.integers(-2048, 2048, (frames * SAMPLES_PER_FRAME, CHANNELS)).astype(np.float32)
    groups = standard_groups(
        POINTS,
        CHANNELS,
        frames,
        point_rate=POINT_RATE,
        samples_per_frame=SAMPLES_PER_FRAME,
        float_storage=True,
        analog_scale=ANALOG_SCALE,
    )
    composed = compose(
        groups,
        Processor.INTEL,
        float_storage=True,
        point_rate=POINT_RATE,
        samples_per_frame=SAMPLES_PER_FRAME,
        coordinates=coordinates,
        word4=word4,
        analog=analog,
    )
    path.write_bytes(bytes(composed))
    return time.perf_counter() - start


def write_canonical_copy(path: Path, copy: Path) -> float:
    """Write the canonical rewrite of ``path`` to ``copy``; returns the seconds it took."""
    start = time.perf_counter()
    copy.write_bytes(canonical(c3dfix.read(path)).data)
    return time.perf_counter() - start


Reader = Callable[[Path], object]


def read_raw(path: Path) -> bytes:
    with open(path, "rb") as handle:
        return handle.read()


def read_c3dfix(path: Path) -> tuple[np.ndarray, np.ndarray]:
    f = c3dfix.read(path)
    return f.points, f.analog


def read_ezc3d(ezc3d: ModuleType, path: Path) -> object:
    return ezc3d.c3d(str(path))


def read_py_c3d(c3d: ModuleType, path: Path) -> int:
    """Every frame's points and analog arrays; returns how many values they held."""
    values = 0
    with open(path, "rb") as handle:
        for _, points, analog in c3d.Reader(handle).read_frames():
            values += points.size + analog.size
    return values


def diff_copy(copy: Path, path: Path) -> bool:
    """The diff harness on the file and its canonical copy; returns the verdict."""
    return diff(path, copy).equivalent


PEERS: dict[str, tuple[str, Callable[[ModuleType, Path], object]]] = {
    "ezc3d": ("ezc3d", read_ezc3d),
    "py-c3d": ("c3d", read_py_c3d),
}
CONTESTANTS = ("raw", "c3dfix", *PEERS, "diff")


def load_reader(name: str, copy: Path | None = None) -> Reader | None:
    """The reader called ``name``, with its module imported; None for a peer that is not installed.
    ``copy`` is the canonical copy that "diff" compares the file with."""
    if name == "raw":
        return read_raw
    if name == "c3dfix":
        return read_c3dfix
    if name == "diff":
        return functools.partial(diff_copy, copy)
    module_name, read = PEERS[name]
    try:
        module = importlib.import_module(module_name)
    except ImportError:
        return None
    return functools.partial(read, module)


def best_time(name: str, path: Path, repeat: int, copy: Path | None = None) -> float | None:
    """Best wall time of ``repeat`` runs of reader ``name``.  Only the read is timed: each
    result is freed after the clock stops."""
    run = load_reader(name, copy)
    if run is None:
        return None
    best = float("inf")
    for _ in range(repeat):
        gc.collect()
        start = time.perf_counter()
        result = run(path)
        elapsed = time.perf_counter() - start
        del result
        best = min(best, elapsed)
    return best


def best_times(path: Path, repeat: int, copy: Path) -> dict[str, float | None]:
    """:func:`best_time` of every contestant, each in a fresh interpreter."""
    read_raw(path)  # every contestant then starts from the same warm page cache
    read_raw(copy)
    context = multiprocessing.get_context("spawn")
    seconds: dict[str, float | None] = {}
    for name in CONTESTANTS:
        with context.Pool(1) as pool:
            seconds[name] = pool.apply(best_time, (name, path, repeat, copy))
    return seconds


def judge(seconds: dict[str, float | None]) -> list[dict]:
    results = []
    for target in TARGETS:
        slower, faster = seconds[target.slower], seconds[target.faster]
        ratio = slower / faster if slower is not None and faster else None
        if ratio is None:
            status = "skipped"
        else:
            status = "pass" if (ratio <= target.limit if target.at_most else ratio >= target.limit) else "FAIL"
        results.append(
            {
                "ratio": target.name,
                "value": ratio,
                "target": f"{'<=' if target.at_most else '>='} {target.limit:g}",
                "status": status,
            }
        )
    return results


def describe(path: Path) -> dict:
    f = c3dfix.read(path)
    return {
        "path": str(path),
        "bytes": f.size,
        "frames": f.frame_count,
        "points": f.point_count,
        "analog_channels": f.analog_channels,
        "samples_per_frame": f.samples_per_frame,
        "processor": f.processor.label,
        "float_storage": bool(f.geometry and f.geometry.float_storage),
        "findings": len(f.findings),
    }


def print_table(report: dict) -> None:
    file = report["file"]
    made = f"generated in {file['generate_seconds']:.1f} s" if file["generate_seconds"] is not None else "reused"
    print(f"file: {file['path']} ({made})")
    print(
        f"      {file['bytes']:,} bytes, {file['frames']} frames, {file['points']} points, "
        f"{file['analog_channels']} analog channels x {file['samples_per_frame']} samples, "
        f"{file['processor']}, {'float' if file['float_storage'] else 'integer'} storage, "
        f"{file['findings']} findings"
    )
    copy = report["canonical_copy"]
    print(
        f"copy: {copy['path']} ({copy['bytes']:,} bytes, canonical rewrite in {copy['write_seconds']:.1f} s, "
        f"diff says {'equivalent' if copy['equivalent'] else 'NOT EQUIVALENT'})"
    )
    print(f"\n{'reader':<16}{'best of ' + str(report['repeat']) + ' (s)':>18}")
    for name, seconds in report["seconds"].items():
        print(f"{name:<16}{'not installed' if seconds is None else f'{seconds:.4f}':>18}")
    print(f"\n{'ratio':<16}{'value':>10}{'target':>10}  result")
    for row in report["targets"]:
        value = "-" if row["value"] is None else f"{row['value']:.2f}"
        print(f"{row['ratio']:<16}{value:>10}{row['target']:>10}  {row['status']}")


def run(path: Path, frames: int, repeat: int, directory: Path) -> dict:
    """Measure every contestant on ``path`` (generated first if missing); the canonical copy
    that "diff" compares it with is written to ``directory``."""
    generate_seconds = None if path.exists() else generate(path, frames)
    copy = directory / "bench-canonical.c3d"
    canonical_seconds = write_canonical_copy(path, copy)
    seconds = best_times(path, repeat, copy)
    return {
        "file": {**describe(path), "generate_seconds": generate_seconds},
        "canonical_copy": {
            "path": str(copy),
            "bytes": copy.stat().st_size,
            "write_seconds": canonical_seconds,
            "equivalent": diff_copy(copy, path),
        },
        "repeat": repeat,
        "seconds": seconds,
        "targets": judge(seconds),
    }


def positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is not a positive integer")
    return value


def frame_count(text: str) -> int:
    value = positive(text)
    if value > MAX_FRAMES:
        raise argparse.ArgumentTypeError(f"{value} frames: the builder writes at most {MAX_FRAMES}")
    return value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--file", type=Path, help="benchmark file: reused if it exists, else generated and kept")
    parser.add_argument(
        "--frames", type=frame_count, default=FRAMES, help=f"frames of a generated file (default {FRAMES}, about 96 MB)"
    )
    parser.add_argument("--repeat", type=positive, default=3, help="repetitions per reader; the best counts")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument("--check", action="store_true", help="exit with status 1 when a target is missed")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="c3dfix-bench-") as directory:
        path = args.file if args.file is not None else Path(directory) / "bench.c3d"
        report = run(path, args.frames, args.repeat, Path(directory))
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print_table(report)
    missed = any(row["status"] == "FAIL" for row in report["targets"])
    return 1 if args.check and missed else 0


if __name__ == "__main__":
    sys.exit(main())
