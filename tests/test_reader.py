"""c3dfix.reading (and the model it builds): errors, sources, decoding of builder-made files,
and the "never loses a byte" property on random input (format §1, §3, §5, §7.2)."""

from __future__ import annotations

import dataclasses
import io
import warnings
from unittest import mock

import numpy as np
import pytest
from conftest import REPO, budget, compose_bytes, floats, group_bytes, param_bytes, section_bytes, u16
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import c3dfix
from c3dfix import C3DError, builder, datasection
from c3dfix.codecs import Processor, codec
from c3dfix.datasection import AnalogCalibration, DataGeometry
from c3dfix.layout import tiling_errors
from c3dfix.records import TYPE_CHAR, TYPE_FLOAT, TYPE_INT16

PROCESSORS = list(Processor)


# --- builder helpers --------------------------------------------------------------------------


def _replace(group: builder.EditableGroup, name: str, type_code: int, dims, value, locked=False) -> None:
    for record in group.params:
        if record.name_text == name:
            record.set(value, group.codec, type_code=type_code, dimensions=dims)
            record.locked = locked or record.locked
            return
    group.add(name, type_code, dims, value, "", locked)


def _fix_data_start(groups) -> None:
    blocks = len(section_bytes(groups)) // 512
    _replace(groups[0], "DATA_START", TYPE_INT16, (), np.array([2 + blocks]), locked=True)


def make_file(
    processor=Processor.INTEL,
    float_storage=True,
    *,
    frames=5,
    points=3,
    channels=2,
    samples=2,
    scale=0.1,
    offsets=None,
    scales=None,
    gen_scale=1.0,
    analog_format=None,
    rng_seed=0,
    coordinates=None,
    word4=None,
    analog=None,
    events=(),
):
    """A builder-made file plus the values it was made from."""
    rng = np.random.default_rng(rng_seed)
    if coordinates is None:
        coordinates = rng.uniform(-2000, 2000, size=(frames, points, 3)).astype(np.float32).astype(np.float64)
    if word4 is None:
        cameras = rng.integers(0, 128, size=(frames, points))
        residual = rng.integers(0, 256, size=(frames, points))
        word4 = (cameras << 8) | residual
        if points:
            word4[0, 0] = -1  # one invalid point
    if analog is None:
        low, high = (0, 65536) if analog_format == "UNSIGNED" else (-2048, 2048)
        analog = rng.integers(low, high, size=(frames * samples, channels)).astype(np.float64)
    offsets = np.zeros(channels, dtype=np.int64) if offsets is None else np.asarray(offsets)
    scales = np.ones(channels) if scales is None else np.asarray(scales, dtype=np.float64)
    groups = builder.standard_groups(
        points,
        channels,
        frames,
        processor=processor,
        float_storage=float_storage,
        scale=scale,
        samples_per_frame=samples,
    )
    analog_group = groups[1]
    _replace(analog_group, "OFFSET", TYPE_INT16, (channels,), offsets)
    _replace(analog_group, "SCALE", TYPE_FLOAT, (channels,), scales)
    _replace(analog_group, "GEN_SCALE", TYPE_FLOAT, (), np.array([gen_scale]))
    if analog_format is not None:
        analog_group.add("FORMAT", TYPE_CHAR, (len(analog_format),), analog_format)
    _fix_data_start(groups)
    data = compose_bytes(
        groups,
        float_storage=float_storage,
        scale=scale,
        samples_per_frame=samples,
        coordinates=coordinates,
        word4=word4,
        analog=analog,
        events=events,
    )
    return data, dict(
        coordinates=coordinates,
        word4=word4,
        analog=analog,
        offsets=offsets,
        scales=scales,
        gen_scale=gen_scale,
        scale=scale,
        frames=frames,
        points=points,
        channels=channels,
        samples=samples,
    )


