"""The byte-diff harness: prove that a rewritten file lost nothing.

Two views of the same question:

* **semantic equivalence** — the reconciled structure (frames, points, channels, rates),
  all 18 header event slots, every group and parameter matched by name (never by ID) with
  its type, dimensions, value bits after processor decoding, description bytes and lock
  flag, and every stored frame word, bit for bit after processor decoding (or, across a
  storage conversion, every coordinate and analog value within a stated bound);
* **byte accounting** — every byte of A is *kept* (same bytes, same or another place),
  *re-encoded* (a processor conversion of a value that decodes identically), *rewritten*
  by a named rule (ID renumbering, pointer recomputation, header sync, padding of analog
  arrays), *discarded* padding (gap bytes that carry no information), or *lost*.

A and B are equivalent when there is no semantic difference and no lost byte.  A value a
rule rewrites (POINT:USED after a point-count reconciliation, a header word) is not a
difference only when B holds exactly what the rule derives; a rule never excuses a change
of type or dimensions, except the ones it is documented to make.  DEC has no -0.0: a -0.0
that becomes +0.0 in a DEC file decodes identically and counts as re-encoded.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass, field

import numpy as np

from .canonical import SALVAGE_GROUP
from .codecs import NotRepresentable, Processor, transcode_reals
from .datasection import BLOCK, DataGeometry, Word4Kind, block_offset
from .header import FIELDS, MAX_EVENTS
from .layout import GapReason, SpanKind
from .model import C3DFile
from .parameters import Group, Parameter, name_key
from .reader import Source, read
from .records import TYPE_BYTE, TYPE_FLOAT, TYPE_INT16, GroupRecord, ParameterRecord

KEPT, REENCODED, REWRITTEN, DISCARDED, LOST = "kept", "re-encoded", "rewritten", "discarded", "lost"
CLASSES = (KEPT, REENCODED, REWRITTEN, DISCARDED, LOST)
MAX_LISTED = 20
LABEL_RANGE = {"label_range_key", "label_range_block"}
EVENT_AREA = {"event_label_key", "event_count", "event_times", "event_status", "event_labels"}
COUNT_TYPES = (TYPE_BYTE, TYPE_INT16)


@dataclass
class ByteRange:
    """A run of A's bytes and what became of them."""

    offset: int
    length: int
    klass: str
    span: str
    rule: str = ""  # for rewritten bytes: which rule
    zero: bool | None = None  # for discarded bytes: were they all zero


@dataclass
class Difference:
    where: str  # "POINT:LABELS", "points[frame 3, point 2, x]", "header event 1", ...
    what: str  # "value", "missing in B", "dimensions", ...
    a: str
    b: str


@dataclass
class DiffReport:
    a_size: int
    b_size: int
    ranges: list[ByteRange] = field(default_factory=list)
    differences: list[Difference] = field(default_factory=list)
    rewrites: list[str] = field(default_factory=list)
    tolerance: float = 0.0

    @property
    def counts(self) -> dict[str, int]:
        totals = Counter()
        for r in self.ranges:
            totals[r.klass] += r.length
        return {klass: totals.get(klass, 0) for klass in CLASSES}

    @property
    def accounted(self) -> int:
        return sum(r.length for r in self.ranges)

    @property
    def equivalent(self) -> bool:
        return not self.differences and self.counts[LOST] == 0 and self.accounted == self.a_size

    def to_dict(self) -> dict:
        return {
            "equivalent": self.equivalent,
            "a_size": self.a_size,
            "b_size": self.b_size,
            "counts": self.counts,
            "accounted": self.accounted,
            "tolerance": self.tolerance,
            "differences": [asdict(d) for d in self.differences],
            "rewrites": self.rewrites,
            "ranges": [asdict(r) for r in self.ranges],
        }

    def summary(self) -> str:
        counts = self.counts
        verdict = "EQUIVALENT" if self.equivalent else "NOT EQUIVALENT"
        lines = [
            f"{verdict}: {self.a_size} bytes of A accounted for "
            f"{100.0 * self.accounted / max(self.a_size, 1):.1f}% — "
            + ", ".join(f"{klass} {counts[klass]}" for klass in CLASSES)
        ]
        lines += [f"  rewritten: {text}" for text in self.rewrites[:MAX_LISTED]]
        if len(self.rewrites) > MAX_LISTED:
            lines.append(f"  ... {len(self.rewrites) - MAX_LISTED} more rewrites")
        for d in self.differences[:MAX_LISTED]:
            lines.append(f"  DIFFERENT {d.where}: {d.what}: A = {d.a} | B = {d.b}")
        if len(self.differences) > MAX_LISTED:
            lines.append(f"  ... {len(self.differences) - MAX_LISTED} more differences")
        for r in self.ranges:
            if r.klass == LOST:
                lines.append(f"  LOST {r.length} bytes at {r.offset} ({r.span})")
        return "\n".join(lines)


