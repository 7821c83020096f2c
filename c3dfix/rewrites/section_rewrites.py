"""The declared rewrites of the parameter section, in the order the plan applies them.

Each makes the section of the canonical form agree with the reconciled model (a structural
value, the data start, a ROTATION pointer), adds what it must hold (required parameters, blank
labels, padded per-channel arrays, the long frame count, the incomplete-source marker, the
salvaged bytes) or says what it leaves out.  Each reports a finding with its code and marks
every record it changes or adds with itself (:meth:`~c3dfix.rewrites.plan.Plan.mark`): the
writer compiles the records, the diff accepts a record of B that differs from A's only where
it is exactly the planned one and cites the rewrite that marked it.
"""

from __future__ import annotations

import numpy as np

from ..codecs import UINT16_MAX
from ..datasection import block_offset
from ..derivations import (
    ARRAY_FILLS,
    ARRAY_PART,
    INCOMPLETE_DESCRIPTION,
    INCOMPLETE_NAME,
    ORPHANS_PREFIX,
    PROVENANCE_DESCRIPTION,
    PROVENANCE_GROUP,
    SALVAGE_GROUP,
    SALVAGE_PREFIX,
    StructuralValue,
    declared_counts,
    long_count_encodings,
    orphans_group_name,
    partial_frame_description,
    salvage_description,
    salvage_name,
    salvaged_tail,
    structural_values,
)
from ..editable import EditableRecord, encode_values
from ..findings import Rule, Severity
from ..layout import GapReason, SpanKind, TailReason
from ..parameter_section import family_part_name, part_ranges
from ..records import TYPE_BYTE, TYPE_CHAR, TYPE_FLOAT, TYPE_INT16, TYPE_NAMES
from .contract import SectionPlan, SectionRewrite
from .layout_rewrites import GAPS

GROUP_RECORD_ADDED = Rule(
    "GROUP_RECORD_ADDED",
    Severity.WARNING,
    "a group record was written for orphan parameters",
    "parameters without a group record",
    f"group {ORPHANS_PREFIX}<group id> added",
)
PARAMETER_SYNCED = Rule(
    "PARAMETER_SYNCED",
    Severity.WARNING,
    "a structural parameter was rewritten to match the data",
    "the parameter disagrees with the reconciled model",
    "value rewritten",
)
PARAMETER_ADDED = Rule(
    "PARAMETER_ADDED",
    Severity.WARNING,
    "a required parameter was added (guide rules 12, 17)",
    "the required parameter is missing",
    "added with a derived or null value",
)
PARAMETER_NOT_ADDED = Rule(
    "PARAMETER_NOT_ADDED",
    Severity.INFO,
    "a missing per-channel array was not added for more than 255 channels",
    "ANALOG:SCALE or OFFSET missing, ANALOG:USED > 255",
    "left out: its default is what every reader assumes, and readers disagree on overflow parts (SCALE2, ...)",
)
PARAMETER_PADDED = Rule(
    "PARAMETER_PADDED",
    Severity.WARNING,
    "ANALOG:SCALE or OFFSET padded to ANALOG:USED entries (V-08)",
    "fewer entries than channels",
    "padded with 1.0 / 0",
)
GAP_SALVAGED = Rule(
    "GAP_SALVAGED",
    Severity.WARNING,
    "bytes no record could claim were kept in a parameter",
    "an unparsed gap in the parameter section",
    f"stored in {SALVAGE_GROUP}:{SALVAGE_PREFIX}<offset>",
)
INCOMPLETE_SOURCE_MARKED = Rule(
    "INCOMPLETE_SOURCE_MARKED",
    Severity.WARNING,
    "the output says that its source was incomplete",
    "SOURCE_TRUNCATED in the source",
    f"{PROVENANCE_GROUP}:{INCOMPLETE_NAME} holds what was declared and what was recovered; a partial last "
    f"frame is kept in {SALVAGE_GROUP}; the declared point and channel counts are kept",
)


class OrphanGroupRecords(SectionRewrite):
    """Parameters whose group record is missing get one, so the output's chain has a group for
    every parameter (the section of the source already names it: ``orphans_group_name``)."""

    def apply(self, plan: SectionPlan) -> None:
        for group, out in zip(plan.source.groups_in_order, plan.section.groups):
            if group.record is None:
                plan.mark(out.head, self)
                plan.note(
                    self.finding(
                        min(p.record.offset for p in group.params),
                        f"{len(group.params)} parameters with id {group.id} had no group record",
                        f"group {orphans_group_name(group.id)} added",
                    )
                )


