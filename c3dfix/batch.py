"""Batch repair of an archive: every C3D file under SRC repaired into the same place under DST.

Each file goes through :func:`c3dfix.repair.repair` in a worker (a local process pool, or a
dask.distributed cluster), sources are only ever opened for reading, and every output is
written to a temporary file, fsynced and renamed, so an interrupted batch leaves no partial
output.  One JSON line per file is appended to the report as soon as the file is done; a
resumed batch keeps the lines of files that are done (and whose output still has the
recorded hash), drops the rest and processes those files again, so the final report holds
exactly one line per file.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import json
import os
import signal
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from .codecs import Processor
from .errors import C3DError
from .reader import read
from .repair import repair
from .status import Status
from .writer import write_atomic

REPORT_NAME = "c3dfix-report.jsonl"
TEMPORARY_GLOB = ".c3dfix-*.tmp"
STATUSES = tuple(Status)


@dataclass(frozen=True)
class Options:
    processor: str | None = "intel"
    ids: str = "sequential"
    dry_run: bool = False


@dataclass(frozen=True)
class Task:
    source: str  # absolute path of the input
    target: str  # absolute path of the output
    relative: str  # path under SRC, with forward slashes
    options: Options


def find_inputs(source: Path, exclude: Path | None = None) -> list[Path]:
    """Every ``*.c3d`` file under ``source`` (extension in any case), sorted, skipping
    ``exclude`` (the destination, when it lies inside the source) and anything that is not a
    regular file or a link (a FIFO would block the batch); a dangling link is kept, so that it
    is reported as unreadable."""
    found = []
    for root, dirs, files in os.walk(source):
        if exclude is not None:
            dirs[:] = [d for d in dirs if (Path(root) / d).resolve() != exclude]
        dirs.sort()
        for name in sorted(files):
            path = Path(root) / name
            if name.lower().endswith(".c3d") and (path.is_symlink() or path.is_file()):
                found.append(path)
    return found


def _size(path: str) -> int:
    try:
        return os.path.getsize(path)
    except OSError:
        return 0


def _ignore_interrupts_and_die_with_parent() -> None:
    """Pool workers: Ctrl-C is the main process's to handle (it cancels what is queued and
    lets running files finish, atomically); and a worker must not outlive a killed batch."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with contextlib.suppress(AttributeError, OSError):
        ctypes.CDLL(None).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG (Linux)


def _sha256(data) -> str:
    return hashlib.sha256(data).hexdigest()


def process(task: Task) -> dict:
    """Repair one file; never raises for a bad input (the report line says what happened)."""
    started = time.perf_counter()
    line = {
        "path": task.relative,
        "size": None,
        "sha256": None,
        "output_sha256": None,
        "status": None,
        "findings": {},
        "verdict": None,
        "seconds": None,
        "error": None,
    }
    try:
        source = read(task.source)
        line["size"], line["sha256"] = source.size, _sha256(source.buffer)
        line["findings"] = dict(sorted(Counter(f.code for f in source.findings).items()))
        processor = Processor.from_name(task.options.processor) if task.options.processor else None
        outcome = repair(source, processor, ids=task.options.ids)
        line["status"] = outcome.status
        if outcome.report is not None:
            line["verdict"] = "equivalent" if outcome.report.equivalent else "not equivalent"
        if outcome.output is None:
            line["error"] = outcome.reason.splitlines()[0]
        else:
            line["output_sha256"] = _sha256(outcome.output)
            if not task.options.dry_run:
                os.makedirs(os.path.dirname(task.target), exist_ok=True)
                write_atomic(task.target, outcome.output)
    except C3DError as error:
        line["status"], line["error"] = Status.UNREADABLE, str(error)
    except OSError as error:
        line["status"], line["error"] = Status.UNREADABLE, f"{type(error).__name__}: {error}"
    except Exception as error:  # a c3dfix bug on one file must not stop an archive
        line["status"], line["error"] = Status.UNREADABLE, f"internal error {type(error).__name__}: {error}"
    line["seconds"] = round(time.perf_counter() - started, 6)
    line["done"] = True
    return line


# --- report --------------------------------------------------------------------------------


def read_report(path: Path) -> dict[str, dict]:
    """The last complete line per file of an existing report (a line cut by a kill is skipped)."""
    lines = {}
    if not path.exists():
        return lines
    for text in path.read_text(encoding="utf-8").splitlines():
        try:
            line = json.loads(text)
        except json.JSONDecodeError:
            continue
        if isinstance(line, dict) and line.get("done") and "path" in line:
            lines[line["path"]] = line
    return lines


def still_done(line: dict, destination: Path, dry_run: bool) -> bool:
    """A report line counts as done when its output (if any) still has the recorded hash."""
    if line.get("status") not in STATUSES:
        return False
    if not Status(line["status"]).written or dry_run:
        return True
    target = destination / line["path"]
    return target.is_file() and _sha256(target.read_bytes()) == line.get("output_sha256")


# --- executors -----------------------------------------------------------------------------