def expected_points(values, float_storage):
    scale = values["scale"]
    coords = values["coordinates"]
    word4 = values["word4"]
    valid = word4 >= 0
    residual = np.where(valid, (word4 & 0xFF) * np.float32(abs(scale)), -1.0)
    masks = np.where(valid, (word4 >> 8) & 0x7F, 0)
    xyz = coords if float_storage else np.rint(coords / scale) * np.float32(scale)
    return xyz, residual, masks


def assert_lossless(f, data):
    assert tiling_errors(f.spans, len(data)) == []
    assert f.to_bytes() == data


# --- errors ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("size", [0, 1, 100, 511])
def test_shorter_than_a_header(size):
    data = (bytes([2, 0x50]) + bytes(size))[:size]
    with pytest.raises(C3DError) as info:
        c3dfix.read(data)
    assert info.value.offset == size
    assert "512" in str(info.value)


@pytest.mark.parametrize("key", [0x00, 0x4F, 0x51, 0xFF])
def test_key_byte_not_0x50(key):
    data = bytearray(make_file()[0])
    data[1] = key
    with pytest.raises(C3DError) as info:
        c3dfix.read(bytes(data))
    assert info.value.offset == 1
    assert f"{key:02x}" in str(info.value).lower()


@pytest.mark.parametrize("block", [0, 1, 3, 200, 255])
def test_parameter_pointer_outside_the_file(block):
    data = bytearray(1024)
    data[0], data[1] = block, 0x50
    data[512:516] = bytes([1, 0x50, 1, 84])
    with pytest.raises(C3DError) as info:
        c3dfix.read(bytes(data))
    assert info.value.offset == 0
    assert "pointer" in info.value.message


def test_parameter_pointer_to_the_last_bytes():
    """The 4-byte parameter header must fit: a pointer to a block with fewer bytes is outside."""
    data = bytes([2, 0x50]) + bytes(510) + bytes([1, 0x50, 1])
    with pytest.raises(C3DError) as info:
        c3dfix.read(data)
    assert info.value.offset == 0


def test_c3derror_is_public():
    assert c3dfix.C3DError is C3DError
    error = C3DError("bad", 0x20)
    assert error.offset == 32 and "0x20" in str(error)


# --- sources ----------------------------------------------------------------------------------


def test_read_from_every_kind_of_source(tmp_path):
    data, _ = make_file()
    path = tmp_path / "walk.c3d"
    path.write_bytes(data)
    array = np.frombuffer(data, dtype=np.uint8)
    sources = [str(path), path, data, bytearray(data), memoryview(data), memoryview(array), io.BytesIO(data)]
    reference = None
    for source in sources:
        f = c3dfix.read(source)
        assert f.to_bytes() == data, type(source)
        if reference is None:
            reference = f
        np.testing.assert_array_equal(f.points, reference.points)
        np.testing.assert_array_equal(f.analog, reference.analog)
    with path.open("rb") as handle:
        f = c3dfix.read(handle)
        assert f.to_bytes() == data and f.source == str(path)
    assert c3dfix.read(str(path)).source == str(path)
    assert c3dfix.read(path).source == str(path)
    assert c3dfix.read(data).source is None


def test_read_from_a_non_byte_memoryview():
    data, _ = make_file()
    view = memoryview(np.frombuffer(data, dtype=np.uint8).view(np.int16))
    assert c3dfix.read(view).to_bytes() == data


def test_read_rejects_unknown_source_type():
    with pytest.raises(TypeError):
        c3dfix.read(12345)


def test_write_is_lossless(tmp_path):
    data, _ = make_file(Processor.DEC, False)
    f = c3dfix.read(data)
    out = tmp_path / "copy.c3d"
    assert c3dfix.write(f, out) == len(data)
    assert out.read_bytes() == data


# --- builder-made files decode to the values they were made from -------------------------------