class StructuralValues(SectionRewrite):
    """The structural parameters agree with the reconciled geometry (PARAMETER_SYNCED: every
    copy of a repeated one, readers differ in which they use; a byte is widened to int16, as
    the header word it copies may not fit a byte) and the required ones that are missing are
    added with a derived or null value (PARAMETER_ADDED, guide rules 12 and 17)."""

    adds_defaults = True

    def __init__(self, synced: Rule, added: Rule):
        super().__init__(synced)
        self.added = added

    def apply(self, plan: SectionPlan) -> None:
        for wanted in structural_values(plan.source, plan.target.frames, plan.target.scale):
            group = plan.group(wanted.group, self, self.added)
            found = group.find(wanted.name)
            if not found:
                data = encode_values([wanted.value], wanted.type_code, plan.codec)
                record = EditableRecord.added(wanted.name, wanted.type_code, (), data, locked=wanted.locked)
                added = self.added.finding(0, f"{wanted.key} was missing", f"added = {wanted.value:g}")
                plan.add(group, record, self, self.added)
                plan.note(added)
            elif wanted.synced:
                for record in found:
                    self._sync(plan, record, wanted)

    def _sync(self, plan: SectionPlan, record: EditableRecord, wanted: StructuralValue) -> None:
        if record.type_code == TYPE_CHAR or not record.data:
            return
        current = record.values(plan.codec)
        if np.float32(current[0]) == np.float32(wanted.value):
            return
        if wanted.key == "POINT:FRAMES" and wanted.value == UINT16_MAX and current[0] in (UINT16_MAX, -1):
            return
        new = current.copy()
        new[0] = wanted.value
        if record.type_code == TYPE_BYTE:
            record.type_code = TYPE_INT16  # the header copy is an integer that may not fit a byte
        record.set_values(new, plan.codec)
        plan.mark(record, self)
        plan.note(self.finding(record.source_offset, f"{wanted.key} {current[0]:g} -> {wanted.value:g}"))


class AnalogArrays(SectionRewrite):
    """ANALOG:SCALE and OFFSET hold an entry per channel, 255 per part (V-08): a short family
    is padded with the default entry (PARAMETER_PADDED), a missing one added (PARAMETER_ADDED),
    except for more than 255 channels, where every reader assumes the defaults anyway and
    readers disagree on overflow parts (PARAMETER_NOT_ADDED); a conversion to integer storage
    that re-quantised channels writes its SCALE and OFFSET (PARAMETER_SYNCED)."""

    adds_defaults = True

    def __init__(self, padded: Rule, added: Rule, not_added: Rule, synced: Rule):
        super().__init__(padded)
        self.added, self.not_added, self.synced = added, not_added, synced

    def apply(self, plan: SectionPlan) -> None:
        _, channels, _ = declared_counts(plan.source)
        if not channels:
            return
        target = plan.target
        rescaled = target.analog_scales is not None and target.analog_offsets is not None
        for base in ARRAY_FILLS:
            self._ensure(plan, base, channels, needed=rescaled)
        if target.analog_scales is not None and target.analog_offsets is not None:
            self._set(plan, "SCALE", target.analog_scales)
            self._set(plan, "OFFSET", target.analog_offsets)

    def _ensure(self, plan: SectionPlan, base: str, count: int, needed: bool) -> None:
        """``needed``: the values will be rewritten (storage conversion): made whatever the count."""
        type_code, fill = ARRAY_FILLS[base]
        group = plan.group("ANALOG", self, self.added)
        family = group.family(base)
        if any(r.type_code == TYPE_CHAR or len(r.dimensions) > 1 for r in family):
            return
        values = np.concatenate([r.values(plan.codec) for r in family]) if family else np.array([])
        if values.size >= count:
            return
        if not family and count > ARRAY_PART and not needed:
            plan.note(
                self.not_added.finding(
                    0, f"ANALOG:{base} missing for {count} channels", f"not added: every reader uses {fill:g}"
                )
            )
            return
        present = values.size
        values = np.concatenate([values, np.full(count - values.size, float(fill))])
        stored = family[0].type_code if family else type_code
        assert stored is not None
        rule = self.rule if family else self.added
        for index, start in part_ranges(count):
            part = values[start : start + ARRAY_PART]
            data = encode_values(part.astype(np.int64) if stored != TYPE_FLOAT else part, stored, plan.codec)
            if index < len(family):
                family[index].data, family[index].dimensions = data, (part.size,)
                plan.mark(family[index], self, rule)
            else:
                record = EditableRecord.added(family_part_name(base, index), stored, (part.size,), data)
                plan.add(group, record, self, rule)
        plan.note(rule.finding(0, f"ANALOG:{base} {present} -> {count} entries", f"filled with {fill:g}"))

    def _set(self, plan: SectionPlan, base: str, values: np.ndarray) -> None:
        """Overwrite a 1-D per-channel family (already padded to ``values.size``) in place."""
        start = 0
        for record in plan.section.group("ANALOG").family(base):
            count = record.dimensions[0] if record.dimensions else 1
            part = values[start : start + count]
            record.set_values(part if record.type_code == TYPE_FLOAT else np.rint(part), plan.codec)
            plan.mark(record, self, self.synced)
            start += count
        plan.note(self.synced.finding(0, f"ANALOG:{base} rewritten for integer storage"))


