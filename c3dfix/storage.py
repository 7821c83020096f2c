"""Converting frames between integer and float storage (``c3dfix convert --storage``).

Integer to float is exact: every int16 coordinate times the scale is what a reader decodes
anyway, and word 4 and analog counts become the same integers as floats.  Float to integer
quantises coordinates by the point scale (max |coordinate| / 32000 when the file has only
the -1 placeholder, format §3.1) and rounds analog values; the largest error is reported so
the diff harness can be run with that bound.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import BinaryIO

import numpy as np

from .calibration import analog_format
from .codecs import Codec
from .columns import reduce_columns
from .datasection import DataGeometry, decode_analog_raw, decode_points, scale_analog
from .frameblocks import walk
from .model import C3DFile

INT16_LIMIT = 32000.0


class StorageError(ValueError):
    """The values do not fit the requested storage."""


@dataclass
class ConvertedFrames:
    """A storage conversion, decided by a statistics pass over the frames (the scale needs
    the peak coordinate, an analog channel's treatment the whole channel) and carried out by
    :meth:`write`, a block of frames at a time; the largest errors are known once written."""

    c3d: C3DFile
    target: Codec
    float_storage: bool
    scale: float  # the signed scale to store: negative for float storage
    coordinate_error: float = 0.0  # largest |decoded - original| coordinate, file units
    analog_error: float = 0.0  # largest |decoded - original| analog value, physical units
    analog_scales: np.ndarray | None = None  # new ANALOG:SCALE when channels were re-quantised
    analog_offsets: np.ndarray | None = None  # new ANALOG:OFFSET likewise
    requantised: np.ndarray | None = None  # per channel: re-quantised (None: every channel kept)

    @property
    def size(self) -> int:
        """Bytes of the converted frames."""
        g = self.c3d.geometry
        if g is None or not g.frames or not g.frame_size:
            return 0
        return g.frames * (g.point_words + g.analog_words) * (4 if self.float_storage else 2)

    def write(self, sink: BinaryIO) -> int:
        """Write the converted frames to ``sink``; returns the bytes written."""
        g = self.c3d.geometry
        if g is None or not g.frames or not g.frame_size:
            return 0
        coordinate_errors, analog_errors = [0.0], []
        for block in walk(self.c3d.buffer, g):
            frame, coordinate_error, analog_error = self._block(block.geometry)
            coordinate_errors.append(coordinate_error)
            analog_errors.append(analog_error)
            sink.write(self.target.encode_float32(frame) if self.float_storage else self.target.encode_int16(frame))
        self.coordinate_error = float(np.max(coordinate_errors))
        self.analog_error = float(np.max(analog_errors)) if self.requantised is not None else 0.0
        return self.size

    def _block(self, geometry: DataGeometry) -> tuple[np.ndarray, float, float]:
        """One block of frames as target words (float64, or int64 for integer storage) and its
        largest coordinate and analog errors."""
        c3d = self.c3d
        data = decode_points(c3d.buffer, geometry, c3d.codec)
        valid = data.points[..., 3] >= 0
        word4 = np.where(valid, data.word4, -1).astype(np.float64)
        xyz = data.points[..., :3].astype(np.float64)
        stored = decode_analog_raw(c3d.buffer, geometry, c3d.codec, c3d.calibration.unsigned)
        analog = stored.astype(np.float64)
        coordinate_error = analog_error = 0.0
        if not self.float_storage:
            xyz = np.where(np.isfinite(xyz), xyz, 0.0)  # NaN marks an invalid point; integers cannot hold it
            quantised = np.rint(xyz / self.scale)
            decoded = quantised.astype(np.float32) * np.float32(self.scale)  # what a reader will compute
            coordinate_error = float(np.abs(decoded.astype(np.float64) - xyz).max(initial=0.0))
            xyz = quantised
            if self.requantised is not None:
                analog, analog_error = self._requantise(analog, scale_analog(stored, c3d.calibration))
        frames = geometry.frames
        frame = np.concatenate(
            [np.concatenate([xyz, word4[..., None]], axis=2).reshape(frames, -1), analog.reshape(frames, -1)], axis=1
        )
        return (frame if self.float_storage else frame.astype(np.int64)), coordinate_error, analog_error

    def _requantise(self, raw: np.ndarray, physical: np.ndarray) -> tuple[np.ndarray, float]:
        """The re-quantised channels' new counts (the others kept) and the largest error."""
        assert self.requantised is not None and self.analog_scales is not None and self.analog_offsets is not None
        gen = self.c3d.calibration.gen_scale or 1.0
        scales, offsets = self.analog_scales, self.analog_offsets
        out = raw.copy()
        for channel in np.flatnonzero(self.requantised):
            out[:, channel] = np.rint(physical[:, channel] / (np.float32(scales[channel]) * gen)) + offsets[channel]
        decoded = (out - offsets) * (scales.astype(np.float32).astype(np.float64) * gen)
        return out, float(np.abs(decoded - physical).max())


@dataclass
class FrameStatistics:
    """What an integer conversion must know of all the frames before it writes the first."""

    peak: float = 0.0  # largest finite |coordinate|
    whole: np.ndarray | None = None  # per channel: every stored value a whole count in range
    analog_peak: np.ndarray | None = None  # per channel: largest |physical value| (NaN propagates)

    @classmethod
    def of(cls, c3d: C3DFile) -> FrameStatistics:
        """One pass over the frames, a block at a time."""
        stats = cls()
        g = c3d.geometry
        if g is None or not g.frames or not g.frame_size:
            return stats
        low = 0 if analog_format(c3d.groups) == "UNSIGNED" else -32768  # integer samples read as uint16
        for block in walk(c3d.buffer, g):
            coordinates = decode_points(c3d.buffer, block.geometry, c3d.codec).points[..., :3]
            stats.peak = max(stats.peak, float(np.abs(coordinates[np.isfinite(coordinates)]).max(initial=0.0)))
            stored = decode_analog_raw(c3d.buffer, block.geometry, c3d.codec, c3d.calibration.unsigned)
            if stored.size:
                stats._add_analog(stored, scale_analog(stored, c3d.calibration), low)
        return stats

    def _add_analog(self, stored: np.ndarray, physical: np.ndarray, low: int) -> None:
        raw = stored.astype(np.float64)
        whole = (
            reduce_columns(np.logical_and, raw == np.rint(raw))
            & (reduce_columns(np.minimum, raw) >= low)
            & (reduce_columns(np.maximum, raw) <= low + 65535)
        )
        peak = reduce_columns(np.maximum, np.abs(physical))
        self.whole = whole if self.whole is None else self.whole & whole
        self.analog_peak = peak if self.analog_peak is None else np.maximum(self.analog_peak, peak)


def storage_scale(c3d: C3DFile, float_storage: bool, peak: float = 0.0) -> float:
    """Magnitude of the scale for the target storage: the file's own, unless integer storage
    needs a real one (the -1 placeholder, or a peak coordinate ``peak`` the scale cannot reach)."""
    current = abs(c3d.geometry.scale) if c3d.geometry else 1.0
    if float_storage:
        return current or 1.0
    if current in (0.0, 1.0) or peak / current > 32767:
        return float(np.float32(peak / INT16_LIMIT)) if peak else 1.0
    return current


def convert_frames(c3d: C3DFile, target: Codec, float_storage: bool) -> ConvertedFrames:
    """The conversion of the frames of ``c3d`` to ``float_storage`` (True) or integer storage,
    encoded by ``target``: decided here, written by :meth:`ConvertedFrames.write`."""
    if float_storage:
        return ConvertedFrames(c3d, target, True, -storage_scale(c3d, True))
    stats = FrameStatistics.of(c3d)
    scale = storage_scale(c3d, False, stats.peak)
    if np.rint(stats.peak / scale) > 32767:
        raise StorageError(f"coordinates exceed the int16 range at scale {scale:g}")
    converted = ConvertedFrames(c3d, target, False, scale)
    if stats.whole is not None and not stats.whole.all():
        assert stats.analog_peak is not None
        _plan_requantisation(converted, stats.whole, stats.analog_peak)
    return converted


def _plan_requantisation(converted: ConvertedFrames, whole: np.ndarray, peaks: np.ndarray) -> None:
    """Integer analog counts: channels whose stored values are already whole counts in range
    keep them (and their SCALE and OFFSET); the others (pre-scaled floats) get a new SCALE
    that spreads their physical range over int16, and OFFSET 0."""
    c3d = converted.c3d
    calibration = c3d.calibration
    unsigned = analog_format(c3d.groups) == "UNSIGNED"  # integer samples will be read as uint16
    gen = calibration.gen_scale or 1.0
    scales, offsets = calibration.scales.copy(), calibration.offsets.copy()
    for channel in np.flatnonzero(~whole):
        peak = float(peaks[channel])
        scales[channel] = float(np.float32(peak / INT16_LIMIT / abs(gen))) if peak else 1.0
        offsets[channel] = 32768.0 if unsigned else 0.0
    converted.analog_scales, converted.analog_offsets, converted.requantised = scales, offsets, ~whole