@pytest.mark.parametrize("float_storage", [False, True], ids=["int", "float"])
@pytest.mark.parametrize("processor", PROCESSORS, ids=lambda p: p.label)
def test_builder_file_decodes(processor, float_storage):
    scale = 0.25
    offsets = [100, 7]  # negative offsets in integer files: see test_negative_offset_with_bipolar_int_samples
    scales = [0.5, 2.0]
    data, values = make_file(
        processor,
        float_storage,
        scale=scale,
        offsets=offsets,
        scales=scales,
        gen_scale=0.25,
        events=[("RHS", 0.5), ("LTO", 1.25)],
    )
    f = c3dfix.read(data)
    assert f.processor is processor
    assert_lossless(f, data)
    assert [x.code for x in f.findings if x.severity != "info"] == []
    assert (f.frame_count, f.point_count, f.analog_channels, f.samples_per_frame) == (5, 3, 2, 2)
    assert f.point_rate == 100.0 and f.analog_rate == 200.0
    assert f.header.float_storage is float_storage
    assert f.header.scale == (-scale if float_storage else scale)
    assert f.header.frame_rate == 100.0
    assert [(label, t, status) for label, t, status in f.header.events] == [(b"RHS ", 0.5, 1), (b"LTO ", 1.25, 1)]

    xyz, residual, masks = expected_points(values, float_storage)
    points = f.points
    assert points.shape == (5, 3, 4) and points.dtype == np.float32
    valid = values["word4"] >= 0
    tolerance = 0 if float_storage else scale / 2 + 1e-3
    assert np.all(np.abs(points[..., :3][valid] - xyz[valid]) <= tolerance)
    if float_storage:
        np.testing.assert_array_equal(points[..., :3], values["coordinates"].astype(np.float32))
    np.testing.assert_allclose(points[..., 3], residual, rtol=1e-6)
    assert points[0, 0, 3] == -1.0
    np.testing.assert_array_equal(f.camera_masks, masks)
    assert f.camera_masks.dtype == np.uint8

    raw = values["analog"]
    assert f.analog_raw.shape == (10, 2)
    np.testing.assert_array_equal(f.analog_raw, raw)
    expected = (raw - np.array(offsets)) * np.array(scales) * 0.25
    assert f.analog.dtype == np.float64
    np.testing.assert_allclose(f.analog, expected, rtol=1e-12)

    assert f.point_labels == ["M001", "M002", "M003"]
    assert f.analog_labels == ["A001", "A002"]
    assert f["POINT:USED"].int_value() == 3
    assert f["ANALOG:GEN_SCALE"].float_value() == 0.25


@pytest.mark.parametrize("processor", PROCESSORS, ids=lambda p: p.label)
def test_processors_decode_identically(processor):
    reference = c3dfix.read(make_file(Processor.INTEL, True, rng_seed=3)[0])
    other = c3dfix.read(make_file(processor, True, rng_seed=3)[0])
    np.testing.assert_array_equal(other.points, reference.points)
    np.testing.assert_array_equal(other.camera_masks, reference.camera_masks)
    np.testing.assert_array_equal(other.analog, reference.analog)


@pytest.mark.parametrize("processor", PROCESSORS, ids=lambda p: p.label)
def test_unsigned_analog_integer_storage(processor):
    offsets = [32768, 2048, 0]
    data, values = make_file(
        processor, False, channels=3, offsets=offsets, scales=[0.1, 1.0, 2.0], analog_format="UNSIGNED"
    )
    f = c3dfix.read(data)
    assert_lossless(f, data)
    assert f.analog_raw.dtype == np.uint16
    assert f.analog_raw.max() > 32767  # a signed reading would turn these negative
    np.testing.assert_array_equal(f.analog_raw, values["analog"])
    np.testing.assert_allclose(f.analog, (values["analog"] - np.array(offsets)) * np.array([0.1, 1.0, 2.0]))


