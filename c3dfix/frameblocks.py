"""Frames a bounded block at a time: any file size in bounded memory.

Every command that walks the whole data section (check, repair, convert, diff, batch) walks
it here, as consecutive sub-geometries of at most :data:`BLOCK_BYTES` of frames.  Each block
is an ordinary :class:`~c3dfix.datasection.DataGeometry` whose first frame is the block's,
so the decoders run on a block unchanged; a small file is one block, so there is one code
path for every size.  Only the Python API's full arrays (``f.points``, ``f.analog``)
materialise the whole section, because the caller asked for them.

A memory map's touched pages count in the resident memory of the process, so a walk over a
big file also gives back the pages of each block it is done with (:func:`release`).
"""

from __future__ import annotations

import hashlib
import mmap
from collections.abc import Iterator
from dataclasses import dataclass
from typing import cast

import numpy as np

from .codecs import Buffer
from .datasection import DataGeometry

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
