"""Mutation fuzzer: damage real and corpus files and run the whole pipeline on each.

Every input goes through read, check (all findings, which decodes the frames), repair
(canonical write + diff) and, when repair writes, a diff of the output against the input.
The only acceptable outcomes are: rejected with C3DError, read with findings, repaired, or
refused by repair.  Anything else — an uncaught exception, a hang (over ``--timeout``
seconds) or a memory blow-up (the address space is capped at ``--memory-mb``) — is a crash,
and its *recipe* (the seed file's name and sha256, and the mutation seed) is saved as JSON
under ``tests/fuzz_regressions/`` so that ``tests/test_fuzz.py`` replays it forever.  A
recipe rather than the bytes: seeds from the shared real corpus must not be copied into the
repository, and the recipe rebuilds the exact input from them.

    python tools/fuzz.py --seconds 60 --seed 1                       # a minute
    python tools/fuzz.py --seconds 3600 --seed 7 --real ../shared/corpus/real   # the long run

Mutations: bit flips, runs of random or repeated bytes, truncation at any offset, random
next-offsets, random header words, random dimensions and counts (16-bit fields of records),
block pointers and processor bytes.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import random
import resource
import signal
import sys
import time
import traceback
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import c3dfix  # noqa: E402
from c3dfix.diff import diff  # noqa: E402
from c3dfix.repair import repair  # noqa: E402

REGRESSIONS = REPO / "tests" / "fuzz_regressions"
DEFAULT_SEEDS = REPO / "corpus"
MAX_SEED_SIZE = 400_000


class Hang(Exception):
    pass


def _alarm(signum, frame):
    raise Hang()


# --- mutations ----------------------------------------------------------------------------


def _records(data: bytes) -> list[int]:
    """Offsets of the records of the (undamaged) seed, for structure-aware mutations."""
    try:
        return [r.offset for r in c3dfix.read(data).chain.records]
    except Exception:
        return []


def bit_flip(rng: random.Random, data: bytearray, records: list[int]) -> None:
    for _ in range(rng.randint(1, 8)):
        at = rng.randrange(len(data))
        data[at] ^= 1 << rng.randrange(8)


def byte_run(rng: random.Random, data: bytearray, records: list[int]) -> None:
    at = rng.randrange(len(data))
    length = rng.randint(1, 64)
    fill = rng.choice([lambda: 0, lambda: 0xFF, lambda: rng.randrange(256)])
    data[at : at + length] = bytes(fill() for _ in range(min(length, len(data) - at)))


def truncate(rng: random.Random, data: bytearray, records: list[int]) -> None:
    del data[rng.randrange(1, len(data)) :]


def _after_name(rng: random.Random, data: bytearray, records: list[int]) -> int:
    """The offset just after the name of a random record of the seed (len(data) if none)."""
    record = rng.choice(records) if records else len(data)
    if record >= len(data):
        return len(data)
    return record + 2 + abs(data[record] - 256 if data[record] > 127 else data[record])


def next_offset(rng: random.Random, data: bytearray, records: list[int]) -> None:
    at = _after_name(rng, data, records)
    if at + 2 <= len(data):
        data[at : at + 2] = rng.choice([0, 1, 2, 0xFFFF, 0x7FFF, 0x8000, rng.randrange(65536)]).to_bytes(2, "little")


def header_word(rng: random.Random, data: bytearray, records: list[int]) -> None:
    word = rng.choice([0, 1, 2, 3, 4, 5, 6, 8, 9, 10, 11, 147, 148, 149, 150]) * 2
    data[word : word + 2] = rng.choice([0, 1, 0xFFFF, 0x7FFF, 0x8000, rng.randrange(65536)]).to_bytes(2, "little")


def dims_and_counts(rng: random.Random, data: bytearray, records: list[int]) -> None:
    """Random bytes right after a record's next-offset: type, dimension count, dimensions, values."""
    at = _after_name(rng, data, records) + 2 + rng.randrange(0, 6)
    if at < len(data):
        data[at] = rng.choice([0, 1, 7, 8, 127, 128, 255, rng.randrange(256)])


def structure_bytes(rng: random.Random, data: bytearray, records: list[int]) -> None:
    """Parameter block pointer, block count, processor byte."""
    parameter = max(0, (data[0] - 1) * 512)
    at = rng.choice([0, 1, parameter + 2, parameter + 3])
    if at < len(data):
        data[at] = rng.choice([0, 1, 2, 3, 84, 85, 86, 255, rng.randrange(256)])


MUTATIONS: dict[str, Callable] = {
    f.__name__: f for f in (bit_flip, byte_run, truncate, next_offset, header_word, dims_and_counts, structure_bytes)
}


# --- running one input -------------------------------------------------------------------


