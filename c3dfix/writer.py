"""Writing a C3DFile back to disk.

Lossless mode re-emits the spans the reader found, so an unmodified file comes back byte
for byte: gaps, padding, junk and trailing bytes included.  Every write goes through a
temporary file and an atomic rename.
"""

from __future__ import annotations

import os
import tempfile

from .codecs import Processor
from .derivations import IdMode, StorageMode
from .errors import CanonicalError
from .model import C3DFile
from .repair import repair

PathLike = str | os.PathLike


def _mode_for(path: PathLike) -> int:
    """The existing file's mode, or what a plain open() would create under the umask."""
    try:
        return os.stat(path).st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def write_atomic(path: PathLike, data: bytes) -> None:
    """Write to a temporary file beside ``path``, flush and fsync it, then rename it over
    ``path``: a crash or Ctrl-C leaves either the old file or the complete new one."""
    directory = os.path.dirname(os.path.abspath(path))
    handle, temporary = tempfile.mkstemp(prefix=".c3dfix-", suffix=".tmp", dir=directory)
    try:
        os.chmod(temporary, _mode_for(path))  # mkstemp makes 0600; a written file gets the usual mode
        with os.fdopen(handle, "wb") as out:
            out.write(data)
            out.flush()
            os.fsync(out.fileno())
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise


def write(
    c3d: C3DFile,
    path: PathLike,
    canonical: bool = False,
    processor: Processor | None = Processor.INTEL,
    ids: IdMode | str = IdMode.SEQUENTIAL,
    storage: StorageMode | str | None = None,
) -> int:
    """Write ``c3d`` to ``path`` (atomically); returns the number of bytes written.

    Lossless by default: the input comes back byte for byte.  With ``canonical=True`` the
    canonical form (``processor=None`` keeps the source's) goes through the same verification
    as ``c3dfix repair``, and :class:`~c3dfix.errors.CanonicalError` is raised, with nothing
    written, when the output would lose information or cannot be stored."""
    if not canonical:
        data = c3d.to_bytes()
    else:
        outcome = repair(c3d, processor, ids=ids, storage=storage)
        if outcome.output is None:
            raise CanonicalError(f"{c3d.source or 'the file'}: not written: {outcome.reason}")
        data = outcome.output
    write_atomic(path, data)
    return len(data)
