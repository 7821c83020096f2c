"""Analog channels: ANALOG:USED against the labels, descriptions and units, and the samples (§5.3, K8).

ANALOG_CALIBRATION_SHORT (:mod:`c3dfix.reading.analog_calibration`) already says when SCALE or
OFFSET is short, and REQUIRED_PARAMETER_MISSING when LABELS is missing altogether; this family
adds the other arrays of one entry per channel, repeated labels, and, from the samples (with
the frame check), the channels that reach the limits of a 16-bit converter.  Findings only.
"""

from __future__ import annotations

import math
import weakref
from collections import Counter, defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..calibration import overflow_family
from ..columns import reduce_columns
from ..findings import Finding, Rule, Severity, listing, plural
from ..force_platforms import ForcePlatforms
from ..frameblocks import ANALOG_RAW, Decoded, scan
from ..parameters import GroupTable, Parameter, decode_text
from .context import ReadContext

if TYPE_CHECKING:
    from ..model import C3DFile

ANALOG_LABELS_SHORT = Rule(
    "ANALOG_LABELS_SHORT",
    Severity.WARNING,
    "ANALOG:LABELS has fewer entries than channels (K8)",
    "the entries of ANALOG:LABELS, LABELS2, ... are fewer than ANALOG:USED",
    "reported; the unnamed channels are shown as A<number>, nothing is added",
)
ANALOG_DESCRIPTIONS_SHORT = Rule(
    "ANALOG_DESCRIPTIONS_SHORT",
    Severity.INFO,
    "ANALOG:DESCRIPTIONS or ANALOG:UNITS has fewer entries than channels, or is missing (K8)",
    "the entries of DESCRIPTIONS (+ DESCRIPTIONS2 ...) or UNITS (+ UNITS2 ...) are fewer than ANALOG:USED",
    "reported; nothing is added",
)
ANALOG_LABEL_DUPLICATE = Rule(
    "ANALOG_LABEL_DUPLICATE",
    Severity.INFO,
    "one label names two or more analog channels",
    "equal ANALOG:LABELS entries (leading and trailing blanks and case ignored) among the channels",
    "kept; a reader that looks channels up by label sees only one of them",
)
ANALOG_SATURATED = Rule(
    "ANALOG_SATURATED",
    Severity.INFO,
    "an analog channel no plate reads clips: samples at the limits of the 16-bit converter (§5.3)",
    "integer samples at or beyond -32767 or 32767 (0 or 65535 when unsigned); reals exactly -32768 or -32767 at the "
    "channel's minimum, 32767 at the maximum of a channel that also goes negative, or 65535 at its maximum",
    "reported with the channel's label and the sample count; plate channels are FP_CHANNEL_SATURATED",
)

RULES = (ANALOG_LABELS_SHORT, ANALOG_DESCRIPTIONS_SHORT, ANALOG_LABEL_DUPLICATE, ANALOG_SATURATED)

# the stored values a 16-bit converter clips at (format §5.3): signed, unsigned, and counts stored as reals
SIGNED_LIMITS = (-32767, 32767)  # at or beyond
UNSIGNED_LIMITS = (0, 65535)


def entries(family: list[Parameter]) -> int:
    """Entries of an array family: strings of a char array (its first dimension is the string
    length), values of a numeric one; a missing family has none."""
    count = 0
    for parameter in family:
        dimensions = parameter.dimensions
        if not parameter.is_char:
            count += parameter.record.element_count
        elif len(dimensions) <= 1:
            count += 1
        else:
            count += math.prod(dimensions[1:])
    return count


def channel_labels(groups: GroupTable, channels: int) -> list[str]:
    """ANALOG:LABELS (+ LABELS2 ...) for ``channels`` channels, stripped; missing ones named as
    the model names them (A001 ...)."""
    labels = [
        label.strip()
        for parameter in overflow_family(groups, "ANALOG", "LABELS")
        if parameter.is_char
        for label in parameter.strings()
    ]
    return labels[:channels] + [f"A{i + 1:03d}" for i in range(len(labels), channels)]


def label_keys(family: list[Parameter], count: int) -> list[bytes]:
    """The first ``count`` labels of a family as stored, leading and trailing blanks (spaces,
    NULs) stripped: bytes, so a file of a thousand labels decodes none to compare them."""
    labels: list[bytes] = []
    for parameter in family:
        if len(labels) >= count:
            break
        if parameter.is_char:
            labels += [raw.strip(b" \0") for raw in parameter.raw_strings()]
    return labels[:count]


def duplicates(labels: list[bytes]) -> dict[bytes, list[int]]:
    """Label (upper-cased) -> the 1-based positions it names, for the labels that name more
    than one (blank labels are not counted: they name nothing)."""
    keys = [label.upper() for label in labels]
    counts = Counter(keys)
    if not any(n > 1 and key for key, n in counts.items()):
        return {}
    positions: dict[bytes, list[int]] = defaultdict(list)
    for index, key in enumerate(keys):
        if key and counts[key] > 1:
            positions[key].append(index + 1)
    return dict(positions)


