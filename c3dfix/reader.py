"""Bytes -> spans -> model, in the order the format imposes (spec §1, §7.2).

Header byte 0 locates the parameter section, whose byte 3 names the processor; only then can
the header words be decoded, the record chain walked and the data section sized.  Every byte
the reader passes over lands in exactly one span, and only a file that cannot be a C3D at
all (too short, wrong key byte, parameter pointer outside the file) raises
:class:`~c3dfix.errors.C3DError`.
"""

from __future__ import annotations

import io
import os
from typing import BinaryIO, Optional, Union

from .chain import ChainEnd, walk_chain
from .codecs import Codec, Processor, codec
from .datasection import BLOCK, DataGeometry, block_offset, round_up_to_block
from .errors import C3DError
from .findings import Finding, Severity
from .geometry import data_start_block, resolve_calibration, resolve_geometry
from .header import DATA_FORMAT_KEY, HEADER_SIZE, Header
from .layout import GapReason, Span, SpanKind, SpanLike, gap
from .model import C3DFile
from .parameters import build_groups

Source = Union[str, os.PathLike, bytes, bytearray, memoryview, BinaryIO]

PARAMETER_HEADER_SIZE = 4
LEGACY_PROCESSOR_CODES = {1: Processor.INTEL, 2: Processor.DEC, 3: Processor.MIPS}


def _load(source: Source) -> tuple[memoryview, Optional[str]]:
    """One read of the whole input (or a zero-copy view of caller-supplied bytes)."""
    if isinstance(source, (bytes, bytearray, memoryview)):
        return memoryview(source).cast("B") if isinstance(source, memoryview) else memoryview(source), None
    if isinstance(source, (str, os.PathLike)):
        with open(source, "rb") as handle:
            return memoryview(handle.read()), os.fspath(source)
    if isinstance(source, io.IOBase) or hasattr(source, "read"):
        return memoryview(source.read()), getattr(source, "name", None)
    raise TypeError(f"cannot read a C3D file from {type(source).__name__}")


def _plausibility(buf: memoryview, processor: Processor, parameter_offset: int, size: int) -> int:
    """How plausible the header and first record look when decoded as ``processor``."""
    candidate = codec(processor)
    header = Header.decompile(buf[:HEADER_SIZE], candidate)
    score = 0
    if 0 < header.frame_rate < 1e6:
        score += 2
    if header.scale != 0 and 1e-9 < abs(header.scale) < 1e6:
        score += 2
    if 0 < block_offset(header.data_start) <= size:
        score += 1
    first = walk_chain(buf, parameter_offset + PARAMETER_HEADER_SIZE, size, candidate)
    score += min(len(first.records), 10)
    return score


def _processor(buf: memoryview, parameter_offset: int, size: int, findings: list[Finding]) -> Processor:
    at = parameter_offset + 3
    byte = buf[at]
    if byte in Processor._value2member_map_:
        return Processor(byte)
    if byte in LEGACY_PROCESSOR_CODES:
        processor = LEGACY_PROCESSOR_CODES[byte]
        findings.append(Finding("PROCESSOR_LEGACY_CODE", Severity.WARNING, at,
                                f"processor byte {byte} instead of {processor.value}",
                                f"read as {processor.label}"))
        return processor
    processor = max(Processor, key=lambda p: _plausibility(buf, p, parameter_offset, size))
    findings.append(Finding("PROCESSOR_UNKNOWN", Severity.WARNING, at,
                            f"processor byte {byte} is not 84, 85 or 86",
                            f"inferred {processor.label} from the most plausible header and records"))
    return processor


