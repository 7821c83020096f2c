"""Group and parameter records of the parameter section: decompile and compile, side by side.

A record keeps every field as it was stored (signed name-length byte, signed id byte, raw
name, raw next-offset, type, dimensions, raw data, description length and raw description)
together with the absolute offset of the record, so that lossless output re-emits ``raw``
and the canonical writer re-compiles from the fields.  Nothing here decodes values or text:
that happens lazily, on request, in :mod:`c3dfix.parameters`.

Archives are many small files of a few hundred records each, so decompiling is the
per-file cost: the fixed-layout fields are read by direct byte indexing and one
precompiled ``struct`` per processor, and records are slotted dataclasses built from
positional fields (not frozen: a frozen dataclass sets each field through
``object.__setattr__``, and keyword construction cost five times as much per record).
Records are never changed after they are made; the writers build new ones
(``dataclasses.replace``).

The byte layout of a record has one home, :func:`compile_group` and
:func:`compile_parameter`, which take the fields themselves: a decompiled record compiles
through them (:meth:`Record.compile`), and so does the editable record the writers and the
builder work on (:class:`c3dfix.editable.EditableRecord`), without building a record first.

**Records as rows.**  The chain walk (:mod:`c3dfix.record_chain`) does not build a record
object per record: it collects each record's fixed fields into one plain tuple, a *row*
(:data:`Row`, fields named by the constants below), and the rules of the reader run over
those rows as columns.  :func:`record_of` makes the record object of a row when someone asks
for it (a parameter looked up by name, the spans of a lossless write), field for field the
one :meth:`ParameterRecord.decompile` makes; :func:`row_of` is the inverse.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from math import prod
from typing import Final, NamedTuple

from .codecs import Codec
from .layout import SpanKind, SpanLike

TYPE_CHAR, TYPE_BYTE, TYPE_INT16, TYPE_FLOAT = -1, 1, 2, 4
VALID_TYPES = (TYPE_CHAR, TYPE_BYTE, TYPE_INT16, TYPE_FLOAT)
TYPE_NAMES = {TYPE_CHAR: "char", TYPE_BYTE: "byte", TYPE_INT16: "int16", TYPE_FLOAT: "float"}
MAX_DIMENSIONS = 7
PARAMETER_HEADER_SIZE = 4  # the bytes of the parameter section before its first record
PARAMETER_SECTION_KEY = 0x50  # byte 1 of those four (byte 0 is legacy, written as 1; format §4.1)

INT8 = (*range(128), *range(-128, 0))  # the signed reading of a byte, by table: no call per byte
# (``memoryview.tobytes`` copies a slice in one call; ``bytes(view[a:b])`` costs half as much again)
_SIGNED_PAIR = struct.Struct("bb").unpack_from  # name length and id, both signed, in one call


class RecordError(Exception):
    """A record cannot be decompiled at this position; used by the chain walker, never public."""

    def __init__(self, message: str, offset: int):
        super().__init__(message)
        self.offset = offset


class Prefix(NamedTuple):
    """The fields every record starts with, enough to follow the chain."""

    name_length: int  # signed: negative means locked
    group_id: int  # signed: negative for groups, positive for parameters
    name: bytes
    next_field_offset: int  # absolute offset of the 16-bit next-offset field
    next_offset: int  # unsigned distance from the field itself to the next record; 0 = last


def _name_end(buf: memoryview, pos: int, bound: int) -> tuple[int, int, int]:
    """Name length, id and the offset of the next-offset field of the record at ``pos``."""
    if pos + 2 > bound:
        raise RecordError("record header runs past the end of the section", pos)
    name_length, group_id = _SIGNED_PAIR(buf, pos)
    if name_length == 0 or group_id == 0:
        raise RecordError("zero name length or zero id", pos)
    field = pos + 2 + (name_length if name_length > 0 else -name_length)
    if field + 2 > bound:
        raise RecordError("name runs past the end of the section", pos)
    return name_length, group_id, field


def _prefix(buf: memoryview, pos: int, bound: int, codec: Codec) -> tuple[int, int, bytes, int, int]:
    """The fields of :class:`Prefix` as a plain tuple (the hot path builds no object for it)."""
    name_length, group_id, field = _name_end(buf, pos, bound)
    return name_length, group_id, buf[pos + 2 : field].tobytes(), field, codec.uint16_at(buf, field)


def decompile_prefix(buf: memoryview, pos: int, bound: int, codec: Codec) -> Prefix:
    return Prefix(*_prefix(buf, pos, bound, codec))


# next-offset, type and dimension count of a parameter record, one struct per byte order:
# a parameter's fixed fields after its name cost one call instead of three
_AFTER_NAME = {order: struct.Struct(order + "HbB").unpack_from for order in "<>"}
_DIMENSIONS = tuple(struct.Struct(f"{count}B").unpack_from for count in range(MAX_DIMENSIONS + 1))  # as a tuple


def _description(buf: memoryview, body: int, bound: int, description_end: int | None) -> tuple[int, int | None, bytes]:
    """End of the record, its description length byte (None when it was written without one,
    quirk P-09: the description is then the bytes from ``body`` to ``description_end``) and
    the description."""
    if description_end is None:
        if body + 1 > bound:
            raise RecordError("description length byte past the end of the section", body)
        length = buf[body]
        end = body + 1 + length
        if end > bound:
            raise RecordError("description runs past the end of the section", body)
        return end, length, buf[body + 1 : end].tobytes()
    if not body <= description_end <= bound:
        raise RecordError("description end outside the record", body)
    return description_end, None, buf[body:description_end].tobytes()


@dataclass(eq=False, slots=True)
class Record(SpanLike):
    """Fields shared by group and parameter records."""

    offset: int
    raw: memoryview
    name_length: int  # signed: negative means locked
    group_id: int  # signed: negative for groups, positive for parameters
    name: bytes
    next_field_offset: int  # absolute offset of the 16-bit next-offset field
    next_offset: int  # unsigned; 0 = last record
    description_length: int | None  # None when the record was written without the byte (P-09)
    description: bytes

    @property
    def next_target(self) -> int | None:
        """Absolute offset the next-offset points to, None for the last record (next = 0)."""
        return None if self.next_offset == 0 else self.next_field_offset + self.next_offset

    @property
    def locked(self) -> bool:
        return self.name_length < 0

    @property
    def has_description_length(self) -> bool:
        return self.description_length is not None

    def describe(self) -> str:
        return f"{self.kind} {self.name.decode('latin-1')} @{self.offset}+{self.length}"

    def compile(self, codec: Codec, next_offset: int | None = None) -> bytes:
        """The record's bytes rebuilt from its fields in ``codec``'s format.

        ``next_offset`` defaults to the record's natural length after its name, so that
        records compiled one after the other chain contiguously; a missing description
        length byte is written, because a compiled record is a well-formed one."""
        raise NotImplementedError

    def compiled_length(self) -> int:
        raise NotImplementedError


@dataclass(eq=False, slots=True)
class GroupRecord(Record):
    kind = SpanKind.GROUP

    @property
    def id(self) -> int:
        """The group's positive ID (the record stores it negated)."""
        return -self.group_id

    @classmethod
    def decompile(
        cls, buf: memoryview, pos: int, bound: int, codec: Codec, description_end: int | None = None
    ) -> GroupRecord:
        """Decompile a group record at ``pos``; with ``description_end`` the description is
        taken as the bytes up to that offset, without a length byte (quirk P-09)."""
        name_length, group_id, name, field, next_offset = _prefix(buf, pos, bound, codec)
        if group_id > 0:
            raise RecordError("not a group record", pos)
        end, length, description = _description(buf, field + 2, bound, description_end)
        return cls(pos, buf[pos:end], name_length, group_id, name, field, next_offset, length, description)

    def compiled_length(self) -> int:
        return group_length(self.name, self.description)

    def compile(self, codec: Codec, next_offset: int | None = None) -> bytes:
        return compile_group(codec, self.name_length, self.group_id, self.name, self.description, next_offset)


