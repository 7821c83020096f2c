"""Walking the linked list of group and parameter records.

The walk follows each record's next-offset, bounded by ``bound`` (the start of the data
section when it lies beyond the parameter block, else the end of the file).  Where a
pointer does not land on the record's natural end, the walker asks each *bridge* in turn
(supplied by :mod:`c3dfix.reading.chain_recovery`, which knows the quirks real files have)
where the chain goes on; when no bridge knows, the walk stops and says where and why, and
the caller keeps the rest as an opaque gap or resynchronises.  The position only ever moves
forward, so a walk cannot loop.

The walk builds no object per record: a well-formed record (its fields inside the bound, a
valid type, its next-offset landing on its natural end) is read inline into one plain tuple,
its row (:data:`~c3dfix.records.Row`), which is what the reader's rules read as columns.  A
record needs a bridge or a rescue only where it is not well formed: only there is its record
object made during the walk (and kept); every other is made from its row when someone asks
(:class:`RecordTable`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from math import prod

from .codecs import Codec
from .findings import Finding
from .layout import Span
from .records import (
    _AFTER_NAME,
    _DIMENSIONS,
    MAX_DIMENSIONS,
    VALID_TYPES,
    GroupRecord,
    ParameterRecord,
    RecordError,
    Row,
    record_of,
    row_of,
    row_value,
)

AnyRecord = GroupRecord | ParameterRecord


class ChainEnd:
    NEXT_ZERO = "next_offset_zero"
    TERMINATOR = "zero_name_length"
    ZERO_ID = "zero_id"
    BOUND = "section_bound"
    UNPARSEABLE = "unparseable_record"
    BROKEN = "broken_pointer"


class RecordTable:
    """The rows of records of one buffer, in file order, and their record objects, made on
    first request and kept (so a record is one object however often it is asked for)."""

    __slots__ = ("_made", "buffer", "rows")

    def __init__(self, buffer: memoryview, rows: list[Row] | None = None, made: dict[int, AnyRecord] | None = None):
        self.buffer = buffer
        self.rows: list[Row] = [] if rows is None else rows
        self._made: dict[int, AnyRecord] = {} if made is None else made

    @classmethod
    def of_records(cls, records: Sequence[AnyRecord]) -> RecordTable:
        """A table of record objects made elsewhere (a test's, a builder's): their rows, and
        the objects themselves as the table's records."""
        return cls(memoryview(b""), [row_of(record) for record in records], dict(enumerate(records)))

    def __len__(self) -> int:
        return len(self.rows)

    def record(self, index: int) -> AnyRecord:
        made = self._made.get(index)
        if made is None:
            made = self._made[index] = record_of(self.buffer, self.rows[index])
        return made

    def made(self, index: int) -> AnyRecord | None:
        """The record object of row ``index`` when one was made already (else None: a caller that
        reads the row makes none)."""
        return self._made.get(index)

    def value_bytes(self, index: int) -> memoryview:
        """The value bytes of the parameter of row ``index`` (its record's, when one is made)."""
        made = self._made.get(index)
        if made is not None:
            assert isinstance(made, ParameterRecord)
            return made.data
        return row_value(self.buffer, self.rows[index])

    def records(self) -> list[AnyRecord]:
        if len(self._made) == len(self.rows):
            return [self._made[i] for i in range(len(self.rows))]
        return [self.record(i) for i in range(len(self.rows))]

    def extend(self, other: RecordTable) -> None:
        start = len(self.rows)
        self.rows.extend(other.rows)
        self._made.update((start + index, record) for index, record in other._made.items())


@dataclass
class Walk:
    """The state a bridge sees: the buffer, the bound, the codec and where to report."""

    buffer: memoryview
    bound: int
    codec: Codec
    findings: list[Finding] = field(default_factory=list)
    slack: list[Span] = field(default_factory=list)


# A bridge gets the walk, a record whose pointer misses its natural end, and the pointer's
# target; it returns the (possibly re-read) record and where the chain continues, or None.
Bridge = Callable[[Walk, AnyRecord, int], tuple[AnyRecord, int] | None]
# A rescue gets the walk, the position of a record that cannot be decompiled and the error;
# it returns a record read another way and where the chain continues, or None.
Rescue = Callable[[Walk, int, RecordError], tuple[AnyRecord, int] | None]