def describe_duplicates(labels: list[bytes], repeated: dict[bytes, list[int]], what: str) -> str:
    """``2 labels name more than one point: 'RKNE' (12, 23), ...``"""
    shown = [f"{decode_text(labels[found[0] - 1])!r} ({', '.join(map(str, found))})" for found in repeated.values()]
    verb = "names" if len(repeated) == 1 else "name"
    return f"{plural(len(repeated), 'label')} {verb} more than one {what}: {listing(shown)}"


def _offset(family: list[Parameter], fallback: int) -> int:
    return family[0].record.offset if family else fallback


def check_channels(ctx: ReadContext, groups: GroupTable, channels: int) -> None:
    if not channels:
        return
    group = groups.get("ANALOG")
    where = group.record.offset if group is not None and group.record is not None else 0
    labels_family = overflow_family(groups, "ANALOG", "LABELS")
    present = entries(labels_family)
    if labels_family and present < channels:  # a missing LABELS is REQUIRED_PARAMETER_MISSING
        ctx.report(
            ANALOG_LABELS_SHORT,
            _offset(labels_family, where),
            f"ANALOG:LABELS has {present} entries for {plural(channels, 'channel')}",
        )
    short = []
    for base in ("DESCRIPTIONS", "UNITS"):
        family = overflow_family(groups, "ANALOG", base)
        count = entries(family)
        if count < channels:
            short.append((family, f"ANALOG:{base} " + (f"has {count} entries" if family else "is missing")))
    if short:
        ctx.report(
            ANALOG_DESCRIPTIONS_SHORT,
            _offset(short[0][0], where),
            "; ".join(text for _, text in short) + f" for {plural(channels, 'channel')}",
        )
    labels = label_keys(labels_family, min(present, channels))
    repeated = duplicates(labels)
    if repeated:
        ctx.report(
            ANALOG_LABEL_DUPLICATE,
            _offset(labels_family, where),
            f"ANALOG:LABELS: {describe_duplicates(labels, repeated, 'channel')}",
        )


@dataclass(frozen=True)
class SampleStatistics:
    """What the content checks need of every analog sample, gathered in one walk over the frames."""

    channels: int
    samples: int  # per channel
    nonzero: np.ndarray  # per channel: some stored sample is not 0 (NaN counts as not 0)
    saturated: np.ndarray  # per channel: samples at the converter's limits
    first_saturated: np.ndarray  # per channel: file offset of the first such sample, -1 when none
    first_sample: int  # file offset of channel 0's first sample
    word_size: int

    def channel_offset(self, channel: int) -> int:
        """File offset of the first sample of a channel (from 0)."""
        return self.first_sample + channel * self.word_size


@dataclass(frozen=True)
class _Limit:
    """One way a sample sits at a converter's limit: ``hit`` says which samples of a column do;
    ``applies`` says, from the channel's smallest and largest sample over the trial, whether
    those samples are clipped there (reals hold counts of either signedness, or scaled values:
    only a limit that is the channel's own extreme counts)."""

    hit: Callable[[np.ndarray], np.ndarray]
    applies: Callable[[float, float], bool] = lambda low, high: True


SIGNED = (
    _Limit(lambda column: column <= SIGNED_LIMITS[0]),
    _Limit(lambda column: column >= SIGNED_LIMITS[1]),
)
UNSIGNED = (
    _Limit(lambda column: column == UNSIGNED_LIMITS[0]),
    _Limit(lambda column: column == UNSIGNED_LIMITS[1]),
)
REALS = (
    _Limit(lambda column: (column == -32768.0) | (column == -32767.0), lambda low, high: low >= -32768.0),
    _Limit(lambda column: column == 32767.0, lambda low, high: high == 32767.0 and low < 0),  # signed counts
    _Limit(lambda column: column == 65535.0, lambda low, high: high == 65535.0),  # unsigned counts
)