@dataclass(eq=False, slots=True)
class ParameterRecord(Record):
    kind = SpanKind.PARAMETER
    type_code: int
    dimensions: tuple[int, ...]
    data_offset: int
    data: memoryview

    @property
    def element_size(self) -> int:
        return abs(self.type_code)

    @property
    def element_count(self) -> int:
        return prod(self.dimensions)

    @classmethod
    def decompile(
        cls, buf: memoryview, pos: int, bound: int, codec: Codec, description_end: int | None = None
    ) -> ParameterRecord:
        name_length, group_id, field = _name_end(buf, pos, bound)
        if group_id < 0:
            raise RecordError("not a parameter record", pos)
        at = field + 2
        if at + 2 > bound:
            raise RecordError("type and dimension count past the end of the section", at)
        next_offset, type_code, ndim = _AFTER_NAME[codec.byte_order](buf, field)
        if type_code not in VALID_TYPES:
            raise RecordError(f"invalid parameter type {type_code}", at)
        if ndim > MAX_DIMENSIONS:
            raise RecordError(f"{ndim} dimensions (at most {MAX_DIMENSIONS})", at + 1)
        at += 2
        if at + ndim > bound:
            raise RecordError("dimensions past the end of the section", at)
        dimensions = _DIMENSIONS[ndim](buf, at)
        at += ndim
        data_end = at + (-type_code if type_code < 0 else type_code) * prod(dimensions)
        if data_end > bound:
            raise RecordError("parameter data runs past the end of the section", at)
        end, length, description = _description(buf, data_end, bound, description_end)
        return cls(
            pos,
            buf[pos:end],
            name_length,
            group_id,
            buf[pos + 2 : field].tobytes(),
            field,
            next_offset,
            length,
            description,
            type_code,
            dimensions,
            at,
            buf[at:data_end],
        )

    def compiled_length(self) -> int:
        return parameter_length(self.name, self.dimensions, self.data, self.description)

    def compile(self, codec: Codec, next_offset: int | None = None, data: bytes | None = None) -> bytes:
        """``data`` replaces the stored value bytes (already in ``codec``'s format), e.g. after
        a processor conversion; by default the raw bytes are copied unchanged."""
        value = bytes(self.data) if data is None else data
        if len(value) != len(self.data):
            raise ValueError("replacement data must keep the parameter's size")
        return compile_parameter(
            codec,
            self.name_length,
            self.group_id,
            self.name,
            self.type_code,
            self.dimensions,
            value,
            self.description,
            next_offset,
        )


