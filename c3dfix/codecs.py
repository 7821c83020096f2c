"""Number formats of the three C3D processor types, vectorized over whole arrays.

The processor byte of the parameter section governs every 16-bit and 32-bit value in the
file, so every other module asks a :class:`Codec` to turn raw bytes into numbers (and back)
instead of calling ``struct`` itself.  Decoders accept any buffer (bytes, memoryview, a
numpy uint8 array or a memory map) and never copy more than the result they return.

DEC reals are VAX F_floating: two little-endian 16-bit words, sign/exponent word first,
exponent excess-128 with the hidden bit at 0.5.  The same bit pattern, with its words
swapped and read as IEEE binary32, is exactly four times the VAX value, which is what
makes an exact, branch-free numpy conversion possible (format §2.1).
"""

from __future__ import annotations

import enum
import struct

import numpy as np

Buffer = bytes | bytearray | memoryview | np.ndarray
INT16_MIN, INT16_MAX = -32768, 32767  # a 16-bit word read signed (every integer, by default; format §2.2)
UINT16_MAX = 65535  # and read unsigned (counts, pointers and frame numbers that only make sense so)


class Processor(enum.IntEnum):
    """Processor type byte values (byte 3 of the parameter section)."""

    INTEL = 84
    DEC = 85
    MIPS = 86

    @property
    def label(self) -> str:
        return self.name.lower()

    @classmethod
    def from_name(cls, name: str) -> Processor:
        try:
            return cls[name.upper()]
        except KeyError:
            raise ValueError(f"unknown processor {name!r} (intel, dec or mips)") from None


class NotRepresentable(ValueError):
    """A value that the target number format cannot hold (e.g. 1e39 or Inf as a VAX float)."""


_VAX_EXPONENT_SHIFT = np.uint32(2 << 23)  # IEEE exponent = VAX exponent - 2
_VAX_WORDS = struct.Struct("<HH")  # sign/exponent word, then the low fraction word
_IEEE_BITS = struct.Struct("<I").pack
_IEEE_FROM_BITS = struct.Struct("<f").unpack


def _as(raw: Buffer, dtype: np.dtype | type = np.uint8) -> np.ndarray:
    """A flat view of ``raw``'s bytes as ``dtype``: one numpy call for a plain buffer."""
    if isinstance(raw, np.ndarray):
        return raw.view(np.uint8).reshape(-1).view(dtype)
    return np.frombuffer(raw, dtype=dtype)


def _as_u8(raw: Buffer) -> np.ndarray:
    return _as(raw)


def _vax_words(raw: Buffer) -> np.ndarray:
    return _as_u8(raw).view("<u2").reshape(-1, 2)


def vax_to_float64(raw: Buffer) -> np.ndarray:
    """Exact VAX F_floating decode; reserved operands (sign set, exponent 0) become NaN."""
    return _vax_words_to_float64(_vax_words(raw))


def vax_to_float32(raw: Buffer) -> np.ndarray:
    """VAX F_floating as float32: exact except for exponents 1 and 2, which IEEE can only
    hold as subnormals (those round; they never occur in real files, format §2.1)."""
    return _vax_longs_to_float32(_as_u8(raw).view("<u4"))


def _vax_words_to_float64(words: np.ndarray) -> np.ndarray:
    """``words[..., 0]`` is the sign/exponent word, ``words[..., 1]`` the low fraction word.

    The words as one IEEE binary32 are four times the VAX value wherever IEEE reads the
    exponent field as a normal number (1..254), so those take one view and one exact
    scaling; exponents 0 and 255 are decoded field by field (:func:`_vax_fields_to_float64`)."""
    bits = (words[..., 0].astype(np.uint32) << 16) | words[..., 1]
    exponent = bits >> 23 & 0xFF
    special = (exponent == 0) | (exponent == 0xFF)
    # zeroed first: exponent 255 would be an IEEE NaN, whose cast raises the invalid flag
    out = np.where(special, 0, bits).astype(np.uint32, copy=False).view(np.float32).astype(np.float64)
    out *= 0.25
    if special.any():
        out[special] = _vax_fields_to_float64(words[special])
    return out


def _vax_fields_to_float64(words: np.ndarray) -> np.ndarray:
    """The VAX F_floating definition, field by field, for any exponent."""
    hi, lo = words[..., 0].astype(np.uint32), words[..., 1].astype(np.uint32)
    exponent = (hi >> 7) & 0xFF
    negative = (hi & 0x8000) != 0
    fraction = ((hi & 0x7F) << 16) | lo
    mantissa = (fraction | 0x800000).astype(np.float64)
    with np.errstate(over="ignore"):
        out = np.ldexp(mantissa, exponent.astype(np.int32) - 152)
    out[negative] *= -1.0
    out[exponent == 0] = 0.0
    out[(exponent == 0) & negative] = np.nan
    return out


