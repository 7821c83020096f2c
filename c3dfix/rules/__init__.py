"""The registry: the reader's stages in the order it runs them, and every finding code.

Each family module defines its :class:`~c3dfix.findings.Rule` constants (code, severity,
meaning, evidence, recovery) next to the function that detects and recovers them, and lists
them in ``RULES``.  :data:`STAGES` is the reader's pipeline: :func:`c3dfix.reader.read` runs
exactly these stages, in this order, each with one signature (it reads what earlier stages put
into the :class:`ReadContext` and adds its own results and findings).  The canonical writer's
codes (:data:`c3dfix.derivations.REWRITES`) join the reader's in :data:`RULES`, where a code
may appear only once; ``python tools/findings_table.py`` renders FINDINGS.md from this module.

A new quirk is one new rule in its family, listed in the family's ``RULES``, and one test; a
new family is one new stage here.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from types import ModuleType

from .. import derivations
from ..calibration import calibration
from ..codecs import codec
from ..datasection import BLOCK, block_offset
from ..findings import Finding, Rule
from ..header import HEADER_SIZE, Header
from . import analog, chain, data, groups, header, names, processor, provenance, structure, values
from .base import PARAMETER_HEADER_SIZE, ReadContext


@dataclass(frozen=True)
class Stage:
    """One step of the reader: the family whose rules it reports, and what it does."""

    family: ModuleType
    run: Callable[[ReadContext], None]


def _processor(ctx: ReadContext) -> None:
    """Byte 3 of the parameter section first: only then can any header word be decoded."""
    ctx.processor = processor.detect_processor(ctx)
    ctx.codec = codec(ctx.processor)
    ctx.header = Header.decompile(ctx.buffer[:HEADER_SIZE], ctx.codec)


def _header(ctx: ReadContext) -> None:
    header.check_header(ctx)
    header_data = block_offset(ctx.require_header().data_start)
    chain_start = ctx.parameter_offset + PARAMETER_HEADER_SIZE
    ctx.bound = header_data if chain_start < header_data <= ctx.size else ctx.size


def _chain(ctx: ReadContext) -> None:
    """The records, and the groups and parameters they make (built by the chain family,
    which needs them to look past the end of the chain)."""
    ctx.chain = chain.read_chain(ctx)


def _groups(ctx: ReadContext) -> None:
    groups.check_groups(ctx, ctx.require_groups())


def _names(ctx: ReadContext) -> None:
    names.check_names(ctx, ctx.require_groups())


def _structure(ctx: ReadContext) -> None:
    ctx.geometry = structure.resolve_structure(ctx, ctx.require_groups(), ctx.require_chain().end)


def _analog(ctx: ReadContext) -> None:
    table = ctx.require_groups()
    if ctx.geometry is None:
        ctx.calibration = calibration(table, 0, False, offsets_unsigned=False, samples_unsigned=False)
    else:
        ctx.calibration = analog.resolve_calibration(ctx, table, ctx.geometry)


def _data(ctx: ReadContext) -> None:
    records_end = ctx.require_chain().end
    if ctx.geometry is None:
        data.check_no_data(ctx, records_end)
    else:  # the declared parameter blocks, or the records if they run longer
        data.check_size(ctx, ctx.geometry, max(records_end, ctx.parameter_offset + ctx.declared_blocks * BLOCK))


def _values(ctx: ReadContext) -> None:
    values.check_values(ctx, ctx.require_groups(), ctx.geometry.analog_channels if ctx.geometry else 0)


def _provenance(ctx: ReadContext) -> None:
    provenance.check_provenance(ctx, ctx.require_groups())


STAGES = (
    Stage(processor, _processor),
    Stage(header, _header),
    Stage(chain, _chain),
    Stage(groups, _groups),
    Stage(names, _names),
    Stage(structure, _structure),
    Stage(analog, _analog),
    Stage(data, _data),
    Stage(values, _values),
    Stage(provenance, _provenance),
)
FAMILIES = tuple(stage.family for stage in STAGES)
# found on first access to the frames, not while reading: injected into the model by the reader
FRAME_CHECK = data.check_frames
READER_RULES: tuple[Rule, ...] = tuple(rule for family in FAMILIES for rule in family.RULES)
RULES: dict[str, Rule] = {rule.code: rule for rule in (*READER_RULES, *derivations.REWRITES)}
# findings that say data is missing from the file: its verdict is salvaged, never clean or repaired
INCOMPLETE_CODES = frozenset({structure.SOURCE_TRUNCATED.code, provenance.SOURCE_WAS_INCOMPLETE.code})


def incomplete(findings: Iterable[Finding]) -> list[Finding]:
    return [finding for finding in findings if finding.code in INCOMPLETE_CODES]


__all__ = [
    "FAMILIES",
    "FRAME_CHECK",
    "INCOMPLETE_CODES",
    "READER_RULES",
    "RULES",
    "STAGES",
    "ReadContext",
    "Rule",
    "Stage",
    "incomplete",
]
