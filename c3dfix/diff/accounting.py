"""Byte accounting: what became of every byte of A.

Every span of A is classed, byte range by byte range: *kept* (same bytes, same or another
place), *re-encoded* (a processor conversion of a value that decodes identically),
*rewritten* under the code of a declared rewrite (:mod:`c3dfix.rewrites`: ID renumbering,
layout, header sync, padding of analog arrays...), *discarded* padding (gap bytes that carry
no information), or *lost*.  What a value's bytes are depends on the semantic comparison, which
runs first.
"""

from __future__ import annotations

import numpy as np

from .. import frameblocks
from ..codecs import NotRepresentable, transcode_reals
from ..datasection import BLOCK
from ..derivations import SALVAGE_GROUP, salvaged_tail
from ..frameblocks import same_bytes, same_view
from ..header import FIELDS
from ..layout import SpanKind, SpanLike
from ..records import (
    PARAMETER_HEADER_SIZE,
    ROW_DIMENSIONS,
    ROW_END,
    ROW_FIELD,
    ROW_GROUP_ID,
    ROW_NAME,
    ROW_NAME_LENGTH,
    ROW_OFFSET,
    ROW_TYPE,
    GroupRecord,
    ParameterRecord,
    Row,
    row_description,
    row_value,
)
from ..rewrites import GAPS, HEADER, IDS, LABEL_RANGE, LAYOUT, Rewrite
from .diff_report import DISCARDED, KEPT, LOST, REENCODED, REWRITTEN, ByteClass, ByteRange
from .semantic import SemanticComparison
from .value_comparison import same_header_value

NO_RECORD = -1  # the counterpart of an orphan group of A: B's group of that name has no record either
EVENT_AREA = {"event_label_key", "event_count", "event_times", "event_status", "event_labels"}
# each field with its bytes and its label, built once, not once per file
HEADER_FIELDS = tuple((spec, slice(spec.offset, spec.offset + spec.size), f"header {spec.name}") for spec in FIELDS)


