"""c3dfix/frameblocks.py: the data section a bounded block of frames at a time.

The block walk itself (consecutive, complete, at least one block, pages released only for a
memory map), then the contract that matters: with blocks of a few frames, ``check``'s content
findings, the report's overview (its traces), ``repair`` (canonical bytes), ``convert``
(processor DEC / MIPS / Intel, storage int / float) and ``diff`` (equal, and with a sample
changed in the third block) give exactly what one block gives, on the synthetic corpus and on
real files.
"""

from __future__ import annotations

import dataclasses
import mmap
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, corpus_files, corpus_id

import c3dfix
from c3dfix import frameblocks, model
from c3dfix.builder import compose, standard_groups
from c3dfix.codecs import Processor
from c3dfix.datasection import DataGeometry
from c3dfix.describe import overview
from c3dfix.diff import LOST
from c3dfix.options import WriteOptions
from c3dfix.reading import data_checks as data_rules
from c3dfix.repair import repair
from c3dfix.status import Status

SYNTHETIC = sorted((REPO / "corpus").glob("*.c3d"))
# real files of every processor and storage, small enough to be walked many times
REAL = [p for p in corpus_files() if p.stat().st_size < 400_000][:24]
FILES = [pytest.param(p, id=p.name) for p in SYNTHETIC] + [pytest.param(p, id=corpus_id(p)) for p in REAL]
CONVERSIONS = [
    (None, None),
    (Processor.INTEL, None),
    (Processor.DEC, None),
    (Processor.MIPS, None),
    (None, "int"),
    (None, "float"),
]
BLOCKS = 7  # the small-block run splits a file into about this many blocks


def geometry(frames: int, frame_size: int = 40) -> DataGeometry:
    return DataGeometry(1024, 2, 2, 1, True, -0.1, frames, 1024 + frames * frame_size)


