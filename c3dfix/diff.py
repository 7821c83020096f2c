"""The byte-diff harness: prove that a rewritten file lost nothing.

Two views of the same question:

* **semantic equivalence** — the reconciled structure (frames, points, channels, rates,
  scale), the header events, every group and parameter matched by name (never by ID) with
  its type, dimensions, value bits after processor decoding, description bytes and lock
  flag, and every point and analog sample, bit for bit (or within a stated bound);
* **byte accounting** — every byte of A is *kept* (same bytes, same or another place),
  *re-encoded* (a processor conversion of a value that decodes identically), *rewritten*
  by a named rule (ID renumbering, pointer recomputation, header sync, padding of analog
  arrays), *discarded* padding (gap bytes that carry no information), or *lost*.

A and B are equivalent when there is no semantic difference and no lost byte.  Parameters
that a rule rewrites (POINT:USED after a point-count reconciliation, for example) are not
differences when B's value is the one the rule derives from A's reconciled model.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import asdict, dataclass, field
from typing import Optional, Union

import numpy as np

from .canonical import SALVAGE_GROUP
from .datasection import block_offset
from .header import FIELDS
from .layout import GapReason, SpanKind
from .model import C3DFile
from .parameters import Group, Parameter, name_key
from .reader import Source, read
from .records import TYPE_CHAR, TYPE_FLOAT, TYPE_INT16, GroupRecord, ParameterRecord

KEPT, REENCODED, REWRITTEN, DISCARDED, LOST = "kept", "re-encoded", "rewritten", "discarded", "lost"
CLASSES = (KEPT, REENCODED, REWRITTEN, DISCARDED, LOST)
MAX_LISTED = 20
STRUCTURAL_HEADER = {"parameter_block", "key", "point_count", "analog_per_frame", "first_frame", "last_frame",
                     "scale", "data_start", "analog_samples_per_frame", "frame_rate"}
EVENT_FIELDS = {"event_label_key", "event_count", "event_times", "event_status", "event_labels"}
LABEL_RANGE = {"label_range_key", "label_range_block"}


@dataclass
class ByteRange:
    """A run of A's bytes and what became of them."""

    offset: int
    length: int
    klass: str
    span: str
    rule: str = ""       # for rewritten bytes: which rule
    zero: Optional[bool] = None  # for discarded bytes: were they all zero


@dataclass
class Difference:
    where: str           # "POINT:LABELS", "points[frame 3, point 2, x]", "header event 1 time" ...
    what: str            # "value", "missing in B", "dimensions", ...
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
        return {"equivalent": self.equivalent, "a_size": self.a_size, "b_size": self.b_size, "counts": self.counts,
                "accounted": self.accounted, "tolerance": self.tolerance,
                "differences": [asdict(d) for d in self.differences], "rewrites": self.rewrites,
                "ranges": [asdict(r) for r in self.ranges]}

    def summary(self) -> str:
        counts = self.counts
        verdict = "EQUIVALENT" if self.equivalent else "NOT EQUIVALENT"
        lines = [f"{verdict}: {self.a_size} bytes of A accounted for "
                 f"{100.0 * self.accounted / max(self.a_size, 1):.1f}% — "
                 + ", ".join(f"{klass} {counts[klass]}" for klass in CLASSES)]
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


def _load(source: Union[Source, C3DFile]) -> C3DFile:
    return source if isinstance(source, C3DFile) else read(source)


def _show(value) -> str:
    if isinstance(value, np.ndarray):
        flat = value.reshape(-1)
        text = np.array2string(flat[:8], separator=", ", max_line_width=10 ** 6)
        return text[:-1] + f", ... ({flat.size} values)]" if flat.size > 8 else text
    if isinstance(value, (bytes, bytearray)):
        return repr(bytes(value)[:60]) + ("..." if len(value) > 60 else "")
    return repr(value)


# --- parameters -------------------------------------------------------------------------------

