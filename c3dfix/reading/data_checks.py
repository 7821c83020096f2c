"""The data section against the file size, and the content of the frames (format §5.6, §9.5).

Size rules run at read time.  Content rules need decoded frames, so they run when the
findings are first asked for (`C3DFile.findings`), keeping `read()` itself lazy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..codecs import INT16_MAX
from ..datasection import BLOCK, DataGeometry, PointData, Word4Kind, all_words, round_up_to_block
from ..findings import Finding, Rule, Severity
from ..frameblocks import POINT_REALS, POINTS, WORD4, Decoded, scan
from .chain_recovery import SPARE_BLOCKS
from .context import ReadContext

FLOAT32_MAX = float(np.finfo(np.float32).max)  # a larger scale is inf as the decode's float32

if TYPE_CHECKING:
    from ..model import C3DFile

DATA_TRUNCATED = Rule(
    "DATA_TRUNCATED",
    Severity.WARNING,
    "the file holds fewer frames than declared (D-01)",
    "declared frames x frame size runs past the end of the file",
    "the whole frames present are decoded; the partial frame is kept as a tail span",
)
TRAILING_BYTES = Rule(
    "TRAILING_BYTES",
    Severity.WARNING,
    "bytes after the data that are not block padding (D-02, §5.9)",
    "the file continues past the block boundary after the last frame (and past one extra zero block)",
    "kept verbatim as a tail span; the message says how many more whole frames would fit",
)
PADDING_NONZERO = Rule(
    "PADDING_NONZERO",
    Severity.INFO,
    "the fill after the last frame up to the block boundary is not zero (§5.6)",
    "non-zero bytes between the last frame and the next block boundary",
    "kept verbatim as padding",
)
NO_DATA_SECTION = Rule(
    "NO_DATA_SECTION",
    Severity.WARNING,
    "no usable data start: neither POINT:DATA_START nor header word 9 points into the file after the parameters",
    "both candidates are 0, 1, inside the parameters or past the end",
    "no frames decoded; the bytes after the parameters are kept as a tail span",
)
WORD4_AS_HALVES = Rule(
    "WORD4_AS_HALVES",
    Severity.WARNING,
    "the residual word of float points was written as two int16 halves instead of a float value (D-06)",
    "word-4 floats that are not 16-bit integers and whose two halves are equal",
    "the half is decoded as the residual word; bytes kept",
)
WORD4_NOT_A_WORD = Rule(
    "WORD4_NOT_A_WORD",
    Severity.WARNING,
    "float residual words that are no 16-bit integer (D-05, D-06)",
    "non-integral, NaN or out-of-range word-4 floats",
    "those points are treated as invalid; bytes kept",
)
INVALID_MARKER_UNSIGNED = Rule(
    "INVALID_MARKER_UNSIGNED",
    Severity.INFO,
    "invalid points marked 65535.0 (the unsigned reading of -1, §5.2)",
    "float word 4 in 32768..65535",
    "read as the signed 16-bit word: those points are invalid",
)
NAN_COORDINATES = Rule(
    "NAN_COORDINATES",
    Severity.INFO,
    "NaN coordinates with a valid-looking residual word (D-05)",
    "x, y or z is NaN while word 4 >= 0",
    "those points are treated as invalid; bytes kept",
)
ALL_POINTS_INVALID = Rule(
    "ALL_POINTS_INVALID",
    Severity.INFO,
    "every point of every frame is marked invalid (D-04)",
    "word 4 < 0 everywhere",
    "coordinates still decoded; residual -1 marks them invalid",
)

RULES = (
    DATA_TRUNCATED,
    TRAILING_BYTES,
    PADDING_NONZERO,
    NO_DATA_SECTION,
    WORD4_AS_HALVES,
    WORD4_NOT_A_WORD,
    INVALID_MARKER_UNSIGNED,
    NAN_COORDINATES,
    ALL_POINTS_INVALID,
)
# the per-point content rules, in the order of the masks :func:`_quirk_masks` returns
FRAME_RULES = (WORD4_AS_HALVES, WORD4_NOT_A_WORD, INVALID_MARKER_UNSIGNED, NAN_COORDINATES)


def check_size(ctx: ReadContext, geometry: DataGeometry, parameters_end: int) -> None:
    size, buf = ctx.size, ctx.buffer
    if geometry.start - parameters_end >= BLOCK:
        ctx.report(
            SPARE_BLOCKS,
            parameters_end,
            f"{(geometry.start - parameters_end) // BLOCK} spare blocks between the parameters and the data",
        )
    if geometry.truncated:
        ctx.report(
            DATA_TRUNCATED,
            geometry.end,
            f"{geometry.declared_frames} frames declared, {geometry.available_frames} in the file",
        )
        return
    end = geometry.end
    padded = min(round_up_to_block(end), size)
    if any(buf[end:padded]):
        ctx.report(PADDING_NONZERO, end, f"{padded - end} bytes of non-zero fill after the last frame")
    extra_zero_block = size == padded + BLOCK and not any(buf[padded:size])
    if size > padded and not extra_zero_block:
        frames = (size - end) // geometry.frame_size if geometry.frame_size else 0
        ctx.report(
            TRAILING_BYTES,
            padded,
            f"{size - padded} bytes after the data" + (f" ({frames} more whole frames would fit)" if frames else ""),
        )


def check_no_data(ctx: ReadContext, parameters_end: int) -> None:
    assert ctx.header is not None, "the header is decoded before the data section"
    ctx.report(
        NO_DATA_SECTION,
        16,
        f"header word 9 = {ctx.header.data_start}; nothing after byte {parameters_end} can be decoded",
    )


class PointChecks:
    """The content findings of the points, gathered a block at a time by the walk the content
    checks share (:func:`c3dfix.frameblocks.scan`), each at the offset of the first point
    showing the quirk: counts add up over the blocks, the first offset is the first block's
    that shows the quirk.  The tallies are lists in the order of :data:`FRAME_RULES` (a rule is
    a frozen dataclass: hashing it hashes its five strings, and a small file paid more for that
    than for its frames).  Integer storage with a finite scale reads only word 4's sign; real
    storage decodes the points only in a block whose stored reals could show a quirk."""

    def __init__(self, c3d: C3DFile):
        geometry = self.geometry = c3d.geometry
        active = geometry is not None and geometry.frames > 0 and geometry.point_count > 0
        self.plain = geometry is not None and _plain_integer(geometry)
        self.reals = geometry is not None and geometry.float_storage
        self.needs = (
            frozenset() if not active else frozenset({WORD4 if self.plain else POINT_REALS if self.reals else POINTS})
        )
        self.counts = [0] * len(FRAME_RULES)
        self.first: list[int | None] = [None] * len(FRAME_RULES)
        self.all_invalid = True

    def visit(self, decoded: Decoded) -> None:
        if self.plain:
            if self.all_invalid:  # the walk goes on to the end: it releases each block's pages
                self.all_invalid = bool(decoded.word4_negative.all())
            return
        assert self.geometry is not None
        if self.reals and "points" not in decoded.__dict__ and _plain_reals(decoded.point_reals):
            if self.all_invalid:
                self.all_invalid = bool((decoded.point_reals[..., 3] < 0).all())
            return
        block, data = decoded.block, decoded.points
        for index, mask in enumerate(_quirk_masks(data)):
            found = int(np.count_nonzero(mask))
            if not found:
                continue
            if self.first[index] is None:
                frame, point = np.argwhere(mask)[0]
                self.first[index] = (
                    block.start + int(frame) * self.geometry.frame_size + int(point) * 4 * self.geometry.word_size
                )
            self.counts[index] += found
        self.all_invalid = self.all_invalid and bool((data.points[..., 3] < 0).all())

    def findings(self) -> list[Finding]:
        geometry = self.geometry
        if not self.needs or geometry is None:
            return []
        total = geometry.frames * geometry.point_count
        findings = [
            rule.finding(offset, f"{count} of {total} points")
            for rule, count, offset in zip(FRAME_RULES, self.counts, self.first)
            if offset is not None
        ]
        if self.all_invalid:
            findings.append(_all_invalid(geometry))
        return findings


def check_frames(c3d: C3DFile) -> list[Finding]:
    """The points' content findings (:class:`PointChecks`) in a walk of their own."""
    checks = PointChecks(c3d)
    if c3d.geometry is not None:
        scan(c3d.buffer, c3d.geometry, c3d.codec, c3d.calibration, [checks])
    return checks.findings()