# --- records as rows ---------------------------------------------------------------------------------

# A record's fixed fields as one tuple: offset, natural end, signed name length, signed id, name
# bytes, offset of the next-offset field, next-offset, type code (0 for a group record),
# dimensions (() for a group record), offset and end of the value bytes (both where the
# description starts, for a group record), the description length byte (None when the record
# was written without one, P-09) and the description's size in bytes.
Row = tuple[int, int, int, int, bytes, int, int, int, tuple[int, ...], int, int, int | None, int]
ROW_OFFSET: Final = 0
ROW_END: Final = 1
ROW_NAME_LENGTH: Final = 2
ROW_GROUP_ID: Final = 3
ROW_NAME: Final = 4
ROW_FIELD: Final = 5
ROW_NEXT: Final = 6
ROW_TYPE: Final = 7
ROW_DIMENSIONS: Final = 8
ROW_DATA: Final = 9
ROW_DATA_END: Final = 10
ROW_DESCRIPTION_LENGTH: Final = 11
ROW_DESCRIPTION_SIZE: Final = 12


def row_value(buf: memoryview, row: Row) -> memoryview:
    """The value bytes of a row of ``buf`` (empty for a group record)."""
    return buf[row[ROW_DATA] : row[ROW_DATA_END]]


def row_description(buf: memoryview, row: Row) -> memoryview:
    """The description bytes of a row of ``buf`` (without their length byte)."""
    return buf[row[ROW_END] - row[ROW_DESCRIPTION_SIZE] : row[ROW_END]]


