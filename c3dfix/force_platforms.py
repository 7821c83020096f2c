"""Force platforms as the FORCE_PLATFORM group describes them (format §6.5).

One :class:`Plate` per plate FORCE_PLATFORM:USED announces, with what TYPE, CORNERS, ORIGIN and
CHANNEL hold for it, read from the stored values and never completed: a parameter that holds
fewer plates than USED leaves the later plates' fields None.  The content checks
(:mod:`c3dfix.reading.force_platform_checks`) and the report page's top view of the plates
(:func:`c3dfix.describe.overview`) both read the group through :func:`force_platforms`.

:data:`PLATE_TYPES` lists the TYPE numbers the public documentation defines, with the analog
outputs each one records (in CHANNEL order) and the size of its CAL_MATRIX; the sources are
cited in docs/format.md §6.5.  Other numbers are kept as stored and named unknown.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np

from .parameters import Group, GroupTable, Parameter


@dataclass(frozen=True)
class PlateType:
    """What a TYPE number means: the outputs a plate of the type records, in CHANNEL order
    (empty when no public source lists them), and the rows x columns of the calibration
    matrix the type needs (None: it needs none)."""

    number: int
    name: str
    outputs: tuple[str, ...] = ()
    cal_matrix: tuple[int, int] | None = None

    @property
    def channels(self) -> int | None:
        """Analog channels a plate of the type needs, None when it is not published."""
        return len(self.outputs) or None


_TYPE2 = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
_TYPE3 = ("Fx12", "Fx34", "Fy14", "Fy23", "Fz1", "Fz2", "Fz3", "Fz4")
PLATE_TYPES: dict[int, PlateType] = {
    plate.number: plate
    for plate in (
        PlateType(1, "forces, centre of pressure and free moment", ("Fx", "Fy", "Fz", "Px", "Py", "Tz")),
        PlateType(2, "forces and moments", _TYPE2),
        PlateType(3, "eight corner outputs (Kistler)", _TYPE3),
        PlateType(4, "forces and moments with a 6 x 6 calibration matrix", _TYPE2, (6, 6)),
        PlateType(5, "eight corner outputs with a 6 x 8 calibration matrix", _TYPE3, (6, 8)),
        PlateType(
            6,
            "three forces at each of four corners with a 12 x 12 calibration matrix",
            tuple(f"F{axis}{corner}" for corner in "1234" for axis in "xyz"),
            (12, 12),
        ),
        PlateType(7, "eight corner outputs with an 8 x 8 calibration matrix", _TYPE3, (8, 8)),
        PlateType(11, "Kistler split-belt treadmill"),
        PlateType(12, "Kistler split-belt treadmill"),
        PlateType(21, "AMTI stairs"),
    )
}

# POINT:UNITS (format §6.1): the length units a file may state, in metres
METRES_PER_UNIT = {"mm": 0.001, "cm": 0.01, "dm": 0.1, "m": 1.0, "in": 0.0254, "ft": 0.3048}


def point_units(groups: GroupTable) -> str | None:
    """POINT:UNITS as stored (stripped), None when it is missing or not text."""
    group = groups.get("POINT")
    parameter = group.get("UNITS") if group is not None else None
    if parameter is None or not parameter.is_char:
        return None
    distinct = sorted({s.strip() for s in parameter.strings()})
    return distinct[0] if len(distinct) == 1 else " ".join(distinct)  # one unit per point: the same one


def metres_per_unit(units: str | None) -> float | None:
    return None if units is None else METRES_PER_UNIT.get(units.strip().lower())


def numbers(parameter: Parameter | None) -> np.ndarray | None:
    """Every value of a numeric parameter as float64 in storage order, None for text or none."""
    if parameter is None or parameter.is_char:
        return None
    return parameter.floats()


@dataclass(frozen=True)
class Plate:
    """One plate: its number (from 1) and what the group stores for it (None where the
    parameter is missing or holds fewer plates)."""

    number: int
    type: int | None
    corners: np.ndarray | None  # (4, 3): x, y, z of corners 1..4
    origin: np.ndarray | None  # (3,)
    channels: tuple[int, ...] | None  # the plate's CHANNEL column, every stored row

    @property
    def kind(self) -> PlateType | None:
        return None if self.type is None else PLATE_TYPES.get(self.type)

    @property
    def needed(self) -> tuple[int, ...] | None:
        """The channel numbers the plate's type reads (the first rows of its column), None
        when the type's channels are not known or the column is missing or too short."""
        kind = self.kind
        if kind is None or kind.channels is None or self.channels is None or len(self.channels) < kind.channels:
            return None
        return self.channels[: kind.channels]


