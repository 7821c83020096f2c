"""Values in a processor-independent form, and how two of them compare.

The diff compares what a file *means*, so a value is decoded exactly (reals to float64, counts
unsigned) before it is compared; within one processor the stored bits are compared instead,
so NaN payloads and DEC dirty zeros count.
"""

from __future__ import annotations

import numpy as np

from ..datasection import DataGeometry, all_words, decode_points
from ..model import C3DFile, word4_halves
from ..parameters import Parameter
from ..records import TYPE_FLOAT, TYPE_INT16


def show(value: object) -> str:
    """A value for a difference line: at most 8 numbers or 60 bytes."""
    if isinstance(value, np.ndarray):
        flat = value.reshape(-1)
        text = np.array2string(flat[:8], separator=", ", max_line_width=10**6)
        return text[:-1] + f", ... ({flat.size} values)]" if flat.size > 8 else text
    if isinstance(value, (bytes, bytearray, memoryview)):
        value = bytes(value)
        return repr(value[:60]) + ("..." if len(value) > 60 else "")
    return repr(value)


def parameter_values(parameter: Parameter) -> bytes | np.ndarray:
    """A value in a processor-independent form: raw bytes for char and byte, exact numbers else."""
    record = parameter.record
    if record.type_code == TYPE_INT16:
        return parameter.codec.uint16(record.data)
    if record.type_code == TYPE_FLOAT:
        return parameter.codec.float64(record.data)
    return bytes(record.data)


def same_numbers(a: np.ndarray, b: np.ndarray, dec: bool) -> np.ndarray:
    """Element-wise: equal values, NaN equal to NaN (same payload when both are IEEE), and the
    sign of zero kept — except into or out of DEC, which has no -0.0."""
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    if not dec:
        same &= np.signbit(a) == np.signbit(b)
    return same


def cleared_zeros(a: np.ndarray, b: np.ndarray) -> int:
    """How many -0.0 of A are +0.0 in B (the one change a conversion into DEC makes)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        return 0
    return int(np.count_nonzero((a == 0) & (b == 0) & np.signbit(a) & ~np.signbit(b)))


def same_values(a: bytes | np.ndarray, b: bytes | np.ndarray, dec: bool) -> bool:
    if isinstance(a, bytes) or isinstance(b, bytes):
        return isinstance(a, bytes) and isinstance(b, bytes) and a == b
    return a.shape == b.shape and bool(same_numbers(np.asarray(a, float), np.asarray(b, float), dec).all())


def same_header_value(a: object, b: object, dec: bool) -> bool:
    """Header values compared after decoding (reals at their stored precision)."""
    if isinstance(a, (list, bytes)):
        return a == b
    va = np.atleast_1d(np.asarray(a, dtype=np.float64)).astype(np.float32)
    vb = np.atleast_1d(np.asarray(b, dtype=np.float64)).astype(np.float32)
    return va.shape == vb.shape and bool(same_numbers(va, vb, dec).all())


def frame_words(c3d: C3DFile, g: DataGeometry) -> np.ndarray:
    """Every stored word of the frames of ``g`` (a block of ``c3d``'s data section), decoded
    exactly: float64 for float storage, int64 for integer storage; a word 4 written as two
    int16 halves (D-06) appears as its half."""
    words = g.frame_size // g.word_size
    if not g.float_storage:
        return c3d.codec.strided(c3d.buffer, g.start, g.frames, g.frame_size, words, "uint16").astype(np.int64)
    values = c3d.codec.float64(c3d.buffer[g.start : g.end]).reshape(g.frames, words)
    if all_words(values[:, 3 : g.point_words : 4]):
        return values  # none is two halves
    points = decode_points(c3d.buffer, g, c3d.codec)
    cells = word4_halves(points)
    if len(cells):
        values[cells[:, 0], cells[:, 1] * 4 + 3] = points.word4[cells[:, 0], cells[:, 1]]
    return values
