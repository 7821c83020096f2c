"""The data section: frame geometry and vectorized decoding of points and analog samples.

Frames are ``P`` point records of four words followed by ``S`` analog samples of ``A``
channels each, all in one word size (int16 when the scale is positive, real32 when it is
negative).  Decoding builds one strided view over the section for the points and one for
the analog block and converts them a cache-sized block of frames at a time, straight into
the result arrays (format §5.1); nothing is decoded until a caller asks for it, and nothing
is allocated for frames the file does not hold (a hostile frame count costs nothing).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .codecs import INT16_MIN, UINT16_MAX, Buffer, Codec
from .enums import Word

BLOCK = 512


def block_offset(block: int) -> int:
    """Byte offset of 1-based block number ``block``."""
    return (block - 1) * BLOCK


def round_up_to_block(offset: int) -> int:
    return -(-offset // BLOCK) * BLOCK


def bytes_per_word(float_storage: bool) -> int:
    """Bytes per stored word: a real32, or an int16 (format §5.1)."""
    return 4 if float_storage else 2


def bytes_per_frame(point_count: int, analog_words: int, float_storage: bool) -> int:
    """Bytes per frame: four words per point, then the analog words of the frame (channels x
    samples per frame)."""
    return (4 * point_count + analog_words) * bytes_per_word(float_storage)


@dataclass(frozen=True)
class DataGeometry:
    """Where the frames are and what each holds.

    The derived sizes are computed once per geometry (``cached_property`` writes the
    instance's ``__dict__``, which a frozen dataclass allows): every rule, the writer and the
    diff ask for ``frame_size`` and ``frames`` again and again, about 170 times per repaired
    file."""

    start: int  # byte offset of frame 0
    point_count: int  # P
    analog_channels: int  # A
    samples_per_frame: int  # S
    float_storage: bool  # real32 words (scale < 0) or int16 words
    scale: float  # POINT:SCALE as stored (sign included)
    declared_frames: int  # N from the parameters / header
    file_size: int

    @cached_property
    def word_size(self) -> int:
        return bytes_per_word(self.float_storage)

    @cached_property
    def point_words(self) -> int:
        return 4 * self.point_count

    @cached_property
    def analog_words(self) -> int:
        return self.analog_channels * self.samples_per_frame

    @cached_property
    def frame_size(self) -> int:
        return bytes_per_frame(self.point_count, self.analog_words, self.float_storage)

    @cached_property
    def available_frames(self) -> int:
        """Whole frames the file holds after ``start`` (unbounded by the declared count)."""
        if self.frame_size == 0:
            return 0
        return max(0, self.file_size - self.start) // self.frame_size

    @cached_property
    def frames(self) -> int:
        """Frames that are both declared and present: the ones that get decoded."""
        if self.frame_size == 0:
            return self.declared_frames
        return min(self.declared_frames, self.available_frames)

    @cached_property
    def end(self) -> int:
        """First byte after the last decoded frame."""
        return self.start + self.frames * self.frame_size

    @cached_property
    def truncated(self) -> bool:
        return self.frame_size > 0 and self.declared_frames > self.available_frames

    def part(self, first: int, count: int) -> DataGeometry:
        """Frames ``first .. first + count - 1`` as a geometry of their own, so that the
        decoders run on a block of frames unchanged (frameblocks, and the cache-sized steps of
        :func:`decode_points`)."""
        return dataclasses.replace(self, start=self.start + first * self.frame_size, declared_frames=count)


ROTATION_VALUES = 17  # reals per ROTATION sub-frame and item: a 4x4 transform and a reliability value


def rotation_block(block: float | None, used: float | None, ratio: float | None, frames: int) -> tuple[int, int] | None:
    """(offset, length) of the ROTATION extension block (format §5.9: per frame, RATIO sub-frames
    of USED transforms of 17 reals) from ROTATION:DATA_START, USED and RATIO; None when the
    parameters declare none."""
    if not block or not used or block < 1 or used < 0:
        return None
    return block_offset(int(block)), int(frames * (ratio or 1) * used * ROTATION_VALUES * 4)


class Cut(Word):
    """Where an incomplete source ends (``SourceExtent.cut``)."""

    NONE = "none"  # complete: every declared frame is in the file
    PARAMETERS = "parameters"  # the record chain runs into the end of the file before it ends
    BEFORE_DATA = "before_data"  # the chain is whole, the file ends before the declared data start
    DATA = "data"  # the file ends inside a frame, or at a frame boundary before the declared count
    ROTATION = "rotation"  # the frames are whole, the ROTATION block after them is not (format §5.9)


@dataclass(frozen=True)
class SourceExtent:
    """What the source declares against what the file holds (format §5.6, D-01).

    A writer given an incomplete source writes the recovered frames but must not shrink what
    the source declares: the counts below are the stored ones (header words 2, 3, 10 and
    POINT:USED / ANALOG:USED, None when missing), whatever the data prove, so a 51-point
    trial cut after its header stays a 51-point trial with 0 frames.  The reader reports
    ``SOURCE_TRUNCATED`` exactly when ``complete`` is false, with :meth:`describe` as the
    message."""

    cut: Cut
    offset: int  # where the source is cut: the first missing byte of the data, or the cut record
    file_size: int
    declared_frames: int  # the frame count the reader chose among the declared ones
    recovered_frames: int  # whole frames in the file (decoded)
    frame_size: int  # bytes per frame of the chosen layout; 0 when no layout was found
    partial_frame_bytes: int  # bytes of the cut frame after the last whole one
    data_start: int | None  # byte offset of frame 0 as read or declared; None when nothing declares one
    header_points: int  # header word 2
    header_analog_values: int  # header word 3 (channels x samples per frame)
    header_samples_per_frame: int  # header word 10
    used_points: int | None  # POINT:USED
    used_analog: int | None  # ANALOG:USED
    rotation: tuple[int, int] | None = None  # (offset, declared length) of a ROTATION block, if any

    @property
    def complete(self) -> bool:
        return self.cut is Cut.NONE

    def describe(self) -> str:
        """What was declared and what was recovered, in one line."""
        data = (
            f"data for {self.recovered_frames:,} of {self.declared_frames:,} declared frames"
            if self.declared_frames or self.cut is not Cut.DATA
            else f"no frame count declared; data for {self.recovered_frames:,} whole frames"
        )
        if self.cut is Cut.PARAMETERS:
            where = (
                f"the parameter chain ends inside a record at byte {self.offset}"
                if self.offset < self.file_size
                else f"the parameter chain is cut at byte {self.offset} before it ends"
            )
            return f"{where}; the file ends at byte {self.file_size}" + (f"; {data}" if self.declared_frames else "")
        if self.cut is Cut.ROTATION and self.rotation is not None:
            start, length = self.rotation
            held = max(0, self.file_size - start)
            return f"the ROTATION block at byte {start} holds {held:,} of its {length:,} declared bytes; {data}"
        if self.cut is Cut.BEFORE_DATA:
            return f"the file ends at byte {self.file_size}, before the data start at byte {self.data_start}; {data}"
        if self.partial_frame_bytes:
            return (
                f"{data}; frame {self.recovered_frames + 1:,} is cut after "
                f"{self.partial_frame_bytes:,} of {self.frame_size:,} bytes"
            )
        if self.cut is Cut.DATA:
            return (
                f"{data}; the file ends after frame {self.recovered_frames:,}"
                if self.recovered_frames
                else (f"{data}; the file ends at the data start")
            )
        return f"all {self.declared_frames:,} declared frames are in the file"


@dataclass(frozen=True)
class PointData:
    """Decoded point records.

    ``points`` is float32 ``(frames, points, 4)``: x, y, z in file units (integer storage
    multiplied by the scale) and the residual (low byte of word 4 times ``|scale|``), with
    -1.0 as residual for points that are not valid (word 4 negative, not a 16-bit value, or
    NaN coordinates).  ``camera_masks`` is uint8 ``(frames, points)``, bit 0 = camera 1,
    0 for invalid points.  ``word4`` keeps the integer word 4 and ``word4_kind`` how a float
    word 4 was read."""

    points: np.ndarray
    camera_masks: np.ndarray
    word4: np.ndarray
    word4_kind: np.ndarray  # int8 (frames, points): a Word4Kind value

    def rows(self, first: int, count: int) -> PointData:
        """Frames ``first .. first + count - 1``: views that a block's decode fills in place."""
        rows = slice(first, first + count)
        return PointData(self.points[rows], self.camera_masks[rows], self.word4[rows], self.word4_kind[rows])


class Word4Kind:
    """How a float word 4 was read (``PointData.word4_kind``)."""

    PLAIN = 0  # a 16-bit integer value
    UNSIGNED = 1  # 32768..65535: the unsigned reading of a negative word (the 65535.0 marker)
    HALVES = 2  # two equal int16 halves instead of a float (D-06)
    NOT_A_WORD = 3  # non-integral, NaN or out of range: the point is invalid


class _Scratch:
    """Temporaries of a blockwise decode, allocated at the first block and reused by every
    other: a fresh temporary per block costs more than its arithmetic, because the
    allocator hands a freed block's memory back to the system and the next block's
    temporaries page-fault again (measured: half of a point block's time)."""

    def __init__(self) -> None:
        self._arrays: dict[tuple[str, type], np.ndarray] = {}

    def get(self, name: str, shape: tuple[int, ...], dtype: type) -> np.ndarray:
        """Temporary ``name`` as ``shape``: its old contents are garbage."""
        key = name, dtype
        size = math.prod(shape)
        array = self._arrays.get(key)
        if array is None or array.size < size:
            array = self._arrays[key] = np.empty(size, dtype)
        return array[:size].reshape(shape)


def all_words(word4: np.ndarray, highest: int = UINT16_MAX) -> bool:
    """Every real word 4 of a block is a word, as :func:`_word4_from_float` tells one: a whole
    number in -32768..``highest`` (NaN and infinities are not).  ``highest`` 32767 leaves out
    the unsigned reading of a negative word: then every word 4 is a plain one."""
    return bool(np.array_equal(word4, np.clip(np.trunc(word4), INT16_MIN, highest)))


def _word4_from_float(values: np.ndarray, scratch: _Scratch) -> tuple[np.ndarray, np.ndarray]:
    """Float word 4 -> (int32 value, is-a-word mask), both scratch arrays: round toward zero
    and keep only values that are integers in -32768..65535 (32768..65535 being the unsigned
    reading of a negative word, e.g. the 65535.0 invalid marker, format §5.2).  The value is
    garbage where the mask is false.  Few passes: this runs over every point of every frame.

    Clipping first puts every value in range, NaN aside, so the integer conversion is exact;
    a value that was out of range comes back as the bound, which differs from it, so one
    comparison tests both "integral" and "in range"."""
    whole = scratch.get("whole", values.shape, np.int32)
    back = scratch.get("back", values.shape, np.float32)
    is_word = scratch.get("is_word", values.shape, np.bool_)
    np.clip(values, INT16_MIN, UINT16_MAX, out=back)
    with np.errstate(invalid="ignore"):
        np.copyto(whole, back, casting="unsafe")  # rounds toward zero; NaN becomes INT_MIN
    np.copyto(back, whole, casting="unsafe")
    np.equal(back, values, out=is_word)
    return whole, is_word


def _word4_halves(buffer: Buffer, geometry: DataGeometry, codec: Codec) -> np.ndarray:
    """Each point's word-4 float read as its two 16-bit halves, ``(frames, points, 2)``."""
    words = codec.strided(
        buffer, geometry.start, geometry.frames, geometry.frame_size, 8 * geometry.point_count, "int16"
    )
    return words.reshape(geometry.frames, geometry.point_count, 8)[..., 6:8]


POINTS_PER_BLOCK = 1 << 16  # points decoded per step: a block's temporaries stay in the CPU cache
_XYZ = np.array([True, True, True, False]).view(np.uint32)[0]  # a point's isnan flags as one word: x, y, z


def decode_points(buffer: Buffer, geometry: DataGeometry, codec: Codec) -> PointData:
    """Every point of ``geometry``'s frames, decoded a block of frames at a time straight
    into the result arrays.  The decode takes a dozen passes over per-point temporaries: over
    a block they stay in the CPU cache, each result page is written while its block is hot,
    and the peak memory is the result plus one block's temporaries."""
    frames, count = geometry.frames, geometry.point_count
    out = _empty_points(frames, count)
    step = max(1, POINTS_PER_BLOCK // count) if count else max(1, frames)
    if frames <= step:  # one block: the geometry and the arrays as they are
        return _decode_point_block(buffer, geometry, codec, out)
    scratch = _Scratch()
    for first in range(0, frames, step):
        rows = min(step, frames - first)
        _decode_point_block(buffer, geometry.part(first, rows), codec, out.rows(first, rows), scratch)
    return out


def _empty_points(frames: int, count: int) -> PointData:
    return PointData(
        np.empty((frames, count, 4), np.float32),
        np.empty((frames, count), np.uint8),
        np.empty((frames, count), np.int16),
        np.empty((frames, count), np.int8),
    )


def _decode_point_block(
    buffer: Buffer,
    geometry: DataGeometry,
    codec: Codec,
    out: PointData | None = None,
    scratch: _Scratch | None = None,
) -> PointData:
    """The points of ``geometry``'s frames, into ``out`` (new arrays when None)."""
    out = _empty_points(geometry.frames, geometry.point_count) if out is None else out
    scratch = _Scratch() if scratch is None else scratch
    if geometry.float_storage:
        valid = _float_points(buffer, geometry, codec, out, scratch)
    else:
        valid = _integer_points(buffer, geometry, codec, out, scratch)
    _residuals_and_masks(out, valid, geometry.scale, scratch)
    return out


def _float_points(
    buffer: Buffer, geometry: DataGeometry, codec: Codec, out: PointData, scratch: _Scratch
) -> np.ndarray:
    """The reals into ``out.points``, their word 4 into ``out.word4`` and ``out.word4_kind``;
    returns which points are valid: word 4 is a non-negative word and x, y, z are not NaN."""
    shape = out.word4.shape
    flat = out.points.reshape(geometry.frames, geometry.point_words)  # a view: ``out`` is contiguous
    codec.strided(
        buffer, geometry.start, geometry.frames, geometry.frame_size, geometry.point_words, "float32", out=flat
    )
    reals = scratch.get("reals", shape, np.float32)
    np.copyto(reals, out.points[..., 3])
    whole, valid = _word4_from_float(reals, scratch)
    np.greater_equal(whole, 32768, out=out.word4_kind.view(np.bool_))  # Word4Kind.UNSIGNED or PLAIN
    np.copyto(out.word4, whole, casting="unsafe")  # 32768..65535 wrap to the negative word they stand for
    if not valid.all():
        _halves(buffer, geometry, codec, out, valid)
    test = scratch.get("test", shape, np.bool_)
    if out.points.size and np.isnan(out.points.max()):  # the maximum is NaN when any value is
        # one contiguous isnan over whole points, read four flags at a time, beats three
        # over the strided x, y and z
        nan = scratch.get("nan", out.points.shape, np.bool_)
        np.isnan(out.points, out=nan)
        nan_xyz = nan.view(np.uint32)[..., 0]
        nan_xyz &= _XYZ
        np.equal(nan_xyz, 0, out=test)
        valid &= test
    np.greater_equal(out.word4, 0, out=test)
    valid &= test
    return valid


def _halves(buffer: Buffer, geometry: DataGeometry, codec: Codec, out: PointData, valid: np.ndarray) -> None:
    """A value that is no 16-bit integer but whose two halves are equal was written as two
    int16 words instead of a float (D-06): the half is the word.  Marks such points valid in
    ``valid`` and the others that are no word NOT_A_WORD (word 0)."""
    out.word4[~valid] = 0
    halves = _word4_halves(buffer, geometry, codec)
    as_halves = ~valid & (halves[..., 0] == halves[..., 1])
    out.word4[as_halves] = halves[..., 0][as_halves]
    out.word4_kind[as_halves] = Word4Kind.HALVES
    valid |= as_halves
    out.word4_kind[~valid] = Word4Kind.NOT_A_WORD


def _integer_points(
    buffer: Buffer, geometry: DataGeometry, codec: Codec, out: PointData, scratch: _Scratch
) -> np.ndarray:
    """The int16 words scaled into ``out.points`` and word 4 as stored; returns which
    points are valid: every word 4 is a word, so its sign alone says."""
    frames, count = geometry.frames, geometry.point_count
    words = scratch.get("words", (frames, geometry.point_words), np.int16)
    codec.strided(buffer, geometry.start, frames, geometry.frame_size, geometry.point_words, "int16", out=words)
    words = words.reshape(frames, count, 4)
    with np.errstate(over="ignore"):  # a garbage scale gives inf, not a warning
        # one pass over whole rows (word 4 is scaled too, and overwritten by the residual)
        np.multiply(words, np.float32(geometry.scale), out=out.points, dtype=np.float32)
    np.copyto(out.word4, words[..., 3])
    out.word4_kind.fill(Word4Kind.PLAIN)
    return np.greater_equal(out.word4, 0, out=scratch.get("is_word", out.word4.shape, np.bool_))


def _residuals_and_masks(out: PointData, valid: np.ndarray, scale: float, scratch: _Scratch) -> None:
    """Residual (low byte of word 4 times ``|scale|``, -1.0 when invalid) into
    ``out.points[..., 3]`` and the camera bits (high byte without its sign bit, 0 when
    invalid) into ``out.camera_masks``; a block of valid points only skips the masking."""
    shape = out.word4.shape
    byte = scratch.get("byte", shape, np.int16)
    residual = scratch.get("reals", shape, np.float32)
    np.bitwise_and(out.word4, 0xFF, out=byte)
    np.copyto(residual, byte)
    with np.errstate(over="ignore"):
        residual *= np.float32(abs(scale))
    np.bitwise_and(out.word4.view(np.uint8)[..., _HIGH_BYTE::2], 0x7F, out=out.camera_masks)
    if not valid.all():
        invalid = scratch.get("test", shape, np.bool_)
        np.logical_not(valid, out=invalid)
        np.copyto(residual, np.float32(-1.0), where=invalid)
        keep = np.negative(valid.view(np.uint8), out=invalid.view(np.uint8))  # 0xFF where valid, else 0
        np.bitwise_and(out.camera_masks, keep, out=out.camera_masks)
    out.points[..., 3] = residual


_HIGH_BYTE = 1 if np.little_endian else 0  # where a native int16's high byte is


@dataclass(frozen=True)
class AnalogCalibration:
    """Per-channel OFFSET and SCALE (padded to the channel count) and GEN_SCALE."""

    offsets: np.ndarray
    scales: np.ndarray
    gen_scale: float
    unsigned: bool  # samples are uint16 (ANALOG:FORMAT = UNSIGNED, integer storage)


def decode_analog_raw(buffer: Buffer, geometry: DataGeometry, codec: Codec, unsigned: bool) -> np.ndarray:
    """``(frames * samples_per_frame, channels)`` as stored: int16/uint16 or float32."""
    frames, channels = geometry.frames, geometry.analog_channels
    kind = "float32" if geometry.float_storage else "uint16" if unsigned else "int16"
    offset = geometry.start + geometry.point_words * geometry.word_size
    values = codec.strided(buffer, offset, frames, geometry.frame_size, geometry.analog_words, kind)
    return values.reshape(frames * geometry.samples_per_frame, channels)


def decode_analog(buffer: Buffer, geometry: DataGeometry, codec: Codec, calibration: AnalogCalibration) -> np.ndarray:
    """float64 ``(frames * samples_per_frame, channels)``: :func:`scale_analog` of
    :func:`decode_analog_raw`, without the stored samples as a whole array: each block of
    frames is widened from the buffer straight into the result and scaled there while it is
    in the CPU cache.

    Bit for bit the same, with one exception that no block size can avoid: where a NaN
    sample meets a NaN OFFSET or factor, numpy's loops return either NaN's payload depending
    on where the element falls in a loop (it is NaN either way)."""
    frames, samples = geometry.frames, geometry.samples_per_frame
    out = np.empty((frames * samples, geometry.analog_channels), dtype=np.float64)
    if not out.size:
        return out
    kind = "float32" if geometry.float_storage else "uint16" if calibration.unsigned else "int16"
    start = geometry.start + geometry.point_words * geometry.word_size
    scaling = _Scaling.of(calibration)
    step = max(1, BLOCK_VALUES // geometry.analog_words)
    with np.errstate(over="ignore", invalid="ignore"):  # see scale_analog
        for first in range(0, frames, step):
            rows = min(step, frames - first)
            target = out[first * samples : (first + rows) * samples]
            offset = start + first * geometry.frame_size
            codec.strided(
                buffer, offset, rows, geometry.frame_size, geometry.analog_words, kind, out=target.reshape(rows, -1)
            )
            scaling.apply(target)
    return out


def scale_analog(raw: np.ndarray, calibration: AnalogCalibration) -> np.ndarray:
    """(raw - OFFSET) x SCALE x GEN_SCALE per channel, in float64 (format §5.3), into one new
    array a block of rows at a time: each block is widened into the result, and the
    subtraction and multiplication find it still in the CPU cache."""
    out = np.empty(raw.shape, dtype=np.float64)
    if not out.size:
        return out
    scaling = _Scaling.of(calibration)
    step = max(1, BLOCK_VALUES // raw.shape[1])
    # signalling NaN samples (widened) and garbage calibration (inf, NaN) give inf and NaN,
    # as stored, without a warning
    with np.errstate(over="ignore", invalid="ignore"):
        for first in range(0, len(raw), step):
            target = out[first : first + step]
            np.copyto(target, raw[first : first + step])
            scaling.apply(target)
    return out


@dataclass(frozen=True)
class _Scaling:
    """One calibration's per-channel operands, also repeated ``tile`` times.

    numpy's inner loop runs along a row, and a row of a dozen channels costs more in loop
    overhead than in arithmetic, so rows are taken ``tile`` samples at a time against the
    tiled values (the same numbers, the same operations)."""

    offsets: np.ndarray
    factors: np.ndarray  # SCALE x GEN_SCALE
    tile: int
    tiled_offsets: np.ndarray
    tiled_factors: np.ndarray
    subtract: bool  # some offset is not +0.0
    multiply: bool  # some factor is not 1.0

    @classmethod
    def of(cls, calibration: AnalogCalibration) -> _Scaling:
        offsets, factors = calibration.offsets, calibration.scales * calibration.gen_scale
        tile = max(1, ROW_VALUES // max(1, offsets.size))
        return cls(
            offsets,
            factors,
            tile,
            np.tile(offsets, tile),
            np.tile(factors, tile),
            subtract=bool(offsets.any() or np.signbit(offsets).any()),  # x - (-0.0) turns -0.0 into +0.0
            multiply=not (factors == 1.0).all(),
        )

    def apply(self, values: np.ndarray) -> None:
        """Scale float64 ``values`` (contiguous, a row per sample) in place; the caller
        silences overflow and invalid.  Subtracting +0.0 and multiplying by 1.0 change no
        bit of any float64 (-0.0 and NaN included), so a calibration of all zero offsets or
        all unit factors skips that pass."""
        whole = len(values) - len(values) % self.tile
        tiled = values[:whole].reshape(-1, self.tiled_offsets.size)
        rest = values[whole:]
        if self.subtract:
            tiled -= self.tiled_offsets
            rest -= self.offsets
        if self.multiply:
            tiled *= self.tiled_factors
            rest *= self.factors


ROW_VALUES = 1024  # values per row of a per-channel operation
BLOCK_VALUES = 1 << 15  # values per block of analog scaling


def pad(values: np.ndarray | None, count: int, fill: float) -> np.ndarray:
    """``values`` cut or padded with ``fill`` to ``count`` entries (spec V-08)."""
    out = np.full(count, fill, dtype=np.float64)
    if values is not None:
        used = min(count, values.size)
        out[:used] = values.reshape(-1)[:used]
    return out