@dataclass
class ChainResult:
    table: RecordTable
    slack: list[Span] = field(default_factory=list)
    start: int = 0
    end: int = 0  # first byte after the last record (or slack) that belongs to the chain
    ended_by: str = ChainEnd.BOUND
    stop_offset: int = 0  # where the walk stopped
    stop_detail: str = ""
    # the walk ran into the end of the file before the chain ended (no terminator, no next-offset
    # 0): the file was cut inside its parameter section (format §9.2), not damaged in place
    cut: bool = False
    findings: list[Finding] = field(default_factory=list)

    @property
    def rows(self) -> list[Row]:
        return self.table.rows

    @property
    def records(self) -> list[AnyRecord]:
        """Every record object, in file order (made from its row on first request)."""
        return self.table.records()

    def record(self, index: int) -> AnyRecord:
        return self.table.record(index)

    def spans(self) -> list:
        """Records and slack in file order (the walk found the records in file order)."""
        return [self.record(piece) if isinstance(piece, int) else piece for piece in self.pieces()]

    def pieces(self) -> list[Span | int]:
        """:meth:`spans` with each record named by its row (an int): no record object made."""
        indices: list[Span | int] = list(range(len(self.rows)))
        if not self.slack:
            return indices
        rows = self.rows
        return sorted([*indices, *self.slack], key=lambda p: rows[p][0] if isinstance(p, int) else p.offset)

    @property
    def broken(self) -> bool:
        return self.ended_by in (ChainEnd.UNPARSEABLE, ChainEnd.BROKEN)

    def extend(self, other: ChainResult, skipped: Span | None) -> None:
        """Append a chain found further on (after resynchronising), with the bytes skipped."""
        self.table.extend(other.table)
        self.slack.extend(([skipped] if skipped is not None and skipped.length else []) + other.slack)
        self.findings.extend(other.findings)
        self.end, self.ended_by, self.cut = other.end, other.ended_by, other.cut
        self.stop_offset, self.stop_detail = other.stop_offset, other.stop_detail


# the decompiler by id byte: a negative id (0x80 and up) is a group's.  Bound once, here: a
# class method looked up on its class makes a new bound method at every call
_DECOMPILE_BY_ID_BYTE: tuple[Callable[..., AnyRecord], ...] = (ParameterRecord.decompile,) * 128 + (
    GroupRecord.decompile,
) * 128


def decompile_record(
    buf: memoryview, pos: int, bound: int, codec: Codec, description_end: int | None = None
) -> AnyRecord:
    if pos + 2 > bound:
        raise RecordError("record header runs past the end of the section", pos)
    return _DECOMPILE_BY_ID_BYTE[buf[pos + 1]](buf, pos, bound, codec, description_end)


def printable(text: bytes) -> bool:
    return all(0x20 <= byte < 0x7F or byte >= 0x80 for byte in text)


def plausible_record_at(buf: memoryview, pos: int, bound: int, codec: Codec) -> bool:
    """True where a chain may continue at ``pos``: the bound itself, a terminator, or a
    record that decompiles with a printable name."""
    if pos == bound:
        return True
    if not 0 <= pos < bound:
        return False
    if buf[pos] == 0:
        return True
    try:
        return printable(decompile_record(buf, pos, bound, codec).name)
    except RecordError:
        return False


_VALID_TYPE = frozenset(VALID_TYPES)


