"""Everything the canonical form derives rather than copies, defined once.

The declared rewrites (:mod:`c3dfix.rewrites`) write these values and the diff accepts them
through the same rewrite objects, so a value is derived in one place.  This module holds:

* the names and descriptions of what c3dfix adds (the added-parameter marker, the orphans
  group, the salvage group), the fixed group IDs and the limits of the canonical form (its
  options are in :mod:`c3dfix.options`);
* the derived values: the header words and the structural parameters computed from the
  reconciled model of the source, and where the bytes after the frames go.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .codecs import UINT16_MAX
from .datasection import BLOCK, round_up_to_block
from .header import DATA_FORMAT_KEY
from .layout import SpanKind, SpanLike, TailReason
from .records import TYPE_FLOAT, TYPE_INT16

if TYPE_CHECKING:
    from .model import C3DFile

# --- what c3dfix adds, and how it names it -------------------------------------------------------

ADDED_DESCRIPTION = b"added by c3dfix"  # the description of every required record c3dfix adds
LONG_FRAMES_DESCRIPTION = b"Number of frames beyond 65535"  # format C12's own wording
TRIAL_START_DESCRIPTION = b"First frame of the trial"  # the TRIAL fields a long count adds (format §5.5)
TRIAL_END_DESCRIPTION = b"Last frame of the trial"
SALVAGE_GROUP = "C3DFIX_SALVAGE"
SALVAGE_PREFIX = "BYTES_"
ORPHANS_PREFIX = "ORPHANS_ID"
PROVENANCE_GROUP = "C3DFIX"  # facts about how the file was made that a reader must see
PROVENANCE_DESCRIPTION = b"c3dfix: how this file was made"
INCOMPLETE_NAME = "INCOMPLETE"  # C3DFIX:INCOMPLETE, the source's SOURCE_TRUNCATED message
INCOMPLETE_DESCRIPTION = b"c3dfix: the source was incomplete; what was declared and what was recovered"


def orphans_group_name(group_id: int) -> str:
    """The group record written for parameters whose group record is missing."""
    return f"{ORPHANS_PREFIX}{group_id}"


def orphans_group_description(group_id: int) -> bytes:
    return f"c3dfix: parameters whose group record (id {group_id}) was missing".encode()


def salvage_name(offset: int) -> str:
    """The salvage parameter holding the unparsed bytes that started at ``offset`` in the source."""
    return f"{SALVAGE_PREFIX}{offset}"


def salvage_description(length: int, offset: int) -> bytes:
    return f"{length} unparsed bytes from offset {offset}".encode()


def partial_frame_description(length: int, offset: int) -> bytes:
    return f"{length} bytes of a frame cut at the end of the source, from offset {offset}".encode()


# --- limits and fixed IDs of the canonical form ----------------------------------------------------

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
CANONICAL_PARAMETER_BLOCK = 2  # the header is block 1, the parameter section follows it
MAX_GROUPS = 127  # the group ID is a signed byte
MAX_PARAMETER_BLOCKS = 255  # the block count is one byte
ARRAY_PART = 255  # entries per record of an overflow family (LABELS, LABELS2, ...; format §6.3)
ARRAY_FILLS = {"SCALE": (TYPE_FLOAT, 1.0), "OFFSET": (TYPE_INT16, 0)}  # ANALOG arrays: type, default entry

# --- derived header words --------------------------------------------------------------------------


def reconciled_scale(c3d: C3DFile) -> float:
    """The point scale the header and POINT:SCALE share (a storage conversion brings its own)."""
    if c3d.geometry is not None:
        return c3d.geometry.scale
    return c3d.header.scale or -1.0


def frame_range(first_frame: int, frames: int) -> tuple[int, int]:
    """Header words 4 and 5 for ``frames`` frames: a long file (more than 65535) that cannot
    keep its first frame number says 1..65535 and leaves the count to POINT:LONG_FRAMES."""
    first = first_frame or 1
    if frames > UINT16_MAX and first + frames - 1 > UINT16_MAX:
        return 1, UINT16_MAX
    return min(first, UINT16_MAX), min(first + frames - 1, UINT16_MAX) if frames else 0


LongCount = tuple[str, str, int, tuple[int, ...], list[float], bytes]  # group, name, type, dims, values, description


def long_count_encodings(first_frame: int, frames: int) -> list[LongCount]:
    """Every encoding of a count of more than 65535 frames beside the clamped header range
    and POINT:FRAMES (format §5.5, C12): POINT:LONG_FRAMES, a real, and the TRIAL fields, two
    16-bit words each (low word first), from the first frame the header states."""
    first, _ = frame_range(first_frame, frames)
    last = first + frames - 1
    return [
        ("POINT", "LONG_FRAMES", TYPE_FLOAT, (), [float(frames)], LONG_FRAMES_DESCRIPTION),
        ("TRIAL", "ACTUAL_START_FIELD", TYPE_INT16, (2,), [first & UINT16_MAX, first >> 16], TRIAL_START_DESCRIPTION),
        ("TRIAL", "ACTUAL_END_FIELD", TYPE_INT16, (2,), [last & UINT16_MAX, last >> 16], TRIAL_END_DESCRIPTION),
    ]


def rate_ratio(c3d: C3DFile) -> int:
    """Header word 10 of a file without analog channels: ANALOG:RATE / POINT:RATE when that
    is a whole number (readers check it, C9), else the word as it was."""
    analog_rate = c3d.first_value("ANALOG:RATE")
    point_rate = c3d.point_rate
    if analog_rate and point_rate and np.isfinite(analog_rate / point_rate):
        ratio = analog_rate / point_rate
        if ratio == int(ratio) and 1 <= ratio <= UINT16_MAX:
            return int(ratio)
    return c3d.header.analog_samples_per_frame


def declared_counts(c3d: C3DFile) -> tuple[int, int, int]:
    """(points, analog channels, samples per frame) the canonical form states: the data
    section's, or, for an incomplete source whose data section was never reached, what the
    source declares (POINT:USED and ANALOG:USED, else the header words), so a trial cut short
    keeps its markers and channels and is a valid 0-frame file."""
    g = c3d.geometry
    if g is not None:
        return g.point_count, g.analog_channels, g.samples_per_frame
    extent = c3d.extent
    if extent is None or extent.complete:
        return 0, 0, 1
    samples = extent.header_samples_per_frame or 1
    points = extent.used_points if extent.used_points is not None else extent.header_points
    values = extent.header_analog_values  # word 3: channels x samples; some writers store the channels
    per_frame = values // samples if values % samples == 0 else values
    channels = extent.used_analog if extent.used_analog is not None else per_frame
    return points, channels, samples


def salvaged_tail(c3d: C3DFile, span: SpanLike) -> bool:
    """Tail bytes the canonical form keeps in the salvage group rather than after the frames,
    where a reader would take them for more frames or for padding: a partial last frame, and
    what follows the parameters of an incomplete source that never reached its data."""
    if span.reason == TailReason.PARTIAL_FRAME:
        return True
    return span.reason == TailReason.NO_DATA_SECTION and c3d.incomplete


def kept_tail(c3d: C3DFile) -> list[SpanLike]:
    """The tail spans the canonical form keeps after the frames (the others are salvaged)."""
    return [
        span
        for span in c3d.pieces  # the spans without the records' (no record object is made)
        if not isinstance(span, int) and span.kind == SpanKind.TAIL and not salvaged_tail(c3d, span)
    ]


def tail_placed_at(body_end: int, tail_start: int) -> int:
    """Where the canonical form puts the kept tail after ``body_end`` bytes of header,
    parameters and frames: the next block boundary plus the source's offset within its
    block, so block pointers into the tail (ROTATION:DATA_START) move by whole blocks."""
    return round_up_to_block(body_end) + tail_start % BLOCK


def blocks_moved(body_end: int, tail_start: int) -> int:
    """How many blocks the kept tail that started at ``tail_start`` moves."""
    return (tail_placed_at(body_end, tail_start) - tail_start) // BLOCK


def header_words(c3d: C3DFile, *, parameter_block: int, data_block: int | None, scale: float) -> dict[str, object]:
    """The structural header words of the canonical form of ``c3d``, for a layout whose
    parameter section starts at ``parameter_block`` and data at ``data_block`` (None: not
    derived, the file has no data section).  Every other header word is copied."""
    points, channels, samples = declared_counts(c3d)
    first, last = frame_range(c3d.header.first_frame, c3d.frame_count)
    words: dict[str, object] = {
        "parameter_block": parameter_block,
        "key": DATA_FORMAT_KEY,
        "point_count": points,
        "analog_per_frame": channels * samples,
        "first_frame": first,
        "last_frame": last,
        "scale": scale,
        "analog_samples_per_frame": samples if channels else rate_ratio(c3d),
        "frame_rate": c3d.point_rate,
    }
    if data_block is not None:
        words["data_start"] = data_block
    return words


# --- derived structural parameters -----------------------------------------------------------------


@dataclass(frozen=True)
class StructuralValue:
    """A parameter the canonical form guarantees.  ``synced``: an existing record's first value
    is rewritten to ``value`` (PARAMETER_SYNCED); otherwise the source's value wins and the
    record is only added, with ``value``, when it is missing (PARAMETER_ADDED)."""

    group: str
    name: str
    type_code: int
    value: float
    synced: bool
    locked: bool = True

    @property
    def key(self) -> str:
        return f"{self.group}:{self.name}"


def structural_values(c3d: C3DFile, frames: int, scale: float) -> list[StructuralValue]:
    """What POINT, ANALOG and FORCE_PLATFORM must hold for ``frames`` frames at ``scale``."""
    points, channels, samples = declared_counts(c3d)
    rate = c3d.point_rate
    values = [
        StructuralValue("POINT", "USED", TYPE_INT16, points, synced=True),
        StructuralValue("POINT", "SCALE", TYPE_FLOAT, scale, synced=True),
        StructuralValue("POINT", "RATE", TYPE_FLOAT, rate, synced=False),
        StructuralValue("POINT", "DATA_START", TYPE_INT16, 0, synced=False),  # the block: set with the layout
        StructuralValue("POINT", "FRAMES", TYPE_INT16, min(frames, UINT16_MAX), synced=True),
        StructuralValue("ANALOG", "USED", TYPE_INT16, channels, synced=True),
        StructuralValue("FORCE_PLATFORM", "USED", TYPE_INT16, 0, synced=False, locked=False),
    ]
    if channels:
        values += [
            StructuralValue("ANALOG", "RATE", TYPE_FLOAT, rate * samples, synced=False),
            StructuralValue("ANALOG", "GEN_SCALE", TYPE_FLOAT, 1.0, synced=False),
        ]
    return values
