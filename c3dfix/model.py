"""C3DFile: what the reader knows about one file, and where each piece came from.

The object holds the input buffer, the spans that tile it, the header, the groups and
parameters, the data geometry and the findings.  Point and analog arrays are decoded on
first access and cached; decoding never changes the spans, so ``to_bytes()`` of a file
that was only read reproduces the input exactly.
"""

from __future__ import annotations

import bisect
import dataclasses
import hashlib
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .calibration import overflow_family
from .chain import ChainResult
from .codecs import Codec, Processor
from .datasection import AnalogCalibration, DataGeometry, PointData, decode_analog_raw, decode_points, scale_analog
from .errors import StrictModeError
from .findings import Finding, Severity
from .header import Header
from .layout import SpanLike, join
from .parameters import Group, GroupTable, Parameter
from .rules.data import check_frames


def digest_arrays(*arrays: np.ndarray) -> str:
    """sha256 over the dtype, shape and bytes of each array, in order."""
    digest = hashlib.sha256()
    for array in arrays:
        digest.update(repr((array.dtype.str, array.shape)).encode())
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


@dataclass(eq=False)
class C3DFile:
    buffer: memoryview
    processor: Processor
    codec: Codec
    header: Header
    parameter_offset: int
    chain: ChainResult
    groups: GroupTable
    parameters: list[Parameter]
    geometry: DataGeometry | None
    calibration: AnalogCalibration
    spans: list[SpanLike]
    structural_findings: list[Finding] = field(default_factory=list)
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

    # parameters ---------------------------------------------------------------
    def __getitem__(self, key: str) -> Parameter:
        """``f["POINT:RATE"]``: the parameter by group and name (see :mod:`c3dfix.parameters`)."""
        group, _, name = key.partition(":")
        if not name:
            raise KeyError(f"{key!r}: use GROUP:PARAMETER")
        return self.groups[group][name]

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
        parameter = self.get(key)
        if parameter is None or parameter.is_char:
            return None
        values = parameter.floats().reshape(-1)
        return float(values[0]) if values.size else None

    @property
    def rotation_region(self) -> tuple[int, int] | None:
        """(offset, length) of the ROTATION extension block (spec §5.9: per frame, RATIO
        sub-frames of USED 4x4 transforms plus a reliability value, all reals), if the file has
        one that lies inside it."""
        block, used = self.first_value("ROTATION:DATA_START"), self.first_value("ROTATION:USED")
        if not block or not used or block < 1 or used < 0:
            return None
        ratio = self.first_value("ROTATION:RATIO") or 1
        start, length = (int(block) - 1) * 512, int(self.frame_count * ratio * used * 17 * 4)
        return (start, length) if length > 0 and start + length <= self.size else None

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
        of the frame contents (found on first access, which decodes the points)."""
        found = sorted([*self.structural_findings, *check_frames(self)], key=lambda finding: finding.offset)
        starts = [span.offset for span in self.spans]
        located = []
        for finding in found:
            index = bisect.bisect_right(starts, finding.offset) - 1
            span = self.spans[index].describe() if 0 <= index < len(self.spans) else ""
            located.append(dataclasses.replace(finding, span=span))
        return located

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
        """float64 ``(frames * samples_per_frame, channels)``: (raw - OFFSET) x SCALE x GEN_SCALE."""
        return scale_analog(self.analog_raw, self.calibration)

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
        equal digests mean equal data, whatever the processor or layout of the file."""
        return digest_arrays(self.points, self.camera_masks, self.analog_raw, self.analog)

    # writing ------------------------------------------------------------------
    def to_bytes(
        self,
        canonical: bool = False,
        processor: Processor | None = Processor.INTEL,
        ids: str = "sequential",
        storage: str | None = None,
    ) -> bytes:
        """The file as spans re-emitted in order: byte-identical to the input.  With
        ``canonical=True``, the canonical form instead (:func:`c3dfix.canonical.canonical`)."""
        if not canonical:
            return join(self.spans)
        from .canonical import canonical as canonical_form  # the writer builds on this module

        return canonical_form(self, processor, ids, storage).data
