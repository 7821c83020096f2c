"""Canonical writer (repair, convert): what it rewrites, each change a finding of its own.

The canonical writer writes one deterministic layout for any file the reader understood.

The canonical form (documented in CANONICAL.md, a promise to users):

* header at block 1, parameter section at block 2 (``01 50 nblocks processor``), data
  right after it, the last block zero-padded;
* groups in order of first appearance (of the group record, or of the first parameter
  when the group record is missing), each followed by its parameters in source order;
* group IDs 1..N in that order (``ids="sequential"``) or fixed IDs for the common groups
  (``ids="standard"``), every parameter carrying its group's ID;
* every next-offset exact, the last record's 0, then zero fill;
* names, lock flags, types, dimensions, descriptions and value bytes copied verbatim,
  except where a processor conversion re-encodes numbers or a named rule rewrites a value
  (header sync, added required parameters) — each such change is a finding;
* header words derived from the reconciled model, reserved words and events copied;
* frames copied verbatim (or re-encoded for another processor), bytes after the data kept.

Canonical output is idempotent: writing the canonical form of a canonical file gives the
same bytes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .codecs import Codec, NotRepresentable, Processor, codec, transcode_reals
from .datasection import BLOCK, Word4Kind, round_up_to_block
from .findings import Finding, Severity
from .header import HEADER_SIZE
from .layout import GapReason, SpanKind
from .model import C3DFile
from .parameters import Group, Parameter, name_key
from .records import TYPE_BYTE, TYPE_CHAR, TYPE_FLOAT, TYPE_INT16, TYPE_NAMES, GroupRecord, ParameterRecord
from .rules.base import Rule
from .storage import ConvertedFrames, StorageError, convert_frames

IDS_SEQUENTIAL, IDS_STANDARD = "sequential", "standard"
STORAGE_FLOAT, STORAGE_INT = "float", "int"
STANDARD_IDS = {
    "POINT": 1,
    "ANALOG": 2,
    "FORCE_PLATFORM": 3,
    "TRIAL": 4,
    "EVENT": 5,
    "EVENT_CONTEXT": 6,
    "SUBJECTS": 7,
    "MANUFACTURER": 8,
    "PROCESSING": 9,
    "ANALYSIS": 10,
    "ROTATION": 11,
    "SEG": 12,
    "FPLOC": 13,
    "SUBJECT": 14,
}
SALVAGE_GROUP = "C3DFIX_SALVAGE"

ID_RENUMBERED = Rule(
    "ID_RENUMBERED",
    Severity.INFO,
    "group IDs were renumbered",
    "canonical ID order",
    "every parameter carries its group's new ID",
)
GROUP_RECORD_ADDED = Rule(
    "GROUP_RECORD_ADDED",
    Severity.WARNING,
    "a group record was written for orphan parameters",
    "parameters without a group record",
    "group ORPHANS_ID<n> added",
)
HEADER_SYNCED = Rule(
    "HEADER_SYNCED",
    Severity.INFO,
    "a header word was rewritten from the reconciled model",
    "header and model disagree",
    "header word rewritten",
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
    "a required parameter was added (seed notes 12, 17)",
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
    f"stored in {SALVAGE_GROUP}:BYTES_<offset>",
)
GAP_DROPPED = Rule(
    "GAP_DROPPED",
    Severity.INFO,
    "padding, slack or spare blocks were not copied",
    "gap bytes that carry no information",
    "dropped; the diff lists them",
)
LABEL_RANGE_ZEROED = Rule(
    "LABEL_RANGE_ZEROED",
    Severity.INFO,
    "header words 148-149 zeroed (the legacy label/range section is not carried along, spec C9)",
    "words 148-149 non-zero",
    "zeroed",
)
STORAGE_CONVERTED = Rule(
    "STORAGE_CONVERTED",
    Severity.INFO,
    "frames converted between integer and float storage",
    "convert --storage",
    "coordinates and analog re-quantised; the largest error is reported",
)
RULES = (
    STORAGE_CONVERTED,
    ID_RENUMBERED,
    GROUP_RECORD_ADDED,
    HEADER_SYNCED,
    PARAMETER_SYNCED,
    PARAMETER_ADDED,
    PARAMETER_NOT_ADDED,
    PARAMETER_PADDED,
    GAP_SALVAGED,
    GAP_DROPPED,
    LABEL_RANGE_ZEROED,
)


class CanonicalError(ValueError):
    """The file cannot be written in the requested form (e.g. a NaN in a DEC file)."""


@dataclass
class CanonicalResult:
    data: bytes
    findings: list[Finding] = field(default_factory=list)
    coordinate_error: float = 0.0  # largest quantisation error of a storage conversion
    analog_error: float = 0.0


# --- values ---------------------------------------------------------------------------------


def convert_values(data: bytes, type_code: int, source: Codec, target: Codec) -> bytes:
    """Parameter value bytes re-encoded for another processor (chars and bytes unchanged)."""
    if source.processor is target.processor or type_code in (TYPE_CHAR, TYPE_BYTE) or not data:
        return bytes(data)
    try:
        if type_code == TYPE_INT16:
            return target.encode_int16(source.uint16(data))
        return transcode_reals(data, source, target)
    except NotRepresentable as error:
        raise CanonicalError(f"cannot store a value as {target.processor.label}: {error}") from error


def _encode(values: Sequence, type_code: int, target: Codec) -> bytes:
    if type_code == TYPE_INT16:
        return target.encode_int16(values)
    if type_code == TYPE_FLOAT:
        return target.encode_float32(values)
    if type_code == TYPE_BYTE:
        return (np.asarray(values, dtype=np.int64) & 0xFF).astype(np.uint8).tobytes()
    raise ValueError("characters are not encoded here")


@dataclass
class _Record:
    """A record on its way out: its fields, the value bytes in the target format."""

    group: str
    name: bytes
    name_length: int
    type_code: int | None  # None for a group record
    dimensions: tuple[int, ...]
    data: bytes
    description: bytes
    source_offset: int = 0  # where the value came from in the source (0 for added records)

    def compile(self, group_id: int, target: Codec, last: bool) -> bytes:
        if self.type_code is None:
            record = GroupRecord(
                offset=0,
                raw=memoryview(b""),
                name_length=self.name_length,
                group_id=-group_id,
                name=self.name,
                next_field_offset=0,
                next_offset=0,
                description_length=None,
                description=self.description,
            )
        else:
            record = ParameterRecord(
                offset=0,
                raw=memoryview(b""),
                name_length=self.name_length,
                group_id=group_id,
                name=self.name,
                next_field_offset=0,
                next_offset=0,
                description_length=None,
                description=self.description,
                type_code=self.type_code,
                dimensions=self.dimensions,
                data_offset=0,
                data=memoryview(self.data),
            )
        return record.compile(target, next_offset=0 if last else None)


def _from_parameter(parameter: Parameter, group: str, target: Codec) -> _Record:
    record = parameter.record
    return _Record(
        group,
        record.name,
        record.name_length,
        record.type_code,
        record.dimensions,
        convert_values(record.data, record.type_code, parameter.codec, target),
        record.description,
        record.data_offset,
    )


def _new_parameter(
    group: str,
    name: str,
    type_code: int,
    dimensions: tuple[int, ...],
    data: bytes,
    description: str,
    locked: bool = False,
) -> _Record:
    raw = name.encode("ascii")
    return _Record(
        group, raw, -len(raw) if locked else len(raw), type_code, dimensions, data, description.encode("ascii")
    )


# --- the writer -------------------------------------------------------------------------------


class _Writer:
    def __init__(self, c3d: C3DFile, processor: Processor | None, ids: str, storage: str | None):
        if ids not in (IDS_SEQUENTIAL, IDS_STANDARD):
            raise ValueError(f"ids must be {IDS_SEQUENTIAL!r} or {IDS_STANDARD!r}")
        if storage not in (None, STORAGE_FLOAT, STORAGE_INT):
            raise ValueError(f"storage must be {STORAGE_FLOAT!r} or {STORAGE_INT!r}")
        self.c3d = c3d
        self.target = codec(processor if processor is not None else c3d.processor)
        self.ids = ids
        self.findings: list[Finding] = []
        self.converted: ConvertedFrames | None = None
        source_float = bool(c3d.geometry and c3d.geometry.float_storage)
        if storage is not None and c3d.geometry is not None and (storage == STORAGE_FLOAT) != source_float:
            try:
                self.converted = convert_frames(c3d, self.target, storage == STORAGE_FLOAT)
            except (StorageError, NotRepresentable) as error:
                raise CanonicalError(str(error)) from error
            self.note(
                STORAGE_CONVERTED,
                c3d.geometry.start,
                f"{'integer' if source_float else 'float'} -> {storage} storage, scale "
                f"{self.converted.scale:g}; largest error: coordinates {self.converted.coordinate_error:g}, "
                f"analog {self.converted.analog_error:g}",
            )

    @property
    def scale(self) -> float:
        """The reconciled point scale (header and POINT:SCALE get the same one)."""
        if self.converted is not None:
            return self.converted.scale
        if self.c3d.geometry is not None:
            return self.c3d.geometry.scale
        return self.c3d.header.scale or -1.0

    def note(self, rule: Rule, offset: int, message: str, action: str = "") -> None:
        self.findings.append(rule.finding(offset, message, action))

    # groups and records ---------------------------------------------------------------------
    def ordered_groups(self) -> list[Group]:
        """Groups in order of first appearance of their group record or first parameter."""
        seen: dict[int, Group] = {}
        owner = {id(g.record): g for g in self.c3d.groups if g.record is not None}
        owner.update({id(p.record): p.group for p in self.c3d.parameters})
        for record in self.c3d.chain.records:
            group = owner[id(record)]
            seen.setdefault(id(group), group)
        return list(seen.values())

    def assign_ids(self, names: list[str]) -> list[int]:
        if len(names) > 127:
            raise CanonicalError(f"{len(names)} groups: a C3D file holds at most 127 (the ID is a signed byte)")
        if self.ids == IDS_SEQUENTIAL:
            return list(range(1, len(names) + 1))
        taken = {STANDARD_IDS[name_key(n)] for n in names if name_key(n) in STANDARD_IDS}
        assigned, used, spare = [], set(), (i for i in range(1, 128) if i not in taken)
        for name in names:
            fixed = STANDARD_IDS.get(name_key(name))
            if fixed is not None and fixed not in used:
                assigned.append(fixed)
            else:
                assigned.append(next(spare))
            used.add(assigned[-1])
        return assigned

    def group_records(self) -> list[tuple[str, list[_Record]]]:
        """(group name, [group record, parameter records...]) in canonical order."""
        out = []
        for group in self.ordered_groups():
            if group.record is None:
                name = f"ORPHANS_ID{group.id}"
                head = _Record(
                    name,
                    name.encode("ascii"),
                    len(name),
                    None,
                    (),
                    b"",
                    f"c3dfix: parameters whose group record (id {group.id}) was missing".encode(),
                )
                self.note(
                    GROUP_RECORD_ADDED,
                    min(p.record.offset for p in group.params),
                    f"{len(group.params)} parameters with id {group.id} had no group record",
                )
            else:
                record = group.record
                head = _Record(group.name, record.name, record.name_length, None, (), b"", record.description)
            out.append((head.group, [head] + [_from_parameter(p, head.group, self.target) for p in group.params]))
        return out

    # header sync ------------------------------------------------------------------------------
    def sync_parameters(self, groups: list[tuple[str, list[_Record]]], frames: int) -> None:
        """Make the structural parameters agree with the reconciled geometry, adding the
        required ones that are missing (with derived or null values)."""
        g = self.c3d.geometry
        points = g.point_count if g else 0
        channels = g.analog_channels if g else 0
        samples = g.samples_per_frame if g else 1
        rate = self.c3d.point_rate
        wanted = {
            ("POINT", "USED"): (TYPE_INT16, points),
            ("POINT", "SCALE"): (TYPE_FLOAT, self.scale),
            ("POINT", "RATE"): (TYPE_FLOAT, rate),
            ("POINT", "DATA_START"): (TYPE_INT16, 0),
            ("POINT", "FRAMES"): (TYPE_INT16, min(frames, 65535)),
            ("ANALOG", "USED"): (TYPE_INT16, channels),
            ("FORCE_PLATFORM", "USED"): (TYPE_INT16, 0),
        }
        if channels:
            wanted.update(
                {("ANALOG", "RATE"): (TYPE_FLOAT, rate * samples), ("ANALOG", "GEN_SCALE"): (TYPE_FLOAT, 1.0)}
            )
        for (group_name, name), (type_code, value) in wanted.items():
            records = self._group(groups, group_name)
            found = [r for r in records[1:] if name_key(r.name) == name]
            if found:
                for record in found:  # every copy of a repeated one: readers differ in which they use
                    self._sync_one(record, f"{group_name}:{name}", value)
                continue
            records.append(
                _new_parameter(
                    records[0].group,
                    name,
                    type_code,
                    (),
                    _encode([value], type_code, self.target),
                    "added by c3dfix",
                    locked=name != "USED" or group_name != "FORCE_PLATFORM",
                )
            )
            self.note(PARAMETER_ADDED, 0, f"{group_name}:{name} was missing", f"added = {value:g}")
        if channels:
            rescaled = self.converted is not None and self.converted.analog_scales is not None
            self._ensure_array(groups, "ANALOG", "SCALE", TYPE_FLOAT, channels, 1.0, needed=rescaled)
            self._ensure_array(groups, "ANALOG", "OFFSET", TYPE_INT16, channels, 0, needed=rescaled)
            if rescaled:
                self._set_array(groups, "ANALOG", "SCALE", self.converted.analog_scales)
                self._set_array(groups, "ANALOG", "OFFSET", self.converted.analog_offsets)
        self._ensure_labels(groups, "POINT", points)
        self._ensure_labels(groups, "ANALOG", channels)

    def _family(self, records: list[_Record], base: str) -> list[_Record]:
        """``base``, ``base2``, ... of one group in suffix order (spec §6.3)."""
        parts = {name_key(r.name): r for r in records[1:]}
        family = [parts[base]] if base in parts else []
        for suffix in range(2, 100):
            if f"{base}{suffix}" not in parts:
                break
            family.append(parts[f"{base}{suffix}"])
        return family

    def _ensure_array(
        self, groups, group_name: str, base: str, type_code: int, count: int, fill: float, needed: bool = False
    ) -> None:
        """Pad (or create) a per-channel array family to ``count`` entries, 255 per part (V-08).
        ``needed``: the values will be rewritten (storage conversion), so create it whatever the count."""
        records = self._group(groups, group_name)
        family = self._family(records, base)
        if any(r.type_code == TYPE_CHAR or len(r.dimensions) > 1 for r in family):
            return
        values = np.concatenate([self._decode(r) for r in family]) if family else np.array([])
        if values.size >= count:
            return
        if not family and count > 255 and not needed:
            # the defaults (1.0, 0) are what every reader assumes anyway, and readers disagree on
            # overflow families (py-c3d reads only the first part): adding them would only hurt
            self.note(
                PARAMETER_NOT_ADDED,
                0,
                f"{group_name}:{base} missing for {count} channels",
                f"not added: every reader uses {fill:g}",
            )
            return
        present = values.size
        values = np.concatenate([values, np.full(count - values.size, float(fill))])
        stored = family[0].type_code if family else type_code
        for index, start in enumerate(range(0, count, 255)):
            part = values[start : start + 255]
            data = _encode(part.astype(np.int64) if stored != TYPE_FLOAT else part, stored, self.target)
            if index < len(family):
                family[index].data, family[index].dimensions = data, (part.size,)
            else:
                records.append(
                    _new_parameter(
                        records[0].group,
                        base + (str(index + 1) if index else ""),
                        stored,
                        (part.size,),
                        data,
                        "added by c3dfix",
                    )
                )
        self.note(
            PARAMETER_PADDED if family else PARAMETER_ADDED,
            0,
            f"{group_name}:{base} {present} -> {count} entries",
            f"filled with {fill:g}",
        )

    def _set_array(self, groups, group_name: str, base: str, values: np.ndarray) -> None:
        """Overwrite a 1-D per-channel family (already padded to ``values.size``) in place."""
        start = 0
        for record in self._family(self._group(groups, group_name), base):
            count = record.dimensions[0] if record.dimensions else 1
            part = values[start : start + count]
            record.data = _encode(
                part if record.type_code == TYPE_FLOAT else np.rint(part).astype(np.int64),
                record.type_code,
                self.target,
            )
            start += count
        self.note(PARAMETER_SYNCED, 0, f"{group_name}:{base} rewritten for integer storage")

    def _ensure_labels(self, groups, group_name: str, count: int) -> None:
        """Add blank LABELS (seed note 17: spaces) when a group has none at all."""
        records = self._group(groups, group_name)
        if self._family(records, "LABELS"):
            return
        for index, start in enumerate(range(0, max(count, 1), 255)):
            part = min(255, count - start) if count else 0
            records.append(
                _new_parameter(
                    records[0].group,
                    "LABELS" + (str(index + 1) if index else ""),
                    TYPE_CHAR,
                    (4, part),
                    b" " * (4 * part),
                    "added by c3dfix",
                )
            )
        self.note(PARAMETER_ADDED, 0, f"{group_name}:LABELS was missing", f"added {count} blank labels")

    def _group(self, groups: list[tuple[str, list[_Record]]], name: str) -> list[_Record]:
        for group_name, records in groups:
            if name_key(group_name) == name:
                return records
        head = _Record(name, name.encode("ascii"), len(name), None, (), b"", b"added by c3dfix")
        groups.append((name, [head]))
        return groups[-1][1]

    def _sync_one(self, record: _Record, key: str, want: float) -> None:
        if key in ("POINT:RATE", "ANALOG:RATE", "ANALOG:GEN_SCALE", "FORCE_PLATFORM:USED", "POINT:DATA_START"):
            return  # the reconciled values come from these parameters (DATA_START: set_data_start)
        if record.type_code == TYPE_CHAR or not record.data:
            return
        current = self._decode(record)
        if np.float32(current[0]) == np.float32(want):
            return
        if key == "POINT:FRAMES" and want == 65535 and current[0] in (65535, -1):
            return
        new = current.copy()
        new[0] = want
        if record.type_code == TYPE_BYTE:
            record.type_code = TYPE_INT16  # the header copy is an integer that may not fit a byte
        record.data = _encode(
            new if record.type_code == TYPE_FLOAT else new.astype(np.int64), record.type_code, self.target
        )
        self.note(PARAMETER_SYNCED, record.source_offset, f"{key} {current[0]:g} -> {want:g}")

    def _decode(self, record: _Record) -> np.ndarray:
        if record.type_code == TYPE_INT16:
            return self.target.uint16(record.data).astype(np.float64)
        if record.type_code == TYPE_FLOAT:
            return self.target.float64(record.data)
        return np.frombuffer(record.data, dtype=np.uint8).astype(np.float64)

    # salvage ------------------------------------------------------------------------------------
    def salvage(self, groups: list[tuple[str, list[_Record]]]) -> None:
        """Unparsed bytes of the parameter section carry information: keep them, as byte
        arrays in a group of their own, instead of dropping them."""
        for span in self.c3d.spans:
            if span.kind == SpanKind.GAP and span.reason == GapReason.UNPARSED:
                chunk = span.to_bytes()
                records = self._group(groups, SALVAGE_GROUP)
                for start in range(0, len(chunk), 255 * 255):
                    piece = chunk[start : start + 255 * 255]
                    rows = -(-len(piece) // 255)
                    dims = (255, rows) if rows > 1 else (len(piece),)
                    records.append(
                        _new_parameter(
                            SALVAGE_GROUP,
                            f"BYTES_{span.offset + start}",
                            TYPE_BYTE,
                            dims,
                            piece.ljust(int(np.prod(dims)), b"\0"),
                            f"{len(piece)} unparsed bytes from offset {span.offset + start}",
                        )
                    )
                self.note(GAP_SALVAGED, span.offset, f"{span.length} unparsed bytes at {span.offset}")
            elif span.kind == SpanKind.GAP and any(span.raw):
                self.note(GAP_DROPPED, span.offset, f"{span.length} bytes of {span.reason} (not all zero)")

    # assembly -------------------------------------------------------------------------------------
    def parameter_section(self, groups: list[tuple[str, list[_Record]]], ids: list[int]) -> bytes:
        flat = [(gid, r) for gid, (_, records) in zip(ids, groups) for r in records]
        body = b"".join(r.compile(gid, self.target, last=i == len(flat) - 1) for i, (gid, r) in enumerate(flat))
        blocks = -(-(4 + len(body) + 1) // BLOCK)
        if blocks > 255:
            raise CanonicalError(f"the parameter section needs {blocks} blocks (at most 255)")
        section = bytes([1, 0x50, blocks, self.target.processor.value]) + body
        return section.ljust(blocks * BLOCK, b"\0")

    def set_data_start(self, groups: list[tuple[str, list[_Record]]], block: int) -> None:
        """Every POINT:DATA_START record (a repeated one too: readers differ in which they use)
        holds the data block, as int16 (C8); an empty one becomes a scalar."""
        for record in (r for r in self._group(groups, "POINT")[1:] if name_key(r.name) == "DATA_START"):
            current = self._decode(record)
            if not current.size:
                record.dimensions, current = (), np.array([0.0])
                self.note(PARAMETER_SYNCED, record.source_offset, "POINT:DATA_START had no value: now a scalar")
            values = current.copy()
            if record.source_offset and (record.type_code != TYPE_INT16 or values[0] != block):
                self.note(
                    PARAMETER_SYNCED,
                    record.source_offset,
                    f"POINT:DATA_START {values[0]:g} ({TYPE_NAMES[record.type_code]}) -> {block} (int16)",
                )
            record.type_code = TYPE_INT16
            values[0] = block
            record.data = _encode(values.astype(np.int64), TYPE_INT16, self.target)

    def frames(self) -> bytes:
        if self.converted is not None:
            return self.converted.data
        g = self.c3d.geometry
        if g is None or g.frames == 0 or g.frame_size == 0:
            return b""
        raw = self.c3d.buffer[g.start : g.end]
        source = self.c3d.codec
        if source.processor is self.target.processor:
            return bytes(raw)
        words = g.frame_size // g.word_size
        if not g.float_storage:
            values = source.strided(raw, 0, g.frames, g.frame_size, words, "uint16")
            return self.target.encode_int16(values)
        return self._convert_float_frames(raw, g, words)

    def _convert_float_frames(self, raw, g, words: int) -> bytes:
        source = self.c3d.codec
        halves = self.c3d.decoded_points.word4_kind == Word4Kind.HALVES if g.point_count else None
        cells = np.argwhere(halves) if halves is not None else np.empty((0, 2), dtype=int)
        columns = cells[:, 1] * 4 + 3
        region = np.frombuffer(raw, np.uint8).reshape(g.frames, words, 4).copy()
        region[cells[:, 0], columns] = 0  # not a real: converted below as two int16
        try:
            out = bytearray(transcode_reals(region.tobytes(), source, self.target))
        except NotRepresentable as error:
            raise CanonicalError(f"frame data cannot be stored as {self.target.processor.label}: {error}") from error
        if len(cells):
            # word 4 written as two int16 halves (D-06) is converted as two int16, not as a real
            half_values = source.strided(raw, 0, g.frames, g.frame_size, 2 * words, "uint16")
            for frame, column in zip(cells[:, 0], columns):
                at = int(frame) * g.frame_size + int(column) * 4
                out[at : at + 4] = self.target.encode_int16(half_values[frame, 2 * column : 2 * column + 2])
        return bytes(out)

    def add_long_frame_count(self, groups: list[tuple[str, list[_Record]]], frames: int) -> None:
        """Above 65535 frames POINT:FRAMES holds 65535; if nothing else holds the count, add
        POINT:LONG_FRAMES (spec C12)."""
        if (
            frames <= 65535
            or self.c3d.get("POINT:LONG_FRAMES") is not None
            or self.c3d.get("TRIAL:ACTUAL_END_FIELD") is not None
        ):
            return
        self._group(groups, "POINT").append(
            _new_parameter(
                "POINT",
                "LONG_FRAMES",
                TYPE_FLOAT,
                (),
                self.target.encode_float32(frames),
                "Number of frames beyond 65535",
            )
        )
        self.note(PARAMETER_ADDED, 0, f"POINT:LONG_FRAMES = {frames}")

    def tail_spans(self) -> list:
        """Bytes after the data (a partial frame, a ROTATION block, trailing data) are kept."""
        return [span for span in self.c3d.spans if span.kind == SpanKind.TAIL]

    def place_tail(self, body: bytes, groups: list[tuple[str, list[_Record]]], ids: list[int]) -> tuple[bytes, bytes]:
        """Append the tail at the same offset modulo 512 as in the source, so block pointers
        into it (ROTATION:DATA_START) move by whole blocks; returns (body, section)."""
        tail = self.tail_spans()
        section = self.parameter_section(groups, ids)
        if not tail:
            return body, section
        start = tail[0].offset
        at = round_up_to_block(len(body)) + start % BLOCK
        moved_blocks = (at - start) // BLOCK
        rotation = (
            next((r for r in self._group(groups, "ROTATION")[1:] if name_key(r.name) == "DATA_START"), None)
            if any(name_key(n) == "ROTATION" for n, _ in groups)
            else None
        )
        if rotation is not None and moved_blocks and rotation.type_code == TYPE_INT16:
            block = self._decode(rotation)
            if block.size and (block[0] - 1) * BLOCK >= start:
                block[0] += moved_blocks
                rotation.data = _encode(block.astype(np.int64), TYPE_INT16, self.target)
                self.note(PARAMETER_SYNCED, 0, f"ROTATION:DATA_START moved by {moved_blocks} blocks")
                section = self.parameter_section(groups, ids)
        tail_bytes = self.convert_rotation(b"".join(span.to_bytes() for span in tail), start)
        return body.ljust(at, b"\0") + tail_bytes, section

    def convert_rotation(self, tail: bytes, start: int) -> bytes:
        """The ROTATION block (reals) in the target's format; other tail bytes carry no known
        structure and are copied as they are."""
        region = self.c3d.rotation_region
        if self.c3d.processor is self.target.processor or region is None or region[0] < start:
            return tail
        begin, length = region[0] - start, region[1]
        try:
            converted = transcode_reals(tail[begin : begin + length], self.c3d.codec, self.target)
        except NotRepresentable as error:
            raise CanonicalError(f"ROTATION data cannot be stored as {self.target.processor.label}: {error}") from error
        self.note(PARAMETER_SYNCED, region[0], f"ROTATION block of {length} bytes converted")
        return tail[:begin] + converted + tail[begin + length :]

    def rate_ratio(self) -> int:
        """Header word 10 of a file without analog channels: ANALOG:RATE / POINT:RATE when that
        is a whole number (readers check it, C9), else the word as it was."""
        analog_rate = self.c3d.first_value("ANALOG:RATE")
        point_rate = self.c3d.point_rate
        if analog_rate and point_rate and np.isfinite(analog_rate / point_rate):
            ratio = analog_rate / point_rate
            if ratio == int(ratio) and 1 <= ratio <= 65535:
                return int(ratio)
        return self.c3d.header.analog_samples_per_frame

    def header(self, frames: int, data_block: int) -> bytes:
        h = self.c3d.header
        g = self.c3d.geometry
        first = h.first_frame if h.first_frame else 1
        changes = {
            "parameter_block": 2,
            "key": 0x50,
            "point_count": g.point_count if g else 0,
            "analog_per_frame": g.analog_channels * g.samples_per_frame if g else 0,
            "first_frame": min(first, 65535),
            "last_frame": min(first + frames - 1, 65535) if frames else 0,
            "scale": self.scale,
            "data_start": data_block,
            "analog_samples_per_frame": g.samples_per_frame if g and g.analog_channels else self.rate_ratio(),
            "frame_rate": self.c3d.point_rate,
        }
        if frames > 65535 and first + frames - 1 > 65535:
            changes["first_frame"], changes["last_frame"] = 1, 65535
        for name, value in changes.items():
            if h.values[name] != value and not (isinstance(value, float) and np.isclose(h.values[name], value)):
                self.note(HEADER_SYNCED, 0, f"header {name} {h.values[name]} -> {value}")
        if h.label_range_key or h.label_range_block:
            self.note(LABEL_RANGE_ZEROED, 294, f"words 148-149 = {h.label_range_key}, {h.label_range_block}")
            changes.update(label_range_key=0, label_range_block=0)
        try:
            return h.compile(self.target, **changes)
        except NotRepresentable as error:
            raise CanonicalError(
                f"a header value cannot be stored as {self.target.processor.label}: {error}"
            ) from error

    def write(self) -> CanonicalResult:
        frames = self.c3d.frame_count
        groups = self.group_records()
        self.sync_parameters(groups, frames)
        self.salvage(groups)
        self.add_long_frame_count(groups, frames)
        ids = self.assign_ids([name for name, _ in groups])
        old = [g.id for g in self.ordered_groups()]
        if ids[: len(old)] != old:
            self.note(ID_RENUMBERED, self.c3d.parameter_offset, f"group IDs {old} -> {ids[: len(old)]}")
        data_block = 2 + len(self.parameter_section(groups, ids)) // BLOCK
        self.set_data_start(groups, data_block)  # same size: the value changes, not the record
        section = self.parameter_section(groups, ids)
        header = self.header(frames, data_block)
        frames_bytes = self.frames()
        end = HEADER_SIZE + len(section) + len(frames_bytes)
        tail, section = self.place_tail(bytes(end), groups, ids)
        body = header + section + frames_bytes + tail[end:]
        return CanonicalResult(body.ljust(round_up_to_block(len(body)), b"\0"), self.findings)


def canonical(
    c3d: C3DFile,
    processor: Processor | None = Processor.INTEL,
    ids: str = IDS_SEQUENTIAL,
    storage: str | None = None,
) -> CanonicalResult:
    """The canonical bytes of ``c3d`` and the findings that say what was rewritten.
    ``processor=None`` keeps the source processor; ``storage`` ("float" or "int") converts
    the frames, otherwise they keep their storage."""
    writer = _Writer(c3d, processor, ids, storage)
    try:
        result = writer.write()
    except NotRepresentable as error:  # a value derived while syncing (e.g. a rate) that cannot be stored
        raise CanonicalError(str(error)) from error
    if writer.converted is not None:
        result.coordinate_error = writer.converted.coordinate_error
        result.analog_error = writer.converted.analog_error
    return result
