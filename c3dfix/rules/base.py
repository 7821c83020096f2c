"""What a rule is, and the context rules read from and report into.

A rule is a stable finding code with its severity and three sentences (what it means, the
evidence that triggers it, what the reader does about it); the function that detects and
recovers it lives next to it in its family module.  The registry in
:mod:`c3dfix.rules` lists every family, so the code table in FINDINGS.md and the reader's
pipeline come from the same place.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..chain import ChainResult
from ..codecs import Codec, Processor
from ..findings import Finding, Severity
from ..header import Header


@dataclass(frozen=True)
class Rule:
    code: str
    severity: Severity
    meaning: str
    evidence: str
    recovery: str

    def finding(self, offset: int, message: str, action: str = "") -> Finding:
        return Finding(self.code, self.severity, offset, message, action or self.recovery)


@dataclass(eq=False)
class ReadContext:
    """Everything the reader has established so far; stages fill it in order."""

    buffer: memoryview
    parameter_offset: int
    processor: Processor | None = None
    codec: Codec | None = None
    header: Header | None = None
    bound: int = 0
    chain: ChainResult | None = None  # the record chain, once walked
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