def _values(parameter: Parameter) -> Union[bytes, np.ndarray]:
    """Value in a processor-independent form: raw bytes for char and byte, exact numbers else."""
    record = parameter.record
    if record.type_code == TYPE_INT16:
        return parameter.codec.uint16(record.data)
    if record.type_code == TYPE_FLOAT:
        return parameter.codec.float64(record.data)
    return bytes(record.data)


def _same_values(a, b) -> bool:
    if isinstance(a, bytes) or isinstance(b, bytes):
        return a == b
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=True) and \
        np.array_equal(np.signbit(a), np.signbit(b))


def _same_header_value(a, b) -> bool:
    """Header values compared after decoding (floats as float32, the stored precision)."""
    if isinstance(a, list) or isinstance(a, bytes):
        return a == b
    va, vb = np.atleast_1d(np.asarray(a, dtype=np.float64)), np.atleast_1d(np.asarray(b, dtype=np.float64))
    return va.shape == vb.shape and np.array_equal(va.astype(np.float32), vb.astype(np.float32), equal_nan=True)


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


class _Diff:
    def __init__(self, a: C3DFile, b: C3DFile, tolerance: float):
        self.a, self.b, self.tolerance = a, b, tolerance
        self.report = DiffReport(a.size, b.size, tolerance=tolerance)
        self.a_groups, self.a_params = _index(a)
        self.b_groups, self.b_params = _index(b)
        self.rewritten: dict[int, str] = {}   # id(A record) -> rule that rewrote its value
        self.different: set[int] = set()      # id(A record) whose value or structure differs

    def differ(self, where: str, what: str, a, b) -> None:
        self.report.differences.append(Difference(where, what, _show(a), _show(b)))

    def account(self, offset: int, length: int, klass: str, span: str, rule: str = "",
                zero: Optional[bool] = None) -> None:
        if length <= 0:
            return
        ranges = self.report.ranges
        if ranges and ranges[-1].klass == klass and ranges[-1].span == span and ranges[-1].rule == rule \
                and ranges[-1].zero == zero and ranges[-1].offset + ranges[-1].length == offset:
            ranges[-1].length += length
        else:
            ranges.append(ByteRange(offset, length, klass, span, rule, zero))

    # structure ------------------------------------------------------------------------------------
    def structure(self) -> None:
        a, b = self.a, self.b
        for what, va, vb in (("frames", a.frame_count, b.frame_count), ("points", a.point_count, b.point_count),
                             ("analog channels", a.analog_channels, b.analog_channels),
                             ("samples per frame", a.samples_per_frame if a.analog_channels else 0,
                              b.samples_per_frame if b.analog_channels else 0),
                             ("point rate", np.float32(a.point_rate), np.float32(b.point_rate))):
            if va != vb:
                self.differ("structure", what, va, vb)
        for index, (ea, eb) in enumerate(zip(a.header.events, b.header.events)):
            if ea[0] != eb[0] or np.float32(ea[1]) != np.float32(eb[1]) or ea[2] != eb[2]:
                self.differ(f"header event {index + 1}", "label, time or status", ea, eb)
        if len(a.header.events) != len(b.header.events):
            self.differ("header events", "count", len(a.header.events), len(b.header.events))

    # parameters -----------------------------------------------------------------------------------
    def expected_rewrite(self, key: str, parameter_b: Parameter) -> Optional[str]:
        """The rule that explains B's value of a structural parameter, if B holds what it derives."""
        a, b = self.a, self.b
        try:
            value = parameter_b.floats().reshape(-1)
        except Exception:
            return None
        if not value.size:
            return None
        first = value[0]
        if key == "POINT:DATA_START":
            return "data start recomputed" if b.geometry and block_offset(int(first)) == b.geometry.start else None
        if key == "ROTATION:DATA_START":
            return "ROTATION block moved"
        if parameter_b.type_code == TYPE_INT16:
            first = float(parameter_b.ints(unsigned=True).reshape(-1)[0])
        if key == "POINT:SCALE" and a.geometry and b.geometry and a.geometry.float_storage != b.geometry.float_storage \
                and (first < 0) == b.geometry.float_storage:
            return "storage conversion"
        derived = {"POINT:USED": a.point_count, "ANALOG:USED": a.analog_channels,
                   "POINT:FRAMES": min(a.frame_count, 65535),
                   "POINT:SCALE": a.geometry.scale if a.geometry else None}
        if key in derived and derived[key] is not None and np.float32(first) == np.float32(derived[key]):
            return "header sync"
        return None

    def parameters(self) -> None:
        for gkey, group_a in self.a_groups.items():
            group_b = self.b_groups.get(gkey)
            name = group_a.name
            if group_b is None:
                self.differ(f"group {name}", "missing in B", "present", "absent")
                continue
            if group_a.record is not None and group_b.record is not None:
                ra, rb = group_a.record, group_b.record
                if ra.description != rb.description:
                    self.differ(f"group {name}", "description", ra.description, rb.description)
                if ra.locked != rb.locked:
                    self.differ(f"group {name}", "lock flag", ra.locked, rb.locked)
                if ra.name != rb.name:
                    self.differ(f"group {name}", "name bytes", ra.name, rb.name)
        for pkey, pa in self.a_params.items():
            where = f"{pa.group.name}:{pa.name}" + (f" (#{pkey[3] + 1})" if pkey[3] else "")
            pb = self.b_params.get(pkey)
            if pb is None:
                self.differ(where, "missing in B", _show(_values(pa)), "absent")
                continue
            ra, rb = pa.record, pb.record
            for what, va, vb in (("name bytes", ra.name, rb.name), ("lock flag", ra.locked, rb.locked),
                                 ("description", ra.description, rb.description)):
                if va != vb:
                    self.differ(where, what, va, vb)
            if ra.type_code == rb.type_code and ra.dimensions == rb.dimensions and \
                    _same_values(_values(pa), _values(pb)):
                continue
            structural = f"{pkey[0]}:{pkey[2]}"
            rule = self.expected_rewrite(structural, pb) or self.padding_rule(structural, pa, pb)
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
                    self.differ(where, "added in B", "absent", _show(_values(pb)))
                else:
                    self.report.rewrites.append(f"{where} added ({explanation})")

    def padding_rule(self, key: str, pa: Parameter, pb: Parameter) -> Optional[str]:
        if key not in ("ANALOG:SCALE", "ANALOG:OFFSET") or pa.is_char or pb.is_char:
            return None
        ga, gb = self.a.geometry, self.b.geometry
        if self.tolerance and ga and gb and ga.float_storage and not gb.float_storage:
            return "storage conversion"  # the analog values themselves are compared within the bound
        va, vb = pa.floats().reshape(-1), pb.floats().reshape(-1)
        fill = 1.0 if key == "ANALOG:SCALE" else 0.0
        if vb.size > va.size and np.array_equal(vb[:va.size], va) and np.all(vb[va.size:] == fill):
            return "analog array padding"
        return None

    def addition_rule(self, pkey, pb: Parameter) -> Optional[str]:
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
        if a.frame_count != b.frame_count or a.point_count != b.point_count:
            return  # reported as a structural difference
        if self._same_data_bytes():
            return
        valid_a, valid_b = a.points[..., 3] >= 0, b.points[..., 3] >= 0
        compared = valid_a & valid_b if self.tolerance else np.ones_like(valid_a)
        self._compare(np.where(compared[..., None], a.points[..., :3], 0),
                      np.where(compared[..., None], b.points[..., :3], 0), "points", ("x", "y", "z"))
        residual_a = np.where(valid_a, a.decoded_points.word4.astype(np.int32) & 0xFF, -1)
        residual_b = np.where(valid_b, b.decoded_points.word4.astype(np.int32) & 0xFF, -1)
        for name, va, vb in (("residual byte (-1 = invalid)", residual_a, residual_b),
                             ("camera mask", a.camera_masks, b.camera_masks)):
            if not np.array_equal(va, vb):
                frame, point = np.argwhere(va != vb)[0]
                self.differ(f"{name}[frame {frame}, point {point}]", "value", int(va[frame, point]),
                            int(vb[frame, point]))
        if a.analog.shape == b.analog.shape:
            self._compare(a.analog, b.analog, "analog", None)

    def _same_data_bytes(self) -> bool:
        ga, gb = self.a.geometry, self.b.geometry
        if ga is None or gb is None or self.a.processor is not self.b.processor:
            return ga is None and gb is None
        return (ga.frame_size, ga.frames, ga.float_storage) == (gb.frame_size, gb.frames, gb.float_storage) and \
            self.a.buffer[ga.start:ga.end] == self.b.buffer[gb.start:gb.end] and \
            np.array_equal(self.a.calibration.offsets, self.b.calibration.offsets) and \
            np.array_equal(self.a.calibration.scales * self.a.calibration.gen_scale,
                           self.b.calibration.scales * self.b.calibration.gen_scale)

    def _compare(self, va: np.ndarray, vb: np.ndarray, name: str, axes) -> None:
        if va.shape != vb.shape:
            self.differ(name, "shape", va.shape, vb.shape)
            return
        if self.tolerance:
            bad = ~(np.isclose(va, vb, rtol=0, atol=self.tolerance) | (np.isnan(va) & np.isnan(vb)))
        else:
            bad = ~((va == vb) | (np.isnan(va) & np.isnan(vb)))
        if not bad.any():
            return
        for index in np.argwhere(bad)[:MAX_LISTED]:
            if axes:
                where = f"{name}[frame {index[0]}, point {index[1]}, {axes[index[2]]}]"
            else:
                where = f"{name}[sample {index[0]}, channel {index[1]}]"
            self.differ(where, "value", float(va[tuple(index)]), float(vb[tuple(index)]))
        if bad.sum() > MAX_LISTED:
            self.differ(name, "values", f"{int(bad.sum())} differ", "")

    # byte accounting ----------------------------------------------------------------------------
    def bytes(self) -> None:
        b_records = {id(pa.record): self.b_params.get(pkey) for pkey, pa in self.a_params.items()}
        for gkey, group_a in self.a_groups.items():
            group_b = self.b_groups.get(gkey)
            if group_a.record is not None:
                b_records[id(group_a.record)] = group_b
        salvaged = b"".join(bytes(p.record.data) for p in self.b_params.values()
                            if p.group.name == SALVAGE_GROUP)
        b_tail = b"".join(bytes(s.raw) for s in self.b.spans if s.kind == SpanKind.TAIL)
        same_layout = self.a.size == self.b.size
        for span in self.a.spans:
            label = span.describe()
            if same_layout and span.raw == self.b.buffer[span.offset:span.end]:
                self.account(span.offset, span.length, KEPT, label)  # same bytes at the same place
            elif span.kind == SpanKind.HEADER:
                self.account_header(span)
            elif span.kind == SpanKind.PARAMETER_HEADER:
                same = bytes(span.raw) == bytes(self.b.buffer[self.b.parameter_offset:self.b.parameter_offset + 4])
                self.account(span.offset, span.length, KEPT if same else REWRITTEN, label,
                             "" if same else "parameter header recomputed")
            elif isinstance(span, (GroupRecord, ParameterRecord)):
                self.account_record(span, b_records.get(id(span)), label)
            elif span.kind == SpanKind.GAP:
                if span.reason == GapReason.UNPARSED:
                    kept = span.to_bytes() in salvaged
                    self.account(span.offset, span.length, KEPT if kept else LOST, label)
                else:
                    self.account(span.offset, span.length, DISCARDED, label, zero=not any(span.raw))
            elif span.kind == SpanKind.DATA:
                self.account(span.offset, span.length, self.data_class(), label)
            elif span.kind == SpanKind.TAIL:
                self.account(span.offset, span.length, KEPT if span.to_bytes() in b_tail else LOST, label)
        if any(d.where.startswith(("points", "analog", "camera")) or d.where == "structure"
               for d in self.report.differences):
            for r in self.report.ranges:
                if r.span.startswith(SpanKind.DATA):
                    r.klass = LOST

    def data_class(self) -> str:
        ga, gb = self.a.geometry, self.b.geometry
        if ga and gb and self.a.buffer[ga.start:ga.end] == self.b.buffer[gb.start:gb.end]:
            return KEPT
        return REENCODED

    def account_header(self, span) -> None:
        a, b = self.a.header, self.b.header
        for spec in FIELDS:
            same_bytes = bytes(a.raw[spec.offset:spec.offset + spec.size]) == \
                bytes(b.raw[spec.offset:spec.offset + spec.size])
            label = f"header {spec.name}"
            if same_bytes:
                klass, rule = KEPT, ""
            elif _same_header_value(a.values[spec.name], b.values[spec.name]):
                klass, rule = REENCODED, ""
            elif spec.name in STRUCTURAL_HEADER:
                klass, rule = REWRITTEN, "header sync"
            elif spec.name in LABEL_RANGE:
                klass, rule = REWRITTEN, "label/range words zeroed"
            elif spec.name in EVENT_FIELDS and spec.name != "event_label_key":
                klass, rule = self._events_class(spec.name), ""
            else:
                klass, rule = LOST, ""
                self.differ(label, "bytes", a.raw[spec.offset:spec.offset + spec.size],
                            b.raw[spec.offset:spec.offset + spec.size])
            self.account(spec.offset, spec.size, klass, label, rule)

    def _events_class(self, name: str) -> str:
        """Event slots beyond the event count carry nothing; used slots were compared above."""
        return REENCODED if not any(d.where.startswith("header event") for d in self.report.differences) else LOST

    def account_record(self, record, counterpart, label: str) -> None:
        if counterpart is None:
            self.account(record.offset, record.length, LOST, label)
            return
        rb = counterpart.record
        if rb is None:  # an orphan group got a record in B: nothing of A to account here
            return
        name_end = record.next_field_offset
        self.account(record.offset, 1, KEPT, label)
        self.account(record.offset + 1, 1, KEPT if record.group_id == rb.group_id else REWRITTEN, label,
                     "" if record.group_id == rb.group_id else "ID renumbering")
        self.account(record.offset + 2, name_end - record.offset - 2, KEPT, label)
        same_next = bytes(record.raw[name_end - record.offset:name_end - record.offset + 2]) == \
            bytes(rb.raw[rb.next_field_offset - rb.offset:rb.next_field_offset - rb.offset + 2])
        self.account(name_end, 2, KEPT if same_next else REWRITTEN, label, "" if same_next else "pointer recomputation")
        if isinstance(record, ParameterRecord):
            rule = self.rewritten.get(id(record), "")
            same_head = (record.type_code, record.dimensions) == (rb.type_code, rb.dimensions)
            self.account(name_end + 2, record.data_offset - (name_end + 2),
                         KEPT if same_head else (REWRITTEN if rule else LOST), label, "" if same_head else rule)
            if id(record) in self.different:
                klass = LOST
            elif bytes(record.data) == bytes(rb.data):
                klass = KEPT
            else:
                klass = REWRITTEN if rule else REENCODED
            self.account(record.data_offset, len(record.data), klass, label, rule if klass == REWRITTEN else "")
            body = record.data_offset + len(record.data)
        else:
            body = name_end + 2
        self.account(body, record.end - body, KEPT, label)

    def run(self) -> DiffReport:
        self.structure()
        self.parameters()
        self.data()
        self.bytes()
        return self.report


def diff(a: Union[Source, C3DFile], b: Union[Source, C3DFile], tolerance: float = 0.0) -> DiffReport:
    """Compare A (the original) with B (a rewrite of it); see the module docstring."""
    return _Diff(_load(a), _load(b), tolerance).run()
