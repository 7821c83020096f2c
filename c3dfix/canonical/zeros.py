"""Negative zeros on their way into DEC, where they become +0.0.

The conversion is exact for every other real, and a -0.0 decodes equal to +0.0, so nothing
refuses it; but a sign bit is information a user may have relied on (12 of 52 real files
tried hold -0.0 analog samples or parameter values), so it is counted and said, not dropped
in silence.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from ..codecs import Codec, Processor
from ..derivations import NEGATIVE_ZERO_CLEARED
from ..findings import Finding
from ..model import C3DFile
from ..records import TYPE_FLOAT

NEGATIVE_ZERO_BITS = 0x80000000  # IEEE binary32 -0.0


def negative_zeros(raw: bytes | memoryview | np.ndarray, source: Codec) -> int:
    """How many of the reals in ``raw`` (stored by ``source``) are -0.0."""
    dtype = source.ieee_float_dtype
    if dtype is None:  # DEC has no -0.0 to lose
        return 0
    words = np.frombuffer(raw, dtype=np.dtype(dtype.str.replace("f", "u")))  # the same bytes as integers
    return int(np.count_nonzero(words == NEGATIVE_ZERO_BITS))


def count_outside_frames(c3d: C3DFile) -> Counter[str]:
    """-0.0 in the header's reals and in every real parameter, by where they are."""
    found: Counter[str] = Counter()
    header = c3d.header.values
    reals = np.array([header["scale"], header["frame_rate"], *header["event_times"]], dtype=np.float32)
    found["header"] = int(np.count_nonzero((reals == 0) & np.signbit(reals)))
    for parameter in c3d.parameters:
        if parameter.record.type_code == TYPE_FLOAT:
            group = parameter.group.name if parameter.group is not None else "?"
            found[f"{group}:{parameter.name}"] += negative_zeros(parameter.record.data, c3d.codec)
    return found


def report(found: Counter[str], source: Processor, target: Processor, notes: list[Finding], offset: int) -> None:
    total = sum(found.values())
    if not total or source is Processor.DEC or target is not Processor.DEC:
        return
    places = ", ".join(f"{where} {count}" for where, count in found.most_common() if count)
    notes.append(NEGATIVE_ZERO_CLEARED.finding(offset, f"{total} negative zeros stored as +0.0 ({places})"))
