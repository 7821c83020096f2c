"""The tolerant reader: bytes -> spans -> model, in the order the format imposes (format §1, §7.2).

Header byte 0 locates the parameter section, whose byte 3 names the processor; only then can
the header words be decoded, the record chain walked and the data section sized.  Every byte
the reader passes over lands in exactly one span, and only a file that cannot be a C3D at
all (too short, wrong key byte, parameter pointer outside the file) raises
:class:`~c3dfix.errors.C3DError`.
"""

from __future__ import annotations

import io
import mmap
import os
from typing import BinaryIO

from ..datasection import block_offset
from ..errors import C3DError
from ..header import DATA_FORMAT_KEY, HEADER_SIZE
from ..model import C3DFile
from ..records import PARAMETER_HEADER_SIZE
from .context import ReadContext
from .span_tiling import tile
from .stages import FRAME_CHECK, STAGES

Source = str | os.PathLike | bytes | bytearray | memoryview | BinaryIO


# a file up to this size is read in one call, a bigger one memory-mapped: the first touch of a
# mapped page costs more than copying it (over the 155 real files, 121 MB, a repair took 0.1 s
# longer mapped than read), and the walks over a big file's frames give its pages back
WHOLE_READ_BYTES = 64 * 2**20


def _load(source: Source) -> tuple[memoryview, str | None]:
    """A view of the input: one read of a path up to :data:`WHOLE_READ_BYTES`, a read-only
    memory map of a bigger one (pages are read only when decoding touches them), the caller's
    bytes, or one read of a file object."""
    if isinstance(source, (bytes, bytearray, memoryview)):
        return memoryview(source).cast("B") if isinstance(source, memoryview) else memoryview(source), None
    if isinstance(source, (str, os.PathLike)):
        with open(source, "rb") as handle:
            size = os.fstat(handle.fileno()).st_size
            if size <= WHOLE_READ_BYTES:  # (a file shorter than the header too: refused below)
                return memoryview(handle.read()), os.fspath(source)
            return memoryview(mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ)), os.fspath(source)
    if isinstance(source, io.IOBase) or hasattr(source, "read"):
        return memoryview(source.read()), getattr(source, "name", None)
    raise TypeError(f"cannot read a C3D file from {type(source).__name__}")


def read(source: Source, strict: bool = False) -> C3DFile:
    """Read a C3D file from a path, bytes, a memoryview or a binary file object.

    Quirks become findings (``C3DFile.findings``); with ``strict=True`` the first finding of
    severity warning or error raises :class:`~c3dfix.errors.StrictModeError` instead."""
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

    ctx = ReadContext(buf, parameter_offset)
    for stage in STAGES:
        ctx.record(stage.run(ctx))
    chain, geometry = ctx.require_chain(), ctx.geometry
    assert ctx.processor is not None  # recorded by the first stage
    c3d = C3DFile(
        buffer=buf,
        processor=ctx.processor,
        codec=ctx.require_codec(),
        header=ctx.require_header(),
        parameter_offset=parameter_offset,
        chain=chain,
        groups=ctx.require_groups(),
        geometry=geometry,
        calibration=ctx.require_calibration(),
        pieces=tile(buf, parameter_offset, chain, geometry),
        structural_findings=ctx.findings,
        extent=ctx.extent,
        frame_check=FRAME_CHECK,
        source=name,
    )
    if strict:
        c3d.raise_for_findings()
    return c3d


__all__ = ["Source", "read"]
