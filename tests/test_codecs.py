"""c3dfix.codecs: Intel / DEC (VAX F_floating) / MIPS numbers (format §2, §2.1)."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from c3dfix import codecs as codecs_module
from c3dfix.codecs import (
    NotRepresentable,
    Processor,
    _vax_fields_to_float64,
    codec,
    float_to_vax,
    transcode_reals,
    vax_to_float32,
    vax_to_float64,
)

SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])

DEC_MIN = 2.0**-128  # smallest VAX F_floating magnitude (e = 1, f = 0)
DEC_LIMIT = 2.0**127  # first magnitude VAX F_floating cannot hold

# format §2.1 test vectors (DEC bytes)
VECTORS = [
    (1.0, "80 40 00 00"),
    (-1.0, "80 C0 00 00"),
    (25.0, "C8 42 00 00"),
    (100.0, "C8 43 00 00"),
]


def h(text: str) -> bytes:
    return bytes.fromhex(text)


# --- spec vectors -------------------------------------------------------------------------


@pytest.mark.parametrize("value, raw", VECTORS)
def test_vax_vector_decodes(value, raw):
    assert vax_to_float64(h(raw)).tolist() == [value]
    assert vax_to_float32(h(raw)).tolist() == [value]
    assert vax_to_float32(h(raw)).dtype == np.float32
    dec = codec(Processor.DEC)
    assert dec.float_at(h(raw), 0) == value
    assert dec.float32(h(raw)).tolist() == [value]
    assert dec.float64(h(raw)).tolist() == [value]


@pytest.mark.parametrize("value, raw", VECTORS)
def test_vax_vector_encodes(value, raw):
    assert float_to_vax(value) == h(raw)
    assert float_to_vax(np.float32(value)) == h(raw)
    assert codec(Processor.DEC).encode_float32([value]) == h(raw)


def test_vax_vectors_as_one_array():
    raw = b"".join(h(r) for _, r in VECTORS)
    values = [v for v, _ in VECTORS]
    assert vax_to_float64(raw).tolist() == values
    assert float_to_vax(np.array(values)) == raw


def test_vax_zero():
    assert float_to_vax(0.0) == b"\0\0\0\0"
    assert float_to_vax(-0.0) == b"\0\0\0\0"  # DEC has no -0
    assert vax_to_float64(b"\0\0\0\0").tolist() == [0.0]
    assert vax_to_float32(b"\0\0\0\0").tolist() == [0.0]


@pytest.mark.parametrize("raw", ["00 00 01 00", "7F 00 FF FF", "00 00 34 12"])
def test_vax_exponent_zero_sign_clear_is_zero_whatever_the_fraction(raw):
    assert vax_to_float64(h(raw)).tolist() == [0.0]
    assert vax_to_float32(h(raw)).tolist() == [0.0]
    assert not math.copysign(1.0, float(vax_to_float64(h(raw))[0])) < 0


@pytest.mark.parametrize("raw", ["00 80 00 00", "7F 80 FF FF", "00 80 34 12"])
def test_vax_reserved_operand_is_nan(raw):
    assert np.isnan(vax_to_float64(h(raw))).all()
    assert np.isnan(vax_to_float32(h(raw))).all()
    assert math.isnan(codec(Processor.DEC).float_at(h(raw), 0))


def test_vax_smallest_and_largest():
    assert vax_to_float64(h("80 00 00 00")).tolist() == [DEC_MIN]  # e = 1, f = 0
    assert vax_to_float64(h("80 80 00 00")).tolist() == [-DEC_MIN]
    largest = h("FF 7F FF FF")  # e = 255, f all ones
    assert vax_to_float64(largest).tolist() == [DEC_LIMIT * (1 - 2.0**-24)]
    assert float_to_vax(DEC_LIMIT * (1 - 2.0**-24)) == largest


def test_vax_is_four_times_smaller_than_shuffled_ieee():
    """format §2.1 byte-shuffle form: IEEE little-endian bytes [b2, b3, b0, b1] = 4 x value."""
    for value, raw in VECTORS:
        b = h(raw)
        ieee = struct.unpack("<f", bytes([b[2], b[3], b[0], b[1]]))[0]
        assert ieee / 4 == value


def test_ieee_vectors():
    assert codec(Processor.INTEL).encode_float32([1.0]) == h("00 00 80 3F")
    assert codec(Processor.MIPS).encode_float32([1.0]) == h("3F 80 00 00")
    assert codec(Processor.INTEL).float_at(h("00 00 80 3F"), 0) == 1.0
    assert codec(Processor.MIPS).float_at(h("3F 80 00 00"), 0) == 1.0


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan, DEC_LIMIT, -DEC_LIMIT, 1e39, 3.4e38])
def test_vax_not_representable(value):
    with pytest.raises(NotRepresentable):
        float_to_vax(value)
    with pytest.raises(NotRepresentable):
        codec(Processor.DEC).encode_float32([1.0, value])


def test_not_representable_is_a_value_error():
    assert issubclass(NotRepresentable, ValueError)


def test_vax_float64_rounding_up_to_the_limit_is_not_silently_corrupted():
    x = float(np.nextafter(DEC_LIMIT, 0.0))  # < 2**127, but rounds to 2**127 at 24 bits
    try:
        raw = float_to_vax(x)
    except NotRepresentable:
        return
    decoded = float(vax_to_float64(raw)[0])
    assert math.isfinite(decoded) and abs(decoded - x) <= x * 2.0**-24


# --- hypothesis: exact encode/decode --------------------------------------------------------

dec_magnitudes = st.floats(min_value=DEC_MIN, max_value=DEC_LIMIT, width=32, exclude_max=True)
dec_values = st.one_of(st.just(0.0), st.tuples(dec_magnitudes, st.booleans()).map(lambda t: -t[0] if t[1] else t[0]))


@SETTINGS
@given(dec_values)
@example(DEC_MIN)
@example(-DEC_MIN)
@example(2.0**-127)
@example(2.0**-126)
@example(float(np.nextafter(np.float32(DEC_LIMIT), np.float32(0))))
def test_vax_roundtrip_exact_for_every_float32_in_range(x):
    value = np.float32(x)
    raw = float_to_vax(value)
    assert len(raw) == 4
    assert vax_to_float64(raw).tolist() == [float(value)]  # exact, subnormal range included
    assert float_to_vax(vax_to_float64(raw)) == raw
    assert float_to_vax(np.array([value], dtype=np.float32)) == raw
    assert codec(Processor.DEC).encode_float32([value]) == raw
    if abs(x) >= 2.0**-126 or x == 0:  # normal float32: exact in float32 too
        assert vax_to_float32(raw).tobytes() == np.array([value], dtype=np.float32).tobytes()  # bit-exact


@SETTINGS
@given(st.lists(dec_values, min_size=0, max_size=20))
def test_vax_array_encode_is_concatenation(values):
    arr = np.array(values, dtype=np.float32)
    raw = float_to_vax(arr) if values else b""
    assert raw == b"".join(float_to_vax(v) for v in arr)
    if values:
        assert vax_to_float64(raw).tolist() == [float(v) for v in arr]


@SETTINGS
@given(st.floats(min_value=0.0, max_value=DEC_MIN, exclude_max=True, width=32, allow_subnormal=True), st.booleans())
@example(2.0**-129, False)
@example(2.0**-149, True)  # smallest float32 subnormal
@example(2.0**-128 - 2.0**-149, True)  # largest float32 below the DEC range
def test_vax_underflow_to_zero(magnitude, negative):
    x = np.float32(-magnitude if negative else magnitude)
    assert float_to_vax(x) == b"\0\0\0\0"
    assert float_to_vax(np.array([x, 1.0], dtype=np.float32)) == b"\0\0\0\0" + float_to_vax(1.0)


def test_vax_underflow_of_float64_subnormal():
    assert float_to_vax(5e-324) == b"\0\0\0\0"
    assert float_to_vax(-1e-300) == b"\0\0\0\0"


@settings(max_examples=100, deadline=None)
@given(st.floats(min_value=DEC_LIMIT, width=32, allow_infinity=True), st.booleans())
def test_vax_huge_raises(magnitude, negative):
    with pytest.raises(NotRepresentable):
        float_to_vax(np.float32(-magnitude if negative else magnitude))


@SETTINGS
@given(st.binary(min_size=4, max_size=4))
def test_vax_every_bit_pattern(raw):
    hi = raw[0] | raw[1] << 8
    exponent, negative = (hi >> 7) & 0xFF, bool(hi & 0x8000)
    exact = vax_to_float64(raw)
    single = vax_to_float32(raw)
    if exponent == 0:
        if negative:
            assert np.isnan(exact).all() and np.isnan(single).all()
        else:
            assert exact.tolist() == [0.0] and single.tolist() == [0.0]
        return
    fraction = (hi & 0x7F) << 16 | raw[2] | raw[3] << 8
    expected = math.ldexp(0x800000 | fraction, exponent - 152) * (-1 if negative else 1)
    assert exact.tolist() == [expected]
    assert single.tolist() == [float(np.float32(expected))]
    assert float_to_vax(exact) == raw  # the mapping is a bijection on non-zero patterns
    if exponent >= 3:  # exact normal binary32: s<<31 | (e-2)<<23 | f
        assert single.view(np.uint32).tolist() == [(negative << 31) | (exponent - 2) << 23 | fraction]


# --- integers -------------------------------------------------------------------------------

INT_FORMAT = {Processor.INTEL: "<", Processor.DEC: "<", Processor.MIPS: ">"}


@SETTINGS
@given(st.sampled_from(list(Processor)), st.lists(st.integers(-32768, 32767), max_size=20))
def test_int16(processor, values):
    c = codec(processor)
    raw = struct.pack(f"{INT_FORMAT[processor]}{len(values)}h", *values)
    assert c.encode_int16(values) == raw
    assert c.int16(raw).tolist() == values
    assert c.int16(raw).dtype == np.int16
    assert c.uint16(raw).tolist() == [v & 0xFFFF for v in values]
    for i, v in enumerate(values):
        assert c.int16_at(raw, 2 * i) == v
        assert c.uint16_at(raw, 2 * i) == v & 0xFFFF


@SETTINGS
@given(st.sampled_from(list(Processor)), st.lists(st.integers(0, 65535), min_size=1, max_size=20))
def test_uint16(processor, values):
    c = codec(processor)
    raw = struct.pack(f"{INT_FORMAT[processor]}{len(values)}H", *values)
    assert c.encode_int16(values) == raw  # unsigned readings keep their bits
    assert c.uint16(raw).tolist() == values
    assert c.uint16(raw).dtype == np.uint16
    assert c.int16(raw).tolist() == [v - 65536 if v > 32767 else v for v in values]


def test_int16_byte_order():
    assert codec(Processor.INTEL).encode_int16([0x1234]) == h("34 12")
    assert codec(Processor.DEC).encode_int16([0x1234]) == h("34 12")
    assert codec(Processor.MIPS).encode_int16([0x1234]) == h("12 34")
    assert codec(Processor.INTEL).int16(h("FF FF")).tolist() == [-1]
    assert codec(Processor.MIPS).uint16(h("80 00")).tolist() == [32768]


@pytest.mark.parametrize("value", [-32769, 65536, 100000])
@pytest.mark.parametrize("processor", list(Processor))
def test_int16_out_of_range(processor, value):
    with pytest.raises(NotRepresentable):
        codec(processor).encode_int16([value])


@SETTINGS
@given(
    st.sampled_from([Processor.INTEL, Processor.MIPS]),
    st.lists(st.floats(width=32, allow_nan=False), min_size=1, max_size=10),
)
def test_ieee_float32(processor, values):
    c = codec(processor)
    raw = struct.pack(f"{INT_FORMAT[processor]}{len(values)}f", *values)
    assert c.encode_float32(values) == raw
    assert c.float32(raw).tolist() == [float(np.float32(v)) for v in values]
    assert c.float64(raw).tolist() == [float(np.float32(v)) for v in values]
    assert c.ieee_float_dtype is not None


def test_processor_values_and_names():
    assert [p.value for p in Processor] == [84, 85, 86]
    assert Processor.from_name("dec") is Processor.DEC
    assert Processor.MIPS.label == "mips"
    assert codec(85).processor is Processor.DEC
    assert codec(Processor.DEC).ieee_float_dtype is None
    with pytest.raises(ValueError):
        Processor.from_name("cray")


@pytest.mark.parametrize("buffer_type", [bytes, bytearray, memoryview, lambda b: np.frombuffer(b, np.uint8)])
@pytest.mark.parametrize("processor", list(Processor))
def test_decoders_accept_any_buffer(processor, buffer_type):
    c = codec(processor)
    raw = c.encode_int16([1, -2, 3, 4]) + c.encode_float32([1.5, -25.0])
    buf = buffer_type(raw)
    assert c.int16(buffer_type(raw[:8])).tolist() == [1, -2, 3, 4]
    assert c.float64(buffer_type(raw[8:])).tolist() == [1.5, -25.0]
    assert c.float_at(buf, 12) == -25.0
    assert c.int16_at(buf, 2) == -2


# --- strided ----------------------------------------------------------------------------------

ITEMSIZE = {"int16": 2, "uint16": 2, "float32": 4}


@st.composite
def strided_case(draw):
    processor = draw(st.sampled_from(list(Processor)))
    kind = draw(st.sampled_from(sorted(ITEMSIZE)))
    rows = draw(st.integers(0, 6))
    columns = draw(st.integers(0, 6))
    size = ITEMSIZE[kind]
    stride = columns * size + draw(st.integers(0, 3)) * 2  # frames hold other words between blocks
    offset = draw(st.integers(0, 9))
    extra = draw(st.integers(0, 5))
    length = offset + rows * stride + extra
    data = draw(st.binary(min_size=length, max_size=length))
    return processor, kind, rows, columns, stride, offset, data


def _naive(c, kind, data, offset, rows, stride, columns):
    size = ITEMSIZE[kind]
    decode = {"int16": c.int16, "uint16": c.uint16, "float32": c.float32}[kind]
    out = [decode(data[offset + r * stride : offset + r * stride + columns * size]) for r in range(rows)]
    dtype = {"int16": np.int16, "uint16": np.uint16, "float32": np.float32}[kind]
    return np.array(out, dtype=dtype).reshape(rows, columns)


@SETTINGS
@given(strided_case())
def test_strided_equals_naive_row_decode(case):
    processor, kind, rows, columns, stride, offset, data = case
    c = codec(processor)
    fast = c.strided(data, offset, rows, stride, columns, kind)
    slow = _naive(c, kind, data, offset, rows, stride, columns)
    assert fast.shape == (rows, columns)
    assert fast.dtype == slow.dtype and fast.dtype.isnative
    np.testing.assert_array_equal(fast, slow)  # NaN (VAX reserved operand) equals NaN


@SETTINGS
@given(strided_case(), st.sampled_from([None, np.float32, np.float64]))
def test_strided_into_out_equals_the_returned_array(case, dtype):
    """``out=`` receives the values :meth:`Codec.strided` returns, cast exactly (a float32
    block of DEC reals is converted in place)."""
    processor, kind, rows, columns, stride, offset, data = case
    c = codec(processor)
    expected = c.strided(data, offset, rows, stride, columns, kind)
    out = np.full((rows, columns), 7, dtype=dtype or expected.dtype)
    with np.errstate(invalid="ignore"):  # signalling NaNs widened
        got = c.strided(data, offset, rows, stride, columns, kind, out=out)
        widened = expected.astype(out.dtype)
    assert got is out
    assert out.tobytes() == widened.tobytes()


def test_vax_float32_equals_the_field_definition_for_every_sign_and_exponent():
    """The shortcuts (exponent 0 by masked fills, 3 and up by one subtraction) against the
    field-by-field definition narrowed to float32, for every first word."""
    rng = np.random.default_rng(3)
    first = np.arange(1 << 16, dtype=np.uint32)
    words = np.stack([first, rng.integers(0, 1 << 16, first.size).astype(np.uint32)], axis=-1)
    raw = words.astype("<u2").tobytes()
    expected = _vax_fields_to_float64(words).astype(np.float32)
    assert vax_to_float32(raw).tobytes() == expected.tobytes()


@pytest.mark.parametrize("processor", list(Processor))
def test_strided_frame_layout(processor):
    """Two frames of [2 point words | 3 analog words]: strided picks the analog block."""
    c = codec(processor)
    frames = [[10, 11, 1, 2, 3], [20, 21, 4, -5, 6]]
    data = b"".join(c.encode_int16(f) for f in frames)
    analog = c.strided(memoryview(data), 4, 2, 10, 3, "int16")
    assert analog.tolist() == [[1, 2, 3], [4, -5, 6]]
    fdata = b"".join(c.encode_float32(f) for f in frames)
    assert c.strided(fdata, 8, 2, 20, 3, "float32").tolist() == [[1, 2, 3], [4, -5, 6]]


@SETTINGS
@given(st.binary(min_size=4, max_size=4))
@example(h("80 7F 00 00"))  # exponent 255: IEEE would read NaN or Inf
@example(h("FF FF FF FF"))
@example(h("00 80 12 34"))  # exponent 0 with the sign set: a reserved operand
@example(h("7F 00 FF FF"))  # exponent 0, sign clear: zero whatever the fraction
def test_dec_float_at_is_the_array_decode(raw):
    """float_at's scalar shortcut for DEC gives exactly what the array decode gives."""
    one = codec(Processor.DEC).float_at(b"\x01" + raw, 1)
    exact = float(vax_to_float64(raw)[0])
    assert (math.isnan(one) and math.isnan(exact)) or (
        one == exact and math.copysign(1, one) == math.copysign(1, exact)
    )