@dataclass(frozen=True)
class ForcePlatforms:
    """The FORCE_PLATFORM group of one file, as stored."""

    group: Group
    used: int
    plates: tuple[Plate, ...]
    channel_rows: int  # rows of FORCE_PLATFORM:CHANNEL (outputs per plate it can hold)

    def parameter(self, name: str) -> Parameter | None:
        return self.group.get(name)

    def offset(self, name: str) -> int:
        """Where a finding about parameter ``name`` points: its record, else USED's, else the
        group's."""
        for candidate in (name, "USED"):
            parameter = self.group.get(candidate)
            if parameter is not None:
                return parameter.record.offset
        return self.group.record.offset if self.group.record is not None else 0

    def plate_channels(self) -> dict[int, list[int]]:
        """Analog channel (from 1) -> the plates that read it, for the plates whose type is known."""
        readers: dict[int, list[int]] = {}
        for plate in self.plates:
            for channel in plate.needed or ():
                if channel > 0:
                    readers.setdefault(channel, []).append(plate.number)
        return readers


def _integers(values: np.ndarray) -> tuple[int, ...]:
    """Stored channel numbers or types as ints; a non-integral or non-finite value becomes -1
    (no channel has that number)."""
    return tuple(int(v) if math.isfinite(v) and v == int(v) else -1 for v in values.tolist())


def channel_rows(parameter: Parameter | None, used: int) -> int:
    """Rows of FORCE_PLATFORM:CHANNEL: its first dimension; a one-dimensional array is taken as
    USED equal columns when it divides evenly, else as one column."""
    values = numbers(parameter)
    if parameter is None or values is None or not values.size:
        return 0
    if len(parameter.dimensions) >= 2:
        return parameter.dimensions[0]
    return values.size // used if used and values.size % used == 0 else values.size


def plates_used(groups: GroupTable) -> int:
    """FORCE_PLATFORM:USED when it is a positive whole number, else 0 (no plates to check)."""
    group = groups.get("FORCE_PLATFORM")
    parameter = group.get("USED") if group is not None else None
    first = parameter.first() if parameter is not None else None
    if first is None or not math.isfinite(first) or first <= 0 or first != int(first):
        return 0
    return int(first)


# the plates of each file's groups, read once: the content checks, the forces and the report
# all ask (the groups of a read file do not change)
_READ: weakref.WeakKeyDictionary[GroupTable, ForcePlatforms | None] = weakref.WeakKeyDictionary()


def force_platforms(groups: GroupTable) -> ForcePlatforms | None:
    """The plates of a file, None when it has no FORCE_PLATFORM group or USED is missing, text,
    or not a positive whole number."""
    if groups not in _READ:
        _READ[groups] = _read_plates(groups)
    return _READ[groups]


def _read_plates(groups: GroupTable) -> ForcePlatforms | None:
    used = plates_used(groups)
    group = groups.get("FORCE_PLATFORM")
    if not used or group is None:
        return None
    types = numbers(group.get("TYPE"))
    corners = numbers(group.get("CORNERS"))
    origins = numbers(group.get("ORIGIN"))
    channel_parameter = group.get("CHANNEL")
    channels = numbers(channel_parameter)
    rows = channel_rows(channel_parameter, used)
    plates = []
    for k in range(used):
        plates.append(
            Plate(
                number=k + 1,
                type=_integers(types[k : k + 1])[0] if types is not None and k < types.size else None,
                corners=corners[12 * k : 12 * k + 12].reshape(4, 3)
                if corners is not None and corners.size >= 12 * (k + 1)
                else None,
                origin=origins[3 * k : 3 * k + 3] if origins is not None and origins.size >= 3 * (k + 1) else None,
                channels=_integers(channels[rows * k : rows * (k + 1)])
                if channels is not None and rows and channels.size >= rows * (k + 1)
                else None,
            )
        )
    return ForcePlatforms(group, used, tuple(plates), rows)


def plates_overview(groups: GroupTable, analog_labels: list[str]) -> list[dict]:
    """Per plate, what the report page draws: type (and its name), corners, origin, channels
    (with their labels), every number finite or None (the page embeds JSON without NaN)."""
    table = force_platforms(groups)
    if table is None:
        return []

    def finite(values: np.ndarray | None) -> list | None:
        if values is None:
            return None
        # 7 significant digits: what a real32 holds, without the float64 tail of its exact decode
        return [float(f"{v:.7g}") if math.isfinite(v) else None for v in values.reshape(-1).tolist()]

    out = []
    for plate in table.plates:
        kind = plate.kind
        channels = plate.needed if plate.needed is not None else plate.channels
        corners = finite(plate.corners)
        out.append(
            {
                "number": plate.number,
                "type": plate.type,
                "type_name": kind.name if kind is not None else ("unknown type" if plate.type is not None else None),
                "corners": None if corners is None else [corners[3 * i : 3 * i + 3] for i in range(4)],
                "origin": finite(plate.origin),
                "channels": None if channels is None else list(channels),
                "labels": None
                if channels is None
                else [analog_labels[c - 1] if 0 < c <= len(analog_labels) else None for c in channels],
            }
        )
    return out