def _vax_longs_to_float32(longs: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``longs`` are the reals read as little-endian 32-bit integers, which puts the low
    fraction word in the high half.  Rotated by 16 bits they are the words in IEEE order,
    where IEEE's exponent is two more than VAX's: exponents from 3 up take one subtraction,
    the rest (zero, reserved operands, subnormal range) :func:`_vax_small_exponents`.

    ``out`` (C-contiguous float32, ``longs``' shape) holds the bits while they are
    rotated, and the small exponents reuse the temporaries, so a block takes three
    temporaries instead of about nine: a fresh temporary of a big block costs page faults (the allocator
    hands freed memory back to the system)."""
    bits = np.left_shift(longs, 16, out=None if out is None else out.view(np.uint32))
    low = longs >> 16
    bits |= low
    magnitude = np.bitwise_and(bits, np.uint32(0x7FFF_FFFF), out=low)
    normal = magnitude >= np.uint32(3 << 23)  # exponent >= 3
    bits -= _VAX_EXPONENT_SHIFT  # wraps where not normal: those are replaced below
    result = bits.view(np.float32)
    if not normal.all():
        _vax_small_exponents(result, longs, magnitude, normal)
    return result


_FLOAT32_NAN = np.float64(np.nan).astype(np.float32)  # the reserved operand, as the field definition narrows it


def _vax_small_exponents(out: np.ndarray, longs: np.ndarray, magnitude: np.ndarray, normal: np.ndarray) -> None:
    """Exponents 0 to 2 into ``out``; ``magnitude`` and ``normal`` are scratch afterwards.

    Exponent 0 is every zero of a file (a dirty zero too) and, with the sign set, a reserved
    operand: common enough in point data to take two masked fills instead of the
    field-by-field definition, which is left to exponents 1 and 2 (IEEE's subnormal range,
    never seen in real files)."""
    exponent0 = magnitude < np.uint32(1 << 23)
    handled = np.logical_or(normal, exponent0, out=normal)
    if not handled.all():
        subnormal = ~handled
        special = longs[subnormal]
        words = np.stack([special & 0xFFFF, special >> 16], axis=-1)
        out[subnormal] = _vax_fields_to_float64(words).astype(np.float32)
    np.copyto(out, np.float32(0.0), where=exponent0)
    sign = np.bitwise_and(longs, 0x8000, out=magnitude)  # the sign bit of the first word
    reserved = np.not_equal(sign, 0, out=handled)
    reserved &= exponent0
    np.copyto(out, _FLOAT32_NAN, where=reserved)


def float_to_vax(values: np.ndarray | float) -> bytes:
    """Exact encode of IEEE values as VAX F_floating bytes.

    Raises :class:`NotRepresentable` for Inf, NaN and magnitudes >= 2**127; magnitudes
    below 2**-128 underflow to 0.0 (DEC has no subnormals)."""
    x = np.atleast_1d(np.asarray(values, dtype=np.float64)).reshape(-1)
    if not np.isfinite(x).all():
        raise NotRepresentable("Inf or NaN cannot be stored as a VAX F_floating value")
    mantissa, exp2 = np.frexp(np.abs(x))  # |x| = m * 2**k, 0.5 <= m < 1
    exponent = exp2.astype(np.int64) + 128
    fraction = np.rint((mantissa - 0.5) * (1 << 24)).astype(np.int64)
    carry = fraction >= (1 << 23)  # rounding of a float64 input may carry into the exponent
    fraction[carry] = 0
    exponent[carry] += 1
    if (exponent[x != 0] > 255).any():
        raise NotRepresentable("magnitude >= 2**127 cannot be stored as a VAX F_floating value")
    zero = (x == 0) | (exponent < 1)
    hi = (np.signbit(x).astype(np.int64) << 15) | (exponent << 7) | (fraction >> 16)
    lo = fraction & 0xFFFF
    hi[zero] = 0
    lo[zero] = 0
    return np.stack([hi, lo], axis=1).astype("<u2").tobytes()


class Codec:
    """Reads and writes the 16-bit and 32-bit numbers of one processor type."""

    def __init__(self, processor: Processor):
        self.processor = Processor(processor)
        big = self.processor is Processor.MIPS
        self._i16 = np.dtype(">i2" if big else "<i2")
        self._u16 = np.dtype(">u2" if big else "<u2")
        self._f32 = None if self.processor is Processor.DEC else np.dtype(">f4" if big else "<f4")
        self._u32 = np.dtype(">u4" if big else "<u4")  # the bits of an IEEE real, for exact transcoding
        # one value at a time (record fields, header words) is the per-file hot path, where a
        # numpy call per value costs ten times a precompiled struct
        order = self.byte_order = ">" if big else "<"
        self._uint16_from = struct.Struct(order + "H").unpack_from
        self._uint16_pack = struct.Struct(order + "H").pack
        self._int16_from = struct.Struct(order + "h").unpack_from
        self._float_from = struct.Struct(order + "f").unpack_from
        self._float_pack = struct.Struct(order + "f").pack
        self._words_from = _VAX_WORDS.unpack_from

    def __repr__(self) -> str:
        return f"Codec({self.processor.label})"

    @property
    def int16_dtype(self) -> np.dtype:
        return self._i16

    @property
    def uint16_dtype(self) -> np.dtype:
        return self._u16

    @property
    def ieee_float_dtype(self) -> np.dtype | None:
        """The numpy dtype of reals, or None for DEC (which needs :func:`vax_to_float32`)."""
        return self._f32

    # decoding -----------------------------------------------------------------
    def int16(self, raw: Buffer) -> np.ndarray:
        return _as(raw, self._i16).astype(np.int16)

    def uint16(self, raw: Buffer) -> np.ndarray:
        return _as(raw, self._u16).astype(np.uint16)

    def float32(self, raw: Buffer) -> np.ndarray:
        if self._f32 is None:
            return vax_to_float32(raw)
        return _as(raw, self._f32).astype(np.float32)

    def float64(self, raw: Buffer) -> np.ndarray:
        """Reals widened without loss (exact for every VAX value, subnormal range included)."""
        if self._f32 is None:
            return vax_to_float64(raw)
        return _as(raw, self._f32).astype(np.float64)

    def strided(
        self,
        buffer: Buffer,
        offset: int,
        rows: int,
        row_stride: int,
        columns: int,
        kind: str,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """Decode ``rows`` x ``columns`` values of ``kind`` (int16, uint16 or float32) laid out
        as rows of ``row_stride`` bytes from ``offset``: one view over the buffer, one
        conversion, no per-row Python (the data-section fast path).  ``out`` (``rows`` x
        ``columns``, any numeric dtype the values cast to exactly) receives them instead of a
        new array, so that a caller filling a big result a block at a time converts each
        block once, straight into the result."""
        if rows <= 0 or columns <= 0:
            if out is not None:
                return out
            return np.empty((max(rows, 0), max(columns, 0)), dtype=self._native(kind))
        if kind == "float32" and self._f32 is None:
            longs = np.ndarray((rows, columns), dtype="<u4", buffer=buffer, offset=offset, strides=(row_stride, 4))
            if out is None:
                return _vax_longs_to_float32(longs)
            if out.dtype == np.float32 and out.flags.c_contiguous:
                _vax_longs_to_float32(longs, out)
            else:
                np.copyto(out, _vax_longs_to_float32(longs))
            return out
        dtype = {"int16": self._i16, "uint16": self._u16, "float32": self._f32}[kind]
        assert dtype is not None  # DEC reals were decoded above
        view = np.ndarray(
            (rows, columns), dtype=dtype, buffer=buffer, offset=offset, strides=(row_stride, dtype.itemsize)
        )
        if out is None:
            return view.astype(dtype.newbyteorder("="))
        np.copyto(out, view)
        return out

    def _native(self, kind: str) -> np.dtype:
        """The dtype :meth:`strided` returns for ``kind``."""
        if kind == "float32":
            return np.dtype(np.float32)
        return (self._i16 if kind == "int16" else self._u16).newbyteorder("=")

    # one value from any contiguous buffer: numpy arrays expose the buffer protocol, which
    # the type stubs do not say (hence the ignores)
    def uint16_at(self, raw: Buffer, offset: int) -> int:
        return self._uint16_from(raw, offset)[0]  # type: ignore[arg-type]

    def int16_at(self, raw: Buffer, offset: int) -> int:
        return self._int16_from(raw, offset)[0]  # type: ignore[arg-type]

    def float_at(self, raw: Buffer, offset: int) -> float:
        """A real widened exactly to a Python float.  A DEC real takes the same shortcut as
        :func:`_vax_words_to_float64` (its swapped words as IEEE, times 0.25) where IEEE reads
        the exponent as a normal number, and the numpy definition for exponents 0 and 255."""
        if self._f32 is None:
            high, low = self._words_from(raw, offset)  # type: ignore[arg-type]
            exponent = high >> 7 & 0xFF
            if exponent in (0, 0xFF):
                return float(vax_to_float64(_as_u8(raw)[offset : offset + 4])[0])
            return _IEEE_FROM_BITS(_IEEE_BITS(high << 16 | low))[0] * 0.25
        return self._float_from(raw, offset)[0]  # type: ignore[arg-type]

    # encoding -----------------------------------------------------------------
    def encode_int16(self, values) -> bytes:
        """Encode integers in -32768..65535 (the unsigned reading keeps its bits).  One
        integer (a next-offset, a header word) takes a precompiled struct, not numpy."""
        if isinstance(values, (int, np.integer)):
            if not INT16_MIN <= values <= UINT16_MAX:
                raise NotRepresentable(f"16-bit integer out of range {INT16_MIN}..{UINT16_MAX}")
            return self._uint16_pack(int(values) & 0xFFFF)
        v = np.atleast_1d(np.asarray(values, dtype=np.int64)).reshape(-1)
        if ((v < INT16_MIN) | (v > UINT16_MAX)).any():
            raise NotRepresentable("16-bit integer out of range -32768..65535")
        return (v & 0xFFFF).astype(self._u16).tobytes()

    def encode_float32(self, values) -> bytes:
        """Encode reals; a finite value too large for binary32 raises instead of becoming Inf.
        One IEEE value takes a precompiled struct, which rounds and overflows as numpy does."""
        if self._f32 is None:
            return float_to_vax(values)
        if isinstance(values, (float, int, np.floating, np.integer)):
            try:
                return self._float_pack(values)
            except OverflowError:
                raise NotRepresentable("a finite value is too large for a 32-bit real") from None
        wide = np.atleast_1d(np.asarray(values, dtype=np.float64)).reshape(-1)
        with np.errstate(over="ignore"):
            narrow = wide.astype(np.float32)
        if (np.isinf(narrow) & np.isfinite(wide)).any():
            raise NotRepresentable("a finite value is too large for a 32-bit real")
        return narrow.astype(self._f32).tobytes()


def transcode_reals(raw: Buffer, source: Codec, target: Codec) -> bytes:
    """Reals from one processor's format to another's, exactly.

    IEEE to IEEE only reorders bytes, so NaN payloads (signalling ones included) survive.  To
    or from DEC the values must come back unchanged (DEC has no -0.0, so a zero's sign is the
    one thing allowed to go): in the range both formats share, the bits move their exponent
    (:func:`_moved_exponents`); otherwise they go through float64 and back, and anything
    that does not survive — a subnormal, a value below 2**-128, Inf, NaN — raises
    :class:`NotRepresentable` instead of being changed."""
    if source.processor is target.processor:
        return bytes(raw)
    if source._f32 is not None and target._f32 is not None:
        return _as_u8(raw).view(source._u32).astype(target._u32).tobytes()
    moved = _moved_exponents(_as_u8(raw).view(source._u32), source._f32 is None)
    if moved is not None:
        return moved.astype(target._u32).tobytes()
    return _through_values(raw, source, target)


_IEEE_NAN_BITS = np.uint32(0x7FC0_0000)  # the NaN a reserved operand becomes (the float64 NaN narrowed)


def _moved_exponents(stored: np.ndarray, from_dec: bool) -> np.ndarray | None:
    """The other format's bits of ``stored`` (the reals as 32-bit integers in their own byte
    order), where every value takes the shortcut, else None: with its 16-bit words in IEEE
    order, a VAX real reads as an IEEE real four times its value (format §2.1), so the bits
    differ by 2 in the exponent field for every VAX exponent from 3 and IEEE exponent up to 253
    (the range both formats hold as normal numbers), and a zero is 0 in both.  A DEC reserved
    operand (exponent 0, sign set) is the NaN the exact route makes of it.  Anything else (the
    subnormal ranges, Inf, NaN, IEEE exponents 254 and 255) goes :func:`_through_values`,
    which decides exactly."""
    bits: np.ndarray = stored.astype(np.uint32)
    if from_dec:
        bits = (bits << 16) | (bits >> 16)  # the VAX words in IEEE order
    exponent = (bits >> 23) & 0xFF
    zero = exponent == 0
    if from_dec:
        if not ((exponent >= 3) | zero).all():
            return None
        out = bits - _VAX_EXPONENT_SHIFT
        out[zero] = np.where(bits[zero] >> 31, _IEEE_NAN_BITS, 0)
        return out
    if not (((exponent != 0) & (exponent <= 253)) | ((bits & 0x7FFF_FFFF) == 0)).all():
        return None
    out = bits + _VAX_EXPONENT_SHIFT
    out[zero] = 0  # DEC has no -0.0
    return (out << 16) | (out >> 16)


def _through_values(raw: Buffer, source: Codec, target: Codec) -> bytes:
    """:func:`transcode_reals` by the values: decoded exactly, encoded, and decoded again to
    prove nothing changed."""
    values = source.float64(raw)
    out = target.encode_float32(values)
    back = target.float64(out)
    same = (back == values) | (np.isnan(back) & np.isnan(values))
    if not same.all():
        bad = values[~same][0]
        raise NotRepresentable(f"{bad!r} cannot be stored exactly as a {target.processor.label} real")
    return out


CODECS = {p: Codec(p) for p in Processor}


def codec(processor: Processor | int) -> Codec:
    return CODECS[Processor(processor)]