class SampleScan:
    """:class:`SampleStatistics` gathered a block at a time by the walk the content checks share
    (:func:`c3dfix.frameblocks.scan`): per channel, whether any sample is not 0, and how many
    samples sit at the converter's limits (counted only in the blocks where the channel's
    minimum or maximum reaches one).

    Integer samples are clipped at -32767 / 32767 (0 / 65535 when unsigned).  Reals may hold
    signed counts, unsigned counts centred on 32768, or scaled values (format §5.3), so a real
    counts only when it is exactly a converter's code and the channel's own extreme: -32768 or
    -32767 at the bottom, 32767 at the top of a channel that also goes negative, 65535 at the top."""

    def __init__(self, c3d: C3DFile):
        g = self.geometry = c3d.geometry
        active = g is not None and g.frames > 0 and g.analog_channels > 0 and g.samples_per_frame > 0
        self.needs = frozenset({ANALOG_RAW}) if active else frozenset()
        if g is None or not active:
            return
        channels, unsigned = g.analog_channels, c3d.calibration.unsigned and not g.float_storage
        self.limits = REALS if g.float_storage else UNSIGNED if unsigned else SIGNED
        limits: tuple[float, float] = (-32767.0, 32767.0) if g.float_storage or not unsigned else UNSIGNED_LIMITS
        self.bottom, self.top = limits
        self.nonzero = np.zeros(channels, dtype=bool)
        self.low = np.full(channels, np.inf)
        self.high = np.full(channels, -np.inf)
        self.hits = np.zeros((len(self.limits), channels), dtype=np.int64)
        self.first = np.full((len(self.limits), channels), -1, dtype=np.int64)
        self.analog_start = g.point_words * g.word_size

    def visit(self, decoded: Decoded) -> None:
        g = self.geometry
        assert g is not None
        raw, block = decoded.analog_raw, decoded.block
        if not raw.size:
            return
        block_low = reduce_columns(np.fmin, raw)  # NaN ignored unless the whole column is NaN
        block_high = reduce_columns(np.fmax, raw)
        self.nonzero |= (block_low != 0) | (block_high != 0)
        self.low, self.high = np.fmin(self.low, block_low), np.fmax(self.high, block_high)
        reaching = np.flatnonzero((block_low <= self.bottom) | (block_high >= self.top))
        if not reaching.size:
            return
        # the channels that reach a limit, a row each (a column of a tall array is strided)
        columns = np.ascontiguousarray(raw[:, reaching].T)
        for index, limit in enumerate(self.limits):
            mask = limit.hit(columns)
            found = np.count_nonzero(mask, axis=1)
            self.hits[index, reaching] += found
            new = reaching[(found > 0) & (self.first[index, reaching] < 0)]
            if new.size:
                frame, sub = np.divmod(np.argmax(mask[np.searchsorted(reaching, new)], axis=1), g.samples_per_frame)
                self.first[index, new] = (
                    block.start
                    + frame * g.frame_size
                    + self.analog_start
                    + (sub * g.analog_channels + new) * g.word_size
                )

    def result(self) -> SampleStatistics | None:
        """The statistics, None without analog samples."""
        g = self.geometry
        if not self.needs or g is None:
            return None
        channels, low, high = g.analog_channels, self.low, self.high
        counted = np.array(
            [[limit.applies(float(low[c]), float(high[c])) for c in range(channels)] for limit in self.limits],
            dtype=bool,
        )
        hits = np.where(counted, self.hits, 0)
        first = np.where(counted & (hits > 0), self.first, np.iinfo(np.int64).max).min(axis=0)
        return SampleStatistics(
            channels,
            g.frames * g.samples_per_frame,
            self.nonzero,
            hits.sum(axis=0),
            np.where(first == np.iinfo(np.int64).max, -1, first),
            g.start + self.analog_start,
            g.word_size,
        )


# the statistics of a file whose frames were walked already (by the content checks), so that a
# later caller (the force plates' setups of the report's overview) does not walk them again
_TAKEN: weakref.WeakKeyDictionary[C3DFile, SampleStatistics | None] = weakref.WeakKeyDictionary()


def sample_statistics(c3d: C3DFile) -> SampleStatistics | None:
    """:class:`SampleScan` of every frame, in a walk of its own unless the content checks took
    them already (:func:`remember_statistics`); None without analog samples."""
    if c3d in _TAKEN:
        return _TAKEN[c3d]
    sampled = SampleScan(c3d)
    if c3d.geometry is not None:
        scan(c3d.buffer, c3d.geometry, c3d.codec, c3d.calibration, [sampled])
    return remember_statistics(c3d, sampled.result())


def remember_statistics(c3d: C3DFile, stats: SampleStatistics | None) -> SampleStatistics | None:
    """Keep what a walk over ``c3d``'s frames found for :func:`sample_statistics` (as long as the
    file lives: the frames of a read file do not change)."""
    _TAKEN[c3d] = stats
    return stats


def check_samples(c3d: C3DFile, stats: SampleStatistics, table: ForcePlatforms | None) -> list[Finding]:
    """ANALOG_SATURATED for the channels no plate of a known type reads (``table``: the file's plates)."""
    plate_channels = set(table.plate_channels()) if table is not None else set()
    clipped = [c for c in range(stats.channels) if stats.saturated[c] and c + 1 not in plate_channels]
    if not clipped:
        return []
    labels = c3d.analog_labels
    named = [f"{c + 1} ({labels[c]}): {stats.saturated[c]} of {stats.samples} samples" for c in clipped]
    first = min(int(stats.first_saturated[c]) for c in clipped)
    return [
        ANALOG_SATURATED.finding(
            first, f"{plural(len(clipped), 'channel')} at the converter's limits: {listing(named)}"
        )
    ]