def _show(value) -> str:
    if isinstance(value, np.ndarray):
        flat = value.reshape(-1)
        text = np.array2string(flat[:8], separator=", ", max_line_width=10**6)
        return text[:-1] + f", ... ({flat.size} values)]" if flat.size > 8 else text
    if isinstance(value, (bytes, bytearray, memoryview)):
        value = bytes(value)
        return repr(value[:60]) + ("..." if len(value) > 60 else "")
    return repr(value)


def _values(parameter: Parameter) -> bytes | np.ndarray:
    """A value in a processor-independent form: raw bytes for char and byte, exact numbers else."""
    record = parameter.record
    if record.type_code == TYPE_INT16:
        return parameter.codec.uint16(record.data)
    if record.type_code == TYPE_FLOAT:
        return parameter.codec.float64(record.data)
    return bytes(record.data)


def _same_numbers(a: np.ndarray, b: np.ndarray, dec: bool) -> np.ndarray:
    """Element-wise: equal values, NaN equal to NaN (same payload when both are IEEE), and the
    sign of zero kept — except into or out of DEC, which has no -0.0."""
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    if not dec:
        same &= np.signbit(a) == np.signbit(b)
    return same


def _same_values(a, b, dec: bool) -> bool:
    if isinstance(a, bytes) or isinstance(b, bytes):
        return isinstance(a, bytes) and isinstance(b, bytes) and a == b
    return a.shape == b.shape and bool(_same_numbers(np.asarray(a, float), np.asarray(b, float), dec).all())


def _group_key(group: Group) -> str:
    return f"ORPHANS_ID{group.id}" if group.synthetic else name_key(group.name)


def _index(c3d: C3DFile) -> tuple[dict, dict]:
    """Groups keyed (name key, occurrence) and parameters keyed (group key, occurrence, name key,
    occurrence): a lookup that survives renumbered IDs and repeated names."""
    groups, params = {}, {}
    seen = Counter()
    for group in c3d.groups:
        key = _group_key(group)
        occurrence = seen[key]
        seen[key] += 1
        groups[(key, occurrence)] = group
        names = Counter()
        for parameter in group.params:
            pkey = name_key(parameter.name)
            params[(key, occurrence, pkey, names[pkey])] = parameter
            names[pkey] += 1
    return groups, params


def frame_words(c3d: C3DFile) -> np.ndarray:
    """Every stored word of every frame, decoded exactly: float64 for float storage, int64 for
    integer storage; a word 4 written as two int16 halves (D-06) appears as its half."""
    g = c3d.geometry
    words = g.frame_size // g.word_size
    if not g.float_storage:
        return c3d.codec.strided(c3d.buffer, g.start, g.frames, g.frame_size, words, "uint16").astype(np.int64)
    values = c3d.codec.float64(c3d.buffer[g.start : g.end]).reshape(g.frames, words)
    if g.point_count:
        halves = c3d.decoded_points.word4_kind == Word4Kind.HALVES
        if halves.any():
            cells = np.argwhere(halves)
            values[cells[:, 0], cells[:, 1] * 4 + 3] = c3d.decoded_points.word4[halves]
    return values