@pytest.mark.parametrize("processor", PROCESSORS, ids=lambda p: p.label)
def test_unsigned_offsets_in_a_float_file(processor):
    """FunctionalWalk: float samples hold offset-binary counts and OFFSET 0x8000 means 32768."""
    offsets = [32768, 32784]
    data, values = make_file(processor, True, offsets=offsets, analog_format="UNSIGNED")
    f = c3dfix.read(data)
    assert f.analog_raw.dtype == np.float32
    np.testing.assert_allclose(f.analog, values["analog"] - np.array(offsets))


@pytest.mark.parametrize("float_storage", [False, True], ids=["int", "float"])
def test_negative_offset_with_bipolar_samples(float_storage):
    """ANALOG:OFFSET is signed unless ANALOG:FORMAT says UNSIGNED (format §2.2, §5.3)."""
    analog = np.tile([[-1000.0], [1000.0]], (5, 1))
    data, _ = make_file(Processor.INTEL, float_storage, channels=1, offsets=[-7], analog=analog)
    f = c3dfix.read(data)
    np.testing.assert_allclose(f.analog[:2, 0], [-993.0, 1007.0])
    assert "ANALOG_OFFSET_UNSIGNED" not in [x.code for x in f.findings]


def test_signed_analog_default():
    data, values = make_file(Processor.INTEL, False, offsets=[-5, 5])
    f = c3dfix.read(data)
    assert f.analog_raw.dtype == np.int16
    assert f.analog_raw.min() < 0
    np.testing.assert_allclose(f.analog, values["analog"] - np.array([-5, 5]))


def test_word4_invalid_markers():
    word4 = np.array([[-1, 0, 0x3E10, -32768, 0x7FC8]])
    coords = np.ones((1, 5, 3))
    for float_storage in (False, True):
        data, _ = make_file(
            Processor.INTEL,
            float_storage,
            frames=1,
            points=5,
            channels=0,
            coordinates=coords,
            word4=word4,
            scale=0.0833333,
        )
        f = c3dfix.read(data)
        residual = f.points[0, :, 3]
        assert residual[0] == -1.0 and residual[3] == -1.0
        assert residual[1] == 0.0
        assert residual[2] == pytest.approx(16 * 0.0833333, rel=1e-6)  # format §5.2 manual example
        assert residual[4] == pytest.approx(0xC8 * 0.0833333, rel=1e-6)  # residual byte > 127 is unsigned
        assert f.camera_masks[0].tolist() == [0, 0, 0x3E, 0, 0x7F]


def test_float_word4_65535_is_invalid():
    """13 Vicon-era float files store invalid points as 65535.0 (= -1 as int16, format §5.2)."""
    data, _ = make_file(
        Processor.INTEL,
        True,
        frames=1,
        points=2,
        channels=0,
        coordinates=np.zeros((1, 2, 3)),
        word4=np.array([[65535, 0x0102]]),
    )
    f = c3dfix.read(data)
    assert f.points[0, :, 3].tolist()[0] == -1.0
    assert f.camera_masks[0].tolist() == [0, 1]


def test_analog_only_file():
    data, values = make_file(Processor.MIPS, False, points=0, channels=4, samples=3)
    f = c3dfix.read(data)
    assert_lossless(f, data)
    assert f.points.shape == (5, 0, 4)
    np.testing.assert_array_equal(f.analog_raw, values["analog"])


def test_header_words():
    data, _ = make_file(Processor.MIPS, False, scale=0.5)
    header = c3dfix.read(data).header
    assert header.parameter_block == 2 and header.key == 0x50
    assert header.point_count == 3 and header.analog_per_frame == 4 and header.analog_samples_per_frame == 2
    assert header.first_frame == 1 and header.last_frame == 5
    assert header.scale == 0.5 and header.frame_rate == 100.0
    assert header.event_label_key == 12345


def test_data_span_and_padding():
    data, _ = make_file(Processor.INTEL, False)
    f = c3dfix.read(data)
    geometry = f.geometry
    data_spans = [s for s in f.spans if s.kind == "data"]
    assert len(data_spans) == 1
    assert data_spans[0].offset == geometry.start and data_spans[0].length == 5 * geometry.frame_size
    assert geometry.frame_size == (4 * 3 + 2 * 2) * 2
    after = [s for s in f.spans if s.offset >= data_spans[0].end]
    assert all(s.kind == "gap" and s.reason == "padding" for s in after)