def run_pipeline(data: bytes) -> str:
    """The outcome class of one input; raises for anything that is a crash."""
    try:
        f = c3dfix.read(data)
    except c3dfix.C3DError:
        return "rejected"
    f.findings
    f.points
    f.analog
    outcome = repair(f)
    if outcome.output is None:
        return "refused"
    again = c3dfix.read(outcome.output)
    if not diff(f, again, tolerance=0.0).equivalent:
        raise AssertionError("repair wrote an output the diff harness does not accept")
    return "repaired"


@dataclass(frozen=True)
class Seed:
    label: str  # "corpus:<name>" (this repository) or "real:<relative path>" (a --real directory)
    data: bytes
    records: tuple[int, ...]


def load_seeds(directories: list[tuple[str, Path]]) -> list[Seed]:
    found = []
    for kind, directory in directories:
        for path in sorted(directory.rglob("*")):
            if path.suffix.lower() == ".c3d" and path.is_file() and path.stat().st_size <= MAX_SEED_SIZE:
                data = path.read_bytes()
                found.append(Seed(f"{kind}:{path.relative_to(directory).as_posix()}", data, tuple(_records(data))))
    return found


def mutant(pool: list[Seed], seed: int, index: int) -> tuple[Seed, bytes]:
    """Input number ``index`` of a run, deterministic in (seed, index): one generator picks
    the seed file, another (which replay needs alone) draws the mutations."""
    source = pool[random.Random(f"{seed}:{index}:pick").randrange(len(pool))]
    return source, mutate(source, seed, index)


def mutate(source: Seed, seed: int, index: int) -> bytes:
    rng = random.Random(f"{seed}:{index}")
    data = bytearray(source.data)
    for name in rng.sample(sorted(MUTATIONS), rng.randint(1, 3)):
        if data:
            MUTATIONS[name](rng, data, list(source.records))
    return bytes(data)


def save_recipe(source: Seed, seed: int, index: int, kind: str, detail: str) -> Path:
    REGRESSIONS.mkdir(parents=True, exist_ok=True)
    recipe = {
        "kind": kind,
        "seed_file": source.label,
        "seed_sha256": hashlib.sha256(source.data).hexdigest(),
        "seed": seed,
        "index": index,
        "detail": detail,
    }
    path = REGRESSIONS / f"{kind}-{seed}-{index}.json"
    path.write_text(json.dumps(recipe, indent=1) + "\n")
    return path


def replay(recipe: dict, directories: dict[str, Path]) -> bytes:
    """The exact input a recipe describes, rebuilt from its seed file (``directories`` maps
    "corpus" and "real" to where those seed files are)."""
    kind, name = recipe["seed_file"].split(":", 1)
    data = (directories[kind] / name).read_bytes()
    if hashlib.sha256(data).hexdigest() != recipe["seed_sha256"]:
        raise ValueError(f"seed file {recipe['seed_file']} has changed")
    return mutate(Seed(recipe["seed_file"], data, tuple(_records(data))), recipe["seed"], recipe["index"])


def fuzz(
    seconds: float,
    seed: int,
    directories: list[tuple[str, Path]],
    timeout: float,
    limit: int | None = None,
    save: bool = True,
) -> Counter:
    pool = load_seeds(directories)
    if not pool:
        raise SystemExit("no seed files")
    outcomes: Counter = Counter()
    signal.signal(signal.SIGALRM, _alarm)
    deadline = time.monotonic() + seconds
    index = 0
    while time.monotonic() < deadline and (limit is None or index < limit):
        source, data = mutant(pool, seed, index)
        signal.setitimer(signal.ITIMER_REAL, timeout)
        try:
            outcomes[run_pipeline(data)] += 1
        except Hang:
            outcomes["hang"] += 1
            kind, detail = "hang", f"over {timeout} s"
        except MemoryError:
            outcomes["memory"] += 1
            kind, detail = "memory", "MemoryError"
        except Exception:
            outcomes["crash"] += 1
            kind, detail = "crash", traceback.format_exc()
        else:
            kind = ""
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        if kind and save:
            print(f"{kind}: recipe saved as {save_recipe(source, seed, index, kind, detail)}", file=sys.stderr)
        index += 1
    return outcomes


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--real", type=Path, action="append", default=[], help="more seed directories (e.g. ../shared/corpus/real)"
    )
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds one input may take")
    parser.add_argument("--memory-mb", type=int, default=4096, help="address-space cap of the fuzzing process")
    args = parser.parse_args()
    cap = args.memory_mb * 1024 * 1024
    resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
    started = time.monotonic()
    directories = [("corpus", DEFAULT_SEEDS)] + [("real", path) for path in args.real]
    outcomes = fuzz(args.seconds, args.seed, directories, args.timeout)
    total = sum(outcomes.values())
    print(
        f"{total} inputs in {time.monotonic() - started:.0f} s (seed {args.seed}): "
        + ", ".join(f"{kind} {count}" for kind, count in sorted(outcomes.items()))
    )
    return 1 if outcomes["crash"] or outcomes["hang"] or outcomes["memory"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
