"""Writing a C3DFile back to disk.

Lossless mode re-emits the spans the reader found, so an unmodified file comes back byte
for byte: gaps, padding, junk and trailing bytes included.
"""

from __future__ import annotations

import os
from typing import Union

from .model import C3DFile


def write(c3d: C3DFile, path: Union[str, os.PathLike]) -> int:
    """Write ``c3d`` to ``path``; returns the number of bytes written."""
    data = c3d.to_bytes()
    with open(path, "wb") as handle:
        handle.write(data)
    return len(data)