def test_parameters_at_block_3_leave_a_gap():
    data, _ = make_file(Processor.INTEL, False)
    f = c3dfix.read(data)
    start = f["POINT:DATA_START"]
    block = start.int_value()
    moved = bytearray(data[:512] + b"\xff" * 512 + data[512:])
    moved[0] = 3
    moved[16:18] = u16(block + 1)
    at = 512 + start.record.data_offset
    moved[at : at + 2] = u16(block + 1)
    f2 = c3dfix.read(bytes(moved))
    assert_lossless(f2, bytes(moved))
    assert f2.parameter_offset == 1024
    assert f2.spans[1].kind == "gap" and f2.spans[1].offset == 512 and f2.spans[1].length == 512
    np.testing.assert_array_equal(f2.points, f.points)
    np.testing.assert_array_equal(f2.analog, f.analog)


def test_truncated_file_keeps_whole_frames_and_the_partial_one():
    data, _values = make_file(Processor.INTEL, False)
    f = c3dfix.read(data)
    cut = f.geometry.start + 3 * f.geometry.frame_size + 7
    short = data[:cut]
    g = c3dfix.read(short)
    assert_lossless(g, short)
    assert g.frame_count == 3
    np.testing.assert_array_equal(g.points, f.points[:3])
    np.testing.assert_array_equal(g.analog, f.analog[:6])
    assert g.spans[-1].kind == "tail" and g.spans[-1].length == 7
    assert "DATA_TRUNCATED" in [x.code for x in g.findings]


@pytest.mark.parametrize("channels", [2, 0])
def test_truncated_inside_the_first_frame(channels):
    data, _ = make_file(Processor.INTEL, False, channels=channels)
    f = c3dfix.read(data)
    short = data[: f.geometry.start + 10]
    g = c3dfix.read(short)
    assert_lossless(g, short)
    assert g.frame_count == 0
    assert g.points.shape == (0, 3, 4)
    assert g.analog.shape == (0, channels)


def _groups_with(point_changes=(), analog_changes=(), points=2, channels=1, frames=3, float_storage=True):
    groups = builder.standard_groups(points, channels, frames, float_storage=float_storage)
    for name, type_code, value in point_changes:
        _replace(groups[0], name, type_code, (), np.array([value]))
    for name, type_code, value in analog_changes:
        _replace(groups[1], name, type_code, (), np.array([value]))
    _fix_data_start(groups)
    coords, word4, analog = np.zeros((frames, points, 3)), np.zeros((frames, points)), np.zeros((frames, channels))
    return compose_bytes(groups, coordinates=coords, word4=word4, analog=analog)


