"""A C3DFile as plain data (for `inspect --json`), as an indented text tree, and as the compact
overview the HTML report draws (byte map, findings, data at a glance).

Every view says where every item came from: the header field offsets, every record's offset,
lock flag, type, dimensions and description, and the spans that tile the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .columns import reduce_columns
from .datasection import DataGeometry
from .force_platforms import plates_overview
from .forces import NotComputed, compute, prepare
from .frameblocks import ANALOG, POINTS, Decoded
from .header import FIELDS
from .layout import GapReason, SpanKind
from .model import C3DFile
from .parameters import Group, Parameter, decode_text
from .records import ROW_END, ROW_OFFSET

PREVIEW = 8
TRACE_SAMPLES = 80  # samples kept of a marker or analog trace: enough to see a flat or empty trial
PLATE_TRACE_SAMPLES = 40  # points of a plate's vertical force on the report page
TRACE_LEVELS = 999  # a trace is stored as integer steps of its range
OVERVIEW_FINDINGS = 100  # findings listed per file in a report; the rest are counted, never hidden
HEX_ROW = 16

# What the byte map colours: each span kind (and gap reason) belongs to one region.
REGION_HEADER, REGION_PARAMETERS, REGION_GAP, REGION_PADDING, REGION_DATA, REGION_TRAILING = (
    "header",
    "parameters",
    "gap",
    "padding",
    "data",
    "trailing",
)
REGIONS = (REGION_HEADER, REGION_PARAMETERS, REGION_GAP, REGION_PADDING, REGION_DATA, REGION_TRAILING)
_REGION_OF_KIND: dict[str, str] = {
    SpanKind.HEADER: REGION_HEADER,
    SpanKind.PARAMETER_HEADER: REGION_PARAMETERS,
    SpanKind.GROUP: REGION_PARAMETERS,
    SpanKind.PARAMETER: REGION_PARAMETERS,
    SpanKind.GAP: REGION_GAP,
    SpanKind.DATA: REGION_DATA,
    SpanKind.TAIL: REGION_TRAILING,
}


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()] if value.ndim else _plain(value.item())
    if isinstance(value, bytes):
        return decode_text(value)
    if isinstance(value, float) and not np.isfinite(value):
        return repr(value)
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


def parameter_value(parameter: Parameter) -> Any:
    if parameter.is_char:
        return parameter.strings()
    return _plain(parameter.floats() if parameter.type_name == "float" else parameter.ints())


def describe_parameter(parameter: Parameter) -> dict:
    record = parameter.record
    return {
        "name": parameter.name,
        "offset": record.offset,
        "length": record.length,
        "type": parameter.type_name,
        "dimensions": list(parameter.dimensions),
        "locked": parameter.locked,
        "description": parameter.description,
        "value": parameter_value(parameter),
    }


def describe_group(group: Group) -> dict:
    return {
        "name": group.name,
        "id": group.id,
        "offset": group.record.offset if group.record else None,
        "synthetic": group.synthetic,
        "locked": group.locked,
        "description": group.description,
        "parameters": [describe_parameter(p) for p in group.params],
    }


def describe(c3d: C3DFile) -> dict:
    header = {
        spec.name: {"offset": spec.offset, "size": spec.size, "value": _plain(c3d.header.values[spec.name])}
        for spec in FIELDS
        if spec.kind != "raw"
    }
    geometry = c3d.geometry
    return {
        "source": c3d.source,
        "size": c3d.size,
        "processor": c3d.processor.label,
        "parameter_offset": c3d.parameter_offset,
        "header": header,
        "events": [
            {"label": decode_text(label), "time": time, "status": status} for label, time, status in c3d.header.events
        ],
        "groups": [describe_group(g) for g in c3d.groups],
        "data": {
            "offset": geometry.start if geometry else None,
            "storage": ("float" if geometry.float_storage else "int") if geometry else None,
            "frames": c3d.frame_count,
            "declared_frames": geometry.declared_frames if geometry else 0,
            "points": c3d.point_count,
            "analog_channels": c3d.analog_channels,
            "samples_per_frame": c3d.samples_per_frame,
            "point_rate": c3d.point_rate,
            "analog_rate": c3d.analog_rate,
            "frame_size": geometry.frame_size if geometry else 0,
        },
        "spans": [{"kind": s.kind, "reason": s.reason, "offset": s.offset, "length": s.length} for s in c3d.spans],
        "findings": [f.to_dict() for f in c3d.findings],
    }


def _short(value: Any) -> str:
    if isinstance(value, list):
        flat = value
        while flat and isinstance(flat[0], list):
            flat = [v for row in flat for v in row]
        shown = ", ".join(
            repr(v) if isinstance(v, str) else f"{v:g}" if isinstance(v, float) else str(v) for v in flat[:PREVIEW]
        )
        more = f", ... ({len(flat)} values)" if len(flat) > PREVIEW else ""
        return f"[{shown}{more}]"
    return f"{value:g}" if isinstance(value, float) else repr(value) if isinstance(value, str) else str(value)


def render_text(info: dict) -> str:
    lines = [
        f"{info['source'] or '<bytes>'}: {info['size']} bytes, {info['processor']} processor, "
        f"parameters at byte {info['parameter_offset']}",
        "header:",
    ]
    for name, field in info["header"].items():
        lines.append(f"  @{field['offset']:<4} {name:26} {_short(field['value'])}")
    for event in info["events"]:
        lines.append(f"  event {event['label']!r} at {event['time']:g} s (status {event['status']})")
    lines.append("groups:")
    for group in info["groups"]:
        where = "synthetic" if group["synthetic"] else f"@{group['offset']}"
        lock = " locked" if group["locked"] else ""
        lines.append(f"  {group['name']} (id {group['id']}, {where}{lock}) {group['description']!r}")
        for p in group["parameters"]:
            lock = " locked" if p["locked"] else ""
            lines.append(
                f"    @{p['offset']:<6} {p['name']:24} {p['type']}{p['dimensions']}{lock} "
                f"= {_short(p['value'])}  {p['description']!r}"
            )
    data = info["data"]
    lines.append(
        f"data: {data['frames']} frames ({data['declared_frames']} declared) of {data['points']} points "
        f"and {data['analog_channels']} analog channels x {data['samples_per_frame']} samples, "
        f"{data['storage']} storage at byte {data['offset']}; {data['point_rate']:g} Hz points, "
        f"{data['analog_rate']:g} Hz analog"
    )
    lines.append(f"spans: {len(info['spans'])} (offset, length, kind)")
    lines += span_lines(info)
    for finding in info["findings"]:
        lines.append(f"finding: {finding['severity']} {finding['code']} @{finding['offset']} {finding['message']}")
    return "\n".join(lines)


def span_lines(info: dict) -> list[str]:
    """The span list of ``describe()``: every byte of the file in exactly one line."""
    return [
        f"  @{span['offset']:<9} +{span['length']:<9} {span['kind']}{'/' + span['reason'] if span['reason'] else ''}"
        for span in info["spans"]
    ]


def render_parameter(c3d: C3DFile, key: str) -> str:
    """One parameter (``GROUP:NAME``) with its record's bytes as a hex dump at file offsets, so a
    value can be checked against the bytes it was decoded from."""
    parameter = c3d[key]
    record = parameter.record
    info = describe_parameter(parameter)
    lines = [
        f"{parameter.group.name if parameter.group else '?'}:{info['name']} @{info['offset']}+{info['length']} "
        f"{info['type']}{info['dimensions']}{' locked' if info['locked'] else ''}  {info['description']!r}",
        f"value: {info['value']!r}",
        "bytes:",
    ]
    raw = bytes(record.raw)
    for start in range(0, len(raw), HEX_ROW):
        row = raw[start : start + HEX_ROW]
        text = "".join(chr(b) if 32 <= b < 127 else "." for b in row)
        lines.append(f"  {record.offset + start:>9}  {row.hex(' '):<{3 * HEX_ROW}} {text}")
    return "\n".join(lines)


def region(kind: str, reason: str) -> str:
    if kind == SpanKind.GAP and reason == GapReason.PADDING:
        return REGION_PADDING
    return _REGION_OF_KIND.get(kind, REGION_GAP)


def _finite(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def _trace_index(samples: int) -> np.ndarray:
    """At most TRACE_SAMPLES evenly spread sample indices, first and last included, increasing."""
    count = min(samples, TRACE_SAMPLES)
    return np.arange(count) * (samples - 1) // max(count - 1, 1)


def _quantised(values: np.ndarray) -> list[dict]:
    """Each column of ``values`` (samples, traces) as its range and integer steps
    0..TRACE_LEVELS (None where missing): a plot at a glance needs the shape and the range, and
    10,000 files must fit in one page.  All columns at once: a tiny file's traces are a few
    numbers, and numpy's cost is per call."""
    values = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(values)
    low = np.where(finite, values, np.inf).min(axis=0, initial=np.inf)
    high = np.where(finite, values, -np.inf).max(axis=0, initial=-np.inf)
    known = finite.any(axis=0)
    span = np.where(known & (high > low), high - low, 1.0)
    base = np.where(known, low, 0.0)
    steps = np.rint((np.where(finite, values, base) - base) / span * TRACE_LEVELS).astype(np.int64)
    return [
        _trace(steps[:, k], finite[:, k], low[k], high[k]) if known[k] else _empty(values.shape[0])
        for k in range(values.shape[1])
    ]


