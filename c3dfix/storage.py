"""Converting frames between integer and float storage (``c3dfix convert --storage``).

Integer to float is exact: every int16 coordinate times the scale is what a reader decodes
anyway, and word 4 and analog counts become the same integers as floats.  Float to integer
quantises coordinates by the point scale (max |coordinate| / 32000 when the file has only
the -1 placeholder, spec §3.1) and rounds analog values; the largest error is reported so
the diff harness can be run with that bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .calibration import analog_format
from .codecs import Codec
from .model import C3DFile

INT16_LIMIT = 32000.0


class StorageError(ValueError):
    """The values do not fit the requested storage."""


@dataclass
class ConvertedFrames:
    data: bytes
    scale: float  # the signed scale to store: negative for float storage
    coordinate_error: float  # largest |decoded - original| coordinate, file units
    analog_error: float  # largest |decoded - original| analog value, physical units
    analog_scales: np.ndarray | None = None  # new ANALOG:SCALE when channels were re-quantised
    analog_offsets: np.ndarray | None = None  # new ANALOG:OFFSET likewise


def storage_scale(c3d: C3DFile, float_storage: bool) -> float:
    """Magnitude of the scale for the target storage: the file's own, unless integer storage
    needs a real one (the -1 placeholder, or coordinates the scale cannot reach)."""
    current = abs(c3d.geometry.scale) if c3d.geometry else 1.0
    if float_storage:
        return current or 1.0
    coordinates = c3d.points[..., :3]
    peak = float(np.abs(coordinates[np.isfinite(coordinates)]).max(initial=0.0))
    if current in (0.0, 1.0) or peak / current > 32767:
        return float(np.float32(peak / INT16_LIMIT)) if peak else 1.0
    return current


def convert_frames(c3d: C3DFile, target: Codec, float_storage: bool) -> ConvertedFrames:
    """The frames of ``c3d`` in ``float_storage`` (True) or integer storage, encoded by ``target``."""
    g = c3d.geometry
    scale = storage_scale(c3d, float_storage)
    signed_scale = -scale if float_storage else scale
    if g is None or not g.frames or not g.frame_size:
        return ConvertedFrames(b"", signed_scale, 0.0, 0.0)
    points = c3d.points
    valid = points[..., 3] >= 0
    word4 = np.where(valid, c3d.decoded_points.word4, -1).astype(np.float64)
    xyz = points[..., :3].astype(np.float64)
    analog = c3d.analog_raw.astype(np.float64)
    coordinate_error = analog_error = 0.0
    scales = offsets = None
    if not float_storage:
        xyz = np.where(np.isfinite(xyz), xyz, 0.0)  # NaN marks an invalid point; integers cannot hold it
        quantised = np.rint(xyz / scale)
        if np.abs(quantised).max(initial=0) > 32767:
            raise StorageError(f"coordinates exceed the int16 range at scale {scale:g}")
        decoded = quantised.astype(np.float32) * np.float32(scale)  # what a reader will compute
        coordinate_error = float(np.abs(decoded.astype(np.float64) - xyz).max(initial=0.0))
        xyz = quantised
        analog, scales, offsets, analog_error = _quantise_analog(c3d, analog)
    frame = np.concatenate(
        [np.concatenate([xyz, word4[..., None]], axis=2).reshape(g.frames, -1), analog.reshape(g.frames, -1)], axis=1
    )
    data = target.encode_float32(frame) if float_storage else target.encode_int16(frame.astype(np.int64))
    return ConvertedFrames(data, signed_scale, coordinate_error, analog_error, scales, offsets)


def _quantise_analog(c3d: C3DFile, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, float]:
    """Integer analog counts: channels whose stored values are already whole counts in range
    keep them (and their SCALE and OFFSET); the others (pre-scaled floats) get a new SCALE
    that spreads their physical range over int16, and OFFSET 0."""
    if not raw.size:
        return raw, None, None, 0.0
    calibration = c3d.calibration
    unsigned = analog_format(c3d.groups) == "UNSIGNED"  # integer samples will be read as uint16
    low = 0 if unsigned else -32768
    whole = np.all(raw == np.rint(raw), axis=0) & (raw.min(axis=0) >= low) & (raw.max(axis=0) <= low + 65535)
    if whole.all():
        return raw, None, None, 0.0
    physical = c3d.analog
    gen = calibration.gen_scale or 1.0
    scales, offsets = calibration.scales.copy(), calibration.offsets.copy()
    out = raw.copy()
    for channel in np.flatnonzero(~whole):
        peak = float(np.abs(physical[:, channel]).max(initial=0.0))
        scales[channel] = float(np.float32(peak / INT16_LIMIT / abs(gen))) if peak else 1.0
        offsets[channel] = 32768.0 if unsigned else 0.0
        out[:, channel] = np.rint(physical[:, channel] / (np.float32(scales[channel]) * gen)) + offsets[channel]
    decoded = (out - offsets) * (scales.astype(np.float32).astype(np.float64) * gen)
    return out, scales, offsets, float(np.abs(decoded - physical).max())
