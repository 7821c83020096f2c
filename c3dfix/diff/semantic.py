"""Semantic comparison: does B mean what A means?

The reconciled structure (frames, points, channels, rates), all 18 header event slots, every
group and parameter matched by name (never by ID) with its type, dimensions, value bits after
processor decoding, description bytes and lock flag, and every stored frame word, bit for bit
after processor decoding (or, across a storage conversion, every coordinate and analog value
within a stated bound).  A value that differs is accepted only where B holds exactly what a
declared rewrite planned (:mod:`c3dfix.rewrites`: the plan of A's canonical section for the
decisions B shows, built by the same rewrite objects the writer applies); the code of that
rewrite is recorded, so the byte accounting can class the bytes as rewritten under it.
"""

from __future__ import annotations

from collections import Counter
from functools import cached_property

import numpy as np

from ..codecs import NotRepresentable, Processor
from ..datasection import DataGeometry, decode_analog, decode_analog_raw, decode_points, scale_analog
from ..derivations import declared_counts, orphans_group_name
from ..editable import EditableGroup, EditableRecord
from ..errors import CanonicalError
from ..findings import Rule
from ..frameblocks import FrameBlock, same_frames, same_view, walk_pair
from ..header import MAX_EVENTS, field_slice
from ..layout import GapReason, SpanKind
from ..model import C3DFile
from ..parameters import Group, Parameter, name_and_key
from ..records import (
    ROW_DATA,
    ROW_DIMENSIONS,
    ROW_END,
    ROW_NAME,
    ROW_NAME_LENGTH,
    ROW_TYPE,
    GroupRecord,
    ParameterRecord,
    Row,
)
from ..rewrites import NEGATIVE_ZEROS, Plan, Target
from .diff_report import MAX_LISTED, Difference
from .value_comparison import frame_words, parameter_values, same_numbers, same_values, show

GroupKey = tuple[str, int]  # (name key, occurrence)
ParameterKey = tuple[str, int, str, int]  # (group key, occurrence, name key, occurrence)


def group_key(group: Group) -> str:
    return orphans_group_name(group.id) if group.synthetic else group.key


def group_name(parameter: Parameter) -> str:
    return parameter.group.name if parameter.group is not None else "?"


ParameterEntry = tuple[int, Group]  # a parameter's row in its file's columns, and its group


def index(c3d: C3DFile) -> tuple[dict[GroupKey, Group], dict[ParameterKey, ParameterEntry]]:
    """Groups keyed (name key, occurrence) and parameters keyed (group key, occurrence, name key,
    occurrence): a lookup that survives renumbered IDs and repeated names.  A parameter is its
    row (:func:`parameter_of` makes its object): nearly every one is compared on its row alone."""
    groups: dict[GroupKey, Group] = {}
    params: dict[ParameterKey, ParameterEntry] = {}
    seen: dict[str, int] = {}
    rows = c3d.chain.rows
    for group in c3d.groups_in_order:  # the order the writer keeps: occurrences match
        key = group_key(group)
        occurrence = seen[key] = seen.get(key, -1) + 1
        groups[(key, occurrence)] = group
        names: dict[str, int] = {}
        for row in group.params.rows:
            pkey = name_and_key(rows[row][ROW_NAME])[1]
            names[pkey] = names.get(pkey, -1) + 1
            params[(key, occurrence, pkey, names[pkey])] = (row, group)
    return groups, params


def parameter_of(c3d: C3DFile, entry: ParameterEntry) -> Parameter:
    """The parameter object of an :func:`index` entry (made once: the file's columns keep it)."""
    columns = c3d.groups.columns
    assert columns is not None  # a file read from bytes: its groups are built from its rows
    return columns.parameters((entry[0],), entry[1].ref)[0]


