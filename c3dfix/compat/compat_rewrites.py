"""The reader-compatibility rewrites, one object each: its rule, its condition, what it writes
of a record, and what it accepts.

The same contract as the canonical form's rewrites (:mod:`c3dfix.rewrites.contract`): applying
a profile calls :meth:`CompatRewrite.make`, which chooses the records whose exact condition
holds (and lists the rest as not made) and calls :meth:`CompatRewrite.write` on each; reading a
file written with profiles back (:func:`c3dfix.compat.restore.unwrap`, the diff through the
layer) calls :func:`accepts`, which applies the same ``write`` of every code a changed record
declares to its kept original and compares: a record whose visible bytes are not exactly what
its declared rewrites make of its original is a difference, never a declared conversion.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from ..codecs import INT16_MAX, INT16_MIN, Codec, codec
from ..editable import EditableGroup, EditableRecord
from ..findings import Finding, Rule
from ..model import C3DFile
from ..parameter_section import ParameterSection
from ..records import TYPE_BYTE, TYPE_FLOAT, TYPE_INT16, TYPE_NAMES
from .group import Original, record_key
from .profiles import (
    ARRAY_PARAMETERS,
    COMPAT_ANALOG_RATE_SYNCED,
    COMPAT_DESCRIPTION_SHORTENED,
    COMPAT_DUPLICATE_RESOLVED,
    COMPAT_INT_TO_REAL,
    COMPAT_POINT_RATE_FROM_HEADER,
    COMPAT_REAL_TO_INT,
    COMPAT_SCALAR_TO_ARRAY,
    COMPAT_TWO_WORDS_FLATTENED,
    INTEGER_PARAMETERS,
    MAX_SIGNED_DESCRIPTION,
    REAL_PARAMETERS,
    TWO_WORD_PARAMETERS,
    readers_needing,
)

SIGNED_INTEGERS = frozenset({"ANALOG:OFFSET"})  # integer parameters every reader takes as signed


@dataclass(frozen=True)
class PlainFacts:
    """What a record's rewrite reads of the plain file besides the record: its processor, its
    point rate (POINT:RATE's first value, the header's rate without one), the header's frame
    rate and its samples per frame (word 10)."""

    codec: Codec
    point_rate: float
    header_rate: float
    samples: int


@dataclass(frozen=True)
class NotMade:
    """A rewrite the profile needs but cannot make exactly: the file is written without it."""

    code: str
    where: tuple[str, ...]  # GROUP:NAME of every record it concerns
    readers: tuple[str, ...]  # who will still fail
    reason: str

    def line(self) -> str:
        more = f" and {len(self.where) - 3} more" if len(self.where) > 3 else ""
        return (
            f"{self.code} {', '.join(self.where[:3])}{more}: not made ({self.reason}); "
            f"still fails in {', '.join(self.readers)}"
        )


class Rewriter:
    """The plain section, and every change made to it, recorded before it is made."""

    def __init__(self, c3d: C3DFile, profiles: tuple[str, ...]):
        self.c3d = c3d
        self.profiles = profiles
        self.target: Codec = codec(c3d.processor)
        self.facts = PlainFacts(
            self.target,
            c3d.point_rate,
            float(c3d.header.values["frame_rate"]),
            int(c3d.header.values["analog_samples_per_frame"]),
        )
        self.section = ParameterSection.from_source(c3d, self.target)
        self.originals: dict[int, Original] = {}  # id(record) -> its original
        self.notes: list[tuple[int, Finding]] = []  # (id of the record, the finding of its rewrite)
        self.where: dict[int, str] = {}  # id of a changed record -> GROUP:NAME
        # the rewrites not made: the records each concerns, by (rule, reason), in the order first refused
        self._refused: dict[tuple[str, str], tuple[Rule, list[str]]] = {}

    def records(self) -> Iterator[tuple[EditableGroup, int, EditableRecord]]:
        """(group, position, record) of every record not moved out, group records included."""
        for group in self.section.groups:
            yield group, 0, group.head
            for position, record in enumerate(group.params, 1):
                original = self.originals.get(id(record))
                if original is None or not original.moved:
                    yield group, position, record

    def parameters(self, keys: frozenset[str]) -> Iterator[tuple[EditableGroup, int, EditableRecord]]:
        """(group, position, record) of the parameters named ``keys`` not moved out, in file order."""
        found = sorted((entry for key in keys for entry in self._by_key.get(key, ())), key=lambda entry: entry[0])
        for _, group, position, record in found:
            original = self.originals.get(id(record))
            if original is None or not original.moved:
                yield group, position, record

    @cached_property
    def _by_key(self) -> dict[str, list[tuple[int, EditableGroup, int, EditableRecord]]]:
        """Every parameter by GROUP:NAME, with its place in the section (a rewrite changes types
        and values, never names or places: the index holds while the rules run)."""
        index: dict[str, list[tuple[int, EditableGroup, int, EditableRecord]]] = defaultdict(list)
        order = 0
        for group in self.section.groups:
            for position, record in enumerate(group.params, 1):
                index[record_key(group, record)].append((order, group, position, record))
                order += 1
        return index

    def key(self, group: EditableGroup, record: EditableRecord) -> str:
        return record_key(group, record)

    def change(
        self, rewrite: CompatRewrite, group: EditableGroup, position: int, record: EditableRecord, message: str
    ) -> None:
        """Keep the original of ``record`` (once), report the rewrite and make it (a record a
        rewrite moves out of its group stays as it is)."""
        original = self.originals.get(id(record))
        if original is None:
            index = next(i for i, candidate in enumerate(self.section.groups, 1) if candidate is group)  # (not ==)
            # a shallow copy (its memo of compiled bytes holds: it is keyed on every field)
            original = self.originals[id(record)] = Original(index, position, record.copy(), [])
            self.where[id(record)] = group.key if position == 0 else record_key(group, record)
        original.codes.append(rewrite.code)
        original.moved = original.moved or rewrite.moves
        message = f"{self.where[id(record)]}: {message}"
        self.notes.append((id(record), rewrite.rule.finding(record.source_offset, message)))
        rewrite.write(record, self.facts)

    @property
    def findings(self) -> list[Finding]:
        return [finding for key, finding in self.notes if key in self.originals]

    def refuse(self, rewrite: CompatRewrite | Rule, where: str, reason: str) -> None:
        """List a rewrite not made (one entry per rule and reason, naming every record)."""
        rule = rewrite.rule if isinstance(rewrite, CompatRewrite) else rewrite
        self._refused.setdefault((rule.code, reason), (rule, []))[1].append(where)

    @property
    def not_made(self) -> list[NotMade]:
        """The rewrites refused, one entry per rule and reason, naming every record."""
        return [
            NotMade(code, tuple(where), tuple(readers_needing(rule, self.profiles)), reason)
            for (code, reason), (rule, where) in self._refused.items()
        ]

    def single_real(self, key: str) -> tuple[EditableGroup, int, EditableRecord] | None:
        """The record ``key`` resolves to (the last), when it holds exactly one real."""
        found = list(self.parameters(frozenset({key})))
        if not found or found[-1][2].type_code != TYPE_FLOAT or len(found[-1][2].data) != 4:
            return None
        return found[-1]


class CompatRewrite:
    """A reader-compatibility rewrite.  ``make`` is the condition (which records, and which not,
    with why); ``write`` what it writes of one record; what it accepts is what ``write`` makes."""

    moves = False  # the rewrite moves records out of their group instead of changing them

    def __init__(self, rule: Rule):
        self.rule = rule

    @property
    def code(self) -> str:
        return self.rule.code

    def make(self, w: Rewriter) -> None:
        raise NotImplementedError

    def write(self, record: EditableRecord, facts: PlainFacts) -> None:
        raise NotImplementedError


class DuplicateResolved(CompatRewrite):
    """Every record of a repeated name but the last moves out of its group (the last is the one
    the C3D rules and c3dfix's lookup resolve the name to)."""

    moves = True

    def make(self, w: Rewriter) -> None:
        for group in w.section.groups:
            keys = [record.key for record in group.params]
            counts = Counter(keys)
            if len(counts) == len(keys):
                continue  # (most groups: no name repeated)
            seen: Counter[str] = Counter()
            for position, (key, record) in enumerate(zip(keys, group.params), 1):
                seen[key] += 1
                if seen[key] < counts[key]:
                    message = f"record {seen[key]} of {counts[key]} moved out, the last stays"
                    w.change(self, group, position, record, message)

    def write(self, record: EditableRecord, facts: PlainFacts) -> None:
        """Nothing of the record changes: it is moved, whole."""


class RealToInt(CompatRewrite):
    def make(self, w: Rewriter) -> None:
        for group, position, record in w.parameters(INTEGER_PARAMETERS):
            if record.type_code != TYPE_FLOAT:
                continue
            key = w.key(group, record)
            values = w.target.float64(record.data)
            low = INT16_MIN if key in SIGNED_INTEGERS else 0
            bad = ~(np.isfinite(values) & (values == np.round(values)) & (values >= low) & (values <= INT16_MAX))
            if bad.any():
                w.refuse(self, key, f"value {values[bad][0]:g} is not an integer in {low}..{INT16_MAX}")
                continue
            w.change(self, group, position, record, "real -> int16, same values")

    def write(self, record: EditableRecord, facts: PlainFacts) -> None:
        values = facts.codec.float64(record.data)
        record.type_code, record.data = TYPE_INT16, facts.codec.encode_int16(values.astype(np.int64))


class IntToReal(CompatRewrite):
    def make(self, w: Rewriter) -> None:
        for group, position, record in w.parameters(REAL_PARAMETERS):
            if record.type_code in (TYPE_INT16, TYPE_BYTE):
                w.change(self, group, position, record, f"{TYPE_NAMES[record.type_code]} -> real, same values")

    def write(self, record: EditableRecord, facts: PlainFacts) -> None:
        if record.type_code == TYPE_INT16:
            values = facts.codec.int16(record.data)
        else:
            values = np.frombuffer(record.data, dtype=np.int8)
        record.type_code, record.data = TYPE_FLOAT, facts.codec.encode_float32(values.astype(np.float64))


class ScalarToArray(CompatRewrite):
    def make(self, w: Rewriter) -> None:
        for group, position, record in w.parameters(ARRAY_PARAMETERS):
            if record.dimensions == ():
                w.change(self, group, position, record, "dimensions [] -> [1]")

    def write(self, record: EditableRecord, facts: PlainFacts) -> None:
        record.dimensions = (1,)


class TwoWordsFlattened(CompatRewrite):
    def make(self, w: Rewriter) -> None:
        for group, position, record in w.parameters(TWO_WORD_PARAMETERS):
            if len(record.dimensions) > 1 and int(np.prod(record.dimensions)) == 2:
                w.change(self, group, position, record, f"dimensions {list(record.dimensions)} -> [2]")

    def write(self, record: EditableRecord, facts: PlainFacts) -> None:
        record.dimensions = (2,)


class DescriptionShortened(CompatRewrite):
    def make(self, w: Rewriter) -> None:
        for group, position, record in list(w.records()):
            if len(record.description) > MAX_SIGNED_DESCRIPTION:
                where = group.key if position == 0 else w.key(group, record)
                size = len(record.description)
                w.change(
                    self,
                    group,
                    position,
                    record,
                    f"description of {size} bytes cut to {MAX_SIGNED_DESCRIPTION} ({where})",
                )

    def write(self, record: EditableRecord, facts: PlainFacts) -> None:
        record.description = record.description[:MAX_SIGNED_DESCRIPTION]


class AnalogRateSynced(CompatRewrite):
    """ANALOG:RATE = POINT:RATE x header word 10, where that product stored as a real divides
    back to word 10 exactly."""

    def make(self, w: Rewriter) -> None:
        found = w.single_real("ANALOG:RATE")
        facts = w.facts
        point_rate = np.float32(facts.point_rate)
        if found is None or facts.samples == 0 or point_rate <= 0:
            return
        group, position, record = found
        stored = w.target.float32(record.data)[0]
        wanted = self.rate(facts)
        if stored == wanted:
            return
        if wanted / point_rate != facts.samples or float(wanted) / float(point_rate) != facts.samples:
            w.refuse(
                self,
                "ANALOG:RATE",
                f"POINT:RATE {point_rate:g} x {facts.samples} stored as a real does not divide back to {facts.samples}",
            )
            return
        w.change(self, group, position, record, f"{stored:g} -> {wanted:g} (= {point_rate:g} x {facts.samples})")

    def rate(self, facts: PlainFacts) -> np.float32:
        return np.float32(np.float32(facts.point_rate) * facts.samples)

    def write(self, record: EditableRecord, facts: PlainFacts) -> None:
        record.data = facts.codec.encode_float32([self.rate(facts)])


class PointRateFromHeader(CompatRewrite):
    """POINT:RATE 0 takes the header's frame rate, when that is above 0."""

    def make(self, w: Rewriter) -> None:
        found = w.single_real("POINT:RATE")
        if found is None or w.target.float32(found[2].data)[0] != 0:
            return
        header_rate = w.facts.header_rate
        if not header_rate > 0:
            w.refuse(
                self, "POINT:RATE", "POINT:RATE and the header frame rate are both 0: only an invented rate would do"
            )
            return
        w.change(self, *found, f"0 -> {header_rate:g} (the header frame rate)")

    def write(self, record: EditableRecord, facts: PlainFacts) -> None:
        record.data = facts.codec.encode_float32([facts.header_rate])


# in the order they are made (COMPAT_RULES's): the records a duplicate moves out are not rewritten
COMPAT_REWRITES = {
    rewrite.code: rewrite
    for rewrite in (
        DuplicateResolved(COMPAT_DUPLICATE_RESOLVED),
        RealToInt(COMPAT_REAL_TO_INT),
        IntToReal(COMPAT_INT_TO_REAL),
        ScalarToArray(COMPAT_SCALAR_TO_ARRAY),
        TwoWordsFlattened(COMPAT_TWO_WORDS_FLATTENED),
        DescriptionShortened(COMPAT_DESCRIPTION_SHORTENED),
        AnalogRateSynced(COMPAT_ANALOG_RATE_SYNCED),
        PointRateFromHeader(COMPAT_POINT_RATE_FROM_HEADER),
    )
}


def rewritten(original: EditableRecord, codes: Iterable[str], facts: PlainFacts) -> EditableRecord:
    """What the rewrites ``codes`` make of ``original``, in the order they were made."""
    record = replace(original)
    for code in codes:
        COMPAT_REWRITES[code].write(record, facts)
    return record


def accepts(original: EditableRecord, codes: Iterable[str], visible: EditableRecord, facts: PlainFacts) -> bool:
    """The record a file shows is exactly what its declared rewrites make of its original."""
    expected = rewritten(original, codes, facts)
    fields = ("name", "name_length", "type_code", "dimensions", "data", "description")
    return all(getattr(expected, name) == getattr(visible, name) for name in fields)