class ByteAccounting:
    def __init__(self, semantic: SemanticComparison):
        self.semantic = semantic
        self.a, self.b = semantic.a, semantic.b
        self.ranges: list[ByteRange] = []
        self.last_key: tuple[ByteClass, str | SpanLike, str, bool | None] | None = None  # of the last range

    def account(
        self, offset: int, length: int, klass: ByteClass, span: str | SpanLike, rule: str = "", zero: bool | None = None
    ) -> None:
        """Add a range, or extend the last one when it continues it with the same class, span,
        rule and zero flag (spans compare as objects: their labels are built only on demand)."""
        if length <= 0:
            return
        key = (klass, span, rule, zero)
        last = self.ranges[-1] if self.ranges else None
        if last is not None and key == self.last_key and last.offset + last.length == offset:
            last.length += length
        else:
            self.ranges.append(ByteRange(offset, length, klass, span, rule, zero))
            self.last_key = key

    def run(self) -> list[ByteRange]:
        semantic, a, b = self.semantic, self.a, self.b
        # A's record rows and the rows of their counterparts in B (None: B has none)
        counterpart: dict[int, int | None] = {
            row: entry[0] if entry is not None else None
            for pkey, (row, _) in semantic.a_params.items()
            for entry in (semantic.b_params.get(pkey),)
        }
        for gkey, group_a in semantic.a_groups.items():
            if group_a.row is not None:
                group_b = semantic.b_groups.get(gkey)
                counterpart[group_a.row] = (
                    None if group_b is None else NO_RECORD if group_b.row is None else group_b.row
                )
        b_rows = b.chain.rows
        salvaged = b"".join(
            bytes(row_value(b.buffer, b_rows[row]))
            for key, (row, _) in semantic.b_params.items()
            if key[0] == SALVAGE_GROUP
        )
        for piece in a.pieces:
            if isinstance(piece, int):
                self.record(a.chain.record(piece), counterpart.get(piece))
                continue
            span = piece
            if span.kind == SpanKind.HEADER:
                self.header()
            elif span.kind == SpanKind.PARAMETER_HEADER:
                start = self.b.parameter_offset
                same = span.raw == self.b.buffer[start : start + PARAMETER_HEADER_SIZE]
                self.account(span.offset, span.length, KEPT if same else REWRITTEN, span, _code(same, LAYOUT))
            elif span.kind == SpanKind.GAP and same_bytes(
                self.a.buffer, span.offset, self.b.buffer, span.offset, span.length
            ):
                self.account(span.offset, span.length, KEPT, span)  # the same bytes at the same place
            elif GAPS.accepts(span):
                self.account(span.offset, span.length, DISCARDED, span, zero=not any(span.raw))
            elif span.kind == SpanKind.GAP:  # unparsed: salvaged, or lost
                self.account(span.offset, span.length, KEPT if span.to_bytes() in salvaged else LOST, span)
            elif span.kind == SpanKind.DATA:
                self.data(span.offset, span.length, span.describe())
            elif span.kind == SpanKind.TAIL:
                self.account(span.offset, span.length, self.tail_class(span, salvaged), span)
        return self.ranges

    # the header ------------------------------------------------------------------------------------
    def header(self) -> None:
        """Field by field.  Every field has a label of its own, so no field's range continues
        another's: each is appended as it is, without :meth:`account`'s merge test."""
        a, b = self.a.header, self.b.header
        event_difference = any(d.where.startswith("header event") for d in self.semantic.differences)
        raw_a, raw_b = bytes(a.raw), bytes(b.raw)  # one copy of 512 bytes: slices of bytes compare fastest
        for spec, at, label in HEADER_FIELDS:
            code = ""
            if raw_a[at] == raw_b[at]:
                klass = KEPT
            elif spec.name in EVENT_AREA:
                klass = LOST if event_difference else REENCODED
            elif same_header_value(a.values[spec.name], b.values[spec.name], self.semantic.dec):
                klass = REENCODED
            elif (rule := self.header_rule(spec.name)) is not None:
                klass, code = REWRITTEN, rule
            else:
                self.semantic.differ(label, "value", a.values[spec.name], b.values[spec.name])
                klass = LOST
            self.ranges.append(ByteRange(spec.offset, spec.size, klass, label, code))
        self.last_key = None  # what follows is another span: it starts a range of its own

    def header_rule(self, name: str) -> str | None:
        """The code under which B's header word is accepted, or None."""
        stored = self.b.header.values[name]
        if name in LABEL_RANGE.words:
            return LABEL_RANGE.code if LABEL_RANGE.accepts(name, stored) else None
        return HEADER.code if HEADER.accepts(self.a, self.semantic.target, name, stored) else None

    # records -----------------------------------------------------------------------------------------
    def record(self, record: GroupRecord | ParameterRecord, row_b: int | None) -> None:
        """One record of A, field by field, against its counterpart's row in B (``row_b``)."""
        if row_b is None:
            self.account(record.offset, record.length, LOST, record)
            return
        if row_b == NO_RECORD:  # an orphan group got a record in B: nothing of A to account here
            return
        b = self.b.buffer
        rb = self.b.chain.rows[row_b]
        if same_view(record.raw, b[rb[ROW_OFFSET] : rb[ROW_END]]) and id(record) not in self.semantic.different:
            # every field kept: the one range the field-by-field accounting below would merge into
            self.account(record.offset, record.length, KEPT, record)
            return
        name_end = record.next_field_offset
        same_prefix = record.name_length == rb[ROW_NAME_LENGTH] and record.name == rb[ROW_NAME]
        self.account(record.offset, 1, KEPT if same_prefix else LOST, record)
        same_id = record.group_id == rb[ROW_GROUP_ID]  # the record's group was matched by name: any ID will do
        self.account(record.offset + 1, 1, KEPT if same_id else REWRITTEN, record, _code(same_id, IDS))
        self.account(
            record.offset + 2, name_end - record.offset - 2, KEPT if record.name == rb[ROW_NAME] else LOST, record
        )
        at_a, at_b = name_end - record.offset, rb[ROW_FIELD]
        same_next = record.raw[at_a : at_a + 2] == b[at_b : at_b + 2]
        self.account(name_end, 2, KEPT if same_next else REWRITTEN, record, _code(same_next, LAYOUT))
        body = name_end + 2
        if isinstance(record, ParameterRecord):
            body = self.parameter_body(record, rb, body)
        same_description = same_view(record.description, row_description(b, rb))
        self.account(body, record.end - body, KEPT if same_description else LOST, record)

    def parameter_body(self, record: ParameterRecord, rb: Row, body: int) -> int:
        """Type, dimensions and value bytes against B's row ``rb``; returns where the description starts."""
        rule = self.semantic.rewritten.get(id(record), "")
        if id(record) in self.semantic.different:
            head, data = LOST, LOST
        else:
            head = KEPT if (record.type_code, record.dimensions) == (rb[ROW_TYPE], rb[ROW_DIMENSIONS]) else REWRITTEN
            data = KEPT if same_view(record.data, row_value(self.b.buffer, rb)) else (REWRITTEN if rule else REENCODED)
        self.account(body, record.data_offset - body, head, record, rule if head == REWRITTEN else "")
        self.account(record.data_offset, len(record.data), data, record, rule if data == REWRITTEN else "")
        return record.data_offset + len(record.data)

    # frames and what follows them ------------------------------------------------------------------
    def data(self, offset: int, length: int, label: str) -> None:
        """The frames: lost word by word where values differ (so the accounting shows where and
        how much), whole when the frames cannot be matched; the rest kept or re-encoded."""
        ga, gb = self.a.geometry, self.b.geometry
        assert ga is not None
        lost = self.semantic.lost_words
        if self.semantic.data_lost and lost is None:
            self.account(offset, length, LOST, label)
            return
        same_bytes = self.semantic.identical_frames
        if lost is None or not lost.size:
            self.account(offset, length, KEPT if same_bytes else REENCODED, label)
            return
        assert gb is not None  # words were compared, so B has frames
        good = KEPT if self.a.processor is self.b.processor and ga.frame_size == gb.frame_size else REENCODED
        # runs of consecutive lost words: breaks where the next index is not the previous + 1
        breaks = np.flatnonzero(np.diff(lost) != 1) + 1
        starts, ends = lost[np.r_[0, breaks]], lost[np.r_[breaks - 1, lost.size - 1]] + 1
        at = offset
        for first, end in zip(starts.tolist(), ends.tolist()):
            begin = offset + first * ga.word_size
            self.account(at, begin - at, good, label)
            self.account(begin, (end - first) * ga.word_size, LOST, label)
            at = offset + end * ga.word_size
        self.account(at, offset + length - at, good, label)

    def tail_class(self, span: SpanLike, salvaged: bytes) -> ByteClass:
        """Bytes after the data are kept; a partial frame is kept among the salvaged bytes; a
        ROTATION block is reals, re-encoded when the processors differ, with the bytes around
        it kept in the same places.  A tail may be most of a file: it is compared where the
        canonical layout puts it, a chunk at a time, and searched for elsewhere in B's tail
        only when it is small."""
        if salvaged_tail(self.a, span):
            return KEPT if span.to_bytes() in salvaged or self.in_b_tail(span) else LOST
        ra, rb = self.a.rotation_region, self.b.rotation_region
        holds_rotation = ra is not None and span.offset <= ra[0] < span.end
        if not (holds_rotation and self.a.processor is not self.b.processor):
            return KEPT if self.in_b_tail(span) else LOST
        if ra is None or rb is None or ra[1] != rb[1] or not span.offset <= ra[0] < ra[0] + ra[1] <= span.end:
            return LOST
        before, after = ra[0] - span.offset, span.end - (ra[0] + ra[1])
        same_around = same_bytes(self.a.buffer, span.offset, self.b.buffer, rb[0] - before, before) and same_bytes(
            self.a.buffer, ra[0] + ra[1], self.b.buffer, rb[0] + rb[1], after
        )
        return REENCODED if same_around and self.converted(ra[0], rb[0], ra[1]) else LOST

    def in_b_tail(self, span: SpanLike) -> bool:
        """``span``'s bytes are in B's tail: where the canonical layout puts them (the source's
        offset moved by whole blocks, :meth:`kept_after_frames`), else, for a tail of at most a
        chunk, anywhere in it."""
        if self.kept_after_frames(span):
            return True
        if span.length > frameblocks.CHUNK_BYTES:
            return False
        b_tails = [s for s in self.b.pieces if not isinstance(s, int) and s.kind == SpanKind.TAIL]
        return span.to_bytes() in b"".join(bytes(s.raw) for s in b_tails)

    def converted(self, at_a: int, at_b: int, length: int) -> bool:
        """A's reals at ``at_a`` converted to B's processor are B's bytes at ``at_b``, compared a
        chunk at a time (a ROTATION block is as big as the frames it follows)."""
        step = frameblocks.CHUNK_BYTES - frameblocks.CHUNK_BYTES % 4  # whole reals per chunk
        for at in range(0, length, step):
            size = min(step, length - at)
            try:
                converted = transcode_reals(self.a.buffer[at_a + at : at_a + at + size], self.a.codec, self.b.codec)
            except NotRepresentable:
                return False
            if converted != self.b.buffer[at_b + at : at_b + at + size]:
                return False
        return True

    def kept_after_frames(self, span: SpanLike) -> bool:
        """B holds ``span``'s bytes where the canonical form puts the source's bytes after the
        frames (moved by whole blocks, :func:`~c3dfix.derivations.tail_placed_at`), whatever B's
        reader makes of them there (zero bytes at the end read back as padding)."""
        at = span.offset + self.semantic.target.moved_blocks * BLOCK
        return (
            same_bytes(self.a.buffer, span.offset, self.b.buffer, at, span.length)
            if at + span.length <= self.b.size
            else False
        )


def _code(same: bool, rewrite: Rewrite) -> str:
    """No rewrite code for bytes that stayed the same."""
    return "" if same else rewrite.code