@pytest.mark.parametrize("frames", [0, 1, 5, 6, 7, 100])
def test_blocks_are_consecutive_and_cover_every_frame(monkeypatch, frames):
    g = geometry(frames)
    monkeypatch.setattr(frameblocks, "BLOCK_BYTES", 3 * g.frame_size)
    found = list(frameblocks.blocks(g))
    assert len(found) == max(1, -(-frames // 3))
    assert [b.first for b in found] == list(range(0, max(frames, 1), 3))
    assert sum(b.geometry.frames for b in found) == frames
    assert all(b.geometry.frame_size == g.frame_size for b in found)
    assert all(b.start == g.start + b.first * g.frame_size for b in found)
    assert found[-1].end == g.end


def test_a_small_section_is_one_block():
    g = geometry(1000)
    assert [(b.first, b.geometry) for b in frameblocks.blocks(g)] == [(0, g)]


def test_release_drops_the_pages_of_a_memory_map_only(tmp_path):
    path = tmp_path / "f"
    path.write_bytes(bytes(range(256)) * 4096)
    with open(path, "rb") as handle:
        mapped = mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ)
        view = memoryview(mapped)
        frameblocks.release(view, 100, len(view))  # a partial first page stays
        assert bytes(view[:256]) == bytes(range(256))  # dropped pages read back from the file
        assert frameblocks.sha256(view) == frameblocks.sha256(path.read_bytes())
        view.release()
        mapped.close()
    frameblocks.release(b"not a map", 0, 9)


def test_same_bytes_compares_every_chunk(monkeypatch):
    monkeypatch.setattr(frameblocks, "CHUNK_BYTES", 5)
    a = bytes(100)
    b = bytearray(a)
    assert frameblocks.same_bytes(a, 0, b, 0, 100)
    b[97] = 1
    assert not frameblocks.same_bytes(a, 0, b, 0, 100)
    assert frameblocks.same_bytes(a, 0, b, 0, 97)
    assert not frameblocks.same_bytes(a, 0, b, 0, 101)


def small_blocks(monkeypatch, path: Path | bytes) -> None:
    """Blocks of a few frames for this file (one frame each for a short one)."""
    g = c3dfix.read(path).geometry
    size = g.frame_size if g is not None and g.frame_size else 1
    frames = g.frames if g is not None else 0
    monkeypatch.setattr(frameblocks, "BLOCK_BYTES", size * max(1, frames // BLOCKS))


def one_block(monkeypatch) -> None:
    monkeypatch.setattr(frameblocks, "BLOCK_BYTES", 2**62)


def findings(path: Path | bytes) -> list[tuple]:
    return [(f.code, f.severity, f.offset, f.message, f.span) for f in c3dfix.read(path).findings]


def repaired(path: Path | bytes, processor: Processor | None, storage: str | None) -> tuple:
    outcome = repair(c3dfix.read(path), WriteOptions(processor, storage=storage))
    result, report = outcome.result, outcome.report
    return (
        outcome.status,
        outcome.reason,
        outcome.output,
        None if result is None else (result.data, [dataclasses.astuple(f) for f in result.findings]),
        None if result is None else (result.coordinate_error, result.analog_error),
        None if report is None else report.to_dict(),
    )


def both(monkeypatch, path: Path | bytes, run):
    """``run()`` with one block, then with blocks of a few frames."""
    one_block(monkeypatch)
    whole = run()
    small_blocks(monkeypatch, path)
    return whole, run()


@pytest.mark.parametrize("path", FILES)
def test_check_findings_do_not_depend_on_the_block_size(monkeypatch, path):
    whole, blocked = both(monkeypatch, path, lambda: findings(path))
    assert blocked == whole


@pytest.mark.parametrize("path", FILES)
def test_the_report_overview_does_not_depend_on_the_block_size(monkeypatch, path):
    whole, blocked = both(monkeypatch, path, lambda: overview(c3dfix.read(path)))
    assert blocked == whole


@pytest.mark.parametrize("path", FILES)
@pytest.mark.parametrize(("processor", "storage"), CONVERSIONS, ids=lambda value: str(value))
def test_repair_and_convert_do_not_depend_on_the_block_size(monkeypatch, path, processor, storage):
    whole, blocked = both(monkeypatch, path, lambda: repaired(path, processor, storage))
    assert blocked == whole


def flipped(data: bytes, frame: int, word: int) -> bytes:
    """``data`` (a file) with one frame word changed: its low byte inverted."""
    g = c3dfix.read(data).geometry
    assert g is not None and g.frames > frame
    changed = bytearray(data)
    changed[g.start + frame * g.frame_size + word * g.word_size] ^= 0xFF
    return bytes(changed)


def synthetic(float_storage: bool, frames: int = 40) -> bytes:
    rng = np.random.default_rng(1)
    coordinates = rng.uniform(-500, 500, (frames, 3, 3)).astype(np.float32)
    word4 = rng.integers(1, 2**15, (frames, 3))
    analog = rng.integers(-2000, 2000, (frames * 2, 2)).astype(np.float32)
    groups = standard_groups(3, 2, frames, samples_per_frame=2, float_storage=float_storage)
    return bytes(
        compose(
            groups,
            float_storage=float_storage,
            samples_per_frame=2,
            coordinates=coordinates,
            word4=word4,
            analog=analog,
        )
    )


DIFFED = [pytest.param(synthetic(True), id="synthetic-float"), pytest.param(synthetic(False), id="synthetic-int")] + [
    pytest.param(p.read_bytes(), id=corpus_id(p)) for p in REAL[:6]
]


@pytest.mark.parametrize("data", DIFFED)
@pytest.mark.parametrize(("processor", "storage"), CONVERSIONS[:5], ids=lambda value: str(value))
def test_diff_of_a_changed_third_block_does_not_depend_on_the_block_size(monkeypatch, data, processor, storage):
    source = c3dfix.read(data)
    g = source.geometry
    if g is None or g.frames < 3 * BLOCKS:
        pytest.skip("too few frames for three blocks")
    output = repair(source, WriteOptions(processor, storage=storage)).output
    if not isinstance(output, bytes):
        pytest.skip("not written")
    step = g.frames // BLOCKS
    changed = flipped(output, 2 * step + 1, 1)

    def run():
        return (
            c3dfix.diff(c3dfix.read(data), output).to_dict(),
            c3dfix.diff(c3dfix.read(data), changed).to_dict(),
        )

    (equal, different), blocked = both(monkeypatch, data, run)
    assert blocked == (equal, different)
    assert not different["equivalent"] and any(r["klass"] == LOST for r in different["ranges"])


def integer_file(scale: float, word4: int, stored_scale: float | None = None) -> bytes:
    """Two points, four integer frames, every word 4 ``word4``; ``stored_scale`` replaces the
    scale's bytes afterwards (a NaN cannot be composed: the builder divides by the scale)."""
    groups = standard_groups(2, 0, 4, float_storage=False, scale=scale)
    data = bytes(
        compose(
            groups,
            float_storage=False,
            scale=scale,
            coordinates=np.zeros((4, 2, 3)),
            word4=np.full((4, 2), word4, np.int64),
        )
    )
    if stored_scale is None:
        return data
    return data.replace(np.float32(scale).tobytes(), np.float32(stored_scale).tobytes())


INTEGER_FILES = [
    pytest.param(integer_file(0.5, word4, stored), id=f"scale {stored or 0.5}, word4 {word4}")
    for stored in (None, float("nan"), float("inf"), 1e38)
    for word4 in (0, -1)
]


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the decode of a non-finite scale
@pytest.mark.parametrize("path", [*FILES, *INTEGER_FILES])
def test_the_integer_frame_check_finds_what_the_point_decode_finds(monkeypatch, path):
    fast = findings(path)
    monkeypatch.setattr(data_rules, "_plain_integer", lambda geometry: False)
    assert findings(path) == fast


def real_file(word4: float, nan: bool = False) -> bytes:
    """Two points, four real frames, the second point's word 4 in frame 3 ``word4`` (the others
    0); ``nan``: that point's x is NaN."""
    groups = standard_groups(2, 0, 4, float_storage=True, scale=-0.5)
    coordinates = np.ones((4, 2, 3))
    if nan:
        coordinates[2, 1, 0] = np.nan
    words = np.zeros((4, 2))
    words[2, 1] = word4
    return bytes(compose(groups, float_storage=True, scale=-0.5, coordinates=coordinates, word4=words))


# a word 4 of every kind the point decode tells apart (plain, invalid, the unsigned marker, no
# word, the int16 bounds and just past them) and NaN coordinates
REAL_FILES = [
    pytest.param(real_file(word4, nan), id=f"word4 {word4}{', NaN x' if nan else ''}")
    for word4 in (0.0, 3.0, -1.0, -0.0, 65535.0, 0.5, 32767.0, 32768.0, -32768.0, -32769.0, 1e9)
    for nan in (False, True)
]


@pytest.mark.parametrize("path", [*FILES, *REAL_FILES])
def test_the_real_frame_check_finds_what_the_point_decode_finds(monkeypatch, path):
    """Real storage decodes the points only in a block whose stored reals could show a quirk:
    the findings are those of a decode of every block."""
    fast = findings(path)
    monkeypatch.setattr(data_rules, "_plain_reals", lambda reals: False)
    assert findings(path) == fast


def stored_reals(data: bytes) -> np.ndarray:
    c3d = c3dfix.read(data)
    g = c3d.geometry
    assert g is not None
    reals = c3d.codec.strided(data, g.start, g.frames, g.frame_size, g.point_words, "float32")
    return reals.reshape(g.frames, g.point_count, 4)


@pytest.mark.parametrize(
    "word4, plain",
    [(0.0, True), (3.0, True), (-1.0, True), (-0.0, True), (32767.0, True), (-32768.0, True)]
    + [(65535.0, False), (0.5, False), (32768.0, False), (-32769.0, False), (1e9, False)],
)
def test_only_a_block_of_plain_words_without_nan_takes_the_shortcut(word4, plain):
    assert data_rules._plain_reals(stored_reals(real_file(word4))) is plain
    assert data_rules._plain_reals(stored_reals(real_file(word4, nan=True))) is False


@pytest.mark.parametrize("path", FILES)
def test_the_data_digest_does_not_depend_on_the_block_size(monkeypatch, path):
    """A big file's digest is taken a block at a time, once per array: the same digest."""
    whole = c3dfix.read(path).data_digest()
    monkeypatch.setattr(model, "WHOLE_DIGEST_BYTES", 0)
    small_blocks(monkeypatch, path)
    assert c3dfix.read(path).data_digest() == whole


TAILS = [p for p in SYNTHETIC if p.name in ("trailing_bytes.c3d", "frames_capped.c3d")]


@pytest.mark.parametrize("name", [p.name for p in TAILS] + ["rotation"])
@pytest.mark.parametrize("processor", [None, Processor.DEC, Processor.MIPS], ids=str)
def test_a_tail_is_written_and_accounted_a_chunk_at_a_time(monkeypatch, tmp_path, name, processor):
    """The bytes after the frames (most of a file whose frame count wrapped) are copied by the
    writer and compared by the diff a chunk at a time, a ROTATION block converted too: chunks of
    a few bytes give what one gives."""
    from test_repair_cli import _rotation_file  # a file with a ROTATION block after its frames

    path = _rotation_file(tmp_path)[0] if name == "rotation" else REPO / "corpus" / name
    whole = repaired(path, processor, None)
    assert whole[0] in (Status.REPAIRED, Status.CLEAN, Status.SALVAGED) and whole[-1]["equivalent"]
    monkeypatch.setattr(frameblocks, "CHUNK_BYTES", 7)
    assert repaired(path, processor, None) == whole


@pytest.mark.parametrize("path", FILES)
def test_the_report_overview_and_the_checks_share_one_walk(monkeypatch, path):
    """A report line's overview asks for the findings with its traces: the content checks and
    the traces take one walk over the frames (each block decoded once), and give what each
    gives alone."""
    checked = c3dfix.read(path)
    expected = (findings(path), overview(checked))  # findings first: the traces walk on their own
    walks = []
    original = frameblocks.walk

    def counted(buffer, geometry):
        walks.append(geometry)
        return original(buffer, geometry)

    monkeypatch.setattr(frameblocks, "walk", counted)
    fresh = c3dfix.read(path)
    shown = overview(fresh)
    assert ([(f.code, f.severity, f.offset, f.message, f.span) for f in fresh.findings], shown) == expected
    assert len(walks) == (1 if fresh.geometry is not None and fresh.geometry.frames else 0)