def same_rows(ra: Row, buffer_a: memoryview, rb: Row, buffer_b: memoryview) -> bool:
    """Two parameter rows hold the same name bytes, lock flag, type, dimensions, value bits
    and description (what :meth:`SemanticComparison.compare_parameter` finds equal without
    decoding anything), read from the rows: no object is made for the parameters that match.
    With the same type and dimensions the values are as long, so one comparison from the value
    to the record's end covers the value, the description and its length byte."""
    return (
        ra[ROW_NAME] == rb[ROW_NAME]
        and (ra[ROW_NAME_LENGTH] < 0) == (rb[ROW_NAME_LENGTH] < 0)
        and ra[ROW_TYPE] == rb[ROW_TYPE]
        and ra[ROW_DIMENSIONS] == rb[ROW_DIMENSIONS]
        and buffer_a[ra[ROW_DATA] : ra[ROW_END]].tobytes() == buffer_b[rb[ROW_DATA] : rb[ROW_END]].tobytes()
    )


def planned_index(plan: Plan) -> tuple[dict[GroupKey, EditableGroup], dict[ParameterKey, EditableRecord]]:
    """The planned section keyed as :func:`index` keys a file: the plan keeps the canonical
    order, so A's keys find their planned records, and what a rewrite adds has the keys B has."""
    groups: dict[GroupKey, EditableGroup] = {}
    params: dict[ParameterKey, EditableRecord] = {}
    seen: dict[str, int] = {}
    for group in plan.section.groups:
        occurrence = seen[group.key] = seen.get(group.key, -1) + 1
        groups[(group.key, occurrence)] = group
        names: dict[str, int] = {}
        for record in group.params:
            key = record.key
            names[key] = names.get(key, -1) + 1
            params[(group.key, occurrence, key, names[key])] = record
    return groups, params


def parameter_where(pkey: ParameterKey, parameter: Parameter) -> str:
    """How a difference names a parameter: GROUP:NAME, with the occurrence of a repeated one."""
    return f"{group_name(parameter)}:{parameter.name}" + (f" (#{pkey[3] + 1})" if pkey[3] else "")


def same_prefix(ra: GroupRecord | ParameterRecord, rb: GroupRecord | ParameterRecord) -> bool:
    """Name bytes, lock flag and description all equal (what :meth:`SemanticComparison.compare_prefix`
    compares), checked without building anything: nearly every record passes."""
    return ra.name == rb.name and ra.locked == rb.locked and ra.description == rb.description