def _converted(raw: bytes, source: Processor, target: Processor, convert) -> bytes | str:
    try:
        return convert(raw, codec(source), codec(target))
    except NotRepresentable:
        return "not representable"


# the edges of the shortcut: both formats' exponent limits, zeros of either sign, DEC's dirty zero
# and reserved operand, IEEE's subnormals, Inf and NaN, each in either format's byte order
EDGE_WORDS = [0, 1, 0x8000_0000, 0x0080_0000, 0x0100_0000, 0x0180_0000, 0x7E80_0000, 0x7EFF_FFFF]
EDGE_WORDS += [0x7F00_0000, 0x7F7F_FFFF, 0x7F80_0000, 0x7FC0_0000, 0xFF80_0001, 0x0000_0080, 0x0000_8000]
EDGE_WORDS += [0x0000_0100, 0x0000_0180, 0x0000_0200, 0x0000_8080, 0xFFFF_7FFF, 0x3F80_0000, 0xC2C8_0000]


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the exact route casts a signalling NaN
@settings(max_examples=400, deadline=None)
@given(
    words=st.lists(st.one_of(st.integers(0, 2**32 - 1), st.sampled_from(EDGE_WORDS)), min_size=1, max_size=40),
    source=st.sampled_from(list(Processor)),
    target=st.sampled_from(list(Processor)),
)
@example(words=EDGE_WORDS, source=Processor.DEC, target=Processor.INTEL)
@example(words=EDGE_WORDS, source=Processor.INTEL, target=Processor.DEC)
@example(words=EDGE_WORDS, source=Processor.MIPS, target=Processor.DEC)
@example(words=EDGE_WORDS, source=Processor.DEC, target=Processor.MIPS)
def test_transcoding_by_the_exponent_is_transcoding_by_the_values(words, source, target):
    """The shortcut of reals to and from DEC (the exponent moved in the bits) gives exactly the
    bytes, or the refusal, of the route through float64 and back, for any bits."""
    assume(source is not target and Processor.DEC in (source, target))
    raw = np.array(words, dtype="<u4").tobytes()
    assert _converted(raw, source, target, transcode_reals) == _converted(
        raw, source, target, codecs_module._through_values
    )


def test_the_shortcut_takes_the_shared_range_only():
    """Zeros and exponents 3..255 of DEC (1..253 of IEEE) move their exponent; any other value
    sends the whole array the exact way."""
    dec, intel = codec(Processor.DEC), codec(Processor.INTEL)
    normal = np.array([0x0000_4080, 0, 0x0000_8000, 0x0000_0180], "<u4")  # 1.0, 0, reserved, exponent 3
    assert codecs_module._moved_exponents(normal, from_dec=True) is not None
    assert codecs_module._moved_exponents(np.array([0x0000_0100], "<u4"), from_dec=True) is None  # exponent 2
    assert codecs_module._moved_exponents(np.array([0x7F7F_FFFF], "<u4"), from_dec=False) is None  # IEEE max
    assert codecs_module._moved_exponents(np.array([0x0000_0001], "<u4"), from_dec=False) is None  # subnormal
    assert np.frombuffer(transcode_reals(normal.tobytes(), dec, intel), "<f4")[[0, 1]].tolist() == [1.0, 0.0]
    assert math.isnan(np.frombuffer(transcode_reals(normal.tobytes(), dec, intel), "<f4")[2])
