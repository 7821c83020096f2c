"""A C3DFile as plain data (for `inspect --json`) and as an indented text tree.

Both views say where every item came from: the header field offsets, every record's offset,
lock flag, type, dimensions and description, and the spans that tile the file.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .header import FIELDS
from .model import C3DFile
from .parameters import Group, Parameter, decode_text

PREVIEW = 8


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
    lines.append(f"spans: {len(info['spans'])}")
    for finding in info["findings"]:
        lines.append(f"finding: {finding['severity']} {finding['code']} @{finding['offset']} {finding['message']}")
    return "\n".join(lines)