class SemanticComparison:
    """Compares A and B; afterwards ``rewritten`` maps id(A record) to the code of the rewrite
    that explains its new value, ``different`` holds the A records that changed without one,
    and ``data_lost`` says whether any frame word differs."""

    def __init__(
        self,
        a: C3DFile,
        b: C3DFile,
        tolerances: tuple[float, float],
        relative: float = 0.0,
        plan: Plan | None = None,
    ):
        """``tolerances``: (coordinates, analog), absolute; ``relative``: a further bound
        relative to B's value (the float32 rounding of decoded coordinates); ``plan``: a plan
        of A's canonical section already made (used only for the decisions B shows)."""
        self.a, self.b = a, b
        self.known_plan = plan
        self.coordinate_tolerance, self.analog_tolerance = tolerances
        self.relative = relative
        self.dec = Processor.DEC in (a.processor, b.processor)
        self.a_groups, self.a_params = index(a)
        self.b_groups, self.b_params = index(b)
        self.differences: list[Difference] = []
        self.rewrites: list[str] = []
        self.rewritten: dict[int, str] = {}
        self.different: set[int] = set()
        self.data_lost = False
        # flat indices (frame * words per frame + word) of A's frame words that differ; None
        # with data_lost: the frames cannot be matched at all
        self.lost_words: np.ndarray | None = None
        self.cleared: Counter[str] = Counter()  # -0.0 read as +0.0 across DEC, by where

    @cached_property
    def target(self) -> Target:
        """What a canonical write of A decided, as B shows it."""
        return Target.read_back(self.a, self.b)

    @cached_property
    def plan(self) -> tuple[Plan, dict[GroupKey, EditableGroup], dict[ParameterKey, EditableRecord]] | None:
        """The parameter section the canonical form of A holds for the decisions B shows (its
        processor, scale, layout), indexed as the files are; None when A's values cannot be
        written in B's format at all (then no rewrite explains a change).  A plan the caller
        already has for A (the writer's) is used when it was made for the same decisions:
        the plan is a function of A and the decisions alone."""
        target = self.target
        plan = self.known_plan
        if plan is None or plan.source is not self.a or not plan.target.same_decisions(target):
            try:
                plan = Plan.of(self.a, target)
                plan.lay_out(target.data_block)
                plan.move_tail(target.tail_start, target.moved_blocks)
            except (CanonicalError, NotRepresentable):
                return None
        return (plan, *planned_index(plan))

    def accepted(self, planned: EditableRecord | None, found: GroupRecord | ParameterRecord) -> Rule | None:
        """The rule under which B's record ``found`` is the record a rewrite planned in its
        place (``planned``), or None: no rewrite changed that record, or B holds another."""
        if planned is None or self.plan is None:
            return None
        marked = self.plan[0].rewrite_of(planned)
        if marked is None:
            return None
        rewrite, rule = marked
        return rule if rewrite.accepts(planned, found) else None

    def planned_group(self, gkey: GroupKey) -> EditableRecord | None:
        group = self.plan[1].get(gkey) if self.plan is not None else None
        return group.head if group is not None else None

    def planned_parameter(self, pkey: ParameterKey) -> EditableRecord | None:
        return self.plan[2].get(pkey) if self.plan is not None else None

    def run(self) -> SemanticComparison:
        self.structure()
        self.parameters()
        self.data()
        if sum(self.cleared.values()):
            self.rewrites.append(NEGATIVE_ZEROS.said(self.cleared))
        return self

    def count_cleared(self, where: str, a: np.ndarray, b: np.ndarray) -> None:
        count = NEGATIVE_ZEROS.cleared(a, b) if self.dec else 0
        if count:
            self.cleared[where] += count

    def differ(self, where: str, what: str, a: object, b: object) -> None:
        self.differences.append(Difference(where, what, show(a), show(b)))

    # structure and header ------------------------------------------------------------------------
    def structure(self) -> None:
        a, b = self.a, self.b
        # what each file states: an incomplete A without a data section states its declared counts
        (points_a, channels_a, samples_a), (points_b, channels_b, samples_b) = declared_counts(a), declared_counts(b)
        for what, va, vb in (
            ("frames", a.frame_count, b.frame_count),
            ("points", points_a, points_b),
            ("analog channels", channels_a, channels_b),
            ("samples per frame", samples_a if channels_a else 0, samples_b if channels_b else 0),
            ("point rate", np.float32(a.point_rate), np.float32(b.point_rate)),
        ):
            if not (va == vb or (np.isnan(va) and np.isnan(vb))):
                self.differ("structure", what, va, vb)
        self.events()
        ha, hb = a.header.values, b.header.values
        for name in ("event_label_key", "event_count"):
            if ha[name] != hb[name]:
                self.differ(f"header {name}", "value", ha[name], hb[name])

    def events(self) -> None:
        """The 18 event slots of the header: label, time (the stored bits within one processor)
        and status, slot by slot only when some differ."""
        a, b = self.a, self.b
        ha, hb = a.header.values, b.header.values
        if a.processor is b.processor:  # the same format: compare the stored bits of every time
            times_at = field_slice("event_times")
            times = np.frombuffer(a.header.raw[times_at], np.uint32) == np.frombuffer(b.header.raw[times_at], np.uint32)
        else:
            times = same_numbers(ha["event_times"], hb["event_times"], self.dec)
            self.count_cleared("header", ha["event_times"], hb["event_times"])
        if (
            times.all()
            and ha["event_labels"] == hb["event_labels"]
            and (ha["event_status"] == hb["event_status"]).all()
        ):
            return
        for slot in range(MAX_EVENTS):
            if (
                not times[slot]
                or ha["event_labels"][slot] != hb["event_labels"][slot]
                or ha["event_status"][slot] != hb["event_status"][slot]
            ):
                self.differ(
                    f"header event {slot + 1}",
                    "label, time or status",
                    (ha["event_labels"][slot], float(ha["event_times"][slot]), int(ha["event_status"][slot])),
                    (hb["event_labels"][slot], float(hb["event_times"][slot]), int(hb["event_status"][slot])),
                )

    # parameters -----------------------------------------------------------------------------------
    def parameters(self) -> None:
        for gkey, group_a in self.a_groups.items():
            group_b = self.b_groups.get(gkey)
            if group_b is None:
                self.differ(f"group {group_a.name}", "missing in B", "present", "absent")
            elif group_a.record is not None and group_b.record is not None:
                self.compare_group(gkey, group_a.record, group_b.record)
            elif group_b.record is not None:  # A's parameters had no group record: B's is the one added
                self.compare_addition_of_group(gkey, group_b)
        a, b = self.a, self.b
        same_format = a.processor is b.processor
        rows_a, rows_b, buffer_a, buffer_b, found = a.chain.rows, b.chain.rows, a.buffer, b.buffer, self.b_params.get
        for pkey, entry_a in self.a_params.items():
            entry_b = found(pkey)
            if entry_b is None:
                pa = parameter_of(a, entry_a)
                self.differ(parameter_where(pkey, pa), "missing in B", parameter_values(pa), "absent")
            elif not (same_format and same_rows(rows_a[entry_a[0]], buffer_a, rows_b[entry_b[0]], buffer_b)):
                self.compare_parameter(pkey, parameter_of(a, entry_a), parameter_of(b, entry_b))
        for gkey, group_b in self.b_groups.items():
            if gkey not in self.a_groups and group_b.record is not None:
                self.compare_addition_of_group(gkey, group_b)
        for pkey, entry_b in self.b_params.items():
            if pkey not in self.a_params:
                self.compare_addition(pkey, parameter_of(b, entry_b))

    def compare_addition_of_group(self, gkey: GroupKey, group_b: Group) -> None:
        """A group record A does not have is accepted when it is exactly one a rewrite adds."""
        assert group_b.record is not None
        rule = self.accepted(self.planned_group(gkey), group_b.record)
        if rule is None:
            self.differ(f"group {group_b.name}", "added in B", "absent", "present")
        else:
            self.rewrites.append(f"group {group_b.name} added ({rule.code})")

    def compare_group(self, gkey: GroupKey, ra: GroupRecord, rb: GroupRecord) -> None:
        if same_prefix(ra, rb):
            return
        rule = self.accepted(self.planned_group(gkey), rb)
        if rule is not None:
            self.rewritten[id(ra)] = rule.code
            self.rewrites.append(f"group {rb.name.decode('latin-1')} by {rule.code}")
            return
        self.compare_prefix(f"group {ra.name.decode('latin-1')}", ra, rb)

    def compare_addition(self, pkey: ParameterKey, pb: Parameter) -> None:
        """A parameter only B has is accepted when it is exactly one a rewrite adds (salvaged
        bytes, a required parameter, a padded array part, the long frame count, the incomplete
        marker), and never when it stands in, with a default, for a record A's unparsed bytes hold."""
        where = f"{group_name(pb)}:{pb.name}"
        planned = self.planned_parameter(pkey)
        rule = self.accepted(planned, pb.record)
        if rule is None:
            self.differ(where, "added in B", "absent", parameter_values(pb))
            return
        assert planned is not None and self.plan is not None
        marked = self.plan[0].rewrite_of(planned)
        if marked is not None and marked[0].adds_defaults:
            held = self.held_in_unparsed(pb.name)
            if held is not None:  # a default must not stand in for a value the file holds
                self.differ(
                    where,
                    "added with a default",
                    f"a record named {pb.name} in A's unparsed bytes at {held}",
                    parameter_values(pb),
                )
        self.rewrites.append(f"{where} added ({rule.code})")

    def compare_parameter(self, pkey: ParameterKey, pa: Parameter, pb: Parameter) -> None:
        ra, rb = pa.record, pb.record
        same_shape = ra.type_code == rb.type_code and ra.dimensions == rb.dimensions
        same_bits = same_shape and same_view(ra.data, rb.data) and pa.codec.processor is pb.codec.processor
        if same_bits and same_prefix(ra, rb):
            return  # the same bits in the same format: nothing to decode, no zero changed its sign
        where = parameter_where(pkey, pa)
        self.compare_prefix(where, ra, rb)
        va, vb = parameter_values(pa), parameter_values(pb)
        if same_shape and same_values(va, vb, self.dec):
            if isinstance(va, np.ndarray) and isinstance(vb, np.ndarray):
                self.count_cleared(where, va, vb)
            return
        rule = self.accepted(self.planned_parameter(pkey), rb)
        if rule is not None:
            self.rewritten[id(ra)] = rule.code
            self.rewrites.append(f"{where} by {rule.code}: {show(va)} -> {show(vb)}")
            return
        self.different.add(id(ra))
        if ra.type_code != rb.type_code:
            self.differ(where, "type", pa.type_name, pb.type_name)
        elif ra.dimensions != rb.dimensions:
            self.differ(where, "dimensions", list(ra.dimensions), list(rb.dimensions))
        else:
            self.differ(where, "value", va, vb)

    def compare_prefix(self, where: str, ra: GroupRecord | ParameterRecord, rb: GroupRecord | ParameterRecord) -> None:
        if same_prefix(ra, rb):
            return
        for what, va, vb in (
            ("name bytes", ra.name, rb.name),
            ("lock flag", ra.locked, rb.locked),
            ("description", ra.description, rb.description),
        ):
            if va != vb:
                self.differ(where, what, va, vb)

    def held_in_unparsed(self, name: str) -> int | None:
        """Where A's unparsed bytes hold what looks like a parameter record of ``name`` (a
        parameter's group ID byte, 1..127, then the name; the name-length byte before it may
        be the damage that left the bytes unparsed), or None."""
        raw = name.encode("ascii")
        for span in self.a.spans:
            if span.kind == SpanKind.GAP and span.reason == GapReason.UNPARSED:
                chunk = span.to_bytes()
                at = chunk.find(raw, 2)
                while at >= 0:
                    if 0 < chunk[at - 1] < 128:
                        return span.offset + at - 2
                    at = chunk.find(raw, at + 1)
        return None

    # data -------------------------------------------------------------------------------------------
    def data(self) -> None:
        a, b = self.a, self.b
        ga, gb = a.geometry, b.geometry
        if (
            ga is None
            or gb is None
            or a.frame_count != b.frame_count
            or a.point_count != b.point_count
            or a.analog_channels != b.analog_channels
            or ga.point_words + ga.analog_words != gb.point_words + gb.analog_words
        ):
            self.data_lost = ga is not None and ga.frames > 0
            return  # reported as a structural difference
        if ga.float_storage == gb.float_storage:
            self.same_storage(ga, gb)
        else:
            self.converted_storage()

    @cached_property
    def identical_frames(self) -> bool:
        """A's and B's frame bytes are the same (the usual rewrite): one comparison, which the
        frame check and the byte accounting share."""
        ga, gb = self.a.geometry, self.b.geometry
        return ga is not None and gb is not None and same_frames(self.a.buffer, ga, self.b.buffer, gb)

    def same_storage(self, ga: DataGeometry, gb: DataGeometry) -> None:
        """Every stored frame word equal: the bytes (same processor) or the exact values; one
        comparison per block of frames, words decoded only for the blocks that differ."""
        a, b = self.a, self.b
        words = ga.frame_size // ga.word_size
        same_format = a.processor is b.processor and ga.frame_size == gb.frame_size
        if same_format and self.identical_frames:
            return  # the same bits in the same format: no block can differ
        listing = Listing("frames", "stored values", "words differ")
        lost = []
        for block_a, block_b in walk_pair(a.buffer, ga, b.buffer, gb):
            compared = self.stored_words(block_a.geometry, block_b.geometry, same_format)
            if compared is None or not compared[0].any():
                continue
            bad, words_a, words_b = compared
            lost.append(np.flatnonzero(bad) + block_a.first * words)
            for frame, word in listing.take(bad):
                listing.add(
                    a.word_name(block_a.first + int(frame), int(word)),
                    "stored value",
                    words_a[frame, word].item(),
                    words_b[frame, word].item(),
                )
        self.report(listing)
        if lost:
            self.lose_words(np.concatenate(lost))

    def stored_words(
        self, ga: DataGeometry, gb: DataGeometry, same_format: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """One block: the (frames, words) mask of words that differ and both sides' decoded
        words; None when the stored bits are identical (nothing is decoded then)."""
        a, b = self.a, self.b
        if same_format:
            # the same format: the stored bits themselves (NaN payloads, DEC dirty zeros) must match
            shape = (ga.frames, ga.frame_size // ga.word_size, ga.word_size)
            stored_a = np.frombuffer(a.buffer[ga.start : ga.end], np.uint8).reshape(shape)
            stored_b = np.frombuffer(b.buffer[gb.start : gb.end], np.uint8).reshape(shape)
            if np.array_equal(stored_a, stored_b):
                return None
            return (stored_a != stored_b).any(axis=2), frame_words(a, ga), frame_words(b, gb)
        words_a, words_b = frame_words(a, ga), frame_words(b, gb)
        if not ga.float_storage:
            return words_a != words_b, words_a, words_b
        self.count_cleared("frames", words_a, words_b)
        return ~same_numbers(words_a, words_b, self.dec), words_a, words_b

    def lose_words(self, flat: np.ndarray) -> None:
        self.data_lost = True
        known = self.lost_words if self.lost_words is not None else np.empty(0, dtype=np.intp)
        self.lost_words = np.union1d(known, flat)

    def converted_storage(self) -> None:
        """Integer <-> float storage: coordinates of valid points and analog values within the
        tolerance; validity, residual byte and cameras exactly.  One pass over the blocks; the
        differences are listed as a whole-file comparison lists them."""
        a, b = self.a, self.b
        ga, gb = a.geometry, b.geometry
        assert ga is not None and gb is not None
        points = Listing("points", "values", "differ")
        analog = Listing("analog", "values", "differ")
        first: dict[str, tuple[str, str, object, object]] = {}  # first residual / camera mismatch
        lost = []
        for block_a, block_b in walk_pair(a.buffer, ga, b.buffer, gb):
            found = self.converted_block(block_a, block_b, points, analog, first)
            if found.size:
                lost.append(found)
        self.report(points)
        for name in EXACT_POINT_FIELDS:
            if name in first:
                self.differ(*first[name])
        self.report(analog)
        if lost:
            self.lose_words(np.concatenate(lost))

    def converted_block(
        self,
        block_a: FrameBlock,
        block_b: FrameBlock,
        points: Listing,
        analog: Listing,
        first: dict[str, tuple[str, str, object, object]],
    ) -> np.ndarray:
        """One block of a storage conversion; returns the flat indices of A's words it loses."""
        a, b = self.a, self.b
        g = block_a.geometry
        words = g.frame_size // g.word_size
        origin = block_a.first * words
        data_a = decode_points(a.buffer, g, a.codec)
        data_b = decode_points(b.buffer, block_b.geometry, b.codec)
        valid_a, valid_b = data_a.points[..., 3] >= 0, data_b.points[..., 3] >= 0
        compared = valid_a & valid_b
        lost = []
        bad = self.compare_values(
            np.where(compared[..., None], data_a.points[..., :3], 0),
            np.where(compared[..., None], data_b.points[..., :3], 0),
            points,
            block_a.first,
            self.coordinate_tolerance,
        )
        if bad is not None:
            frame, point, axis = np.nonzero(bad)
            lost.append(origin + frame * words + point * 4 + axis)
        residual_a = np.where(valid_a, data_a.word4.astype(np.int32) & 0xFF, -1)
        residual_b = np.where(valid_b, data_b.word4.astype(np.int32) & 0xFF, -1)
        exact = zip(EXACT_POINT_FIELDS, (residual_a, data_a.camera_masks), (residual_b, data_b.camera_masks))
        for name, va, vb in exact:
            if not np.array_equal(va, vb):
                frames, cells = np.nonzero(va != vb)
                lost.append(origin + frames * words + cells * 4 + 3)
                frame, point = frames[0], cells[0]
                first.setdefault(
                    name,
                    (
                        f"{name}[frame {block_a.first + frame}, point {point}]",
                        "value",
                        int(va[frame, point]),
                        int(vb[frame, point]),
                    ),
                )
        samples = max(g.samples_per_frame, 1)
        analog_a = decode_analog(a.buffer, g, a.codec, a.calibration)
        raw_b = decode_analog_raw(b.buffer, block_b.geometry, b.codec, b.calibration.unsigned)
        bad = self.compare_values(
            analog_a, scale_analog(raw_b, b.calibration), analog, block_a.first * samples, self.analog_tolerance
        )
        if bad is not None:
            sample, channel = np.nonzero(bad)
            frame, sub_sample = np.divmod(sample, samples)
            lost.append(origin + frame * words + g.point_words + sub_sample * g.analog_channels + channel)
        return np.unique(np.concatenate(lost)) if lost else np.empty(0, dtype=np.intp)

    def compare_values(
        self, va: np.ndarray, vb: np.ndarray, listing: Listing, origin: int, tolerance: float
    ) -> np.ndarray | None:
        """The mask of one block's values further apart than ``tolerance`` (None when there is
        none), the first of them listed; ``origin``: the block's first frame (points) or
        sample (analog)."""
        with np.errstate(invalid="ignore"):
            bad = ~(np.isclose(va, vb, rtol=self.relative, atol=tolerance) | (np.isnan(va) & np.isnan(vb)))
        if not bad.any():
            return None
        for at in listing.take(bad):
            where = (
                f"{listing.name}[frame {origin + at[0]}, point {at[1]}, {'xyz'[at[2]]}]"
                if bad.ndim == 3
                else f"{listing.name}[sample {origin + at[0]}, channel {at[1]}]"
            )
            listing.add(where, "value", float(va[tuple(at)]), float(vb[tuple(at)]))
        return bad

    def report(self, listing: Listing) -> None:
        """The listed differences of one kind, and how many there were when not all are listed."""
        for line in listing.lines:
            self.differ(*line)
        if listing.total > MAX_LISTED:
            self.differ(listing.name, listing.what, f"{listing.total} {listing.verb}", "")


EXACT_POINT_FIELDS = ("residual byte (-1 = invalid)", "camera mask")  # compared exactly across a storage change


class Listing:
    """Differences of one kind over the blocks of frames: the first MAX_LISTED listed, all counted."""

    def __init__(self, name: str, what: str, verb: str):
        self.name, self.what, self.verb = name, what, verb
        self.total = 0
        self.lines: list[tuple[str, str, object, object]] = []

    def take(self, bad: np.ndarray) -> np.ndarray:
        """Count the differences of a block's mask; the indices of those still to be listed."""
        self.total += int(np.count_nonzero(bad))
        return np.argwhere(bad)[: MAX_LISTED - len(self.lines)]

    def add(self, where: str, what: str, a: object, b: object) -> None:
        self.lines.append((where, what, a, b))
