"""Records on their way out: the one editable form of a group or parameter record.

A :class:`~c3dfix.records.GroupRecord` or :class:`~c3dfix.records.ParameterRecord` is what
the reader decompiled, with its offset and raw bytes, and never changes; a
:class:`~c3dfix.parameters.Parameter` is the read-only view of one in the model.  What is
written is an :class:`EditableRecord`: the fields of a record (name bytes, lock flag, type,
dimensions, value bytes, description bytes) with nothing tied to a place, so the canonical
writer (:mod:`c3dfix.canonical`), the compatibility layer (:mod:`c3dfix.compat`) and the
builder of test and corpus files (:mod:`c3dfix.builder`) change the same thing, and compile
it through the one byte layout, :mod:`c3dfix.records`.

An editable record is made from a decompiled one (:meth:`EditableRecord.from_record`), for a
record c3dfix adds (:meth:`EditableRecord.added`), or from Python values
(:meth:`EditableRecord.from_values`, :meth:`EditableRecord.for_group`).  Value bytes are in
one processor's format, which an :class:`EditableGroup` knows, so a group can add and set
parameters from values; numbers are encoded by :func:`encode_values` and char arrays padded
and cut by :func:`encode_value`, for every caller.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .calibration import overflow_parts
from .codecs import Codec, Processor, codec
from .derivations import ADDED_DESCRIPTION
from .parameters import name_key
from .records import (
    ROW_DATA,
    ROW_DESCRIPTION_LENGTH,
    ROW_DIMENSIONS,
    ROW_GROUP_ID,
    ROW_NAME,
    ROW_NAME_LENGTH,
    ROW_NEXT,
    ROW_TYPE,
    TYPE_BYTE,
    TYPE_CHAR,
    TYPE_FLOAT,
    TYPE_INT16,
    GroupRecord,
    ParameterRecord,
    Row,
    compile_group,
    compile_parameter,
    row_description,
    row_value,
)

Value = np.ndarray | Sequence[str] | str | float | int | Sequence[float]  # what a parameter is made from


def encode_values(values: Sequence[float] | np.ndarray, type_code: int, target: Codec) -> bytes:
    """Numbers as value bytes of ``type_code`` in ``target``'s format (integers wrap as stored)."""
    if type_code == TYPE_INT16:
        return target.encode_int16(values)
    if type_code == TYPE_FLOAT:
        return target.encode_float32(values)
    if type_code == TYPE_BYTE:
        return (np.asarray(values, dtype=np.int64) & 0xFF).astype(np.uint8).tobytes()
    raise ValueError("characters are not encoded here")


def _strings(value: Value) -> list[str]:
    """The strings of a char value: one string, or a sequence of them."""
    if isinstance(value, str):
        return [value]
    if isinstance(value, np.ndarray | int | float) or not all(isinstance(item, str) for item in value):
        raise TypeError(f"a char parameter holds strings, not {value!r}")
    return [str(item) for item in value]


def encode_value(value: Value, type_code: int, dimensions: tuple[int, ...], target: Codec, name: str = "") -> bytes:
    """The value bytes of a parameter of ``type_code`` and ``dimensions`` holding ``value``.

    Chars: one string or a sequence, each padded with blanks or cut to the first dimension (the
    width), Latin-1, then padded or cut to the element count.  Numbers: any array-like with as
    many elements as the dimensions hold, taken in FORTRAN order (the first index fastest, as
    C3D stores them), encoded in ``target``'s format by :func:`encode_values`."""
    count = int(np.prod(dimensions))
    if type_code == TYPE_CHAR:
        width = dimensions[0] if dimensions else 1
        raw = b"".join(s.encode("latin-1").ljust(width, b" ")[:width] for s in _strings(value))
        return raw.ljust(count, b" ")[:count]
    flat = np.asarray(value).reshape(-1, order="F")
    if flat.size != count:
        raise ValueError(f"{name}: {flat.size} values for dimensions {dimensions}")
    return encode_values(flat, type_code, target)


def _name_length(name: bytes, locked: bool) -> int:
    return -len(name) if locked else len(name)