def _trace(steps: np.ndarray, finite: np.ndarray, low: float, high: float) -> dict:
    listed = steps.tolist()
    if not finite.all():
        listed = [s if ok else None for s, ok in zip(listed, finite.tolist())]
    return {"low": float(low), "high": float(high), "steps": listed}


def _empty(samples: int) -> dict:
    return {"low": None, "high": None, "steps": [None] * samples}


@dataclass
class _TraceSamples:
    """What the two traces need of all the frames, gathered in one pass over the blocks."""

    valid_frames: np.ndarray  # per point: frames in which it is valid
    points: np.ndarray  # (trace frames, points, 4): the decoded points at the trace's frames
    low: np.ndarray  # per analog channel: smallest value (NaN ignored, NaN when all are)
    high: np.ndarray  # per analog channel: largest value
    analog: np.ndarray  # (trace samples, channels): the analog values at the trace's samples


class _Traces:
    """The traces' samples gathered a block at a time in the walk the content checks take
    (:meth:`~c3dfix.model.C3DFile.findings_with`): each block is decoded once for both."""

    def __init__(self, g: DataGeometry):
        self.geometry = g
        self.frames, self.samples = _trace_index(g.frames), _trace_index(g.frames * g.samples_per_frame)
        self.valid = np.zeros(g.point_count, dtype=np.int64)
        self.low = np.full(g.analog_channels, np.nan)
        self.high = self.low.copy()
        self.point_rows: list[np.ndarray] = []
        self.analog_rows: list[np.ndarray] = []
        # a kind the file does not have has no trace: a file without analog decodes no analog
        self.has_points, self.has_analog = g.point_count > 0, g.analog_channels > 0 and g.samples_per_frame > 0
        self.needs = frozenset({POINTS} if self.has_points else set()) | frozenset(
            {ANALOG} if self.has_analog else set()
        )

    def visit(self, decoded: Decoded) -> None:
        block = decoded.block
        if self.has_points:
            points = decoded.points.points
            self.valid += (points[..., 3] >= 0).sum(axis=0)
            self.point_rows.append(points[_within(self.frames, block.first, block.geometry.frames)])
        if self.has_analog:
            analog = decoded.analog
            self.low = np.fmin(self.low, reduce_columns(np.fmin, analog))
            self.high = np.fmax(self.high, reduce_columns(np.fmax, analog))
            first_sample = block.first * self.geometry.samples_per_frame
            self.analog_rows.append(analog[_within(self.samples, first_sample, analog.shape[0])])

    def samples_taken(self) -> _TraceSamples:
        return _TraceSamples(self.valid, _stacked(self.point_rows), self.low, self.high, _stacked(self.analog_rows))


