"""The context the reader's stages read from and report into.

A rule (:class:`~c3dfix.findings.Rule`) is a stable finding code; the function that detects
and recovers it lives next to it in its family module.  The registry in :mod:`c3dfix.rules`
lists the stages in the order the reader runs them, so the code table in FINDINGS.md and the
reader's pipeline come from the same place.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TypeVar

from ..chain import ChainResult
from ..codecs import Codec, Processor
from ..datasection import AnalogCalibration, DataGeometry, SourceExtent
from ..findings import Finding, Rule
from ..header import Header
from ..parameters import GroupTable, Parameter

T = TypeVar("T")


PARAMETER_HEADER_SIZE = 4  # 01 50 nblocks processor: the bytes before the first record


class StageOrderError(RuntimeError):
    """A stage ran before the stage that provides what it reads: a bug in the registry order."""


@dataclass(eq=False)
class ReadContext:
    """Everything the reader has established so far; the stages of :data:`c3dfix.rules.STAGES`
    fill it in order, and the reader builds the model from it."""

    buffer: memoryview
    parameter_offset: int
    processor: Processor | None = None
    codec: Codec | None = None
    header: Header | None = None
    bound: int = 0
    chain: ChainResult | None = None  # the record chain, once walked
    groups: GroupTable | None = None
    parameters: list[Parameter] = field(default_factory=list)
    geometry: DataGeometry | None = None
    calibration: AnalogCalibration | None = None
    extent: SourceExtent | None = None  # what the source declares against what it holds
    findings: list[Finding] = field(default_factory=list)

    @property
    def size(self) -> int:
        return len(self.buffer)

    @property
    def declared_blocks(self) -> int:
        return self.buffer[self.parameter_offset + 2]

    def report(self, rule: Rule, offset: int, message: str, action: str = "") -> Finding:
        finding = rule.finding(offset, message, action)
        self.findings.append(finding)
        return finding

    def require_codec(self) -> Codec:
        return _required(self.codec, "codec")

    def require_header(self) -> Header:
        return _required(self.header, "header")

    def require_chain(self) -> ChainResult:
        return _required(self.chain, "chain")

    def require_groups(self) -> GroupTable:
        return _required(self.groups, "groups")


def _required(value: T | None, what: str) -> T:
    if value is None:
        raise StageOrderError(f"no {what} yet: a stage runs before the one that reads it")
    return value
