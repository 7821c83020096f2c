"""Words with a fixed spelling: the base of every kind, status, severity and mode.

They are stored in JSON reports and baselines and compared with plain strings read back from
them, so each member *is* its string (a ``str`` subclass) and prints as it (Python 3.10 has no
``enum.StrEnum`` yet).
"""

from __future__ import annotations

from enum import Enum


class Word(str, Enum):
    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:  # f"{kind:10}" pads the word itself
        return str.__format__(self.value, spec)
