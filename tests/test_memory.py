"""Any file size in bounded memory (``-m slow``): every command on a multi-GB file <= 300 MB.

A sparse file of 2 GiB (a real header and parameter section, then zero frames: see
``tools/bench.py``'s ``generate_sparse``) goes through ``check``, ``repair``, ``diff`` against
the repaired copy, ``convert`` (processor and storage) and ``batch``, each in a process of
its own whose peak resident memory is its own ``ru_maxrss``.  The data section is walked a
bounded block at a time (:mod:`c3dfix.frameblocks`), so the peak does not grow with the file.
The fast tests of the same streaming are in ``test_frameblocks.py``.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest
from conftest import REPO

sys.path.insert(0, str(REPO / "tools"))
try:
    import bench
finally:
    sys.path.remove(str(REPO / "tools"))

SIZE = 2 * 2**30


@pytest.fixture(scope="module")
def peaks(tmp_path_factory) -> dict:
    directory = tmp_path_factory.mktemp("memory")
    if shutil.disk_usage(directory).free < 3 * SIZE:  # a sparse file may still be stored whole
        pytest.skip("not enough free disk for the multi-GB file and its outputs")
    path = directory / "big.c3d"
    frames = bench.generate_sparse(path, SIZE)
    assert frames > 1_000_000
    return bench.command_peaks(path, directory)["commands"]


@pytest.mark.slow
@pytest.mark.parametrize("command", [name for name, _ in bench.command_lines(Path("big.c3d"), Path("memory"))])
def test_every_command_on_a_multi_gb_file_stays_within_300_mb(peaks, command):
    row = peaks[command]
    assert row["exit"] in (0, 4), row["error"]
    assert row["peak"] <= bench.COMMAND_PEAK, f"{command}: peak {row['peak'] / bench.MB:.0f} MB"