def _all_invalid(geometry: DataGeometry) -> Finding:
    """ALL_POINTS_INVALID, worded alike by the integer check and the point decode."""
    total = geometry.frames * geometry.point_count
    return ALL_POINTS_INVALID.finding(geometry.start, f"all {total} points are invalid")


def _plain_integer(geometry: DataGeometry) -> bool:
    """Integer storage with a scale that is finite as float32: an int16 times it is finite or
    inf, never NaN, and word 4 is always a plain word, so no per-point rule can fire and only word 4's sign
    matters (a tiny file paid more for a full point decode than for anything it reads)."""
    return not geometry.float_storage and abs(geometry.scale) <= FLOAT32_MAX


def _plain_reals(reals: np.ndarray) -> bool:
    """A block of real points none of whose quirks can fire (most blocks): no NaN, and every
    word 4 a whole number in -32768..32767, so it is a plain word and a point is valid
    exactly where it is not negative.  Four passes instead of a full decode's dozen."""
    if np.isnan(reals.max()):  # the maximum is NaN when any value is
        return False
    return all_words(np.ascontiguousarray(reals[..., 3]), INT16_MAX)  # (passes over a copy beat strided ones)


def _quirk_masks(data: PointData) -> tuple[np.ndarray, ...]:
    """Per point of one block (of at least one frame): halves, not a word, unsigned marker,
    NaN with a valid word; none for a block without NaN and with every word 4 plain, as most
    are (two whole-array tests instead of eight masks and counts: the minimum of the points
    is NaN when any value is, residuals included, which only costs the full test)."""
    kind, points = data.word4_kind, data.points
    if not kind.any() and not np.isnan(points.min()):
        return ()
    nan = np.isnan(points[..., 0]) | np.isnan(points[..., 1]) | np.isnan(points[..., 2])  # no short-axis reduce
    return (
        kind == Word4Kind.HALVES,
        kind == Word4Kind.NOT_A_WORD,
        kind == Word4Kind.UNSIGNED,
        nan & (data.word4 >= 0) & (kind != Word4Kind.NOT_A_WORD),
    )