def _stacked(rows: list[np.ndarray]) -> np.ndarray:
    """The rows of all blocks; empty for a kind that was not decoded (its trace is None)."""
    return np.concatenate(rows) if rows else np.empty((0, 0))


def _within(index: np.ndarray, first: int, count: int) -> np.ndarray:
    """The entries of a sorted whole-section ``index`` that fall in a block, relative to it."""
    return index[(index >= first) & (index < first + count)] - first


def _marker_trace(c3d: C3DFile, samples: _TraceSamples, rate: float | None) -> dict | None:
    """The marker with the most valid frames: x, y and z decimated, invalid frames missing."""
    if not c3d.frame_count or not c3d.point_count:
        return None
    best = int(np.argmax(samples.valid_frames))
    xyz = samples.points[:, best, :3].astype(np.float64)
    xyz[~(samples.points[:, best, 3] >= 0)] = np.nan
    return {
        "label": c3d.point_labels[best],
        "valid_frames": int(samples.valid_frames[best]),
        "seconds": c3d.frame_count / rate if rate else None,
        **dict(zip("xyz", _quantised(xyz))),
    }


def _analog_trace(c3d: C3DFile, samples: _TraceSamples, rate: float | None) -> dict | None:
    """The analog channel with the widest range (a flat trial shows as a flat line)."""
    total = c3d.frame_count * c3d.samples_per_frame
    if not total or not c3d.analog_channels:
        return None
    spread = np.nan_to_num(samples.high - samples.low, nan=-1.0)
    best = int(np.argmax(spread))
    return {
        "label": c3d.analog_labels[best],
        "seconds": total / rate if rate else None,
        "values": _quantised(samples.analog[:, best : best + 1])[0],
    }


