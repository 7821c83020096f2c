"""Canonical writer (repair, convert): one deterministic layout for any file the reader understood.

The canonical form (documented in CANONICAL.md, a promise to users):

* header at block 1, parameter section at block 2 (``01 50 nblocks processor``), data
  right after it, the last block zero-padded;
* groups in order of first appearance (of the group record, or of the first parameter
  when the group record is missing), each followed by its parameters in source order;
* group IDs 1..N in that order (``IdMode.SEQUENTIAL``) or fixed IDs for the common groups
  (``IdMode.STANDARD``), every parameter carrying its group's ID;
* every next-offset exact, the last record's 0, then zero fill;
* names, lock flags, types, dimensions, descriptions and value bytes copied verbatim,
  except where a processor conversion re-encodes numbers or a declared rewrite changes a
  value (header sync, added required parameters) — each such change is a finding;
* header words derived from the reconciled model, reserved words and events copied;
* frames copied verbatim (or re-encoded for another processor), bytes after the data kept.

What is derived, and under which rewrite code, is defined once in :mod:`c3dfix.derivations`;
the diff harness accepts exactly those rewrites.  Canonical output is idempotent: writing the
canonical form of a canonical file gives the same bytes.

``processor=None`` keeps the source's processor, here and in every function that takes one
(:func:`c3dfix.repair`, :func:`c3dfix.write`, batch); the default is Intel.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from ..codecs import Codec, NotRepresentable, Processor, codec
from ..datasection import BLOCK, round_up_to_block
from ..derivations import (
    HEADER_SYNCED,
    ID_RENUMBERED,
    LABEL_RANGE_WORDS,
    LABEL_RANGE_ZEROED,
    STORAGE_CONVERTED,
    IdMode,
    StorageMode,
    header_words,
    reconciled_scale,
)
from ..errors import CanonicalError
from ..findings import Finding
from ..header import FIELD_OFFSETS, HEADER_SIZE
from ..model import C3DFile
from ..storage import ConvertedFrames, StorageError, convert_frames
from .frames import Tail, frame_bytes
from .section import ParameterSection
from .sync import Sync
from .zeros import count_outside_frames as zeros_outside_frames
from .zeros import report as report_zeros

__all__ = ["CanonicalError", "CanonicalResult", "canonical"]


@dataclass
class CanonicalResult:
    data: bytes
    findings: list[Finding] = field(default_factory=list)
    coordinate_error: float = 0.0  # largest quantisation error of a storage conversion
    analog_error: float = 0.0


def canonical(
    c3d: C3DFile,
    processor: Processor | None = Processor.INTEL,
    ids: IdMode | str = IdMode.SEQUENTIAL,
    storage: StorageMode | str | None = None,
) -> CanonicalResult:
    """The canonical bytes of ``c3d`` and the findings that say what was rewritten.
    ``processor=None`` keeps the source processor; ``storage`` converts the frames to float
    or integer storage, otherwise they keep theirs."""
    mode = IdMode(ids)
    target = codec(processor if processor is not None else c3d.processor)
    notes: list[Finding] = []
    try:
        converted = _convert_storage(c3d, target, None if storage is None else StorageMode(storage), notes)
        data = _write(c3d, target, mode, converted, notes)
    except NotRepresentable as error:  # a value derived while syncing (e.g. a rate) that cannot be stored
        raise CanonicalError(str(error)) from error
    result = CanonicalResult(data, notes)
    if converted is not None:
        result.coordinate_error, result.analog_error = converted.coordinate_error, converted.analog_error
    return result


def _convert_storage(
    c3d: C3DFile, target: Codec, storage: StorageMode | None, notes: list[Finding]
) -> ConvertedFrames | None:
    g = c3d.geometry
    if storage is None or g is None or (storage == StorageMode.FLOAT) == g.float_storage:
        return None
    try:
        converted = convert_frames(c3d, target, storage == StorageMode.FLOAT)
    except (StorageError, NotRepresentable) as error:
        raise CanonicalError(str(error)) from error
    notes.append(
        STORAGE_CONVERTED.finding(
            g.start,
            f"{'float' if g.float_storage else 'integer'} -> {storage} storage, scale {converted.scale:g}; "
            f"largest error: coordinates {converted.coordinate_error:g}, analog {converted.analog_error:g}",
        )
    )
    return converted


def _write(c3d: C3DFile, target: Codec, mode: IdMode, converted: ConvertedFrames | None, notes: list[Finding]) -> bytes:
    frames = c3d.frame_count
    scale = converted.scale if converted is not None else reconciled_scale(c3d)
    section = ParameterSection.from_source(c3d, target, notes)
    sync = Sync(section, c3d, notes)
    sync.structure(frames, scale, converted)
    sync.salvage()
    sync.provenance()
    sync.long_frame_count(frames)
    ids = section.assign_ids(mode)
    old = [group.source_id for group in section.groups if group.source_id is not None]
    if ids[: len(old)] != old:
        notes.append(ID_RENUMBERED.finding(c3d.parameter_offset, f"group IDs {old} -> {ids[: len(old)]}"))
    data_block = 2 + section.blocks()
    sync.data_start(data_block)  # same size: the value changes, not the record
    header = _header(c3d, target, data_block, scale, notes)
    to_dec = target.processor is Processor.DEC and c3d.processor is not Processor.DEC
    zeros = zeros_outside_frames(c3d) if to_dec else Counter()
    frame_data = frame_bytes(c3d, target, converted, zeros)
    end = HEADER_SIZE + section.blocks() * BLOCK + len(frame_data)
    tail = Tail(c3d)
    sync.rotation_moved(tail.start, tail.moved_blocks(end))
    tail_bytes = tail.bytes(target, notes, zeros) if tail.spans else b""
    report_zeros(zeros, c3d.processor, target.processor, notes, c3d.parameter_offset)
    body = header + section.compile(ids) + frame_data
    if tail_bytes:
        body = body.ljust(tail.placed_at(end), b"\0") + tail_bytes
    return body.ljust(round_up_to_block(len(body)), b"\0")


def _close(stored: object, derived: object) -> bool:
    """Close enough to say nothing about (the writer still writes the derived value)."""
    if isinstance(derived, float):
        return stored == derived or bool(np.isclose(float(stored), derived))  # type: ignore[arg-type]
    return stored == derived


def _header(c3d: C3DFile, target: Codec, data_block: int, scale: float, notes: list[Finding]) -> bytes:
    h = c3d.header
    changes = header_words(c3d, parameter_block=2, data_block=data_block, scale=scale)
    for name, value in changes.items():
        if not _close(h.values[name], value):
            notes.append(HEADER_SYNCED.finding(0, f"header {name} {h.values[name]} -> {value}"))
    if any(h.values[name] for name in LABEL_RANGE_WORDS):
        words = ", ".join(str(h.values[name]) for name in LABEL_RANGE_WORDS)
        notes.append(LABEL_RANGE_ZEROED.finding(FIELD_OFFSETS[LABEL_RANGE_WORDS[0]], f"words 148-149 = {words}"))
        changes.update(dict.fromkeys(LABEL_RANGE_WORDS, 0))
    try:
        return h.compile(target, **changes)
    except NotRepresentable as error:
        raise CanonicalError(f"a header value cannot be stored as {target.processor.label}: {error}") from error
