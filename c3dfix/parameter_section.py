"""The parameter section on its way out: groups with their records, looked up by name.

The writer builds one :class:`ParameterSection` from the source model, lets the declared
rewrites (:mod:`c3dfix.rewrites`, applied in order by their plan) adjust it, lays it out once
its size is known, and compiles it once.  Every record keeps the source's name bytes, lock flag, type, dimensions and
description; only the value bytes are converted to the target processor here.  The records are
:class:`~c3dfix.editable.EditableRecord` s in :class:`~c3dfix.editable.EditableGroup` s.

The canonical form is what :meth:`ParameterSection.compile` writes by default; its options
lay out what a composed file needs instead (:mod:`c3dfix.builder`): any record order and a
chain whose last next-offset points at the terminating zero byte.  Group IDs are always
given, so they may repeat or come in any order.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from .codecs import Codec, NotRepresentable, Processor, transcode_reals
from .datasection import BLOCK
from .derivations import (
    ARRAY_PART,
    MAX_GROUPS,
    MAX_PARAMETER_BLOCKS,
    STANDARD_IDS,
    orphans_group_description,
    orphans_group_name,
)
from .editable import EditableGroup, EditableRecord
from .errors import CanonicalError
from .model import C3DFile
from .options import IdMode
from .parameters import Group, name_key
from .record_chain import ChainEnd
from .records import (
    PARAMETER_HEADER_SIZE,
    PARAMETER_SECTION_KEY,
    ROW_END,
    ROW_NAME,
    ROW_OFFSET,
    ROW_TYPE,
    TYPE_BYTE,
    TYPE_CHAR,
    TYPE_INT16,
)

RecordOrder = Sequence[tuple[int, int | None]]  # (group index, parameter index or None for the group record)
CHAIN_ENDS = (ChainEnd.NEXT_ZERO, ChainEnd.TERMINATOR)  # how a compiled chain may end


def convert_values(data: bytes | memoryview, type_code: int, source: Codec, target: Codec) -> bytes:
    """Parameter value bytes re-encoded for another processor (chars and bytes unchanged)."""
    if source.processor is target.processor or type_code in (TYPE_CHAR, TYPE_BYTE) or not data:
        return bytes(data)
    try:
        if type_code == TYPE_INT16:
            return target.encode_int16(source.uint16(data))
        return transcode_reals(data, source, target)
    except NotRepresentable as error:
        raise CanonicalError(f"cannot store a value as {target.processor.label}: {error}") from error


def family_part_name(base: str, index: int) -> str:
    """The name of part ``index`` (from 0) of an overflow family: LABELS, LABELS2, ..."""
    return base + (str(index + 1) if index else "")


def part_ranges(count: int) -> Iterable[tuple[int, int]]:
    """(index, start) of each part of an array of ``count`` entries, ARRAY_PART per record."""
    return enumerate(range(0, count, ARRAY_PART))


def grouped_order(groups: Sequence[EditableGroup]) -> list[tuple[int, int | None]]:
    """Each group record followed by its parameters: the conventional record order."""
    return [item for g, group in enumerate(groups) for item in [(g, None)] + [(g, p) for p in range(len(group.params))]]


class ParameterSection:
    """The groups of the canonical file, looked up by name, laid out and compiled once."""

    def __init__(self, target: Codec, groups: Iterable[EditableGroup] = ()):
        self.target = target
        self.groups: list[EditableGroup] = list(groups)
        self.ids: list[int] = []  # the group IDs last assigned (assign_ids)

    @classmethod
    def from_source(cls, c3d: C3DFile, target: Codec) -> ParameterSection:
        """Groups in order of first appearance of their group record or first parameter, each
        with its parameters in source order, values in ``target``'s format; orphans get a group
        record of their own (named by :func:`~c3dfix.derivations.orphans_group_name`)."""
        section = cls(target)
        for group in c3d.groups_in_order:
            section.groups.append(_out_group(c3d, group, target))
        return section

    def has(self, name: str) -> bool:
        return any(group.key == name for group in self.groups)

    def group(self, name: str) -> EditableGroup:
        """The first group of ``name``; a missing one is added (a required group, guide rule 12)."""
        for group in self.groups:
            if group.key == name:
                return group
        self.groups.append(EditableGroup(name, EditableRecord.added(name, None), processor=self.target.processor))
        return self.groups[-1]

    def assign_ids(self, mode: IdMode) -> list[int]:
        """Group IDs in group order: 1..N, or the fixed IDs of the common groups first."""
        self.ids = self._ids_for(mode)
        return self.ids

    def _ids_for(self, mode: IdMode) -> list[int]:
        names = [group.name for group in self.groups]
        if len(names) > MAX_GROUPS:
            raise CanonicalError(f"{len(names)} groups: a C3D file holds at most 127 (the ID is a signed byte)")
        if mode == IdMode.SEQUENTIAL:
            return list(range(1, len(names) + 1))
        taken = {STANDARD_IDS[name_key(n)] for n in names if name_key(n) in STANDARD_IDS}
        assigned: list[int] = []
        used: set[int] = set()
        spare = (i for i in range(1, MAX_GROUPS + 1) if i not in taken)
        for name in names:
            fixed = STANDARD_IDS.get(name_key(name))
            assigned.append(fixed if fixed is not None and fixed not in used else next(spare))
            used.add(assigned[-1])
        return assigned

    def blocks(self) -> int:
        """Blocks the compiled section takes: header bytes, records, the terminating zero."""
        # a record's length does not depend on its group's ID: any IDs size the section, the
        # assigned ones let compile reuse the bytes
        ids = self.ids if len(self.ids) == len(self.groups) else list(range(1, len(self.groups) + 1))
        return _blocks_for(sum(map(len, self.compiled(ids))))

    def compile(
        self, ids: Sequence[int], *, order: RecordOrder | None = None, chain_end: str = ChainEnd.NEXT_ZERO
    ) -> bytes:
        """The section: its header, every record and zero fill to whole blocks.  ``ids``: the
        ID of each group, in group order.  By default the canonical form: each group record
        followed by its parameters, the last record's next-offset 0.  ``order`` lists the
        records in any order, as (group index, parameter index or None for the group record);
        ``chain_end`` :attr:`ChainEnd.TERMINATOR` gives the last record its length after its
        name as next-offset, so that it points at the zero byte that ends the section."""
        body = b"".join(self.compiled(ids, order=order, chain_end=chain_end))
        blocks = _blocks_for(len(body))
        header = bytes([1, PARAMETER_SECTION_KEY, blocks, self.target.processor.value])
        return (header + body).ljust(blocks * BLOCK, b"\0")

    def compiled(
        self, ids: Sequence[int], *, order: RecordOrder | None = None, chain_end: str = ChainEnd.NEXT_ZERO
    ) -> list[bytes]:
        """Every record's bytes, in the order :meth:`compile` writes them (same options)."""
        if len(ids) < len(self.groups):
            raise ValueError(f"{len(ids)} group IDs for {len(self.groups)} groups")
        if chain_end not in CHAIN_ENDS:
            raise ValueError(f"a compiled chain ends by {' or '.join(CHAIN_ENDS)}, not {chain_end!r}")
        groups = self.groups
        if order is None:
            flat = [(record, gid) for group, gid in zip(groups, ids) for record in (group.head, *group.params)]
        else:
            flat = [(groups[g].head if p is None else groups[g].params[p], ids[g]) for g, p in order]
        last = len(flat) - 1 if chain_end == ChainEnd.NEXT_ZERO else -1
        return [record.compiled(gid, self.target, i == last) for i, (record, gid) in enumerate(flat)]


