"""C3DFile: what the reader knows about one file, and where each piece came from.

The object holds the input buffer, the spans that tile it, the header, the groups and
parameters, the data geometry and the findings.  Point and analog arrays are decoded on
first access and cached; decoding never changes the spans, so ``to_bytes()`` of a file
that was only read reproduces the input exactly.
"""

from __future__ import annotations

import bisect
import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .calibration import overflow_family
from .codecs import Codec, Processor
from .datasection import (
    AnalogCalibration,
    DataGeometry,
    PointData,
    SourceExtent,
    Word4Kind,
    decode_analog,
    decode_analog_raw,
    decode_points,
    rotation_block,
)
from .errors import StrictModeError
from .findings import Finding, Severity
from .frameblocks import FrameConsumer, scan, walk
from .header import Header
from .layout import SpanLike, join
from .parameters import Group, GroupTable, Parameter
from .record_chain import ChainResult
from .records import ROW_END, ROW_GROUP_ID, ROW_NAME, ROW_OFFSET, GroupRecord, ParameterRecord

WHOLE_DIGEST_BYTES = 64 * 2**20  # frames of at most this size are digested as whole arrays


def digest_arrays(*arrays: np.ndarray) -> str:
    """sha256 over the dtype, shape and bytes of each array, in order."""
    digest = hashlib.sha256()
    for array in arrays:
        digest.update(repr((array.dtype.str, array.shape)).encode())
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


def first_number(parameter: Parameter | None, unsigned_counts: bool = False) -> float | None:
    """The first value of a numeric parameter, or None when it is missing, text or empty.
    ``unsigned_counts``: integers and bytes read as unsigned (counts, blocks: guide rule 10)."""
    value = parameter.first(unsigned=unsigned_counts) if parameter is not None else None
    return None if value is None else float(value)


def word4_halves(data: PointData) -> np.ndarray:
    """``(n, 2)`` (frame, point) cells of decoded points (a whole file's or a block's) whose
    word 4 holds two int16 halves instead of a real (D-06)."""
    return np.argwhere(data.word4_kind == Word4Kind.HALVES)