def assert_reads_and_decodes(data: bytes):
    """Read, tile, round-trip, decode: what every input that is not rejected must allow."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        f = c3dfix.read(data)
        assert_lossless(f, data)
        assert f.points.shape == (f.frame_count, f.point_count, 4)
        assert f.analog.shape == (f.frame_count * f.samples_per_frame, f.analog_channels)
        f.camera_masks
        f.findings
    return f


def test_negative_real_frame_count_does_not_lose_bytes():
    data = _groups_with(point_changes=[("FRAMES", TYPE_FLOAT, -3.0)])
    f = assert_reads_and_decodes(data)
    assert f.frame_count == 3  # the header range is the fallback


def test_negative_real_point_count_does_not_crash_decoding():
    data = _groups_with(point_changes=[("USED", TYPE_FLOAT, -1.0)])
    f = assert_reads_and_decodes(data)
    assert f.point_count == 2


def test_nan_analog_rate_with_header_word_10_zero():
    data = bytearray(_groups_with(analog_changes=[("RATE", TYPE_FLOAT, float("nan"))]))
    data[18:20] = b"\0\0"
    assert_reads_and_decodes(bytes(data))


def test_nan_header_rate_with_point_rate_zero():
    data = bytearray(_groups_with(point_changes=[("RATE", TYPE_FLOAT, 0.0)]))
    data[20:24] = floats([float("nan")])
    assert_reads_and_decodes(bytes(data))


def test_negative_analog_rate_with_header_word_10_zero():
    data = bytearray(_groups_with(analog_changes=[("RATE", TYPE_FLOAT, -200.0)]))
    data[18:20] = b"\0\0"
    f = assert_reads_and_decodes(bytes(data))
    assert f.samples_per_frame >= 0


def test_absurd_analog_rate_with_header_word_10_zero():
    data = bytearray(_groups_with(analog_changes=[("RATE", TYPE_FLOAT, 1e30)]))
    data[18:20] = b"\0\0"
    assert_reads_and_decodes(bytes(data))


def _with_group(extra: builder.EditableGroup) -> bytes:
    groups = builder.standard_groups(2, 1, 3)
    groups.append(extra)
    _fix_data_start(groups)
    return compose_bytes(groups, coordinates=np.zeros((3, 2, 3)), word4=np.zeros((3, 2)), analog=np.zeros((3, 1)))


def test_non_integral_trial_field_is_not_fatal():
    trial = builder.group("TRIAL", 4, "trial")
    trial.add("ACTUAL_START_FIELD", TYPE_FLOAT, (2,), np.array([1.5, 0.0]))
    trial.add("ACTUAL_END_FIELD", TYPE_FLOAT, (2,), np.array([3.0, 0.0]))
    assert_reads_and_decodes(_with_group(trial))


def test_integral_real_trial_fields_are_used():
    trial = builder.group("TRIAL", 4, "trial")
    trial.add("ACTUAL_START_FIELD", TYPE_INT16, (2,), np.array([1, 0]))
    trial.add("ACTUAL_END_FIELD", TYPE_FLOAT, (2,), np.array([3.0, 0.0]))
    f = assert_reads_and_decodes(_with_group(trial))
    assert f.frame_count == 3


def test_offset_family_without_its_base_parameter():
    groups = builder.standard_groups(3, 1, 5, float_storage=False, samples_per_frame=2)
    _replace(groups[1], "OFFSET", TYPE_INT16, (1,), np.array([32768]))
    next(p for p in groups[1].params if p.name_text == "OFFSET").rename("OFFSET2")
    _fix_data_start(groups)
    data = compose_bytes(
        groups,
        float_storage=False,
        samples_per_frame=2,
        coordinates=np.zeros((5, 3, 3)),
        word4=np.zeros((5, 3)),
        analog=np.full((10, 1), 32770.0),
    )
    f = assert_reads_and_decodes(data)
    np.testing.assert_allclose(f.analog, 2.0)


def test_unsigned_offset_evidence_without_format():
    """D-11 (16bitanalog.c3d): no ANALOG:FORMAT, OFFSET 0x8000 and samples near 32768."""
    data, _ = make_file(Processor.INTEL, False, channels=1, offsets=[32768], analog=np.full((10, 1), 32770.0))
    f = assert_reads_and_decodes(data)
    # In integer storage samples and offset read the same way give the same difference, so
    # no evidence is needed (or reported); float storage is where the reading matters.
    np.testing.assert_allclose(f.analog, 2.0)


def test_record_start_on_the_last_byte_of_the_file():
    data = bytes([2, 0x50]) + bytes(510) + bytes([1, 0x50, 1, 84, 0x05])
    f = c3dfix.read(data)
    assert_lossless(f, data)


# --- hypothesis: never loses a byte ---------------------------------------------------------------

record_names = st.sampled_from(
    [b"POINT", b"ANALOG", b"USED", b"SCALE", b"RATE", b"DATA_START", b"FRAMES", b"LABELS", b"X"]
)


@st.composite
def record_chunk(draw):
    """Something that may sit in a parameter section: a record (well-formed or not) or junk."""
    kind = draw(st.sampled_from(["group", "param", "junk", "zeros"]))
    processor = 84
    if kind == "group":
        raw = group_bytes(
            draw(record_names),
            draw(st.integers(1, 4)),
            draw(st.binary(max_size=6)),
            length_byte=draw(st.booleans()),
            next_offset=draw(st.one_of(st.none(), st.integers(0, 0xFFFF))),
        )
    elif kind == "param":
        type_code = draw(st.sampled_from([-1, 1, 2, 4]))
        dims = tuple(draw(st.lists(st.integers(0, 4), max_size=2)))
        count = int(np.prod(dims)) if dims else 1
        data = draw(st.binary(min_size=abs(type_code) * count, max_size=abs(type_code) * count))
        raw = param_bytes(
            draw(record_names),
            draw(st.integers(-2, 4)) or 1,
            type_code,
            dims,
            data,
            draw(st.binary(max_size=4)),
            processor=processor,
            next_offset=draw(st.one_of(st.none(), st.integers(0, 0xFFFF))),
        )
    elif kind == "junk":
        raw = draw(st.binary(min_size=1, max_size=24))
    else:
        raw = bytes(draw(st.integers(1, 8)))
    if draw(st.integers(0, 9)) == 0 and raw:  # flip one byte
        at = draw(st.integers(0, len(raw) - 1))
        raw = raw[:at] + bytes([draw(st.integers(0, 255))]) + raw[at + 1 :]
    return raw


@st.composite
def plausible_file(draw):
    size = draw(st.integers(516, 3000))
    data = bytearray(draw(st.binary(min_size=size, max_size=size)))
    data[0], data[1] = 2, 0x50
    data[515] = draw(st.sampled_from([84, 85, 86, 84, 0, 1, 2, 3, 0x99]))
    if draw(st.booleans()):  # a parameter section made of record-like chunks
        body = b"".join(draw(st.lists(record_chunk(), max_size=10)))
        end = min(size, 516 + len(body))
        data[516:end] = body[: end - 516]
    if draw(st.booleans()):  # header data start pointing somewhere in the file
        data[16:18] = u16(draw(st.integers(0, size // 512 + 2)))
    if draw(st.booleans()):
        data[514] = draw(st.integers(0, 6))
    return bytes(data)


@budget(400, derandomize=True, database=None)
@given(plausible_file())
def test_random_bytes_are_rejected_or_read_losslessly(data):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            f = c3dfix.read(data)
        except C3DError:
            return
    assert tiling_errors(f.spans, len(data)) == []
    assert f.to_bytes() == data


@settings(
    max_examples=100, deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(st.binary(min_size=0, max_size=1200))
def test_unconstrained_random_bytes(data):
    data = data[:-1] + b"\0" if data else data  # see test_record_start_on_the_last_byte_of_the_file
    try:
        f = c3dfix.read(data)
    except C3DError:
        return
    assert f.to_bytes() == data


BASES = {}


def _base(processor, float_storage):
    key = (processor, float_storage)
    if key not in BASES:
        BASES[key] = make_file(processor, float_storage, frames=4, points=2, channels=2, samples=2)[0]
    return BASES[key]


@budget(300, derandomize=True, database=None)
@given(
    st.sampled_from(PROCESSORS),
    st.booleans(),
    st.lists(st.tuples(st.integers(0, 1100), st.integers(0, 255)), min_size=1, max_size=6),
)
def test_mutated_builder_files_read_and_decode(processor, float_storage, mutations):
    """Byte mutations of a clean file (mostly in the header and parameters): read, tile,
    round-trip, and decode points and analog without any exception."""
    data = bytearray(_base(processor, float_storage))
    for at, value in mutations:
        data[at % len(data)] = value
    data = bytes(data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            f = c3dfix.read(data)
        except C3DError:
            return
        assert tiling_errors(f.spans, len(data)) == []
        assert f.to_bytes() == data
        f.findings
        assert f.points.shape[0] == f.frame_count
        assert f.analog.shape[0] == f.frame_count * f.samples_per_frame or f.analog_channels == 0
        f.camera_masks
        f.point_labels
        f.analog_labels


# --- the data section decoded a block at a time -------------------------------------------------


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.sampled_from(list(Processor)),
    st.booleans(),
    st.integers(0, 30),
    st.integers(0, 4),
    st.integers(0, 3),
    st.integers(1, 3),
    st.integers(1, 7),
    st.data(),
)
def test_points_decoded_in_blocks_equal_one_block(
    processor, float_storage, frames, points, channels, samples, block, data
):
    """Any bytes (NaNs, non-words, halves, negative words) decode the same block by block."""
    geometry = DataGeometry(
        start=3,
        point_count=points,
        analog_channels=channels,
        samples_per_frame=samples,
        float_storage=float_storage,
        scale=-0.5 if float_storage else 0.25,
        declared_frames=frames,
        file_size=0,
    )
    size = 3 + frames * geometry.frame_size + data.draw(st.integers(0, 5))
    buffer = data.draw(st.binary(min_size=size, max_size=size))
    geometry = dataclasses.replace(geometry, file_size=size)
    whole = datasection._decode_point_block(buffer, geometry, codec(processor))
    with mock.patch.object(datasection, "POINTS_PER_BLOCK", block):
        blocks = datasection.decode_points(buffer, geometry, codec(processor))
    for name in ("points", "camera_masks", "word4", "word4_kind"):
        expected, got = getattr(whole, name), getattr(blocks, name)
        assert got.dtype == expected.dtype and got.shape == expected.shape
        assert np.array_equal(got, expected, equal_nan=True), name


@settings(max_examples=100, deadline=None)
@given(
    st.integers(0, 70),
    st.integers(0, 40),
    st.sampled_from([np.int16, np.uint16, np.float32]),
    st.integers(0, 2**32 - 1),
    st.booleans(),
)
def test_analog_scaled_by_tiled_blocks_equals_the_formula(rows, channels, dtype, seed, strided):
    """(raw - OFFSET) x (SCALE x GEN_SCALE) per channel, bit for bit, whatever the shape."""
    rng = np.random.default_rng(seed)
    raw = rng.integers(-(2**15), 2**15, (rows, 2 * channels if strided else channels)).astype(dtype)
    raw = raw[:, ::2] if strided else raw
    calibration = AnalogCalibration(
        rng.normal(0, 100, channels), rng.normal(0, 1, channels), float(rng.normal()), unsigned=False
    )
    expected = raw.astype(np.float64)
    expected -= calibration.offsets
    expected *= calibration.scales * calibration.gen_scale
    with mock.patch.object(datasection, "BLOCK_VALUES", int(rng.integers(1, 200))):
        got = datasection.scale_analog(raw, calibration)
    assert got.dtype == np.float64 and np.array_equal(got, expected)


@pytest.mark.parametrize("limit, mapped", [(None, False), (0, True)])
def test_a_path_is_read_in_one_call_up_to_the_limit_and_mapped_above(tmp_path, monkeypatch, limit, mapped):
    """A file up to WHOLE_READ_BYTES is one read (a map's first touch of every page costs more
    than the copy), a bigger one a read-only memory map; both read the same file."""
    import mmap

    import c3dfix.reading as reader_module

    path = tmp_path / "f.c3d"
    path.write_bytes((REPO / "corpus" / "clean_intel_float.c3d").read_bytes())
    if limit is not None:
        monkeypatch.setattr(reader_module, "WHOLE_READ_BYTES", limit)
    c3d = c3dfix.read(path)
    assert isinstance(c3d.buffer.obj, mmap.mmap) is mapped
    assert bytes(c3d.buffer) == path.read_bytes()
    assert c3d.findings == c3dfix.read(path.read_bytes()).findings
