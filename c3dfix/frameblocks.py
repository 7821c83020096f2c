"""Frames a bounded block at a time: any file size in bounded memory.

Every command that walks the whole data section (check, repair, convert, diff, batch) walks
it here, as consecutive sub-geometries of at most :data:`BLOCK_BYTES` of frames.  Each block
is an ordinary :class:`~c3dfix.datasection.DataGeometry` whose first frame is the block's,
so the decoders run on a block unchanged; a small file is one block, so there is one code
path for every size.  Only the Python API's full arrays (``f.points``, ``f.analog``)
materialise the whole section, because the caller asked for them.

A memory map's touched pages count in the resident memory of the process, so a walk over a
big file also gives back the pages of each block it is done with (:func:`release`).

Several consumers of one file's frames share one walk (:func:`scan`): the content checks
(the points' quirks, the analog samples' statistics) and the report's traces each get every
block with its points and analog samples decoded once (:class:`Decoded`), whoever asks first.
"""

from __future__ import annotations

import hashlib
import mmap
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol, cast

import numpy as np

from .codecs import Buffer, Codec
from .datasection import (
    AnalogCalibration,
    DataGeometry,
    PointData,
    decode_analog_raw,
    decode_points,
    scale_analog,
)

BLOCK_BYTES = 4 * 2**20  # frames per block: as many as fit, at least one (tests shrink it); a
# block costs up to about 25 times its size at the peak (a DEC conversion and its diff)
CHUNK_BYTES = 16 * 2**20  # bytes per step of a plain byte walk (hashing, comparing)

Bytes = bytes | bytearray | memoryview


@dataclass(frozen=True)
class FrameBlock:
    """Frames ``first .. first + geometry.frames - 1`` of a data section, as their own geometry."""

    first: int  # index of the block's first frame in the whole section
    geometry: DataGeometry  # starts at the block's first frame, ``frames`` = the block's frames

    @property
    def start(self) -> int:
        return self.geometry.start

    @property
    def end(self) -> int:
        return self.geometry.end