def row_of(record: GroupRecord | ParameterRecord) -> Row:
    """The row of a record object (the inverse of :func:`record_of`)."""
    if isinstance(record, ParameterRecord):
        data, data_end = record.data_offset, record.data_offset + len(record.data)
        type_code, dimensions = record.type_code, record.dimensions
    else:
        data = data_end = record.next_field_offset + 2
        type_code, dimensions = 0, ()
    return (
        record.offset,
        record.offset + len(record.raw),
        record.name_length,
        record.group_id,
        record.name,
        record.next_field_offset,
        record.next_offset,
        type_code,
        dimensions,
        data,
        data_end,
        record.description_length,
        len(record.description),
    )


def record_of(buf: memoryview, row: Row) -> GroupRecord | ParameterRecord:
    """The record object of a row of ``buf``: the fields :meth:`GroupRecord.decompile` or
    :meth:`ParameterRecord.decompile` read there (views of ``buf`` for the raw and value
    bytes, a copy of the description)."""
    offset, end, name_length, group_id, name, field, next_offset, type_code, dims, data, data_end, length, _ = row
    description = row_description(buf, row).tobytes()
    if group_id < 0:
        return GroupRecord(
            offset, buf[offset:end], name_length, group_id, name, field, next_offset, length, description
        )
    return ParameterRecord(
        offset,
        buf[offset:end],
        name_length,
        group_id,
        name,
        field,
        next_offset,
        length,
        description,
        type_code,
        dims,
        data,
        buf[data:data_end],
    )


# --- the byte layout of a record (format §4.3), from its fields ---------------------------------------


def group_length(name: bytes, description: bytes) -> int:
    """Bytes of a compiled group record: name length, id, name, next-offset, description."""
    return 2 + len(name) + 2 + 1 + len(description)


def parameter_length(name: bytes, dimensions: tuple[int, ...], data: bytes | memoryview, description: bytes) -> int:
    """Bytes of a compiled parameter record: as a group record's, plus type, dimension count,
    dimensions and value bytes."""
    return 2 + len(name) + 2 + 2 + len(dimensions) + len(data) + 1 + len(description)


def _prefix_bytes(codec: Codec, name_length: int, group_id: int, name: bytes, next_offset: int) -> bytes:
    return bytes([name_length & 0xFF, group_id & 0xFF]) + name + codec.encode_int16(next_offset)


def compile_group(
    codec: Codec, name_length: int, group_id: int, name: bytes, description: bytes, next_offset: int | None = None
) -> bytes:
    """A group record's bytes in ``codec``'s format.  ``name_length`` and ``group_id`` as stored
    (signed: a negative length is locked, a group's id is negative); ``next_offset`` defaults to
    the record's length after its name, so that records compiled one after the other chain
    contiguously.  The description length byte is always written."""
    if next_offset is None:
        next_offset = 2 + 1 + len(description)
    return _prefix_bytes(codec, name_length, group_id, name, next_offset) + bytes([len(description)]) + description


def compile_parameter(
    codec: Codec,
    name_length: int,
    group_id: int,
    name: bytes,
    type_code: int,
    dimensions: tuple[int, ...],
    data: bytes,
    description: bytes,
    next_offset: int | None = None,
) -> bytes:
    """A parameter record's bytes in ``codec``'s format (fields as for :func:`compile_group`);
    ``data`` are the value bytes, already in that format."""
    if next_offset is None:
        next_offset = 2 + 2 + len(dimensions) + len(data) + 1 + len(description)
    return (
        _prefix_bytes(codec, name_length, group_id, name, next_offset)
        + bytes([type_code & 0xFF, len(dimensions)])
        + bytes(dimensions)
        + data
        + bytes([len(description)])
        + description
    )