@dataclass(slots=True)
class EditableRecord:
    """One group or parameter record to be written; ``type_code`` None for a group record.
    Value bytes are in the format of the processor written (the group's)."""

    name: bytes
    name_length: int  # negative: locked (guide rule 9)
    type_code: int | None
    dimensions: tuple[int, ...]
    data: bytes
    description: bytes
    source_offset: int = 0  # where the value came from in the source (0 for group and added records)
    # the last compiled bytes and the fields they came from (see compiled)
    memo: tuple[tuple, bytes] | None = field(default=None, init=False, repr=False, compare=False)

    # constructors -------------------------------------------------------------------------------------
    @classmethod
    def from_record(
        cls, record: GroupRecord | ParameterRecord, data: bytes | None = None, source_offset: int | None = None
    ) -> EditableRecord:
        """A decompiled record made editable.  ``data`` replaces its value bytes (converted to
        another processor's format); ``source_offset`` defaults to where a parameter's value
        stood (a group record: 0)."""
        if isinstance(record, GroupRecord):
            return cls(record.name, record.name_length, None, (), b"", record.description)
        value = bytes(record.data) if data is None else data
        offset = record.data_offset if source_offset is None else source_offset
        return cls(
            record.name, record.name_length, record.type_code, record.dimensions, value, record.description, offset
        )

    @classmethod
    def from_row(cls, row: Row, buffer: memoryview, data: bytes | None = None) -> EditableRecord:
        """:meth:`from_record` of the record a row of ``buffer`` describes, without making it."""
        description = row_description(buffer, row).tobytes()
        if row[ROW_GROUP_ID] < 0:
            return cls(row[ROW_NAME], row[ROW_NAME_LENGTH], None, (), b"", description)
        value = row_value(buffer, row).tobytes() if data is None else data
        return cls(
            row[ROW_NAME], row[ROW_NAME_LENGTH], row[ROW_TYPE], row[ROW_DIMENSIONS], value, description, row[ROW_DATA]
        )

    @classmethod
    def added(
        cls,
        name: str,
        type_code: int | None,
        dimensions: tuple[int, ...] = (),
        data: bytes = b"",
        description: bytes = ADDED_DESCRIPTION,
        locked: bool = False,
    ) -> EditableRecord:
        """A record c3dfix adds, with value bytes already encoded (a group record: ``type_code``
        None)."""
        raw = name.encode("ascii")
        return cls(raw, _name_length(raw, locked), type_code, dimensions, data, description)

    @classmethod
    def from_values(
        cls,
        name: str,
        type_code: int,
        dimensions: Sequence[int],
        value: Value,
        target: Codec,
        description: str = "",
        locked: bool = False,
    ) -> EditableRecord:
        """A parameter from Python values (text Latin-1, value as :func:`encode_value` takes it)."""
        raw = name.encode("latin-1")
        dims = tuple(dimensions)
        data = encode_value(value, type_code, dims, target, name)
        return cls(raw, _name_length(raw, locked), type_code, dims, data, description.encode("latin-1"))

    @classmethod
    def for_group(cls, name: str, description: str = "", locked: bool = False) -> EditableRecord:
        """A group record from text (Latin-1)."""
        raw = name.encode("latin-1")
        return cls(raw, _name_length(raw, locked), None, (), b"", description.encode("latin-1"))

    def copy(self) -> EditableRecord:
        """A shallow copy, its memo of compiled bytes with it (the memo is keyed on every field)."""
        twin = EditableRecord(
            self.name,
            self.name_length,
            self.type_code,
            self.dimensions,
            self.data,
            self.description,
            self.source_offset,
        )
        twin.memo = self.memo
        return twin

    # what the record says ------------------------------------------------------------------------------
    @property
    def key(self) -> str:
        """The lookup key of the name (upper case, trailing blanks and NULs dropped)."""
        return name_key(self.name)

    @property
    def name_text(self) -> str:
        """The name as stored, as text (Latin-1: every byte a character, as the model reads it)."""
        return self.name.decode("latin-1")

    @property
    def locked(self) -> bool:
        return self.name_length < 0

    @locked.setter
    def locked(self, locked: bool) -> None:
        self.name_length = _name_length(self.name, locked)

    def values(self, target: Codec) -> np.ndarray:
        """The numbers stored, as float64 (integers unsigned, as counts are)."""
        if self.type_code == TYPE_INT16:
            return target.uint16(self.data).astype(np.float64)
        if self.type_code == TYPE_FLOAT:
            return target.float64(self.data)
        return np.frombuffer(self.data, dtype=np.uint8).astype(np.float64)

    # changing it ---------------------------------------------------------------------------------------
    def rename(self, name: str) -> None:
        """Give the record the name ``name`` (Latin-1), keeping its lock flag."""
        locked = self.locked
        self.name = name.encode("latin-1")
        self.locked = locked

    def set_values(self, values: np.ndarray, target: Codec) -> None:
        """Store ``values`` in the record's own type (integers truncated unless it is real)."""
        assert self.type_code is not None
        numbers = values if self.type_code == TYPE_FLOAT else values.astype(np.int64)
        self.data = encode_values(numbers, self.type_code, target)

    def set(
        self,
        value: Value,
        target: Codec,
        *,
        type_code: int | None = None,
        dimensions: Sequence[int] | None = None,
    ) -> None:
        """Store ``value`` (as :meth:`from_values` takes it), optionally with a new type and
        dimensions; the dimensions must hold exactly the numbers given."""
        type_code = self.type_code if type_code is None else type_code
        if type_code is None:
            raise ValueError(f"{self.name_text} is a group record: it holds no value")
        dims = self.dimensions if dimensions is None else tuple(dimensions)
        self.data = encode_value(value, type_code, dims, target, self.name_text)
        self.type_code, self.dimensions = type_code, dims

    # its bytes -----------------------------------------------------------------------------------------
    def compile(self, group_id: int, target: Codec, next_offset: int | None = None) -> bytes:
        """The record's bytes for a group of ID ``group_id`` (positive), in ``target``'s format;
        ``next_offset`` as :func:`c3dfix.records.compile_group` takes it."""
        if self.type_code is None:
            return compile_group(target, self.name_length, -group_id, self.name, self.description, next_offset)
        return compile_parameter(
            target,
            self.name_length,
            group_id,
            self.name,
            self.type_code,
            self.dimensions,
            self.data,
            self.description,
            next_offset,
        )

    def compiled(self, group_id: int, target: Codec, last: bool) -> bytes:
        """The record's bytes, ``last`` with next-offset 0.  Remembered with every input they
        come from, and rebuilt when one changed: the writer sizes the section twice and
        compiles it once, and its rules change a few records in between."""
        state = self._state(group_id, target.processor, last)
        if self.memo is None or self.memo[0] != state:
            compiled = self.compile(group_id, target, next_offset=0 if last else None)
            self.memo = (state, compiled)
        return self.memo[1]

    def reuse(self, row: Row, raw: bytes, source: Processor, target: Codec) -> None:
        """Remember the bytes ``raw`` of the record ``row`` describes as what :meth:`compiled`
        gives for its group ID and place, when they are exactly that: the same processor (values
        and next-offset encoded alike), a description length byte (P-09 records lack it), and a
        next-offset that is 0 or the record's length after its name, as compiled records chain.
        Most records of a file are copied unchanged, and compiling them was a fifth of a small
        file's canonical write; a record a rule changes no longer matches and is compiled anew."""
        if source is not target.processor or row[ROW_DESCRIPTION_LENGTH] is None:
            return
        next_offset = row[ROW_NEXT]
        if next_offset not in (0, len(raw) - 2 - len(row[ROW_NAME])):
            return
        self.memo = (self._state(abs(row[ROW_GROUP_ID]), source, next_offset == 0), raw)

    def _state(self, group_id: int, processor: Processor, last: bool) -> tuple:
        """Every input of the compiled bytes (what :attr:`memo` remembers them with)."""
        fields = (self.name, self.name_length, self.type_code, self.dimensions, self.data, self.description)
        return (*fields, group_id, processor, last)


