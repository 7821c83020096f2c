"""The registry of recovery rules: every finding code the reader can report, in one place.

Each family module defines its :class:`~c3dfix.rules.base.Rule` constants (code, severity,
meaning, evidence, recovery) next to the function that detects and recovers them, and lists
them in ``RULES``.  A new quirk is one new rule in its family, one line here if it is a new
family, and one test.  ``python tools/findings_table.py`` renders FINDINGS.md from this
registry.
"""

from __future__ import annotations

from . import analog, chain, data, groups, header, names, processor, structure, values
from .base import ReadContext, Rule

FAMILIES = (processor, header, chain, groups, names, values, structure, analog, data)
RULES: dict[str, Rule] = {rule.code: rule for family in FAMILIES for rule in family.RULES}

__all__ = ["FAMILIES", "RULES", "ReadContext", "Rule"]
