"""One file through the whole pipeline: tolerant read, canonical write, diff verification.

`c3dfix repair`, `c3dfix convert`, the batch runner and the regression corpus all go through
:func:`repair`, so a file is judged the same way wherever it is processed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from .canonical import IDS_SEQUENTIAL, CanonicalError, CanonicalResult, canonical
from .codecs import Processor
from .diff import DiffReport, diff
from .findings import Finding, Severity
from .model import C3DFile

CLEAN, REPAIRED, REFUSED, UNREADABLE = "clean", "repaired", "refused", "unreadable"


@dataclass
class Outcome:
    """What happened to one file; ``output`` is set only when it may be written."""

    source: C3DFile
    status: str                       # CLEAN, REPAIRED or REFUSED
    output: Optional[bytes] = None
    result: Optional[CanonicalResult] = None
    report: Optional[DiffReport] = None
    reason: str = ""                  # why a REFUSED file was not written

    @property
    def findings(self) -> list[Finding]:
        return self.source.findings


def recovered_something(findings: list[Finding]) -> bool:
    return any(Severity.ORDER[f.severity] >= Severity.ORDER[Severity.WARNING] for f in findings)


def repair(source: C3DFile, processor: Optional[Processor] = Processor.INTEL, ids: str = IDS_SEQUENTIAL,
           storage: Optional[str] = None) -> Outcome:
    """The canonical form of ``source``, written only if the diff harness proves it lost
    nothing (within the quantisation bound of a storage conversion)."""
    try:
        result = canonical(source, processor, ids=ids, storage=storage)
    except CanonicalError as error:
        return Outcome(source, REFUSED, reason=str(error))
    bound = max(result.coordinate_error, result.analog_error)
    report = diff(source, result.data, tolerance=bound * (1 + 1e-9) if bound else 0.0)
    if not report.equivalent:
        return Outcome(source, REFUSED, result=result, report=report,
                       reason="the output would lose information:\n" + report.summary())
    status = REPAIRED if recovered_something(source.findings) else CLEAN
    return Outcome(source, status, result.data, result, report)