def overview(c3d: C3DFile) -> dict:
    """What the HTML report shows of one file, compact enough for a report line: adjacent spans
    of one region merged (lengths exact, so the byte map sums to the file size), findings with
    their offsets, the data counts and rates, one marker and one analog channel decimated, and
    per force platform its type, corners, origin and channels (empty without plates)."""
    runs: list[dict] = []
    rows = c3d.chain.rows
    for piece in c3d.pieces:  # the spans, a record by its row: no record object is made
        if isinstance(piece, int):
            name, offset, length = (
                REGION_PARAMETERS,
                rows[piece][ROW_OFFSET],
                rows[piece][ROW_END] - rows[piece][ROW_OFFSET],
            )
        else:
            name, offset, length = region(piece.kind, piece.reason), piece.offset, piece.length
        if runs and runs[-1]["region"] == name:
            runs[-1]["length"] += length
            runs[-1]["spans"] += 1
            continue
        runs.append({"region": name, "offset": offset, "length": length, "spans": 1, "first": c3d.span_label(offset)})
    geometry = c3d.geometry
    traces = _Traces(geometry) if geometry is not None and geometry.frames else None
    findings = c3d.findings_with([traces] if traces is not None else [])  # one walk: checks and traces
    point_rate, analog_rate = _finite(c3d.point_rate), _finite(c3d.analog_rate)
    samples = traces.samples_taken() if traces is not None else None
    return {
        "size": c3d.size,
        "processor": c3d.processor.label,
        "runs": runs,
        "findings": [
            {"code": f.code, "severity": str(f.severity), "offset": f.offset, "message": f.message}
            for f in findings[:OVERVIEW_FINDINGS]
        ],
        "findings_not_listed": max(0, len(findings) - OVERVIEW_FINDINGS),
        "data": {
            "frames": c3d.frame_count,
            "points": c3d.point_count,
            "analog_channels": c3d.analog_channels,
            "point_rate": point_rate,
            "analog_rate": analog_rate,
            "storage": ("float" if geometry.float_storage else "int") if geometry else None,
        },
        "marker": _marker_trace(c3d, samples, point_rate) if samples else None,
        "analog": _analog_trace(c3d, samples, analog_rate) if samples else None,
        "plates": _plates_with_forces(c3d, samples),  # the page's top view of the plates, and their forces
    }


def _plates_with_forces(c3d: C3DFile, samples: _TraceSamples | None) -> list[dict]:
    """The plates' overview, each computed plate with ``vertical``: its vertical force (along the
    plate's -z, loaded positive in a lab whose plates' z points down) at every other sample of
    the analog trace (PLATE_TRACE_SAMPLES points, computed from the rows the trace decoded
    already) and ``seconds``; a plate that cannot be computed gets ``not_computed``: why."""
    plates = plates_overview(c3d.groups, c3d.analog_labels)
    if not plates or samples is None or not samples.analog.size:
        return plates
    setups, _ = prepare(c3d)
    rows = samples.analog[:: max(1, -(-len(samples.analog) // PLATE_TRACE_SAMPLES))]
    total = c3d.frame_count * c3d.samples_per_frame
    rate = _finite(c3d.analog_rate)
    for plate, setup in zip(plates, setups):
        if isinstance(setup, NotComputed):
            plate["not_computed"] = setup.line()
            continue
        vertical = -(compute(setup, rows).force @ setup.axes[:, 2])
        plate["vertical"] = _quantised(vertical[:, np.newaxis])[0]
        plate["seconds"] = total / rate if rate else None
    return plates