@dataclass(eq=False)
class C3DFile:
    buffer: memoryview
    processor: Processor
    codec: Codec
    header: Header
    parameter_offset: int
    chain: ChainResult
    groups: GroupTable
    geometry: DataGeometry | None
    calibration: AnalogCalibration
    # the spans that tile the file, each record named by its row in the chain (an int): the
    # records' objects are made only when the spans are asked for (:attr:`spans`)
    pieces: list[SpanLike | int]
    structural_findings: list[Finding] = field(default_factory=list)
    # what the source declares against what the file holds (None: built, not read)
    extent: SourceExtent | None = None
    # the content checks run on first access to the findings (they decode the points); the
    # reader passes the registry's, so the model knows no rules
    frame_check: Callable[..., list[Finding]] | None = None  # (c3d, consumers=()) -> findings
    source: str | None = None

    def __repr__(self) -> str:
        name = self.source or f"<{self.size} bytes>"
        return (
            f"<C3DFile {name} {self.processor.label} {self.frame_count} frames, "
            f"{self.point_count} points, {self.analog_channels} analog channels>"
        )

    @property
    def size(self) -> int:
        return len(self.buffer)

    @cached_property
    def spans(self) -> list[SpanLike]:
        """Every byte of the file in exactly one span, in file order (records included)."""
        record = self.chain.record
        return [record(piece) if isinstance(piece, int) else piece for piece in self.pieces]

    def span_label(self, offset: int) -> str:
        """``describe()`` of the span holding byte ``offset`` ("" outside the file), without
        making the spans."""
        starts = self._span_starts
        index = bisect.bisect_right(starts, offset) - 1
        if not 0 <= index < len(starts):
            return ""
        piece = self.pieces[index]
        if not isinstance(piece, int):
            return piece.describe()
        row = self.chain.rows[piece]
        kind = GroupRecord.kind if row[ROW_GROUP_ID] < 0 else ParameterRecord.kind
        return f"{kind} {row[ROW_NAME].decode('latin-1')} @{row[ROW_OFFSET]}+{row[ROW_END] - row[ROW_OFFSET]}"

    @cached_property
    def _span_starts(self) -> list[int]:
        rows = self.chain.rows
        return [rows[piece][ROW_OFFSET] if isinstance(piece, int) else piece.offset for piece in self.pieces]

    # parameters ---------------------------------------------------------------
    @cached_property
    def groups_in_order(self) -> tuple[Group, ...]:
        """Groups in order of first appearance of their group record or of their first parameter
        (guide rule 7: parameters may come first): the order the canonical form keeps.  Two
        groups of one name (Vicon's two PROCESSING groups) stay two groups: a record belongs to
        the group record whose ID it carries.  Read from the rows the groups were built from
        (which group owns each row), so no parameter object is made for it."""
        groups, columns = list(self.groups), self.groups.columns
        assert columns is not None and columns.table is self.chain.table  # a read file's groups: its rows'
        owner = {group.row: index for index, group in enumerate(groups) if group.row is not None}
        owner.update(zip(columns.parameter_rows, columns.owners))
        return tuple(groups[index] for index in dict.fromkeys(owner[row] for row in range(len(columns.rows))))

    @property
    def parameters(self) -> list[Parameter]:
        """Every parameter, in file order."""
        return self.groups.parameters()

    def __getitem__(self, key: str) -> Parameter:
        """``f["POINT:RATE"]``: the parameter by group and name (see :mod:`c3dfix.parameters`)."""
        group_name, _, name = key.partition(":")
        if not name:
            raise KeyError(f"{key!r}: use GROUP:PARAMETER")
        if group_name not in self.groups:
            raise KeyError(f"{key!r}: no group {group_name!r} in {self.source or 'this file'}")
        group = self.groups[group_name]
        if name not in group.params:
            raise KeyError(f"{key!r}: group {group.name!r} has no parameter {name!r}")
        return group.params[name]

    def __contains__(self, key: object) -> bool:
        """``"POINT:RATE" in f``: the same lookup rules as ``f[key]``."""
        return isinstance(key, str) and self.get(key) is not None

    def get(self, key: str) -> Parameter | None:
        try:
            return self[key]
        except KeyError:
            return None

    def group(self, name: str) -> Group:
        return self.groups[name]

    # data section -------------------------------------------------------------
    @property
    def frame_count(self) -> int:
        """Frames decoded: declared and present in the file."""
        return self.geometry.frames if self.geometry else 0

    @property
    def incomplete(self) -> bool:
        """The file holds less than it declares: frames, records or blocks are missing."""
        return self.extent is not None and not self.extent.complete

    @property
    def point_count(self) -> int:
        return self.geometry.point_count if self.geometry else 0

    @property
    def analog_channels(self) -> int:
        return self.geometry.analog_channels if self.geometry else 0

    @property
    def samples_per_frame(self) -> int:
        return self.geometry.samples_per_frame if self.geometry else 0

    def first_value(self, key: str) -> float | None:
        """The first value of a numeric parameter, or None when it is missing, text or empty."""
        return first_number(self.get(key))

    @property
    def rotation_region(self) -> tuple[int, int] | None:
        """(offset, length) of the ROTATION extension block (format §5.9: per frame, RATIO
        sub-frames of USED 4x4 transforms plus a reliability value, all reals), if the file has
        one that lies inside it."""
        region = rotation_block(
            self.first_value("ROTATION:DATA_START"),
            self.first_value("ROTATION:USED"),
            self.first_value("ROTATION:RATIO"),
            self.frame_count,
        )
        return region if region is not None and region[1] > 0 and sum(region) <= self.size else None

    @property
    def point_rate(self) -> float:
        rate = self.first_value("POINT:RATE")
        return self.header.frame_rate if rate is None else rate

    @property
    def analog_rate(self) -> float:
        rate = self.first_value("ANALOG:RATE")
        return self.point_rate * self.samples_per_frame if rate is None else rate

    # findings -----------------------------------------------------------------
    @cached_property
    def findings(self) -> list[Finding]:
        """Every finding in file order: those of the structure (found while reading) and those
        of the frame contents (found on first access, which decodes the points).  Each is
        rebuilt with its span by position (``dataclasses.replace`` inspects the fields on
        every call and cost more than locating the span)."""
        return self._located(self.frame_check(self) if self.frame_check else [])

    def findings_with(self, consumers: Sequence[FrameConsumer]) -> list[Finding]:
        """:attr:`findings`, with ``consumers`` of the frames (the report's traces) given every
        block of the same walk the content checks take, so the frames are decoded once; when
        the findings are known already, the consumers get a walk of their own."""
        if "findings" in self.__dict__ or self.frame_check is None:
            if self.geometry is not None:
                scan(self.buffer, self.geometry, self.codec, self.calibration, consumers)
            return self.findings
        found = self.__dict__["findings"] = self._located(self.frame_check(self, consumers))
        return found

    def _located(self, content: list[Finding]) -> list[Finding]:
        found = sorted([*self.structural_findings, *content], key=lambda finding: finding.offset)
        label = self.span_label
        return [Finding(f.code, f.severity, f.offset, f.message, f.action, label(f.offset)) for f in found]

    def raise_for_findings(self) -> None:
        """Raise StrictModeError for the first finding of severity warning or worse."""
        for finding in self.findings:
            if finding.severity >= Severity.WARNING:
                raise StrictModeError(finding)

    @cached_property
    def decoded_points(self) -> PointData:
        return decode_points(self.buffer, self._geometry_or_empty(), self.codec)

    def _geometry_or_empty(self) -> DataGeometry:
        if self.geometry is not None:
            return self.geometry
        return DataGeometry(
            start=0,
            point_count=0,
            analog_channels=0,
            samples_per_frame=0,
            float_storage=False,
            scale=1.0,
            declared_frames=0,
            file_size=self.size,
        )

    @property
    def points(self) -> np.ndarray:
        """float32 ``(frames, points, 4)``: x, y, z, residual (-1 = invalid); see PointData."""
        return self.decoded_points.points

    def word_name(self, frame: int, word: int) -> str:
        """Stored word ``word`` of frame ``frame`` for people: which point and axis, or which
        analog sample and channel."""
        g = self._geometry_or_empty()
        if word < g.point_words:
            return f"points[frame {frame}, point {word // 4}, {('x', 'y', 'z', 'word 4')[word % 4]}]"
        sample, channel = divmod(word - g.point_words, max(g.analog_channels, 1))
        return f"analog[sample {frame * g.samples_per_frame + sample}, channel {channel}]"

    @property
    def word4_halves(self) -> np.ndarray:
        """``(n, 2)`` (frame, point) cells of a float file whose word 4 holds two int16 halves
        instead of a real (D-06): converting or comparing them as reals would be wrong."""
        if not self.point_count:
            return np.empty((0, 2), dtype=np.intp)
        return word4_halves(self.decoded_points)

    @property
    def camera_masks(self) -> np.ndarray:
        """uint8 ``(frames, points)``: bit 0 = camera 1 (0 for invalid points)."""
        return self.decoded_points.camera_masks

    @cached_property
    def analog_raw(self) -> np.ndarray:
        """``(frames * samples_per_frame, channels)`` as stored: int16, uint16 or float32."""
        return decode_analog_raw(self.buffer, self._geometry_or_empty(), self.codec, self.calibration.unsigned)

    @cached_property
    def analog(self) -> np.ndarray:
        """float64 ``(frames * samples_per_frame, channels)``: (raw - OFFSET) x SCALE x GEN_SCALE,
        scaled straight from the buffer: ``analog_raw`` is decoded only for a caller that asks."""
        return decode_analog(self.buffer, self._geometry_or_empty(), self.codec, self.calibration)

    # labels -------------------------------------------------------------------
    def _labels(self, group: str, count: int) -> list[str]:
        labels = [
            s
            for parameter in overflow_family(self.groups, group, "LABELS")
            if parameter.is_char
            for s in parameter.strings()
        ]
        return labels[:count] + [f"{group[0]}{i + 1:03d}" for i in range(len(labels), count)]

    @property
    def point_labels(self) -> list[str]:
        """POINT:LABELS (+ LABELS2 ...) for the points in the frames; missing ones named P001 ..."""
        return self._labels("POINT", self.point_count)

    @property
    def analog_labels(self) -> list[str]:
        return self._labels("ANALOG", self.analog_channels)

    def data_digest(self) -> str:
        """sha256 of the decoded frames (shapes, points, camera masks, raw and scaled analog):
        equal digests mean equal data, whatever the processor or layout of the file.  The
        arrays of a big file are never held whole: they are decoded a block of frames at a
        time, once for each array, into the same digest the whole arrays give."""
        g = self._geometry_or_empty()
        if g.frames * g.frame_size <= WHOLE_DIGEST_BYTES:
            return digest_arrays(self.points, self.camera_masks, self.analog_raw, self.analog)
        digest = hashlib.sha256()
        samples, channels = g.frames * g.samples_per_frame, g.analog_channels
        unsigned = self.calibration.unsigned
        parts: tuple[tuple[Callable[[DataGeometry], np.ndarray], tuple[int, ...]], ...] = (
            (lambda b: decode_points(self.buffer, b, self.codec).points, (g.frames, g.point_count, 4)),
            (lambda b: decode_points(self.buffer, b, self.codec).camera_masks, (g.frames, g.point_count)),
            (lambda b: decode_analog_raw(self.buffer, b, self.codec, unsigned), (samples, channels)),
            (lambda b: decode_analog(self.buffer, b, self.codec, self.calibration), (samples, channels)),
        )
        for decode, shape in parts:
            first = True
            for block in walk(self.buffer, g):
                values = decode(block.geometry)
                if first:
                    digest.update(repr((values.dtype.str, shape)).encode())
                    first = False
                digest.update(np.ascontiguousarray(values).tobytes())
        return digest.hexdigest()

    # writing ------------------------------------------------------------------
    def to_bytes(self) -> bytes:
        """The file as its spans re-emitted in order: byte-identical to the input (the
        canonical form is :func:`c3dfix.repair` or :func:`c3dfix.canonical.canonical`)."""
        return join(self.spans)