class BlankLabels(SectionRewrite):
    """A group of points or channels without any LABELS gets blank ones (guide rule 17: spaces)."""

    adds_defaults = True

    def apply(self, plan: SectionPlan) -> None:
        points, channels, _ = declared_counts(plan.source)
        for group_name, count in (("POINT", points), ("ANALOG", channels)):
            group = plan.group(group_name, self)
            if group.family("LABELS"):
                continue
            for index, start in enumerate(range(0, max(count, 1), ARRAY_PART)):
                part = min(ARRAY_PART, count - start) if count else 0
                record = EditableRecord.added(family_part_name("LABELS", index), TYPE_CHAR, (4, part), b" " * 4 * part)
                plan.add(group, record, self)
            plan.note(self.finding(0, f"{group_name}:LABELS was missing", f"added {count} blank labels"))


class SalvagedBytes(SectionRewrite):
    """Bytes of the parameter section no record claims carry information: they are kept as
    byte arrays in a group of their own, 255 x 255 bytes a record, as is a partial last frame
    and what follows the parameters of a source cut before its data (``salvaged_tail``)."""

    def apply(self, plan: SectionPlan) -> None:
        for span in plan.source.spans:
            dropped = GAPS.finding_for(span)  # the gaps not kept, said in file order with the kept ones
            if dropped is not None:
                plan.note(dropped)
            elif span.kind == SpanKind.GAP and span.reason == GapReason.UNPARSED:
                self._keep(plan, span.to_bytes(), span.offset, None)
                plan.note(self.finding(span.offset, f"{span.length} unparsed bytes at {span.offset}"))
            elif span.kind == SpanKind.TAIL and salvaged_tail(plan.source, span):
                partial = span.reason == TailReason.PARTIAL_FRAME
                description = partial_frame_description(span.length, span.offset) if partial else None
                self._keep(plan, span.to_bytes(), span.offset, description)

    def _keep(self, plan: SectionPlan, chunk: bytes, offset: int, description: bytes | None) -> None:
        group = plan.group(SALVAGE_GROUP, self)
        for start in range(0, len(chunk), ARRAY_PART * ARRAY_PART):
            piece = chunk[start : start + ARRAY_PART * ARRAY_PART]
            rows = -(-len(piece) // ARRAY_PART)
            dims = (ARRAY_PART, rows) if rows > 1 else (len(piece),)
            at = offset + start
            data = piece.ljust(int(np.prod(dims)), b"\0")
            text = salvage_description(len(piece), at) if description is None else description
            plan.add(group, EditableRecord.added(salvage_name(at), TYPE_BYTE, dims, data, text), self)


class IncompleteMarker(SectionRewrite):
    """An incomplete source says so in the file itself (C3DFIX:INCOMPLETE), so that a check of
    the output reports it and a repair of the output keeps it; a source that already says so
    keeps its own record."""

    def apply(self, plan: SectionPlan) -> None:
        source = plan.source
        extent = source.extent
        if extent is None or extent.complete or source.get(f"{PROVENANCE_GROUP}:{INCOMPLETE_NAME}") is not None:
            return
        text = extent.describe().encode("latin-1")
        group = plan.group(PROVENANCE_GROUP, self)
        if not group.params:
            group.head.description = PROVENANCE_DESCRIPTION
            plan.mark(group.head, self)
        record = EditableRecord.added(INCOMPLETE_NAME, TYPE_CHAR, (len(text),), text, INCOMPLETE_DESCRIPTION)
        plan.add(group, record, self)
        plan.note(self.finding(extent.offset, extent.describe()))


class LongFrameCount(SectionRewrite):
    """Above 65535 frames the header's frame range and POINT:FRAMES hold 65535, and the count
    is written in every encoding the format has for it that the source lacks (format §5.5,
    C12): POINT:LONG_FRAMES (a real), and the TRIAL fields ACTUAL_START_FIELD and
    ACTUAL_END_FIELD (two 16-bit words each, low word first), the first frame as the header
    states it.  Readers differ in which they look at."""

    def apply(self, plan: SectionPlan) -> None:
        frames = plan.target.frames
        if frames <= UINT16_MAX:
            return
        for group, name, type_code, dimensions, values, description in long_count_encodings(
            plan.source.header.first_frame, frames
        ):
            if plan.source.get(f"{group}:{name}") is None:
                data = encode_values(values, type_code, plan.codec)
                record = EditableRecord.added(name, type_code, dimensions, data, description)
                plan.add(plan.group(group, self), record, self)
                plan.note(self.finding(0, f"{group}:{name} = {' '.join(f'{v:g}' for v in values)}"))


class DataStartPointer(SectionRewrite):
    """Every POINT:DATA_START record (a repeated one too: readers differ in which they use)
    holds the block the frames start at, as int16 (C8); an empty one becomes a scalar.  Applied
    once the section is laid out (the value changes, never the size)."""

    def apply(self, plan: SectionPlan) -> None:
        block = plan.target.data_block
        assert block is not None, "the data start is written once the section is laid out"
        for record in plan.section.group("POINT").find("DATA_START"):
            current = record.values(plan.codec)
            if not current.size:
                record.dimensions, current = (), np.array([0.0])
                plan.note(self.finding(record.source_offset, "POINT:DATA_START had no value: now a scalar"))
            if record.source_offset and (record.type_code != TYPE_INT16 or current[0] != block):
                assert record.type_code is not None
                plan.note(
                    self.finding(
                        record.source_offset,
                        f"POINT:DATA_START {current[0]:g} ({TYPE_NAMES[record.type_code]}) -> {block} (int16)",
                    )
                )
            before = record.type_code, record.dimensions, record.data
            record.type_code = TYPE_INT16
            values = current.copy()
            values[0] = block
            record.set_values(values, plan.codec)
            if (record.type_code, record.dimensions, record.data) != before:
                plan.mark(record, self)


class RotationPointer(SectionRewrite):
    """ROTATION:DATA_START follows its block when the bytes after the frames move by whole
    blocks (format §5.9).  Applied once the frames are written and the tail is placed."""

    def apply(self, plan: SectionPlan) -> None:
        target = plan.target
        if not target.moved_blocks or not plan.section.has("ROTATION"):
            return
        found = plan.section.group("ROTATION").find("DATA_START")
        if not found or found[0].type_code != TYPE_INT16:
            return
        record = found[0]
        block = record.values(plan.codec)
        if block.size and block_offset(int(block[0])) >= target.tail_start:
            block[0] += target.moved_blocks
            record.set_values(block, plan.codec)
            plan.mark(record, self)
            plan.note(self.finding(0, f"ROTATION:DATA_START moved by {target.moved_blocks} blocks"))


ORPHAN_GROUPS = OrphanGroupRecords(GROUP_RECORD_ADDED)
STRUCTURAL_VALUES = StructuralValues(PARAMETER_SYNCED, PARAMETER_ADDED)
ANALOG_ARRAYS = AnalogArrays(PARAMETER_PADDED, PARAMETER_ADDED, PARAMETER_NOT_ADDED, PARAMETER_SYNCED)
BLANK_LABELS = BlankLabels(PARAMETER_ADDED)
SALVAGED_BYTES = SalvagedBytes(GAP_SALVAGED)
INCOMPLETE_MARKER = IncompleteMarker(INCOMPLETE_SOURCE_MARKED)
LONG_FRAME_COUNT = LongFrameCount(PARAMETER_ADDED)
DATA_START = DataStartPointer(PARAMETER_SYNCED)
ROTATION = RotationPointer(PARAMETER_SYNCED)
# in the order the plan applies them: the records they add are appended in this order
BEFORE_LAYOUT = (
    ORPHAN_GROUPS,
    STRUCTURAL_VALUES,
    ANALOG_ARRAYS,
    BLANK_LABELS,
    SALVAGED_BYTES,
    INCOMPLETE_MARKER,
    LONG_FRAME_COUNT,
)
SECTION_REWRITES = (*BEFORE_LAYOUT, DATA_START, ROTATION)
