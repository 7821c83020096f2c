"""Walking the linked list of group and parameter records.

The walk follows each record's next-offset, bounded by ``bound`` (the start of the data
section when it lies beyond the parameter block, else the end of the file).  Where a
pointer disagrees with the record's natural end the walker applies the bridges that real
files need (spec §7.2 step 5), each reported as a finding:

* the pointer lands beyond the natural end on a plausible record: the bytes in between are
  slack (P-10);
* the pointer lands short, inside the record, on a plausible record: the description was
  written without its length byte (P-09);
* the pointer is implausible but its byte-swapped value, or the natural end itself, leads
  on (P-07).

Anything else ends the walk; the caller keeps the bytes after it as an opaque gap.  The
position only ever moves forward, so the walk cannot loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Union

from .codecs import Codec
from .findings import Finding, Severity
from .layout import GapReason, Span, gap
from .records import GroupRecord, ParameterRecord, RecordError

AnyRecord = Union[GroupRecord, ParameterRecord]


class ChainEnd:
    NEXT_ZERO = "next_offset_zero"
    TERMINATOR = "zero_name_length"
    ZERO_ID = "zero_id"
    BOUND = "section_bound"
    BROKEN = "broken"


@dataclass
class ChainResult:
    records: list[AnyRecord] = field(default_factory=list)
    slack: list[Span] = field(default_factory=list)
    end: int = 0          # first byte after the last record (or slack) that belongs to the chain
    ended_by: str = ChainEnd.BOUND
    findings: list[Finding] = field(default_factory=list)

    def spans(self) -> list:
        """Records and slack in file order."""
        return sorted([*self.records, *self.slack], key=lambda span: span.offset)


def decompile_record(buf: memoryview, pos: int, bound: int, codec: Codec,
                     description_end: Optional[int] = None) -> AnyRecord:
    kind = GroupRecord if buf[pos + 1] >= 0x80 else ParameterRecord
    return kind.decompile(buf, pos, bound, codec, description_end)


def _printable(name: bytes) -> bool:
    return all(0x20 <= byte < 0x7F or byte >= 0x80 for byte in name)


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
        return _printable(decompile_record(buf, pos, bound, codec).name)
    except RecordError:
        return False


def _body_end(record: AnyRecord) -> int:
    """Where the description (length byte included) of ``record`` starts."""
    if isinstance(record, ParameterRecord):
        return record.data_offset + len(record.data)
    return record.next_field_offset + 2


def walk_chain(buf: memoryview, start: int, bound: int, codec: Codec) -> ChainResult:
    """Walk records from ``start`` (the first byte after the 4-byte parameter header)."""
    result = ChainResult(end=start)
    pos = start
    while True:
        if pos >= bound:
            result.ended_by = ChainEnd.BOUND
            break
        if buf[pos] == 0:
            result.ended_by = ChainEnd.TERMINATOR
            break
        if pos + 1 < bound and buf[pos + 1] == 0:
            result.ended_by = ChainEnd.ZERO_ID
            break
        try:
            record = decompile_record(buf, pos, bound, codec)
        except RecordError as error:
            result.ended_by = ChainEnd.BROKEN
            result.findings.append(Finding("CHAIN_UNPARSEABLE_RECORD", Severity.ERROR, error.offset,
                                           f"record at {pos} cannot be read: {error}",
                                           "chain ends here; the rest is kept as an opaque gap"))
            break
        target = record.next_target
        if target is None:
            result.records.append(record)
            pos = record.end
            result.ended_by = ChainEnd.NEXT_ZERO
            break
        record, pos = _follow(buf, record, target, bound, codec, result)
        result.records.append(record)
        if pos is None:
            result.ended_by = ChainEnd.BROKEN
            pos = record.end
            break
    result.end = pos
    return result


def _follow(buf: memoryview, record: AnyRecord, target: int, bound: int, codec: Codec,
            result: ChainResult) -> tuple[AnyRecord, Optional[int]]:
    """Decide where the chain goes after ``record``; returns the (possibly re-read) record
    and the next position, or None when the chain cannot be followed."""
    natural = record.end
    name = record.name.decode("latin-1")
    if target == natural:
        return record, target
    if natural < target <= bound and plausible_record_at(buf, target, bound, codec):
        result.slack.append(gap(buf, natural, target, GapReason.SLACK))
        result.findings.append(Finding("RECORD_SLACK", Severity.INFO, natural,
                                       f"{target - natural} bytes between the end of {name} and its next record",
                                       "kept as slack"))
        return record, target
    if record.offset + 2 < target < natural and _body_end(record) <= target \
            and _printable(bytes(buf[_body_end(record):target])) \
            and plausible_record_at(buf, target, bound, codec):
        reread = type(record).decompile(buf, record.offset, bound, codec, description_end=target)
        result.findings.append(Finding("DESCRIPTION_LENGTH_MISSING", Severity.WARNING, _body_end(record),
                                       f"{name} has no description length byte; its pointer ends the record "
                                       f"{natural - target} bytes early",
                                       "description taken as the bytes up to the pointer"))
        return reread, target
    swapped = ((record.next_offset & 0xFF) << 8) | (record.next_offset >> 8)
    if record.next_field_offset + swapped == natural or plausible_record_at(buf, natural, bound, codec):
        how = "byte-swapped" if record.next_field_offset + swapped == natural else "unusable"
        result.findings.append(Finding("NEXT_OFFSET_BAD", Severity.WARNING, record.next_field_offset,
                                       f"{name} has a {how} next-offset {record.next_offset} "
                                       f"(points to {target}, record ends at {natural})",
                                       "continued at the record's natural end"))
        return record, natural
    result.findings.append(Finding("CHAIN_BROKEN", Severity.ERROR, record.next_field_offset,
                                   f"{name} points to {target}; neither there nor at its end ({natural}) "
                                   f"does a record follow", "chain ends here; the rest is kept as an opaque gap"))
    return record, None