def frames_per_block(*geometries: DataGeometry) -> int:
    """Frames per block: as many as fit in BLOCK_BYTES for the widest of ``geometries``."""
    return max(1, BLOCK_BYTES // max(1, *(g.frame_size for g in geometries)))


def blocks(geometry: DataGeometry, step: int | None = None) -> Iterator[FrameBlock]:
    """The frames of ``geometry`` in consecutive blocks of ``step`` frames (default
    :func:`frames_per_block`); always at least one block, an empty one when there is no
    frame, so a caller needs no case for an empty section."""
    total, step = geometry.frames, step or frames_per_block(geometry)
    for first in range(0, max(total, 1), step):
        yield FrameBlock(first, geometry.part(first, min(step, total - first)))


def walk(buffer: Buffer, geometry: DataGeometry) -> Iterator[FrameBlock]:
    """:func:`blocks`, releasing each block's pages of ``buffer`` once the caller is done with it."""
    for block in blocks(geometry):
        yield block
        release(buffer, block.start, block.end)


def walk_frames(buffer: Buffer, geometry: DataGeometry | None) -> Iterator[FrameBlock]:
    """:func:`walk` of the blocks that hold frames: none for a file without a data section or
    frames (where :func:`blocks` gives one empty block)."""
    if geometry is not None and geometry.frames:
        yield from (block for block in walk(buffer, geometry) if block.geometry.frames)


def walk_pair(
    a: Buffer, geometry_a: DataGeometry, b: Buffer, geometry_b: DataGeometry
) -> Iterator[tuple[FrameBlock, FrameBlock]]:
    """The same frames of two sections (a file and its rewrite), block by block, released."""
    step = frames_per_block(geometry_a, geometry_b)
    for block_a, block_b in zip(blocks(geometry_a, step), blocks(geometry_b, step)):
        yield block_a, block_b
        release(a, block_a.start, block_a.end)
        release(b, block_b.start, block_b.end)


def release(buffer: Buffer, start: int, end: int) -> None:
    """Give back the resident pages of bytes ``start .. end`` of a memory-mapped ``buffer``
    (a view of the whole map, as the reader makes; the pages are read again from the file if
    touched later); nothing for other buffers.  Only
    whole pages inside the range are dropped: a page shared with the next block stays."""
    target = buffer.obj if isinstance(buffer, memoryview) else buffer
    if not hasattr(target, "madvise") or not hasattr(mmap, "MADV_DONTNEED"):
        return  # not a memory map (or no madvise on this system)
    mapped = cast(mmap.mmap, target)  # (a duck test: tests may stand in for mmap.mmap)
    first = -(-start // mmap.PAGESIZE) * mmap.PAGESIZE
    last = min(end, len(mapped)) // mmap.PAGESIZE * mmap.PAGESIZE
    if last > first:
        mapped.madvise(mmap.MADV_DONTNEED, first, last - first)


def chunks(buffer: Bytes, start: int = 0, end: int | None = None) -> Iterator[memoryview]:
    """Bytes ``start .. end`` of ``buffer`` in views of at most :data:`CHUNK_BYTES`, each
    released once the caller is done with it."""
    view = memoryview(buffer).cast("B")
    stop = len(view) if end is None else end
    for at in range(start, stop, CHUNK_BYTES):
        upto = min(at + CHUNK_BYTES, stop)
        yield view[at:upto]
        release(buffer, at, upto)


def sha256(buffer: Bytes) -> str:
    """sha256 of a whole buffer, a chunk at a time."""
    digest = hashlib.sha256()
    for chunk in chunks(buffer):
        digest.update(chunk)
    return digest.hexdigest()


def same_bytes(a: Bytes, a_start: int, b: Bytes, b_start: int, length: int) -> bool:
    """Bytes ``a[a_start : a_start + length]`` equal to ``b[b_start : b_start + length]``
    (False when either buffer is shorter), compared a chunk at a time."""
    view_a, view_b = memoryview(a).cast("B"), memoryview(b).cast("B")
    if len(view_a) < a_start + length or len(view_b) < b_start + length:
        return False
    for at in range(0, length, CHUNK_BYTES):
        size = min(CHUNK_BYTES, length - at)
        same = _equal(view_a[a_start + at : a_start + at + size], view_b[b_start + at : b_start + at + size])
        release(a, a_start + at, a_start + at + size)
        release(b, b_start + at, b_start + at + size)
        if not same:
            return False
    return True


def same_view(a: Bytes, b: Bytes) -> bool:
    """Two short byte ranges (a record, its value bytes) equal, compared as bytes: == of two
    memoryviews goes element by element, several times slower for a record's bytes than the
    two copies."""
    return len(a) == len(b) and bytes(a) == bytes(b)


def _equal(a: Bytes, b: Bytes) -> bool:
    """Two byte ranges equal, at memcmp speed (== of two memoryviews goes element by element)."""
    return len(a) == len(b) and bool(np.array_equal(np.frombuffer(a, np.uint8), np.frombuffer(b, np.uint8)))


def same_frames(a: Bytes, geometry_a: DataGeometry, b: Bytes, geometry_b: DataGeometry) -> bool:
    """The decoded frames of two sections are byte for byte the same."""
    length = geometry_a.end - geometry_a.start
    return geometry_b.end - geometry_b.start == length and same_bytes(a, geometry_a.start, b, geometry_b.start, length)


# --- one walk for every consumer of the frames ----------------------------------------------------

# what a consumer decodes
POINTS, POINT_REALS, WORD4, ANALOG_RAW, ANALOG = "points", "point_reals", "word4", "analog_raw", "analog"


class Decoded:
    """One block's frames, decoded on first request and kept for the other consumers: the
    points (:class:`~c3dfix.datasection.PointData`) or their stored reals, the stored analog samples and the
    scaled ones (from the stored ones, as :func:`~c3dfix.datasection.scale_analog` scales)."""

    def __init__(self, buffer: Buffer, block: FrameBlock, codec: Codec, calibration: AnalogCalibration):
        self.buffer, self.block, self.codec, self.calibration = buffer, block, codec, calibration

    @cached_property
    def points(self) -> PointData:
        return decode_points(self.buffer, self.block.geometry, self.codec)

    @cached_property
    def point_reals(self) -> np.ndarray:
        """(frames, points, 4) float32: the points' words of real storage as stored, before word
        4 is taken apart: what a check that most blocks pass looks at first."""
        g = self.block.geometry
        reals = self.codec.strided(self.buffer, g.start, g.frames, g.frame_size, g.point_words, "float32")
        return reals.reshape(g.frames, g.point_count, 4)

    @cached_property
    def word4_negative(self) -> np.ndarray:
        """(frames, points): word 4 is negative.  In integer storage that is what makes a point
        invalid, and it is read alone (from the decoded points when some consumer decoded them)."""
        if "points" in self.__dict__:
            return self.points.word4 < 0
        g = self.block.geometry
        words = self.codec.strided(self.buffer, g.start, g.frames, g.frame_size, g.point_words, "int16")
        return words[:, 3::4] < 0

    @cached_property
    def analog_raw(self) -> np.ndarray:
        return decode_analog_raw(self.buffer, self.block.geometry, self.codec, self.calibration.unsigned)

    @cached_property
    def analog(self) -> np.ndarray:
        return scale_analog(self.analog_raw, self.calibration)


class FrameConsumer(Protocol):
    """What a consumer of the frames offers :func:`scan`: what it decodes (of POINTS, WORD4,
    ANALOG_RAW, ANALOG; empty when it has nothing to do), and a call per block."""

    needs: frozenset[str]

    def visit(self, decoded: Decoded) -> None: ...


def scan(
    buffer: Buffer,
    geometry: DataGeometry,
    codec: Codec,
    calibration: AnalogCalibration,
    consumers: Sequence[FrameConsumer],
) -> None:
    """Walk the frames once (:func:`walk`) for every consumer that needs them: each block is
    decoded as far as the consumers need, in one order (points before word 4, so word 4 comes
    from the points when they are decoded anyway), and given to each consumer in turn."""
    active = [consumer for consumer in consumers if consumer.needs]
    if not active:
        return
    needs = frozenset().union(*(consumer.needs for consumer in active))
    for block in walk(buffer, geometry):
        decoded = Decoded(buffer, block, codec, calibration)
        if POINTS in needs:
            decoded.points  # noqa: B018  (decoded first: word 4 comes from it)
        for consumer in active:
            consumer.visit(decoded)
