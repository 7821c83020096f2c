"""Deciding the data-section geometry from the header and the parameters.

The parameters are the documented master copy of every structural value and the header
words are the fallback (spec §3.1, §5.5).  Every integer that can never be negative is read
unsigned (spec §2.2), and every parameter is read through its type (seed note 14: a frame
count may be stored as a real).
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from .datasection import AnalogCalibration, DataGeometry, block_offset, pad
from .errors import ParameterTypeError
from .header import Header
from .parameters import GroupTable, Parameter

MAX_SIXTEEN_BIT = 65535


def _count(parameter: Optional[Parameter]) -> Optional[int]:
    """A non-negative count stored as int16 (read unsigned), byte or integral real."""
    if parameter is None or parameter.is_char:
        return None
    try:
        values = parameter.ints(unsigned=True)
    except ParameterTypeError:
        return None
    return int(values.reshape(-1)[0]) if values.size else None


def _real(parameter: Optional[Parameter]) -> Optional[float]:
    if parameter is None or parameter.is_char or not parameter.floats().size:
        return None
    return float(parameter.floats().reshape(-1)[0])


def _param(groups: GroupTable, group: str, name: str) -> Optional[Parameter]:
    found = groups.get(group)
    return found.get(name) if found is not None else None


def trial_frame(parameter: Optional[Parameter]) -> Optional[int]:
    """TRIAL:ACTUAL_START/END_FIELD: two unsigned 16-bit words, low word first, high x 65536."""
    if parameter is None or parameter.is_char:
        return None
    try:
        words = parameter.ints(unsigned=True).reshape(-1)
    except ParameterTypeError:
        return None
    if words.size < 2:
        return None
    return int(words[0]) + int(words[1]) * 65536


def declared_frame_count(groups: GroupTable, header: Header) -> int:
    """N by the priority of spec §5.5: POINT:FRAMES, then (at 65535) POINT:LONG_FRAMES or the
    TRIAL fields, then the header's frame range."""
    frames = _count(_param(groups, "POINT", "FRAMES"))
    if frames is None:
        real = _real(_param(groups, "POINT", "FRAMES"))
        frames = int(real) if real is not None and np.isfinite(real) and real >= 0 else None
    if frames is None or frames == MAX_SIXTEEN_BIT:
        long_frames = _real(_param(groups, "POINT", "LONG_FRAMES"))
        if long_frames is not None and np.isfinite(long_frames) and long_frames > 0:
            return int(long_frames)
        start = trial_frame(_param(groups, "TRIAL", "ACTUAL_START_FIELD"))
        end = trial_frame(_param(groups, "TRIAL", "ACTUAL_END_FIELD"))
        if start is not None and end is not None and end >= start:
            return end - start + 1
    if frames is not None:
        return frames
    first, last = header.first_frame, header.last_frame
    return last - first + 1 if last >= first and (first or last) else 0


def data_start_block(groups: GroupTable, header: Header, earliest: int, size: int) -> Optional[int]:
    """The first candidate block (POINT:DATA_START, then header word 9) that starts at or
    after ``earliest`` (the end of the parameter records) and inside the file."""
    for block in (_count(_param(groups, "POINT", "DATA_START")), header.data_start):
        if block and block > 1 and earliest <= block_offset(block) <= size:
            return block
    return None


def resolve_geometry(groups: GroupTable, header: Header, data_block: int, size: int) -> DataGeometry:
    points = _count(_param(groups, "POINT", "USED"))
    if points is None:
        points = header.point_count
    scale = _real(_param(groups, "POINT", "SCALE"))
    if scale is None:
        scale = header.scale
    samples = header.analog_samples_per_frame
    if samples == 0:
        analog_rate = _real(_param(groups, "ANALOG", "RATE"))
        point_rate = _real(_param(groups, "POINT", "RATE")) or header.frame_rate
        if analog_rate and point_rate:
            samples = max(1, int(round(analog_rate / point_rate)))
    channels = _count(_param(groups, "ANALOG", "USED"))
    if channels is None:
        channels = header.analog_per_frame // samples if samples else 0
    return DataGeometry(start=block_offset(data_block), point_count=points, analog_channels=channels,
                        samples_per_frame=max(samples, 1) if channels else samples, float_storage=scale < 0,
                        scale=scale, declared_frames=declared_frame_count(groups, header), file_size=size)


def overflow_family(groups: GroupTable, group: str, base: str) -> list[Parameter]:
    """``base``, ``base2``, ``base3`` ... in suffix order: one logical array (spec §6.3)."""
    found = groups.get(group)
    if found is None:
        return []
    family = []
    for suffix in ["", *map(str, range(2, 100))]:
        parameter = found.get(base + suffix)
        if parameter is None:
            if suffix:
                break
            continue
        family.append(parameter)
    return family


def _family_values(family: list[Parameter], unsigned: bool) -> Optional[np.ndarray]:
    parts = []
    for parameter in family:
        if parameter.is_char:
            continue
        if parameter.type_name == "float":
            parts.append(parameter.floats().reshape(-1, order="F"))
        else:
            parts.append(parameter.ints(unsigned=unsigned).astype(np.float64).reshape(-1, order="F"))
    return np.concatenate(parts) if parts else None


def analog_format_unsigned(groups: GroupTable) -> bool:
    parameter = _param(groups, "ANALOG", "FORMAT")
    if parameter is None or not parameter.is_char:
        return False
    strings = parameter.strings()
    return bool(strings) and strings[0].strip().upper() == "UNSIGNED"


def resolve_calibration(groups: GroupTable, channels: int, float_storage: bool) -> AnalogCalibration:
    unsigned = analog_format_unsigned(groups)
    offsets = _family_values(overflow_family(groups, "ANALOG", "OFFSET"), unsigned)
    scales = _family_values(overflow_family(groups, "ANALOG", "SCALE"), unsigned=False)
    gen_scale = _real(_param(groups, "ANALOG", "GEN_SCALE"))
    return AnalogCalibration(offsets=pad(offsets, channels, 0.0), scales=pad(scales, channels, 1.0),
                             gen_scale=1.0 if gen_scale is None else gen_scale,
                             unsigned=unsigned and not float_storage)
