"""The diff of an edited file: replay the recorded edit on A, accept exactly what it makes.

B records the edit it was made with (C3DFIX:EDITS, :mod:`c3dfix.edits.record`).  The diff
replays that edit on A through the same edit objects the writer used, on the same plan (the
canonical form's for the decisions B shows, its processor and group IDs; or A's own records for
an edit that kept A's layout), and computes from it every byte B must hold outside its frames:
the header, the parameter section, the fill and the bytes after the frames.  B's bytes there
must be exactly those; B's frames must be A's kept frames and columns, word for word (the
stored bits within one processor, the exact values across two), compared a block of frames at
a time.  Anything else is a difference.

The byte accounting then says what became of every byte of A: kept (moved or not), re-encoded
(another processor), rewritten under the code of the rewrite or edit that planned it (an edit's
removed frames and columns too, with their counts), discarded (gaps of no information) or lost.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from ..codecs import NotRepresentable
from ..datasection import DataGeometry, block_offset, round_up_to_block
from ..derivations import (
    CANONICAL_PARAMETER_BLOCK,
    blocks_moved,
    kept_tail,
    reconciled_scale,
)
from ..edits import (
    SHIFT,
    EditPlan,
    EditRefused,
    KeptLayout,
    Layout,
    Recipe,
    RecipeError,
    canonical_tail,
    leaks,
    run,
)
from ..edits.rules import EDIT_ANONYMISED, EDIT_CROPPED, EDIT_DROPPED, EDIT_RECORDED, EDIT_RULES
from ..errors import CanonicalError
from ..frameblocks import walk_pair
from ..header import FIELDS
from ..layout import GapReason, SpanKind, SpanLike
from ..model import C3DFile
from ..options import IdMode
from ..records import GroupRecord, ParameterRecord
from ..rewrites import GAPS, HEADER, IDS, LABEL_RANGE, LAYOUT, NEGATIVE_ZEROS, Plan, Target
from .diff_report import (
    DISCARDED,
    KEPT,
    LOST,
    MAX_LISTED,
    REENCODED,
    REWRITTEN,
    ByteClass,
    ByteRange,
    Difference,
    DiffReport,
)
from .semantic import Listing
from .value_comparison import frame_words, same_header_value, same_numbers, show

EDIT_CODES = frozenset(rule.code for rule in EDIT_RULES)
MAX_FRAME_RANGES = 1 << 16  # more word runs than this in the kept frames: summed per block (bounded memory)


class Expected:
    """What B must hold outside its frames, and where its frames go, for A and the edit;
    ``records``: the bytes B holds for each of A's records (by id of A's record)."""

    def __init__(
        self,
        plan: EditPlan,
        head: bytes,
        data_start: int,
        frames_end: int,
        after: bytes,
        records: dict[int, bytes],
        kept: KeptLayout | None = None,
    ):
        self.plan, self.head, self.data_start, self.frames_end, self.after = plan, head, data_start, frames_end, after
        self.records = records
        self.kept = kept

    @property
    def size(self) -> int:
        return self.frames_end + len(self.after)


def replay(a: C3DFile, b: C3DFile, recipe: Recipe, layout: Layout) -> Expected:
    """The edit made again on A, laid out as the writer lays it out."""
    if layout == Layout.KEPT:
        base = Plan(a, Target(a.codec, a.frame_count, reconciled_scale(a)))
        plan = run(EditPlan.kept(a, base), recipe)
        kept = KeptLayout(plan)
        head = kept.head()
        records = {id(piece.span): piece.data for piece in kept.pieces if piece.span is not None}
        return Expected(plan, head, kept.data_start, kept.frames_end, kept.after, records, kept)
    base = Plan.of(a, Target(b.codec, a.frame_count, reconciled_scale(a)))
    plan = run(EditPlan.canonical(a, base), recipe)
    section = base.section
    ids = _ids_as_b(section, b)
    blocks = section.blocks()
    base.lay_out(CANONICAL_PARAMETER_BLOCK + blocks)
    header = a.header.compile(b.codec, **{**HEADER.writes(a, base.target), **LABEL_RANGE.apply(a, []), **plan.header})
    data_start = block_offset(CANONICAL_PARAMETER_BLOCK + blocks)
    g = a.geometry
    frames_end = data_start
    if g is not None and g.frames and g.frame_size:
        frames_end += plan.selection.frames * plan.selection.geometry(g, data_start, 0).frame_size
    tail = kept_tail(a)
    placed, tail_bytes = canonical_tail(a, b.codec, frames_end)
    base.move_tail(tail[0].offset if tail else 0, blocks_moved(frames_end, tail[0].offset) if tail else 0)
    head = header + section.compile(ids)
    end = placed + len(tail_bytes)
    after = bytes(placed - frames_end) + tail_bytes + bytes(round_up_to_block(end) - end)
    flat = [(record, gid) for group, gid in zip(section.groups, ids) for record in (group.head, *group.params)]
    records = {
        id(plan.origin[id(record)]): record.compiled(gid, b.codec, index == len(flat) - 1)
        for index, (record, gid) in enumerate(flat)
        if id(record) in plan.origin
    }
    return Expected(plan, head, data_start, frames_end, after, records)


def _ids_as_b(section, b: C3DFile) -> list[int]:
    """The group IDs of the canonical assignment B shows (sequential unless B is standard)."""
    shown = [group.id for group in b.groups_in_order if group.record is not None]
    for mode in (IdMode.SEQUENTIAL, IdMode.STANDARD):
        ids = section.assign_ids(mode)
        if ids == shown:
            return ids
    return section.assign_ids(IdMode.SEQUENTIAL)


class EditedDiff:
    """A against B, an edit of A (see the module docstring)."""

    def __init__(self, a: C3DFile, b: C3DFile, recipe: Recipe, layout: Layout):
        self.a, self.b, self.recipe, self.layout = a, b, recipe, layout
        self.differences: list[Difference] = []
        self.rewrites: list[str] = []
        self.ranges: list[ByteRange] = []
        self.lost_words: np.ndarray = np.empty(0, dtype=np.intp)
        self.frames_lost = False
        self.cleared: Counter[str] = Counter()
        self.last_key: tuple[ByteClass, str | SpanLike, str] | None = None

    def differ(self, where: str, what: str, a: object, b: object) -> None:
        self.differences.append(Difference(where, what, show(a), show(b)))

    def run(self) -> DiffReport:
        a, b = self.a, self.b
        try:
            expected = replay(a, b, self.recipe, self.layout)
        except (EditRefused, RecipeError, CanonicalError, NotRepresentable) as error:
            self.differ("C3DFIX:EDITS", "the recorded edit cannot be made on A", str(error), "recorded in B")
            self.ranges = [ByteRange(0, a.size, LOST, "the whole file")]
            return self.report()
        self.expected = expected
        plan = expected.plan
        self.rewrites += [change.line() for change in plan.changes]
        self.rewrites += self.rewritten_by_the_canonical_form(plan)
        self.compare_outside_frames(expected)
        self.compare_frames(expected)
        names = plan.subject_names
        if names:
            g = b.geometry
            regions = [(0, bytes(b.buffer[: g.start]))] if g is not None else [(0, bytes(b.buffer))]
            if g is not None:
                regions.append((g.end, bytes(b.buffer[g.end :])))
            found = leaks(names, regions)
            if found is not None:
                self.differ(f"byte {found[1]}", "an anonymised name is still in B", "(not shown)", "present")
        if sum(self.cleared.values()):
            self.rewrites.append(NEGATIVE_ZEROS.said(self.cleared))
        self.account(expected)
        return self.report()

    def report(self) -> DiffReport:
        a = self.a
        return DiffReport(
            a.size,
            self.b.size,
            ranges=self.ranges,
            differences=self.differences,
            rewrites=self.rewrites,
            tolerance=0.0,
            incomplete=a.extent.describe() if a.incomplete and a.extent else "",
        )

    def rewritten_by_the_canonical_form(self, plan: EditPlan) -> list[str]:
        lines = []
        for group in plan.section.groups:
            for record in [group.head, *group.params]:
                marked = plan.plan.rewrite_of(record)
                if marked is not None and marked[1].code not in EDIT_CODES:
                    lines.append(f"{group.name}:{record.name_text} by {marked[1].code}")
        return lines

    # bytes outside the frames ---------------------------------------------------------------------
    def compare_outside_frames(self, expected: Expected) -> None:
        b = self.b
        head = bytes(b.buffer[: expected.data_start])
        if head != expected.head:
            self.locate(expected.head, head)
        after = bytes(b.buffer[expected.frames_end :])
        if after != expected.after:
            at = _first_difference(expected.after, after)
            self.differ(
                f"bytes after the frames (byte {expected.frames_end + at})",
                "value",
                f"{len(expected.after)} bytes as the edit places them",
                f"{len(after)} bytes, another at {expected.frames_end + at}",
            )

    def locate(self, planned: bytes, found: bytes) -> None:
        """Name where B's header and parameter section differ from what the edit writes."""
        listed = 0
        for spec in FIELDS:
            at = slice(spec.offset, spec.offset + spec.size)
            if planned[at] != found[at]:
                self.differ(f"header {spec.name}", "value", planned[at], found[at])
                listed += 1
        for span in self.b.spans:
            if listed >= MAX_LISTED or span.offset >= len(found):
                break
            if span.kind == SpanKind.HEADER:
                continue
            end = min(span.end, len(found))
            if planned[span.offset : end] != found[span.offset : end]:
                self.differ(_where(self.b, span), "bytes", "as the edit writes them", bytes(span.raw)[:60])
                listed += 1
        if len(planned) != len(found) or not listed:
            first = _first_difference(planned, found)
            self.differ("parameter section", "layout", f"{len(planned)} bytes before the frames", f"differs at {first}")

    # frames ---------------------------------------------------------------------------------------
    def compare_frames(self, expected: Expected) -> None:
        a, b = self.a, self.b
        ga, gb = a.geometry, b.geometry
        selection = expected.plan.selection
        if ga is None or not ga.frames or not ga.frame_size:
            return
        want = selection.geometry(ga, expected.data_start, b.size)
        if (
            gb is None
            or (gb.start, gb.frames, gb.point_count, gb.analog_channels, gb.samples_per_frame)
            != (
                want.start,
                want.frames,
                want.point_count,
                want.analog_channels,
                want.samples_per_frame,
            )
            or gb.float_storage != want.float_storage
        ):
            shown = None if gb is None else (gb.start, gb.frames, gb.point_count, gb.analog_channels)
            self.differ(
                "structure",
                "data start, frames, points, channels",
                (want.start, want.frames, want.point_count, want.analog_channels),
                shown,
            )
            self.frames_lost = True
            return
        columns = selection.word_columns(ga)
        words = ga.frame_size // ga.word_size
        same_format = a.processor is b.processor
        dec = a.processor is not b.processor and "DEC" in (a.processor.name, b.processor.name)
        kept = ga.part(selection.first, selection.frames)
        listing = Listing("frames", "stored values", "words differ")
        lost = []
        for block_a, block_b in walk_pair(a.buffer, kept, b.buffer, gb):
            bad, values_a, values_b = self.block(block_a.geometry, block_b.geometry, columns, same_format, dec)
            if bad is None:
                continue
            frames, cells = np.nonzero(bad)
            lost.append((selection.first + block_a.first + frames) * words + columns[cells])
            for frame, word in listing.take(bad):
                listing.add(
                    a.word_name(selection.first + block_a.first + int(frame), int(columns[word])),
                    "stored value",
                    values_a[frame, word].item(),
                    values_b[frame, word].item(),
                )
        for line in listing.lines:
            self.differ(*line)
        if listing.total > MAX_LISTED:
            self.differ(listing.name, listing.what, f"{listing.total} {listing.verb}", "")
        if lost:
            self.lost_words = np.unique(np.concatenate(lost))

    def block(
        self, ga: DataGeometry, gb: DataGeometry, columns: np.ndarray, same_format: bool, dec: bool
    ) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
        """One block: the (frames, B words) mask of words that differ, and both sides' values."""
        a, b = self.a, self.b
        if same_format:
            stored_a = np.frombuffer(a.buffer[ga.start : ga.end], np.uint8).reshape(
                ga.frames, ga.frame_size // ga.word_size, ga.word_size
            )[:, columns, :]
            stored_b = np.frombuffer(b.buffer[gb.start : gb.end], np.uint8).reshape(
                gb.frames, gb.frame_size // gb.word_size, gb.word_size
            )
            if np.array_equal(stored_a, stored_b):
                return None, stored_a, stored_b
            return (stored_a != stored_b).any(axis=2), frame_words(a, ga)[:, columns], frame_words(b, gb)
        words_a, words_b = frame_words(a, ga)[:, columns], frame_words(b, gb)
        if not ga.float_storage:
            bad = words_a != words_b
        else:
            count = NEGATIVE_ZEROS.cleared(words_a, words_b) if dec else 0
            if count:
                self.cleared["frames"] += count
            bad = ~same_numbers(words_a, words_b, dec)
        return (bad if bad.any() else None), words_a, words_b

    # the accounting -------------------------------------------------------------------------------
    def account_range(self, offset: int, length: int, klass: ByteClass, span: str | SpanLike, rule: str = "") -> None:
        if length <= 0:
            return
        key = (klass, span, rule)
        last = self.ranges[-1] if self.ranges else None
        if last is not None and key == self.last_key and last.offset + last.length == offset:
            last.length += length
            return
        self.ranges.append(ByteRange(offset, length, klass, span, rule))
        self.last_key = key

    def account(self, expected: Expected) -> None:
        a = self.a
        plan = expected.plan
        editable = {
            id(plan.origin[id(record)]): record
            for group in plan.section.groups
            for record in [group.head, *group.params]
            if id(record) in plan.origin
        }
        removed = {id(plan.origin[id(record)]) for record in plan.removed if id(record) in plan.origin}
        differs = bool(self.differences)
        for span in a.spans:
            if span.kind == SpanKind.HEADER:
                self.header(plan)
            elif span.kind == SpanKind.DATA:
                self.data(span, plan)
            elif differs and span.kind != SpanKind.TAIL:
                self.account_range(span.offset, span.length, LOST, span)  # B is not what the edit makes
            elif isinstance(span, GroupRecord | ParameterRecord):
                self.record(span, editable.get(id(span)), id(span) in removed, plan)
            elif span.kind == SpanKind.PARAMETER_HEADER:
                start = self.b.parameter_offset
                same = span.raw == self.b.buffer[start : start + 4]
                code = (SHIFT if self.layout == Layout.KEPT else LAYOUT).code
                self.account_range(span.offset, span.length, KEPT if same else REWRITTEN, span, "" if same else code)
            elif span.kind == SpanKind.GAP:
                self.gap(span)
            else:  # the tail: placed (and a ROTATION block converted) exactly as planned
                converted = a.processor is not self.b.processor and a.rotation_region is not None
                klass = LOST if differs else REENCODED if converted else KEPT
                self.account_range(span.offset, span.length, klass, span)

    def header(self, plan: EditPlan) -> None:
        raw_a, raw_b = bytes(self.a.header.raw), bytes(self.b.header.raw)
        lost = any(d.where.startswith("header") for d in self.differences)
        for spec in FIELDS:
            at = slice(spec.offset, spec.offset + spec.size)
            code = ""
            if raw_a[at] == raw_b[at]:
                klass = KEPT
            elif lost:
                klass = LOST
            elif spec.name in plan.header_rules:
                klass, code = REWRITTEN, plan.header_rules[spec.name].code
            elif self.layout == Layout.KEPT:
                klass, code = REWRITTEN, SHIFT.code  # the data start, when the data moved
            elif spec.name in LABEL_RANGE.words:
                klass, code = REWRITTEN, LABEL_RANGE.code
            elif same_header_value(self.a.header.values[spec.name], self.b.header.values[spec.name], True):
                klass = REENCODED
            else:
                klass, code = REWRITTEN, HEADER.code
            self.ranges.append(ByteRange(spec.offset, spec.size, klass, f"header {spec.name}", code))

    def record(self, record: GroupRecord | ParameterRecord, planned, removed: bool, plan: EditPlan) -> None:
        """A record of A: removed (an inverse recipe's record), rewritten whole by the edit that
        changed it, else field by field against the bytes B holds for it."""
        if removed:
            self.account_range(record.offset, record.length, REWRITTEN, record, EDIT_RECORDED.code)
            return
        held = self.expected.records.get(id(record))
        if planned is None or held is None:
            self.account_range(record.offset, record.length, LOST, record)
            return
        marked = plan.plan.rewrite_of(planned)
        rule = marked[1].code if marked is not None else ""
        if marked is not None and marked[0] is not SHIFT and rule in EDIT_CODES:
            self.account_range(record.offset, record.length, REWRITTEN, record, rule)
            return
        raw = bytes(record.raw)
        kept = self.layout == Layout.KEPT
        name_end = record.next_field_offset - record.offset
        if raw == held:
            self.account_range(record.offset, record.length, KEPT, record)
            return
        self.account_range(record.offset, 1, KEPT, record)
        same_id = raw[1] == held[1]
        self.account_range(record.offset + 1, 1, KEPT if same_id else REWRITTEN, record, "" if same_id else IDS.code)
        self.account_range(record.offset + 2, name_end - 2, KEPT, record)
        same_next = raw[name_end : name_end + 2] == held[name_end : name_end + 2]
        pointer = (SHIFT if kept else LAYOUT).code
        self.account_range(
            record.offset + name_end, 2, KEPT if same_next else REWRITTEN, record, "" if same_next else pointer
        )
        body = name_end + 2
        if raw[body:] == held[body:]:
            klass = KEPT
        elif marked is not None:
            klass = REWRITTEN
        else:
            klass, rule = (REENCODED, "") if len(raw) == len(held) else (KEPT, "")  # a description length byte added
        self.account_range(
            record.offset + body, record.length - body, klass, record, rule if klass == REWRITTEN else ""
        )

    def gap(self, span: SpanLike) -> None:
        kept = self.expected.kept
        if kept is not None:
            self.kept_gap(span, kept)
        elif GAPS.accepts(span):
            self.discard(span.offset, span.length, span)
        else:  # unparsed: salvaged by GAP_SALVAGED, exactly as planned
            self.account_range(span.offset, span.length, KEPT, span)

    def kept_gap(self, span: SpanLike, kept: KeptLayout) -> None:
        """In the kept layout gaps stay: the fill after the chain gives up (or gains) zeros, spare
        blocks the section grows into go, and padding after frames that changed is new; a gap
        that held an anonymised name has it zeroed."""
        if span.offset in self.expected.plan.gap_bytes:
            self.account_range(span.offset, span.length, REWRITTEN, span, EDIT_ANONYMISED.code)
        elif kept.fill is not None and span is kept.fill:
            held = min(span.length, len(kept.fill_bytes))
            self.account_range(span.offset, held, KEPT, span)
            self.discard(span.offset + held, span.length - held, span)
        elif span.reason == GapReason.SPARE:
            gone = span.length - len(kept.spare_bytes)
            self.discard(span.offset, gone, span)
            self.account_range(span.offset + gone, span.length - gone, KEPT, span)
        elif (
            span.offset >= kept.source.parameter_offset
            and span.reason == GapReason.PADDING
            and not (self.expected.plan.selection.whole)
        ):
            self.discard(span.offset, span.length, span)
        else:
            self.account_range(span.offset, span.length, KEPT, span)

    def discard(self, offset: int, length: int, span: SpanLike) -> None:
        if length > 0:
            raw = bytes(self.a.buffer[offset : offset + length])
            self.ranges.append(ByteRange(offset, length, DISCARDED, span, zero=not any(raw)))

    def summed(
        self, span: SpanLike, first: int, last: int, mask: np.ndarray, good: ByteClass, lost: np.ndarray
    ) -> None:
        """Dropped columns of a long trial: a range per class and block of frames, the bytes of
        each class counted exactly (a range per word run of every frame would take memory in
        proportion to the file)."""
        ga = self.a.geometry
        assert ga is not None
        size, word = ga.frame_size, ga.word_size
        words = size // word
        kept, dropped = int(mask.sum()) * word, int((~mask).sum()) * word
        step = max(1, MAX_FRAME_RANGES // 4)
        text = _summed_label(first, last)
        for start in range(first, last, step):
            end = min(last, start + step)
            frames = end - start
            in_block = lost[(lost >= start * words) & (lost < end * words)] if lost.size else lost
            lost_bytes = int(in_block.size) * word
            at = span.offset + start * size
            self.account_range(at, frames * kept - lost_bytes, good, text)
            self.account_range(at + frames * kept - lost_bytes, lost_bytes, LOST, text)
            self.account_range(at + frames * kept, frames * dropped, REWRITTEN, text, EDIT_DROPPED.code)

    def data(self, span: SpanLike, plan: EditPlan) -> None:
        """A's frames: removed frames and columns rewritten under the edit's code, kept words
        kept (or re-encoded), words that differ lost."""
        ga = self.a.geometry
        assert ga is not None
        label = span.describe()
        if self.frames_lost:
            self.account_range(span.offset, span.length, LOST, label)
            return
        selection = plan.selection
        good = KEPT if self.a.processor is self.b.processor else REENCODED
        size = ga.frame_size
        self.account_range(span.offset, selection.first * size, REWRITTEN, label, EDIT_CROPPED.code)
        first, last = selection.first, selection.first + selection.frames
        words = size // ga.word_size
        mask = np.zeros(words, dtype=bool)
        mask[selection.word_columns(ga)] = True
        runs = _runs(mask)
        lost = self.lost_words
        lost_frames = set((lost // words).tolist()) if lost.size else set()
        if len(runs) > 1 and (last - first) * len(runs) > MAX_FRAME_RANGES:
            self.summed(span, first, last, mask, good, lost)
        else:
            for frame in range(first, last):
                at = span.offset + frame * size
                if frame in lost_frames:
                    row = mask.astype(np.int8)
                    row[lost[(lost // words) == frame] % words] = 2
                    frame_runs = _runs(row)
                else:
                    frame_runs = runs
                for start, end, value in frame_runs:
                    klass, code = {0: (REWRITTEN, EDIT_DROPPED.code), 1: (good, ""), 2: (LOST, "")}[int(value)]
                    self.account_range(at + start * ga.word_size, (end - start) * ga.word_size, klass, label, code)
        tail_start = span.offset + last * size
        self.account_range(tail_start, span.end - tail_start, REWRITTEN, label, EDIT_CROPPED.code)


def _summed_label(first: int, last: int) -> str:
    return f"frames {first}..{last - 1} (kept and dropped words summed per block of frames)"


def _runs(values: np.ndarray) -> list[tuple[int, int, int]]:
    """(start, end, value) of each run of equal values."""
    if not values.size:
        return []
    breaks = np.flatnonzero(np.diff(values.astype(np.int64)) != 0) + 1
    starts = np.r_[0, breaks]
    ends = np.r_[breaks, values.size]
    return [(int(s), int(e), int(values[s])) for s, e in zip(starts, ends)]


def _first_difference(a: bytes, b: bytes) -> int:
    shorter = min(len(a), len(b))
    differ = np.flatnonzero(np.frombuffer(a[:shorter], np.uint8) != np.frombuffer(b[:shorter], np.uint8))
    return int(differ[0]) if differ.size else shorter


def _where(c3d: C3DFile, span: SpanLike) -> str:
    if isinstance(span, ParameterRecord):
        for group in c3d.groups:
            if any(p.record is span for p in group.params):
                return f"{group.name}:{span.name.decode('latin-1')}"
    if isinstance(span, GroupRecord):
        return f"group {span.name.decode('latin-1')}"
    return span.describe()
