"""Findings: quirks reported as data, with a stable code and the byte offset of the evidence.

Findings are to c3dfix what warnings are to pydicom, except that they are values a program
can test, count and compare between runs (the corpus runner keys regressions on codes).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass


class Severity:
    INFO = "info"
    WARNING = "warning"
    ERROR = "error"

    ORDER = {INFO: 0, WARNING: 1, ERROR: 2}


@dataclass(frozen=True)
class Finding:
    code: str        # stable identifier, e.g. "DESCRIPTION_LENGTH_MISSING"
    severity: str    # Severity.INFO / WARNING / ERROR
    offset: int      # absolute byte offset of the evidence
    message: str     # one line, for people
    action: str = "" # what the reader did about it
    span: str = ""   # description of the span the offset belongs to

    def to_dict(self) -> dict:
        return asdict(self)

    def line(self) -> str:
        action = f" -> {self.action}" if self.action else ""
        return f"{self.severity:7} {self.code:28} @0x{self.offset:06x} ({self.offset}) {self.message}{action}"
