"""What an edit works on, for the writer and the diff alike.

:class:`EditPlan` is the output's parameter section (a :class:`~c3dfix.rewrites.Plan`: the
canonical form's, with its rewrites applied, or the source's own records for ``--keep-layout``),
the header words the edits change, which frames and data columns are kept
(:class:`Selection`), and what was changed, said for people (:class:`Change`).  The edit
objects change its records and mark each one they change (``plan.mark``), so the diff, which
builds the same plan by replaying the recorded operations, knows who wrote every byte.

The helpers below read and write the entries of char arrays (labels, lists of labels) and the
per-item entries of any array, in the record's own format.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..datasection import DataGeometry
from ..derivations import PROVENANCE_GROUP, SALVAGE_GROUP
from ..editable import EditableGroup, EditableRecord
from ..findings import Rule
from ..parameters import name_key
from ..records import TYPE_CHAR, GroupRecord, ParameterRecord
from ..rewrites import HEADER, LABEL_RANGE, Plan, SectionRewrite
from .operations import Layout, Operation
from .rules import Refused

if TYPE_CHECKING:
    from ..model import C3DFile

# c3dfix's groups, never edited (the compat layer's group named as compat/profiles.py does: the
# compat package imports the diff, which imports this package)
OWN_GROUPS = frozenset({PROVENANCE_GROUP, SALVAGE_GROUP, "C3DFIX_COMPAT"})


@dataclass(frozen=True)
class Change:
    """One change an edit made, for people: its code, where, what was there and what is now."""

    code: str
    where: str
    before: str
    after: str

    def line(self) -> str:
        return f"{self.code} {self.where}: {self.before} -> {self.after}"


@dataclass
class Selection:
    """The frames and data columns of the source the output keeps, in order: frames
    ``first .. first + frames - 1`` (indices into the source's frames), the points and analog
    channels at ``points`` and ``channels`` (the source's indices)."""

    first: int
    frames: int
    points: list[int]
    channels: list[int]
    source_frames: int
    source_points: int
    source_channels: int

    @classmethod
    def of(cls, c3d: C3DFile) -> Selection:
        return cls(
            0,
            c3d.frame_count,
            list(range(c3d.point_count)),
            list(range(c3d.analog_channels)),
            c3d.frame_count,
            c3d.point_count,
            c3d.analog_channels,
        )

    @property
    def frames_whole(self) -> bool:
        return self.first == 0 and self.frames == self.source_frames

    @property
    def columns_whole(self) -> bool:
        return len(self.points) == self.source_points and len(self.channels) == self.source_channels

    @property
    def whole(self) -> bool:
        return self.frames_whole and self.columns_whole

    def word_columns(self, g: DataGeometry) -> np.ndarray:
        """The source's frame words the output keeps, in the output's order: four per point,
        then for every sample of a frame the kept channels."""
        points = (4 * np.asarray(self.points, dtype=np.intp)[:, None] + np.arange(4)).reshape(-1)
        samples = np.arange(g.samples_per_frame, dtype=np.intp)[:, None] * g.analog_channels
        analog = (g.point_words + samples + np.asarray(self.channels, dtype=np.intp)).reshape(-1)
        return np.concatenate([points, analog]).astype(np.intp)

    def geometry(self, g: DataGeometry, start: int, file_size: int) -> DataGeometry:
        """The output's frames: kept frames and columns, from byte ``start``."""
        return DataGeometry(
            start=start,
            point_count=len(self.points),
            analog_channels=len(self.channels),
            samples_per_frame=g.samples_per_frame,
            float_storage=g.float_storage,
            scale=g.scale,
            declared_frames=self.frames,
            file_size=file_size,
        )


def select_words(raw: bytes | memoryview, g: DataGeometry, columns: np.ndarray | None) -> bytes | memoryview:
    """The kept words of a block of frames ``g`` stored as ``raw`` (all of its words)."""
    if columns is None:
        return raw
    words = np.frombuffer(raw, np.uint8).reshape(g.frames, g.frame_size // g.word_size, g.word_size)
    return np.ascontiguousarray(words[:, columns, :]).tobytes()


# --- char arrays and per-item arrays ---------------------------------------------------------------


def entry_count(record: EditableRecord) -> int:
    """Strings in a char array (one for 0 or 1 dimension), entries along the last dimension else."""
    dims = record.dimensions
    if record.type_code == TYPE_CHAR:
        return int(np.prod(dims[1:])) if len(dims) >= 2 else 1
    return dims[-1] if dims else 1


def entry_size(record: EditableRecord) -> int:
    """Bytes of one entry (see :func:`entry_count`)."""
    assert record.type_code is not None
    dims = record.dimensions
    if record.type_code == TYPE_CHAR:
        return dims[0] if len(dims) >= 2 else len(record.data)
    return abs(record.type_code) * (int(np.prod(dims[:-1])) if dims else 1)


def raw_entries(record: EditableRecord) -> list[bytes]:
    size, count = entry_size(record), entry_count(record)
    return [record.data[i * size : (i + 1) * size] for i in range(count)]


def texts(record: EditableRecord) -> list[str]:
    """The strings of a char array as the model shows them (trailing blanks and NULs dropped)."""
    return [raw.decode("latin-1").rstrip(" \0") for raw in raw_entries(record)]


def is_list(record: EditableRecord) -> bool:
    """A char array of strings (two dimensions: width, count)."""
    return record.type_code == TYPE_CHAR and len(record.dimensions) == 2


def set_texts(record: EditableRecord, values: Sequence[str], width: int | None = None) -> None:
    """Store ``values`` as the strings of a 2-D char array: each padded with blanks to the width,
    which is the record's own unless a value is longer (then the longest value's)."""
    encoded = [value.encode("latin-1") for value in values]
    need = max((len(raw) for raw in encoded), default=0)
    width = max(record.dimensions[0] if record.dimensions else 0, need) if width is None else width
    if need > width or width > 255:
        raise Refused(f"{record.name_text}: a string of {need} characters does not fit (at most 255)")
    record.data = b"".join(raw.ljust(width, b" ") for raw in encoded)
    record.dimensions = (width, len(encoded))


def set_raw_entries(record: EditableRecord, entries: Sequence[bytes]) -> None:
    """Store whole entries (each :func:`entry_size` bytes) along the last dimension."""
    dims = record.dimensions
    record.data = b"".join(entries)
    if record.type_code == TYPE_CHAR and len(dims) < 2:
        record.dimensions = (len(record.data),) if dims else ()
    else:
        record.dimensions = (*dims[:-1], len(entries)) if dims else (len(entries),)


def base_name(key: str) -> str:
    """The family a parameter belongs to: LABELS2 -> LABELS (format §6.3)."""
    return key.rstrip("0123456789") or key


# --- the plan of an edit ---------------------------------------------------------------------------


@dataclass
class EditPlan:
    """The output of an edit as it is being planned (see the module docstring)."""

    source: C3DFile
    plan: Plan
    layout: Layout
    base_header: dict[str, object]  # the header's values before the edits (canonical: the derived ones)
    header: dict[str, object] = field(default_factory=dict)  # words the edits change
    header_rules: dict[str, Rule] = field(default_factory=dict)  # and under which code
    selection: Selection = field(init=False)
    changes: list[Change] = field(default_factory=list)
    operations: list[Operation] = field(default_factory=list)  # the operations made, resolved
    inverse: list[Operation] | None = field(default_factory=list)  # None once one cannot be undone
    removed: list[EditableRecord] = field(default_factory=list)  # records an edit removed
    subject_names: list[str] = field(default_factory=list)  # anonymised names: never recorded, only checked
    origin: dict[int, GroupRecord | ParameterRecord] = field(default_factory=dict)  # id(record) -> the source's
    pseudonym_key: bytes | None = None  # generated pseudonyms (a batch shares one); never stored
    gap_bytes: dict[int, bytes] = field(default_factory=dict)  # kept layout: a gap's new bytes, by its offset

    def __post_init__(self) -> None:
        self.selection = Selection.of(self.source)
        for group, out in zip(self.source.groups_in_order, self.plan.section.groups):
            if group.record is not None:
                self.origin[id(out.head)] = group.record
            for parameter, record in zip(group.params, out.params):
                self.origin[id(record)] = parameter.record

    @classmethod
    def canonical(cls, source: C3DFile, plan: Plan) -> EditPlan:
        """On top of the canonical form: the plan with its rewrites; the header words it derives."""
        base = {**source.header.values, **HEADER.writes(source, plan.target)}
        base.update(LABEL_RANGE.apply(source, []))
        return cls(source, plan, Layout.CANONICAL, base)

    @classmethod
    def kept(cls, source: C3DFile, plan: Plan) -> EditPlan:
        """In the source's layout: the plan of its records as they are (no rewrite applied)."""
        return cls(source, plan, Layout.KEPT, dict(source.header.values))

    # the section ---------------------------------------------------------------------------------
    @property
    def section(self):
        return self.plan.section

    @property
    def codec(self):
        return self.plan.codec

    def groups(self, name: str) -> list[EditableGroup]:
        return [group for group in self.section.groups if group.key == name_key(name)]

    def group(self, name: str) -> EditableGroup | None:
        found = self.groups(name)
        return found[0] if found else None

    def find(self, key: str) -> EditableRecord | None:
        """GROUP:NAME as the model looks it up: the last record of that name in the group(s)."""
        group_name, _, name = key.partition(":")
        found = [record for group in self.groups(group_name) for record in group.find(name_key(name))]
        return found[-1] if found else None

    def family(self, group_name: str, base: str) -> list[EditableRecord]:
        group = self.group(group_name)
        return [] if group is None else group.family(base)

    def records(self) -> Iterator[tuple[EditableGroup, EditableRecord]]:
        for group in self.section.groups:
            for record in group.params:
                yield group, record

    def where(self, record: EditableRecord) -> str:
        """GROUP:NAME of a record of the section, for people."""
        for group, candidate in self.records():
            if candidate is record:
                return f"{group.name}:{record.name_text}"
        return record.name_text

    def mark(self, record: EditableRecord, edit: SectionRewrite) -> None:
        self.plan.mark(record, edit)

    def note(self, code: str, where: str, before: object, after: object) -> None:
        self.changes.append(Change(code, where, str(before), str(after)))

    def set_header(self, name: str, value: object, rule: Rule) -> None:
        self.header[name] = value
        self.header_rules[name] = rule

    def header_value(self, name: str) -> object:
        return self.header.get(name, self.base_header[name])

    # frames ------------------------------------------------------------------------------------
    @property
    def first_frame(self) -> int:
        """The number of the output's first frame, as the header states it (0 counts as 1)."""
        return int(self.header_value("first_frame")) or 1  # type: ignore[call-overload]

    @property
    def last_frame(self) -> int:
        return self.first_frame + self.selection.frames - 1

    @property
    def point_rate(self) -> float:
        return self.source.point_rate

    # labels ------------------------------------------------------------------------------------
    def labels(self, group_name: str) -> list[tuple[EditableRecord, int, str]]:
        """The labels of the points or channels the output keeps: (record, index in it, text)."""
        count = len(self.selection.points if group_name == "POINT" else self.selection.channels)
        found = []
        for record in self.family(group_name, "LABELS"):
            if not is_list(record) and record.type_code == TYPE_CHAR and entry_count(record) == 1 and count == 1:
                found.append((record, 0, texts(record)[0]))  # one label stored as a plain string
            elif is_list(record):
                found += [(record, index, text) for index, text in enumerate(texts(record))]
        return found[:count]

    def references(self, group_name: str, labels: set[str]) -> list[EditableRecord]:
        """Lists of labels of this kind elsewhere (POINT:ANGLES, ...): 2-D char arrays outside the
        per-item arrays and c3dfix's own groups whose every non-blank string is such a label."""
        found = []
        for group, record in self.records():
            if group.key in OWN_GROUPS or group.key in ("EVENT", "EVENT_CONTEXT", "SUBJECTS") or not is_list(record):
                continue
            if group.key in ("POINT", "ANALOG") and base_name(record.key) in PER_ITEM[group.key]:
                continue
            strings = [text for text in texts(record) if text]
            if strings and all(text in labels for text in strings):
                found.append(record)
        return found


# the per-item arrays of the point and analog groups: one entry per point or channel (format §6.1)
PER_ITEM = {
    "POINT": ("LABELS", "DESCRIPTIONS"),
    "ANALOG": ("LABELS", "DESCRIPTIONS", "UNITS", "SCALE", "OFFSET", "GAIN"),
}


def remove_entry(plan: EditPlan, records: list[EditableRecord], index: int, edit: SectionRewrite) -> bool:
    """Remove entry ``index`` of the logical array ``records`` (a family: LABELS, LABELS2, ...):
    later entries move down, across parts, each part keeping its own width (widened when an entry
    that moves in is longer); the last part loses one.  False when the array has no such entry."""
    sizes = [entry_count(record) for record in records]
    if index >= sum(sizes):
        return False
    if len(records) > 1 and sizes[-1] == 1:
        raise Refused(f"{records[-1].name_text} would be left without an entry: c3dfix does not remove a record")
    entries: list[bytes] = [raw for record in records for raw in raw_entries(record)]
    del entries[index]
    start = 0
    for number, record in enumerate(records):
        count = sizes[number] - (1 if number == len(records) - 1 else 0)
        part, start = entries[start : start + count], start + count
        before = (record.dimensions, record.data)
        size = entry_size(record)
        if record.type_code == TYPE_CHAR and any(len(raw) != size for raw in part):
            # an entry moved in from a part of another width: blanks (and NULs) beyond a string
            # may go, a longer string widens the part
            size = max(size, *(len(raw.rstrip(b" \0")) for raw in part))
            part = [raw[:size] if len(raw) >= size else raw.ljust(size, b" ") for raw in part]
            if size > 255:
                raise Refused(f"{record.name_text}: a string of {size} characters does not fit (at most 255)")
            record.dimensions = (size, *record.dimensions[1:])
        set_raw_entries(record, part)
        if (record.dimensions, record.data) != before:
            plan.mark(record, edit)
    return True