def read(source: Source) -> C3DFile:
    """Read a C3D file from a path, bytes, a memoryview or a binary file object."""
    buf, name = _load(source)
    size = len(buf)
    if size < HEADER_SIZE:
        raise C3DError(f"{size} bytes is shorter than the 512-byte header", size)
    if buf[1] != DATA_FORMAT_KEY:
        raise C3DError(f"key byte is 0x{buf[1]:02x}, not 0x50: not a C3D file", 1)
    parameter_block = buf[0]
    parameter_offset = block_offset(parameter_block)
    if parameter_block < 2 or parameter_offset + PARAMETER_HEADER_SIZE > size:
        raise C3DError(f"parameter section pointer {parameter_block} lies outside the file", 0)

    findings: list[Finding] = []
    processor = _processor(buf, parameter_offset, size, findings)
    number_codec = codec(processor)
    header = Header.decompile(buf[:HEADER_SIZE], number_codec)

    header_data = block_offset(header.data_start)
    chain_start = parameter_offset + PARAMETER_HEADER_SIZE
    bound = header_data if chain_start < header_data <= size else size
    chain = walk_chain(buf, chain_start, bound, number_codec)
    findings.extend(chain.findings)
    groups, parameters = build_groups(chain.records, number_codec)

    data_block = data_start_block(groups, header, chain.end, size)
    geometry = resolve_geometry(groups, header, data_block, size) if data_block else None
    calibration = resolve_calibration(groups, geometry.analog_channels if geometry else 0,
                                      geometry.float_storage if geometry else False)
    spans = _tile(buf, parameter_offset, chain, geometry, number_codec)
    return C3DFile(buffer=buf, processor=processor, codec=number_codec, header=header,
                   parameter_offset=parameter_offset, chain=chain, groups=groups, parameters=parameters,
                   geometry=geometry, calibration=calibration, spans=spans,
                   findings=sorted(findings, key=lambda f: f.offset), source=name)


def _tile(buf: memoryview, parameter_offset: int, chain, geometry: Optional[DataGeometry],
          number_codec: Codec) -> list[SpanLike]:
    """Cut the whole buffer into spans, in file order, leaving no byte out."""
    size = len(buf)
    spans: list[SpanLike] = [Span(SpanKind.HEADER, 0, buf[:HEADER_SIZE])]
    if parameter_offset > HEADER_SIZE:
        spans.append(gap(buf, HEADER_SIZE, parameter_offset, GapReason.BEFORE_PARAMETERS))
    spans.append(Span(SpanKind.PARAMETER_HEADER, parameter_offset,
                      buf[parameter_offset:parameter_offset + PARAMETER_HEADER_SIZE]))
    spans.extend(chain.spans())

    section_end = geometry.start if geometry else size
    declared_end = min(parameter_offset + buf[parameter_offset + 2] * BLOCK, section_end)
    after_chain = {ChainEnd.TERMINATOR: GapReason.TERMINATOR, ChainEnd.ZERO_ID: GapReason.TERMINATOR,
                   ChainEnd.BROKEN: GapReason.UNPARSED}.get(chain.ended_by, GapReason.PADDING)
    if after_chain == GapReason.UNPARSED:
        declared_end = section_end
    _add_gap(spans, buf, chain.end, max(declared_end, chain.end), after_chain)
    _add_gap(spans, buf, max(declared_end, chain.end), section_end, GapReason.SPARE)
    if geometry is None:
        return spans
    if geometry.end > geometry.start:
        spans.append(Span(SpanKind.DATA, geometry.start, buf[geometry.start:geometry.end]))
    _tile_after_data(spans, buf, geometry)
    return spans


def _add_gap(spans: list[SpanLike], buf: memoryview, start: int, end: int, reason: str) -> None:
    if end > start:
        spans.append(gap(buf, start, end, reason))


def _tile_after_data(spans: list[SpanLike], buf: memoryview, geometry: DataGeometry) -> None:
    """Bytes after the last whole frame: a partial frame, block padding (whose fill is not
    always zero), one extra all-zero block, and whatever else follows as tail (spec §5.6)."""
    size, end = len(buf), geometry.end
    if end >= size:
        return
    if geometry.truncated:
        spans.append(Span(SpanKind.TAIL, end, buf[end:size], "partial_frame"))
        return
    padded = min(round_up_to_block(end), size)
    _add_gap(spans, buf, end, padded, GapReason.PADDING)
    extra = min(padded + BLOCK, size)
    if extra > padded and not any(buf[padded:extra]) and extra == size:
        spans.append(gap(buf, padded, extra, GapReason.PADDING))
        return
    if size > padded:
        spans.append(Span(SpanKind.TAIL, padded, buf[padded:size]))