@dataclass
class EditableGroup:
    """A group record and its parameters, in the order they are written.  ``id`` is the group's
    ID as the source has it, or as a composed file is to have it (None for a group c3dfix
    adds); ``processor`` is the format of its records' value bytes."""

    name: str
    head: EditableRecord
    params: list[EditableRecord] = field(default_factory=list)
    id: int | None = None
    processor: Processor = field(kw_only=True)

    @classmethod
    def new(
        cls, name: str, group_id: int, description: str = "", locked: bool = False, *, processor: Processor
    ) -> EditableGroup:
        """An empty group from text, to be filled with :meth:`add`."""
        return cls(name, EditableRecord.for_group(name, description, locked), [], group_id, processor=processor)

    @property
    def key(self) -> str:
        return name_key(self.name)

    @property
    def codec(self) -> Codec:
        return codec(self.processor)

    def find(self, name: str) -> list[EditableRecord]:
        """Every record of ``name``, in order (a repeated one: readers differ in which they use)."""
        return [record for record in self.params if record.key == name]

    def family(self, base: str) -> list[EditableRecord]:
        """``base``, ``base2``, ... in suffix order: one logical array (format §6.3)."""
        return overflow_parts(base, {record.key: record for record in self.params}.get)

    def add(
        self,
        name: str,
        type_code: int,
        dimensions: Sequence[int],
        value: Value,
        description: str = "",
        locked: bool = False,
    ) -> EditableGroup:
        """Append a parameter made from Python values (see :func:`encode_value`)."""
        self.params.append(
            EditableRecord.from_values(name, type_code, dimensions, value, self.codec, description, locked)
        )
        return self

    def set(
        self, name: str, value: Value, *, type_code: int | None = None, dimensions: Sequence[int] | None = None
    ) -> EditableRecord:
        """Store ``value`` in the first parameter of ``name`` (see :meth:`EditableRecord.set`)."""
        found = self.find(name)
        if not found:
            raise KeyError(f"{self.name} has no parameter {name}")
        found[0].set(value, self.codec, type_code=type_code, dimensions=dimensions)
        return found[0]