def _blocks_for(body: int) -> int:
    """Blocks a section of ``body`` record bytes takes, with its header and terminating zero."""
    blocks = -(-(PARAMETER_HEADER_SIZE + body + 1) // BLOCK)
    if blocks > MAX_PARAMETER_BLOCKS:
        raise CanonicalError(f"the parameter section needs {blocks} blocks (at most 255)")
    return blocks


def _out_group(c3d: C3DFile, group: Group, target: Codec) -> EditableGroup:
    """A group of ``c3d`` with its parameters, read from their rows (no parameter object is made)."""
    if group.record is None:
        name = orphans_group_name(group.id)
        head = EditableRecord.added(name, None, description=orphans_group_description(group.id))
    else:
        assert group.row is not None  # a group read from the file's rows
        name = group.name
        head = _out_record(c3d, group.row, target)
    params = [_out_parameter(c3d, group, index, target) for index in group.params.rows]
    return EditableGroup(name, head, params, group.id, processor=target.processor)


def _out_parameter(c3d: C3DFile, group: Group, index: int, target: Codec) -> EditableRecord:
    """Row ``index`` of ``c3d``'s records, its values converted to ``target``'s format."""
    row = c3d.chain.rows[index]
    try:
        data = convert_values(c3d.chain.table.value_bytes(index), row[ROW_TYPE], c3d.codec, target)
    except CanonicalError as error:
        where = f"{group.name}:{row[ROW_NAME].decode('latin-1')}"
        raise CanonicalError(f"{error} (parameter {where}); {way_out(target)}") from error
    return _out_record(c3d, index, target, data)


def _out_record(c3d: C3DFile, index: int, target: Codec, data: bytes | None = None) -> EditableRecord:
    """Row ``index`` of ``c3d``'s records made editable (``data``: its converted values), its own
    bytes remembered as its compiled form where they are that (:meth:`EditableRecord.reuse`).
    A record whose object the reader made already (one it recovered) is read from the object."""
    table = c3d.chain.table
    row, made = table.rows[index], table.made(index)  # (a made record's row is its row_of)
    if made is None:
        out = EditableRecord.from_row(row, c3d.buffer, data)
        raw = c3d.buffer[row[ROW_OFFSET] : row[ROW_END]].tobytes()
    else:
        out = EditableRecord.from_record(made, data)
        raw = bytes(made.raw)
    out.reuse(row, raw, c3d.processor, target)
    return out


def way_out(target: Codec) -> str:
    """What a refused conversion can do instead: the processors that hold every real exactly."""
    return f"keep {' or '.join(p.label for p in Processor if p is not target.processor)} for this file"
