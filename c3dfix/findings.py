"""Findings: quirks reported as data, with a stable code and the byte offset of the evidence.

Findings are to c3dfix what warnings are to pydicom, except that they are values a program
can test, count and compare between runs (the corpus runner keys regressions on codes).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass

from .enums import Word


class Severity(Word):
    """How much a finding matters; ordered, so ``severity >= Severity.WARNING`` reads as it says."""

    INFO = "info"
    WARNING = "warning"
    ERROR = "error"

    @property
    def rank(self) -> int:
        return _RANK[self]

    # ordered by rank, not alphabetically as the str base class would (max() of findings too)
    def __ge__(self, other: str) -> bool:
        return self.rank >= Severity(other).rank

    def __gt__(self, other: str) -> bool:
        return self.rank > Severity(other).rank

    def __le__(self, other: str) -> bool:
        return not self > other

    def __lt__(self, other: str) -> bool:
        return not self >= other


_RANK = {Severity.INFO: 0, Severity.WARNING: 1, Severity.ERROR: 2}


def plural(number: int, noun: str) -> str:
    """``1 file``, ``2 files``: every count c3dfix prints."""
    return f"{number} {noun}" if number == 1 else f"{number} {noun}s"


def listing(items: Sequence[str], limit: int = 5) -> str:
    """``A, B, C and 3 more``: a finding names what it counts without a line of a thousand names."""
    shown = ", ".join(items[:limit])
    return f"{shown} and {len(items) - limit} more" if len(items) > limit else shown


def needs_attention(findings: Iterable[Finding]) -> bool:
    """Any finding of severity warning or worse: the file is not clean."""
    return any(finding.severity >= Severity.WARNING for finding in findings)


@dataclass(frozen=True)
class Finding:
    code: str  # stable identifier, e.g. "DESCRIPTION_LENGTH_MISSING"
    severity: Severity
    offset: int  # absolute byte offset of the evidence
    message: str  # one line, for people
    action: str = ""  # what the reader did about it
    span: str = ""  # description of the span the offset belongs to

    def to_dict(self) -> dict:
        return asdict(self)

    def line(self) -> str:
        action = f" -> {self.action}" if self.action else ""
        return f"{self.severity:7} {self.code:28} @0x{self.offset:06x} ({self.offset}) {self.message}{action}"


@dataclass(frozen=True)
class Rule:
    """A stable finding code with its severity and three sentences for FINDINGS.md: what it
    means, the evidence that triggers it, what c3dfix does about it."""

    code: str
    severity: Severity
    meaning: str
    evidence: str
    recovery: str

    def finding(self, offset: int, message: str, action: str = "") -> Finding:
        return Finding(self.code, self.severity, offset, message, action or self.recovery)