def walk_chain(
    buf: memoryview,
    start: int,
    bound: int,
    codec: Codec,
    bridges: Sequence[Bridge] = (),
    rescues: Sequence[Rescue] = (),
) -> ChainResult:
    """Walk records from ``start`` (the first byte after the 4-byte parameter header)."""
    walk = Walk(buf, bound, codec)
    table = RecordTable(buf)
    result = ChainResult(table, start=start, end=start)
    rows = table.rows
    made = table._made
    append = rows.append
    after_name = _AFTER_NAME[codec.byte_order]
    uint16_at = codec.uint16_at
    valid_type, dimensions_of, most_dimensions = _VALID_TYPE, _DIMENSIONS, MAX_DIMENSIONS
    pos = start
    # the loop keeps its state in locals (once per record) and writes the result when it stops
    while True:
        stop = pos  # where the walk stops, unless the branch that stops it says otherwise
        if pos >= bound:
            ended_by = ChainEnd.BOUND
            break
        name_byte = buf[pos]
        if name_byte == 0:
            ended_by = ChainEnd.TERMINATOR
            break
        id_byte = buf[pos + 1] if pos + 1 < bound else 0x80  # past the bound: the decompile says so
        if id_byte == 0:
            ended_by = ChainEnd.ZERO_ID
            break
        # a well-formed record, read inline into its row (what the decompilers read, without a
        # call or an object); anything out of the ordinary is left to them
        row = None
        if pos + 2 <= bound:
            field_at = pos + 2 + (name_byte if name_byte < 128 else 256 - name_byte)
            body = field_at + 2
            if id_byte >= 128:  # a group record
                if body + 1 <= bound:
                    end = body + 1 + buf[body]
                    if end <= bound:
                        next_offset = uint16_at(buf, field_at)
                        size = end - body - 1
                        row = (
                            pos,
                            end,
                            name_byte if name_byte < 128 else name_byte - 256,
                            id_byte - 256,
                            buf[pos + 2 : field_at].tobytes(),
                            field_at,
                            next_offset,
                            0,
                            (),
                            body,
                            body,
                            size,
                            size,
                        )
            elif body + 2 <= bound:
                next_offset, type_code, count = after_name(buf, field_at)
                at = body + 2
                if type_code in valid_type and count <= most_dimensions and at + count <= bound:
                    dims = dimensions_of[count](buf, at)
                    at += count
                    data_end = at + (-type_code if type_code < 0 else type_code) * prod(dims)
                    if data_end < bound:
                        end = data_end + 1 + buf[data_end]
                        if end <= bound:
                            size = end - data_end - 1
                            row = (
                                pos,
                                end,
                                name_byte if name_byte < 128 else name_byte - 256,
                                id_byte,
                                buf[pos + 2 : field_at].tobytes(),
                                field_at,
                                next_offset,
                                type_code,
                                dims,
                                at,
                                data_end,
                                size,
                                size,
                            )
        if row is not None:
            append(row)
            if next_offset == 0:
                pos = end
                ended_by = ChainEnd.NEXT_ZERO
                break
            target = field_at + next_offset
            if target == end:
                pos = target
                continue
            record = record_of(buf, row)
        else:
            try:
                record = _DECOMPILE_BY_ID_BYTE[id_byte](buf, pos, bound, codec)  # decompile_record, inlined
            except RecordError as error:
                rescued = next((r for r in (rescue(walk, pos, error) for rescue in rescues) if r is not None), None)
                if rescued is None:
                    stop, ended_by, result.stop_detail = error.offset, ChainEnd.UNPARSEABLE, str(error)
                    break
                made[len(rows)] = rescued[0]
                append(row_of(rescued[0]))
                pos = rescued[1]
                continue
            append(row_of(record))
            end = record.offset + len(record.raw)
            if record.next_offset == 0:
                made[len(rows) - 1] = record
                pos = end
                ended_by = ChainEnd.NEXT_ZERO
                break
            target = record.next_field_offset + record.next_offset
            if target == end:
                made[len(rows) - 1] = record
                pos = target
                continue
        made[len(rows) - 1] = record
        for bridge in bridges:
            bridged = bridge(walk, record, target)
            if bridged is not None:
                record, pos = bridged
                rows[-1] = row_of(record)
                made[len(rows) - 1] = record
                break
        else:
            pos = record.end
            stop, ended_by = record.next_field_offset, ChainEnd.BROKEN
            result.stop_detail = (
                f"{record.name.decode('latin-1')} points to {target}; neither there nor at "
                f"its end ({record.end}) does a record follow"
            )
            break
    result.stop_offset, result.ended_by = stop, ended_by
    result.end = pos
    result.cut = bound == len(buf) and result.ended_by in (ChainEnd.BOUND, ChainEnd.UNPARSEABLE)
    result.slack, result.findings = walk.slack, walk.findings
    return result