def run_local(tasks: list[Task], jobs: int) -> Iterator[dict]:
    if jobs <= 1:
        for task in tasks:
            yield process(task)
        return
    with ProcessPoolExecutor(max_workers=jobs, initializer=_ignore_interrupts_and_die_with_parent) as pool:
        pending = set()
        queue = iter(tasks)
        try:
            for task in queue:
                pending.add(pool.submit(process, task))
                if len(pending) >= 4 * jobs:
                    done, pending = wait(pending, return_when=FIRST_COMPLETED)
                    yield from (future.result() for future in done)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                yield from (future.result() for future in done)
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise


def run_dask(tasks: list[Task], scheduler: str) -> Iterator[dict]:
    """Spread the files over a dask.distributed cluster (``pip install c3dfix[dask]``); every
    worker must see SRC and DST at the same paths (a shared file system)."""
    try:
        from dask.distributed import Client, as_completed
    except ImportError as error:
        raise RuntimeError("the dask executor needs dask.distributed: pip install 'c3dfix[dask]'") from error
    with Client(scheduler) as client:
        futures = client.map(process, tasks, pure=False)
        for future in as_completed(futures):
            yield future.result()


# --- the batch -----------------------------------------------------------------------------


@dataclass
class Summary:
    lines: list[dict] = field(default_factory=list)  # files processed by this run
    earlier: list[dict] = field(default_factory=list)  # files a resumed run found done already
    seconds: float = 0.0

    @property
    def skipped(self) -> int:
        return len(self.earlier)

    @property
    def statuses(self) -> Counter:
        """Over the whole batch, earlier runs included: a resume must not hide a failure."""
        return Counter(line["status"] for line in [*self.earlier, *self.lines])

    @property
    def failed(self) -> bool:
        return any(Status(line["status"]).failed for line in [*self.earlier, *self.lines])

    def table(self) -> str:
        statuses = self.statuses
        codes = Counter()
        for line in self.lines:
            codes.update(line["findings"])
        size = sum(line["size"] or 0 for line in self.lines)
        rate = len(self.lines) / self.seconds if self.seconds else 0.0
        out = [
            f"{len(self.lines)} files processed, {self.skipped} skipped as already done, "
            f"{size / 1e6:.1f} MB in {self.seconds:.1f} s ({rate:.1f} files/s, "
            f"{size / 1e6 / self.seconds if self.seconds else 0.0:.1f} MB/s)",
            "  whole batch: " + "  ".join(f"{status} {statuses.get(status, 0)}" for status in STATUSES),
        ]
        if codes:
            out.append("  findings:")
            width = max(len(code) for code in codes)
            out += [f"    {code:{width}}  {count}" for code, count in sorted(codes.items())]
        failures = [line for line in [*self.earlier, *self.lines] if Status(line["status"]).failed]
        out += [f"  {line['status'].upper()} {line['path']}: {line['error']}" for line in failures]
        return "\n".join(out)


def run_batch(
    source: Path,
    destination: Path,
    *,
    jobs: int = 0,
    options: Options = Options(),
    report: Path | None = None,
    resume: bool = False,
    fail_fast: bool = False,
    executor: str = "local",
    scheduler: str | None = None,
    progress: bool | None = None,
    on_line: Callable[[dict], None] | None = None,
) -> Summary:
    source, destination = source.resolve(), destination.resolve()
    if not source.is_dir():
        raise NotADirectoryError(f"{source} is not a directory")
    if destination == source or destination in source.parents:
        raise ValueError(f"DST {destination} would overwrite files of SRC {source}: choose a directory outside it")
    if executor == "dask" and not scheduler:
        raise ValueError("--executor dask needs --scheduler ADDRESS")
    destination.mkdir(parents=True, exist_ok=True)
    for stale in destination.rglob(TEMPORARY_GLOB):  # left by a killed run; never a complete output
        stale.unlink()
    report = (report or destination / REPORT_NAME).resolve()
    inputs = find_inputs(source, exclude=destination)
    done = {}
    if resume:
        done = {
            path: line for path, line in read_report(report).items() if still_done(line, destination, options.dry_run)
        }
    report.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(report, "".join(json.dumps(line) + "\n" for line in done.values()).encode())
    tasks = []
    for path in inputs:
        relative = path.relative_to(source).as_posix()
        if relative not in done:
            tasks.append(Task(str(path), str(destination / relative), relative, options))
    summary = Summary(earlier=list(done.values()))
    total = sum(_size(task.source) for task in tasks)
    jobs = jobs or os.cpu_count() or 1
    results: Iterable[dict] = run_dask(tasks, scheduler) if executor == "dask" else run_local(tasks, jobs)
    started = time.perf_counter()
    bar = tqdm(
        total=total,
        unit="B",
        unit_scale=True,
        desc="c3dfix batch",
        file=sys.stderr,
        disable=not (sys.stderr.isatty() if progress is None else progress),
    )
    with open(report, "a", encoding="utf-8") as out, bar:
        for line in results:
            out.write(json.dumps(line) + "\n")
            out.flush()
            summary.lines.append(line)
            bar.update(line["size"] or 0)
            bar.set_postfix(files=f"{len(summary.lines)}/{len(tasks)}", refresh=False)
            if on_line is not None:
                on_line(line)
            if fail_fast and Status(line["status"]).failed:
                break
    summary.seconds = time.perf_counter() - started
    return summary