class _Diff:
    def __init__(self, a: C3DFile, b: C3DFile, tolerance: float):
        self.a, self.b, self.tolerance = a, b, tolerance
        self.dec = Processor.DEC in (a.processor, b.processor)
        self.report = DiffReport(a.size, b.size, tolerance=tolerance)
        self.a_groups, self.a_params = _index(a)
        self.b_groups, self.b_params = _index(b)
        self.rewritten: dict[int, str] = {}  # id(A record) -> rule that rewrote its value (or type/dims)
        self.different: set[int] = set()  # id(A record) whose value, type or dimensions differ
        self.data_lost = False

    def differ(self, where: str, what: str, a, b) -> None:
        self.report.differences.append(Difference(where, what, _show(a), _show(b)))

    def account(
        self, offset: int, length: int, klass: str, span: str, rule: str = "", zero: bool | None = None
    ) -> None:
        if length <= 0:
            return
        ranges = self.report.ranges
        last = ranges[-1] if ranges else None
        if (
            last
            and (last.klass, last.span, last.rule, last.zero) == (klass, span, rule, zero)
            and last.offset + last.length == offset
        ):
            last.length += length
        else:
            ranges.append(ByteRange(offset, length, klass, span, rule, zero))

    # structure and header ------------------------------------------------------------------------
    def structure(self) -> None:
        a, b = self.a, self.b
        for what, va, vb in (
            ("frames", a.frame_count, b.frame_count),
            ("points", a.point_count, b.point_count),
            ("analog channels", a.analog_channels, b.analog_channels),
            (
                "samples per frame",
                a.samples_per_frame if a.analog_channels else 0,
                b.samples_per_frame if b.analog_channels else 0,
            ),
            ("point rate", np.float32(a.point_rate), np.float32(b.point_rate)),
        ):
            if not (va == vb or (np.isnan(va) and np.isnan(vb))):
                self.differ("structure", what, va, vb)
        ha, hb = a.header.values, b.header.values
        if a.processor is b.processor:  # the same format: compare the stored bits of every time
            times = np.frombuffer(a.header.raw[304:376], np.uint32) == np.frombuffer(b.header.raw[304:376], np.uint32)
        else:
            times = _same_numbers(ha["event_times"], hb["event_times"], self.dec)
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
        for name in ("event_label_key", "event_count"):
            if ha[name] != hb[name]:
                self.differ(f"header {name}", "value", ha[name], hb[name])

    def header_rule(self, name: str) -> str | None:
        """ "header sync" when B's structural header word is what B's own model derives."""
        b, hb = self.b, self.b.header.values
        g = b.geometry
        first = self.a.header.first_frame or 1
        frames = b.frame_count
        derived = {
            "parameter_block": b.parameter_offset // BLOCK + 1,
            "key": 0x50,
            "point_count": b.point_count,
            "data_start": g.start // BLOCK + 1 if g else None,
            "analog_per_frame": b.analog_channels * b.samples_per_frame,
            "analog_samples_per_frame": b.samples_per_frame if b.analog_channels else None,
            "first_frame": 1 if frames > 65535 and first + frames - 1 > 65535 else first,
            "last_frame": 65535
            if frames > 65535 and first + frames - 1 > 65535
            else (min(first + frames - 1, 65535) if frames else 0),
        }
        if name in derived:
            return "header sync" if derived[name] is None or hb[name] == derived[name] else None
        if name in ("scale", "frame_rate"):
            parameter = b.get("POINT:SCALE" if name == "scale" else "POINT:RATE")
            value = g.scale if name == "scale" and g else b.point_rate
            if parameter is not None and not parameter.is_char and parameter.floats().size:
                value = parameter.floats().reshape(-1)[0]
            return "header sync" if np.float32(hb[name]) == np.float32(value) else None
        if name in LABEL_RANGE:
            return "label/range words zeroed" if hb[name] == 0 else None
        return None

    # parameters -----------------------------------------------------------------------------------
    def parameters(self) -> None:
        for gkey, group_a in self.a_groups.items():
            group_b = self.b_groups.get(gkey)
            if group_b is None:
                self.differ(f"group {group_a.name}", "missing in B", "present", "absent")
            elif group_a.record is not None and group_b.record is not None:
                self.compare_prefix(f"group {group_a.name}", group_a.record, group_b.record)
        for pkey, pa in self.a_params.items():
            where = f"{pa.group.name}:{pa.name}" + (f" (#{pkey[3] + 1})" if pkey[3] else "")
            pb = self.b_params.get(pkey)
            if pb is None:
                self.differ(where, "missing in B", _values(pa), "absent")
                continue
            ra, rb = pa.record, pb.record
            self.compare_prefix(where, ra, rb)
            if (
                ra.type_code == rb.type_code
                and ra.dimensions == rb.dimensions
                and _same_values(_values(pa), _values(pb), self.dec)
            ):
                continue
            rule = self.value_rule(f"{pkey[0]}:{pkey[2]}", pa, pb)
            if rule is not None:
                self.rewritten[id(ra)] = rule
                self.report.rewrites.append(f"{where} by {rule}: {_show(_values(pa))} -> {_show(_values(pb))}")
                continue
            self.different.add(id(ra))
            if ra.type_code != rb.type_code:
                self.differ(where, "type", pa.type_name, pb.type_name)
            elif ra.dimensions != rb.dimensions:
                self.differ(where, "dimensions", list(ra.dimensions), list(rb.dimensions))
            else:
                self.differ(where, "value", _values(pa), _values(pb))
        for pkey, pb in self.b_params.items():
            if pkey not in self.a_params:
                explanation = self.addition_rule(pkey, pb)
                where = f"{pb.group.name}:{pb.name}"
                if explanation is None:
                    self.differ(where, "added in B", "absent", _values(pb))
                else:
                    self.report.rewrites.append(f"{where} added ({explanation})")

    def compare_prefix(self, where: str, ra, rb) -> None:
        for what, va, vb in (
            ("name bytes", ra.name, rb.name),
            ("lock flag", ra.locked, rb.locked),
            ("description", ra.description, rb.description),
        ):
            if va != vb:
                self.differ(where, what, va, vb)

    def value_rule(self, key: str, pa: Parameter, pb: Parameter) -> str | None:
        """The named rule that explains B's value of ``key``, or None.  Only the changes each
        rule is documented to make are accepted (see CANONICAL.md)."""
        ra, rb = pa.record, pb.record
        same_shape = ra.type_code == rb.type_code and ra.dimensions == rb.dimensions
        if pa.is_char or pb.is_char:
            return None
        first_b = self.first(pb)
        if first_b is None:
            return None
        rest_same = _same_values(_values(pa)[1:], _values(pb)[1:], self.dec)  # only the first value is derived
        a, b = self.a, self.b
        if key == "POINT:DATA_START":  # recomputed, and stored as int16 (C8)
            ok = (
                ra.dimensions == rb.dimensions
                and rb.type_code == TYPE_INT16
                and b.geometry is not None
                and block_offset(int(first_b)) == b.geometry.start
            )
            return "data start recomputed" if ok else None
        if key in ("POINT:USED", "ANALOG:USED", "POINT:FRAMES"):
            derived = {
                "POINT:USED": a.point_count,
                "ANALOG:USED": a.analog_channels,
                "POINT:FRAMES": min(a.frame_count, 65535),
            }[key]
            widened = ra.type_code == TYPE_BYTE and rb.type_code == TYPE_INT16 and ra.dimensions == rb.dimensions
            return "header sync" if (same_shape or widened) and rest_same and first_b == derived else None
        if key == "POINT:SCALE" and same_shape and rest_same and a.geometry and b.geometry:
            if a.geometry.float_storage != b.geometry.float_storage:
                return "storage conversion" if (first_b < 0) == b.geometry.float_storage else None
            return "header sync" if np.float32(first_b) == np.float32(a.geometry.scale) else None
        if key in ("ANALOG:SCALE", "ANALOG:OFFSET") and ra.type_code == rb.type_code:
            ga, gb = a.geometry, b.geometry
            if self.tolerance and ga and gb and ga.float_storage and not gb.float_storage:
                return "storage conversion"  # the analog values themselves are compared within the bound
            return self.padding_rule(key, pa, pb)
        if key == "ROTATION:DATA_START" and same_shape and rest_same:
            return self.rotation_rule(pa, first_b)
        return None

    def first(self, parameter: Parameter) -> float | None:
        values = parameter.ints(unsigned=True) if parameter.type_code in COUNT_TYPES else parameter.floats()
        values = values.reshape(-1)
        return float(values[0]) if values.size else None

    def padding_rule(self, key: str, pa: Parameter, pb: Parameter) -> str | None:
        if len(pa.dimensions) > 1 or len(pb.dimensions) != 1:
            return None
        va, vb = pa.floats().reshape(-1), pb.floats().reshape(-1)
        fill = 1.0 if key == "ANALOG:SCALE" else 0.0
        if vb.size > va.size and _same_values(va, vb[: va.size], self.dec) and np.all(vb[va.size :] == fill):
            return "analog array padding"
        return None

    def rotation_rule(self, pa: Parameter, new_block: float) -> str | None:
        """The ROTATION block moved with the tail: B's pointer lands on A's block (its bytes, or
        its reals re-encoded when the processors differ)."""
        old = self.first(pa)
        region = self.a.rotation_region
        if old is None or region is None:
            return None
        start_a, start_b = block_offset(int(old)), block_offset(int(new_block))
        length = region[1]
        try:
            expected = transcode_reals(self.a.buffer[start_a : start_a + length], self.a.codec, self.b.codec)
        except NotRepresentable:
            return None
        return "ROTATION block moved" if expected == self.b.buffer[start_b : start_b + length] else None

    def addition_rule(self, pkey, pb: Parameter) -> str | None:
        if pkey[0] == SALVAGE_GROUP:
            return "salvaged unparsed bytes"
        if pb.record.description == b"added by c3dfix":
            return "added required parameter"
        if pkey[0].startswith("ORPHANS_ID"):
            return "group record for orphans"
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

    def same_storage(self, ga: DataGeometry, gb: DataGeometry) -> None:
        """Every stored frame word equal: the bytes (same processor) or the exact values."""
        a, b = self.a, self.b
        if a.processor is b.processor and ga.frame_size == gb.frame_size:
            # the same format: the stored bits themselves (NaN payloads, DEC dirty zeros) must match
            shape = (ga.frames, ga.frame_size // ga.word_size, ga.word_size)
            stored_a = np.frombuffer(a.buffer[ga.start : ga.end], np.uint8).reshape(shape)
            stored_b = np.frombuffer(b.buffer[gb.start : gb.end], np.uint8).reshape(shape)
            if np.array_equal(stored_a, stored_b):
                return
            bad = (stored_a != stored_b).any(axis=2)
            words_a, words_b = frame_words(a), frame_words(b)
        else:
            words_a, words_b = frame_words(a), frame_words(b)
            bad = ~_same_numbers(words_a, words_b, self.dec) if ga.float_storage else words_a != words_b
        if bad.any():
            self.data_lost = True
            for frame, word in np.argwhere(bad)[:MAX_LISTED]:
                self.differ(
                    self.word_name(ga, int(frame), int(word)),
                    "stored value",
                    words_a[frame, word].item(),
                    words_b[frame, word].item(),
                )
            if bad.sum() > MAX_LISTED:
                self.differ("frames", "stored values", f"{int(bad.sum())} words differ", "")

    @staticmethod
    def word_name(g: DataGeometry, frame: int, word: int) -> str:
        if word < g.point_words:
            return f"points[frame {frame}, point {word // 4}, {('x', 'y', 'z', 'word 4')[word % 4]}]"
        sample, channel = divmod(word - g.point_words, g.analog_channels)
        return f"analog[sample {frame * g.samples_per_frame + sample}, channel {channel}]"

    def converted_storage(self) -> None:
        """Integer <-> float storage: coordinates of valid points and analog values within the
        tolerance; validity, residual byte and cameras exactly."""
        a, b = self.a, self.b
        valid_a, valid_b = a.points[..., 3] >= 0, b.points[..., 3] >= 0
        compared = valid_a & valid_b
        self.compare_values(
            np.where(compared[..., None], a.points[..., :3], 0),
            np.where(compared[..., None], b.points[..., :3], 0),
            "points",
            ("x", "y", "z"),
        )
        residual_a = np.where(valid_a, a.decoded_points.word4.astype(np.int32) & 0xFF, -1)
        residual_b = np.where(valid_b, b.decoded_points.word4.astype(np.int32) & 0xFF, -1)
        for name, va, vb in (
            ("residual byte (-1 = invalid)", residual_a, residual_b),
            ("camera mask", a.camera_masks, b.camera_masks),
        ):
            if not np.array_equal(va, vb):
                self.data_lost = True
                frame, point = np.argwhere(va != vb)[0]
                self.differ(
                    f"{name}[frame {frame}, point {point}]", "value", int(va[frame, point]), int(vb[frame, point])
                )
        self.compare_values(a.analog, b.analog, "analog", None)

    def compare_values(self, va: np.ndarray, vb: np.ndarray, name: str, axes) -> None:
        with np.errstate(invalid="ignore"):
            bad = ~(np.isclose(va, vb, rtol=0, atol=self.tolerance) | (np.isnan(va) & np.isnan(vb)))
        if not bad.any():
            return
        self.data_lost = True
        for index in np.argwhere(bad)[:MAX_LISTED]:
            where = (
                f"{name}[frame {index[0]}, point {index[1]}, {axes[index[2]]}]"
                if axes
                else f"{name}[sample {index[0]}, channel {index[1]}]"
            )
            self.differ(where, "value", float(va[tuple(index)]), float(vb[tuple(index)]))
        if bad.sum() > MAX_LISTED:
            self.differ(name, "values", f"{int(bad.sum())} differ", "")

    # byte accounting ----------------------------------------------------------------------------
    def bytes(self) -> None:
        counterpart = {id(pa.record): self.b_params.get(pkey) for pkey, pa in self.a_params.items()}
        for gkey, group_a in self.a_groups.items():
            if group_a.record is not None:
                counterpart[id(group_a.record)] = self.b_groups.get(gkey)
        salvaged = b"".join(bytes(p.record.data) for p in self.b_params.values() if p.group.name == SALVAGE_GROUP)
        b_tail = b"".join(bytes(s.raw) for s in self.b.spans if s.kind == SpanKind.TAIL)
        for span in self.a.spans:
            label = span.describe()
            if span.kind == SpanKind.HEADER:
                self.account_header()
            elif span.kind == SpanKind.PARAMETER_HEADER:
                same = span.raw == self.b.buffer[self.b.parameter_offset : self.b.parameter_offset + 4]
                self.account(
                    span.offset,
                    span.length,
                    KEPT if same else REWRITTEN,
                    label,
                    "" if same else "parameter header recomputed",
                )
            elif isinstance(span, (GroupRecord, ParameterRecord)):
                self.account_record(span, counterpart.get(id(span)), label)
            elif span.kind == SpanKind.GAP and span.raw == self.b.buffer[span.offset : span.end]:
                self.account(span.offset, span.length, KEPT, label)  # the same bytes at the same place
            elif span.kind == SpanKind.GAP and span.reason == GapReason.UNPARSED:
                self.account(span.offset, span.length, KEPT if span.to_bytes() in salvaged else LOST, label)
            elif span.kind == SpanKind.GAP:
                self.account(span.offset, span.length, DISCARDED, label, zero=not any(span.raw))
            elif span.kind == SpanKind.DATA:
                self.account(span.offset, span.length, self.data_class(), label)
            elif span.kind == SpanKind.TAIL:
                self.account(span.offset, span.length, self.tail_class(span, b_tail), label)

    def tail_class(self, span, b_tail: bytes) -> str:
        """Bytes after the data are kept; a ROTATION block among them is reals, re-encoded when
        the processors differ, with the bytes around it kept in the same places."""
        ra, rb = self.a.rotation_region, self.b.rotation_region
        holds_rotation = ra is not None and span.offset <= ra[0] < span.end
        if not (holds_rotation and self.a.processor is not self.b.processor):
            return KEPT if span.to_bytes() in b_tail else LOST
        if ra is None or rb is None or ra[1] != rb[1] or not span.offset <= ra[0] < ra[0] + ra[1] <= span.end:
            return LOST
        try:
            converted = transcode_reals(self.a.buffer[ra[0] : ra[0] + ra[1]], self.a.codec, self.b.codec)
        except NotRepresentable:
            return LOST
        before, after = ra[0] - span.offset, span.end - (ra[0] + ra[1])
        same_around = (
            self.a.buffer[span.offset : ra[0]] == self.b.buffer[rb[0] - before : rb[0]]
            and self.a.buffer[ra[0] + ra[1] : span.end] == self.b.buffer[rb[0] + rb[1] : rb[0] + rb[1] + after]
        )
        return REENCODED if same_around and converted == self.b.buffer[rb[0] : rb[0] + rb[1]] else LOST

    def data_class(self) -> str:
        if self.data_lost:
            return LOST
        ga, gb = self.a.geometry, self.b.geometry
        if gb is not None and self.a.buffer[ga.start : ga.end] == self.b.buffer[gb.start : gb.end]:
            return KEPT
        return REENCODED

    def account_header(self) -> None:
        a, b = self.a.header, self.b.header
        event_difference = any(d.where.startswith("header event") for d in self.report.differences)
        for spec in FIELDS:
            label = f"header {spec.name}"
            if a.raw[spec.offset : spec.offset + spec.size] == b.raw[spec.offset : spec.offset + spec.size]:
                self.account(spec.offset, spec.size, KEPT, label)
            elif spec.name in EVENT_AREA:
                self.account(spec.offset, spec.size, LOST if event_difference else REENCODED, label)
            elif _same_header_value(a.values[spec.name], b.values[spec.name], self.dec):
                self.account(spec.offset, spec.size, REENCODED, label)
            elif self.header_rule(spec.name):
                self.account(spec.offset, spec.size, REWRITTEN, label, self.header_rule(spec.name))
            else:
                self.differ(label, "value", a.values[spec.name], b.values[spec.name])
                self.account(spec.offset, spec.size, LOST, label)

    def account_record(self, record, counterpart, label: str) -> None:
        if counterpart is None:
            self.account(record.offset, record.length, LOST, label)
            return
        rb = counterpart.record
        if rb is None:  # an orphan group got a record in B: nothing of A to account here
            return
        name_end = record.next_field_offset
        same_prefix = record.name_length == rb.name_length and record.name == rb.name
        self.account(record.offset, 1, KEPT if same_prefix else LOST, label)
        self.account(
            record.offset + 1,
            1,
            KEPT if record.group_id == rb.group_id else REWRITTEN,
            label,
            "" if record.group_id == rb.group_id else "ID renumbering",
        )
        self.account(record.offset + 2, name_end - record.offset - 2, KEPT if record.name == rb.name else LOST, label)
        same_next = (
            record.raw[name_end - record.offset : name_end - record.offset + 2]
            == rb.raw[rb.next_field_offset - rb.offset : rb.next_field_offset - rb.offset + 2]
        )
        self.account(name_end, 2, KEPT if same_next else REWRITTEN, label, "" if same_next else "pointer recomputation")
        body = name_end + 2
        if isinstance(record, ParameterRecord):
            rule = self.rewritten.get(id(record), "")
            if id(record) in self.different:
                head, data = LOST, LOST
            else:
                head = KEPT if (record.type_code, record.dimensions) == (rb.type_code, rb.dimensions) else REWRITTEN
                data = KEPT if record.data == rb.data else (REWRITTEN if rule else REENCODED)
            self.account(body, record.data_offset - body, head, label, rule if head == REWRITTEN else "")
            self.account(record.data_offset, len(record.data), data, label, rule if data == REWRITTEN else "")
            body = record.data_offset + len(record.data)
        self.account(body, record.end - body, KEPT if record.description == rb.description else LOST, label)

    def run(self) -> DiffReport:
        self.structure()
        self.parameters()
        self.data()
        self.bytes()
        return self.report


def _same_header_value(a, b, dec: bool) -> bool:
    """Header values compared after decoding (reals at their stored precision)."""
    if isinstance(a, (list, bytes)):
        return a == b
    va = np.atleast_1d(np.asarray(a, dtype=np.float64)).astype(np.float32)
    vb = np.atleast_1d(np.asarray(b, dtype=np.float64)).astype(np.float32)
    return va.shape == vb.shape and bool(_same_numbers(va, vb, dec).all())


def _load(source: Source | C3DFile) -> C3DFile:
    return source if isinstance(source, C3DFile) else read(source)


def diff(a: Source | C3DFile, b: Source | C3DFile, tolerance: float = 0.0) -> DiffReport:
    """Compare A (the original) with B (a rewrite of it); see the module docstring."""
    return _Diff(_load(a), _load(b), tolerance).run()
