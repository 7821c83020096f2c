"""The canonical form, as c3dfix/canonical.py's docstring promises it (spec §7.3, C1-C12).

Every output is checked with an independent parser written here from the spec (``struct`` and numpy
only, never c3dfix's records or codecs), against c3dfix's reading of the source:

* layout: header at block 1, parameters at block 2 behind ``01 50 nblocks processor``, every next-offset
  exact, the last record's 0, zero fill, the smallest block count that holds the records and a zero byte,
  the data right after (header word 9 = 2 + nblocks), the file a whole number of blocks;
* IDs: 1..N in order of first appearance (``ids="sequential"``) or STANDARD_IDS (``ids="standard"``); every
  group record directly followed by its own parameters in source order, each carrying the group's ID;
* nothing dropped: every group and parameter with its name bytes, lock flag, type, dimensions (d = 0 stays
  d = 0), description bytes and value (raw bytes for the same processor, the exact value otherwise), unless a
  finding names the parameter; every added parameter carries a finding;
* header words agree with POINT:DATA_START / USED / SCALE / RATE / FRAMES, ANALOG:USED / RATE;
* frames and tail: the same bytes for the same processor, the same values for another;
* idempotence for every file and target, processor conversion exact both ways (Intel -> DEC -> MIPS ->
  Intel gives the original canonical bytes), int -> float storage exact, float -> int within the reported
  quantisation error; the same over random builder-made files (hypothesis).

Bugs found are ``xfail(strict=True)`` at the end, each on a minimal file.
"""

from __future__ import annotations

import struct
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Optional

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import c3dfix
from c3dfix import builder
from c3dfix.canonical import STANDARD_IDS, CanonicalError, canonical
from c3dfix.codecs import Processor
from c3dfix.datasection import Word4Kind
from c3dfix.diff import diff
from c3dfix.records import TYPE_BYTE, TYPE_CHAR, TYPE_FLOAT, TYPE_INT16
from conftest import CORPUS_PRESENT, SKIP_NO_CORPUS, assemble_file, corpus_files, corpus_id, floats, int16s, \
    param_bytes, group_bytes

REPO = Path(__file__).resolve().parents[1]
SYNTHETIC = sorted((REPO / "corpus").glob("*.c3d"))
INTEL, DEC, MIPS = 84, 85, 86
TARGETS = {"intel": Processor.INTEL, "dec": Processor.DEC, "mips": Processor.MIPS, "keep": None}
# spec D-08 "keep ANALOG:RATE": the data hold S samples per frame but ANALOG:RATE / POINT:RATE is not S
D08_KEPT_RATE = {"biomechanics-foundation__c3dio/evart.c3d", "corpus/analog_rate_not_multiple.c3d",
                 "corpus/samples_per_frame_mismatch.c3d"}


def _cases():
    cases = [pytest.param(p, id=corpus_id(p)) for p in corpus_files()]
    if not CORPUS_PRESENT:
        cases.append(pytest.param(None, id="no-real-corpus", marks=pytest.mark.skip(reason=SKIP_NO_CORPUS)))
    return cases + [pytest.param(p, id=f"corpus/{p.name}") for p in SYNTHETIC]


def _name(path: Path) -> str:
    return f"corpus/{path.name}" if path.parent == REPO / "corpus" else corpus_id(path)


# === an independent parser of canonical files (spec §2-§5) ============================================
def u16(buf: bytes, at: int, proc: int) -> int:
    return struct.unpack_from(">H" if proc == MIPS else "<H", buf, at)[0]


def words16(raw: bytes, proc: int) -> np.ndarray:
    """16-bit words as their unsigned bit patterns."""
    return np.frombuffer(raw, dtype=">u2" if proc == MIPS else "<u2").astype(np.uint16)


def reals(raw: bytes, proc: int) -> np.ndarray:
    """Reals as float64, exactly.  DEC (spec §2.1): hi word = sign, exponent e (excess 128), 7 fraction bits;
    lo word = 16 fraction bits; x = ldexp(0x800000 | f, e - 152); e = 0 is 0.0 (sign clear) or a reserved
    operand (NaN)."""
    if proc != DEC:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return np.frombuffer(raw, dtype=">f4" if proc == MIPS else "<f4").astype(np.float64)
    w = np.frombuffer(raw, dtype="<u2").reshape(-1, 2).astype(np.int64)
    exponent = (w[:, 0] >> 7) & 0xFF
    fraction = ((w[:, 0] & 0x7F) << 16) | w[:, 1]
    out = np.ldexp((fraction | 0x800000).astype(np.float64), (exponent - 152).astype(np.int32))
    out[(w[:, 0] & 0x8000) != 0] *= -1
    out[exponent == 0] = np.where((w[:, 0][exponent == 0] & 0x8000) != 0, np.nan, 0.0)
    return out


def value_of(type_code: int, data: bytes, proc: int):
    """A value in processor-independent form: uint16 bit patterns, float64, or bytes (char and byte)."""
    if type_code == 2:
        return words16(data, proc)
    if type_code == 4:
        return reals(data, proc)
    return bytes(data)


def same_value(a, b, to_dec: bool = False) -> bool:
    """Equal bytes, or equal numbers with equal signs (NaN equal to NaN).  ``to_dec``: b was written as DEC,
    which has no -0, so a -0.0 may come back as +0.0 (test_dec_turns_negative_zero_into_zero)."""
    if isinstance(a, bytes) or isinstance(b, bytes):
        return a == b
    if a.shape != b.shape or not np.array_equal(a, b, equal_nan=True):
        return False
    sign = np.signbit(a) == np.signbit(b)
    if to_dec:
        sign |= (a == 0) & ~np.signbit(b)
    return bool(sign.all())


def key_of(name: bytes) -> str:
    return bytes(name).decode("latin-1").rstrip(" \0").upper()


@dataclass
class Rec:
    offset: int
    name_length: int
    id: int
    name: bytes
    next: int
    type: Optional[int]
    dims: tuple
    data: bytes
    desc: bytes
    end: int

    @property
    def is_group(self) -> bool:
        return self.id < 0


@dataclass
class Parsed:
    data: bytes
    proc: int = 0
    nblocks: int = 0
    records: list = field(default_factory=list)
    header: dict = field(default_factory=dict)
    problems: list = field(default_factory=list)

    @cached_property
    def groups(self) -> list:
        """[(group record, [its parameter records])] in file order."""
        out = []
        for r in self.records:
            if r.is_group:
                out.append((r, []))
            elif out and -out[-1][0].id == r.id:
                out[-1][1].append(r)
            else:
                self.problems.append(f"parameter {r.name!r} (id {r.id}) does not follow its group record")
        return out

    def lookup(self, group: str, name: str) -> Optional[Rec]:
        """The last parameter ``name`` of the groups named ``group`` (lookup keys), as c3dfix and ezc3d."""
        found = None
        for g, params in self.groups:
            if key_of(g.name) == group:
                for p in params:
                    if key_of(p.name) == name:
                        found = p
        return found

    def number(self, group: str, name: str) -> Optional[float]:
        r = self.lookup(group, name)
        if r is None or r.type not in (2, 4) or not r.data:
            return None
        return float(reals(r.data[:4], self.proc)[0]) if r.type == 4 else int(words16(r.data[:2], self.proc)[0])


def parse(data: bytes) -> Parsed:
    buf = bytes(data)
    out = Parsed(buf)
    bad = out.problems.append
    if len(buf) < 1024 or len(buf) % 512:
        bad(f"size {len(buf)} is not a whole number of blocks (at least 2)")
    if buf[0] != 2 or buf[1] != 0x50:
        bad(f"header bytes 0-1 are {buf[0]} {buf[1]:#04x}, not 2 0x50")
    if buf[512:514] != b"\x01\x50":
        bad(f"parameter header bytes 0-1 are {buf[512:514].hex()}, not 0150")
    out.nblocks, out.proc = buf[514], buf[515]
    if out.proc not in (INTEL, DEC, MIPS):
        bad(f"processor byte {out.proc}")
        return out
    end = 512 + 512 * out.nblocks
    at = 516
    while True:
        if at + 4 > end:
            bad("the records run off the section before a record with next = 0")
            break
        name_length, rid = struct.unpack_from("bb", buf, at)
        if name_length == 0:
            bad(f"a zero name length at {at} ends the chain instead of next = 0")
            break
        name = buf[at + 2:at + 2 + abs(name_length)]
        field_at = at + 2 + abs(name_length)
        nxt = u16(buf, field_at, out.proc)
        p = field_at + 2
        if rid < 0:
            type_code, dims, value = None, (), b""
        else:
            type_code = struct.unpack_from("b", buf, p)[0]
            dims = tuple(buf[p + 2:p + 2 + buf[p + 1]])
            p += 2 + len(dims)
            size = abs(type_code) * int(np.prod(dims))
            value = buf[p:p + size]
            p += size
        desc = buf[p + 1:p + 1 + buf[p]]
        rec = Rec(at, name_length, rid, name, nxt, type_code, dims, value, desc, p + 1 + buf[p])
        out.records.append(rec)
        if nxt == 0:
            break
        if field_at + nxt != rec.end:
            bad(f"{name!r} at {at}: next-offset {nxt} lands at {field_at + nxt}, the record ends at {rec.end}")
        at = field_at + nxt
    last = out.records[-1].end if out.records else 516
    if any(buf[last:end]):
        bad("non-zero bytes between the last record and the end of the parameter section")
    needed = -(-(last - 512 + 1) // 512)
    if out.nblocks != needed:
        bad(f"{out.nblocks} parameter blocks declared, {needed} hold the records and a zero byte")
    h = out.header
    for name, at in (("point_count", 2), ("analog_per_frame", 4), ("first_frame", 6), ("last_frame", 8),
                     ("data_start", 16), ("samples_per_frame", 18), ("label_range_key", 294),
                     ("label_range_block", 296)):
        h[name] = u16(buf, at, out.proc)
    h["scale"], h["frame_rate"] = (float(v) for v in reals(buf[12:16] + buf[20:24], out.proc))
    if h["data_start"] != 2 + out.nblocks:
        bad(f"header word 9 = {h['data_start']}, the parameters end at block {1 + out.nblocks}")
    return out


# === the source, as c3dfix read it ======================================================================
def source_groups(f) -> list:
    """Groups in order of first appearance of their group record or of their first parameter."""
    owner = {id(g.record): g for g in f.groups if g.record is not None}
    owner.update({id(p.record): p.group for p in f.parameters})
    seen = {}
    for span in f.spans:
        if id(span) in owner:
            seen.setdefault(id(owner[id(span)]), owner[id(span)])
    return list(seen.values())


REWRITES = ("PARAMETER_SYNCED", "PARAMETER_PADDED", "PARAMETER_ADDED")


def named_keys(findings) -> set[str]:
    """GROUP:NAME of every parameter a finding says was rewritten, padded or added."""
    return {x.message.split()[0].upper() for x in findings if x.code in REWRITES}


def covered(key: str, named: set[str]) -> bool:
    """A key or a member of its overflow family (SCALE2 of SCALE, spec §6.3) is named by a finding."""
    return any(key == n or (key.startswith(n) and key[len(n):].isdigit()) for n in named)


def record_problems(f, result, parsed: Parsed) -> list[str]:
    """Every group and parameter of the source is in the output, in order, unchanged unless named."""
    problems = []
    named = named_keys(result.findings)
    target, source_proc = parsed.proc, f.processor.value
    out = parsed.groups
    for index, group in enumerate(source_groups(f)):
        if index >= len(out):
            problems.append(f"group {group.name} missing")
            continue
        record, params = out[index]
        if group.record is None:
            if record.name != f"ORPHANS_ID{group.id}".encode() or \
                    "GROUP_RECORD_ADDED" not in {x.code for x in result.findings}:
                problems.append(f"orphans of id {group.id} written as {record.name!r} without GROUP_RECORD_ADDED")
        else:
            source = group.record
            for what, a, b in (("name", source.name, record.name), ("lock", source.locked, record.name_length < 0),
                               ("description", source.description, record.desc)):
                if a != b:
                    problems.append(f"group {source.name!r}: {what} {a!r} -> {b!r}")
        gkey = key_of(record.name)
        for position, parameter in enumerate(group.params):
            source = parameter.record
            key = f"{gkey}:{key_of(source.name)}"
            if position >= len(params):
                problems.append(f"{key} missing")
                continue
            written = params[position]
            for what, a, b in (("name", source.name, written.name), ("lock", source.locked, written.name_length < 0),
                               ("description", source.description, written.desc)):
                if a != b:
                    problems.append(f"{key}: {what} {a!r} -> {b!r}")
            allowed = covered(key, named)
            if (source.type_code, source.dimensions) != (written.type, written.dims):
                if not allowed:
                    problems.append(f"{key}: type/dims {source.type_code}{list(source.dimensions)} -> "
                                    f"{written.type}{list(written.dims)} without a finding")
                continue
            if target == source_proc:
                if bytes(source.data) != written.data and not allowed:
                    problems.append(f"{key}: value bytes changed without a finding")
            elif not same_value(value_of(source.type_code, bytes(source.data), source_proc),
                                value_of(written.type, written.data, target), target == DEC) and not allowed:
                problems.append(f"{key}: value changed by the processor conversion without a finding: "
                                f"{value_of(source.type_code, bytes(source.data), source_proc)!r:.80} -> "
                                f"{value_of(written.type, written.data, target)!r:.80}")
        for written in params[len(group.params):]:
            key = f"{gkey}:{key_of(written.name)}"
            if gkey != "C3DFIX_SALVAGE" and not covered(key, named):
                problems.append(f"{key} added without a finding")
    for record, params in out[len(source_groups(f)):]:
        gkey = key_of(record.name)
        if gkey == "C3DFIX_SALVAGE":
            if "GAP_SALVAGED" not in {x.code for x in result.findings}:
                problems.append("salvage group without GAP_SALVAGED")
        elif record.desc != b"added by c3dfix" or not all(covered(f"{gkey}:{key_of(p.name)}", named) for p in params):
            problems.append(f"group {gkey} added without findings")
    return problems


def header_problems(f, parsed: Parsed, rel: str) -> list[str]:
    """Header words 2, 3, 4-5, 7-8, 9, 10, 11-12 agree with the parameters and the frames (C8, C9, K1-K3)."""
    problems = []
    h, number = parsed.header, parsed.number
    ds = parsed.lookup("POINT", "DATA_START")
    if ds is None or ds.type != 2 or number("POINT", "DATA_START") != h["data_start"]:
        problems.append(f"POINT:DATA_START {ds and number('POINT', 'DATA_START')} (type {ds and ds.type}), "
                        f"header word 9 = {h['data_start']}")
    if number("POINT", "USED") != h["point_count"]:
        problems.append(f"POINT:USED {number('POINT', 'USED')}, header word 2 = {h['point_count']}")
    used = number("ANALOG", "USED")
    if used is None or used * (h["samples_per_frame"] if used else 0) != h["analog_per_frame"]:
        problems.append(f"ANALOG:USED {used} x word 10 = {h['samples_per_frame']}, word 3 = {h['analog_per_frame']}")
    for name, word in (("SCALE", "scale"), ("RATE", "frame_rate")):
        value = number("POINT", name)
        if value is None or np.float32(value) != np.float32(h[word]):
            problems.append(f"POINT:{name} {value}, header {h[word]}")
    rate = number("ANALOG", "RATE")
    if used and rel not in D08_KEPT_RATE and \
            (rate is None or np.float32(rate) != np.float32(h["samples_per_frame"] * h["frame_rate"])):
        problems.append(f"ANALOG:RATE {rate} != word 10 ({h['samples_per_frame']}) x POINT:RATE")
    frames = f.frame_count
    stored = number("POINT", "FRAMES")
    if stored is None or (int(stored) & 0xFFFF) != min(frames, 65535):
        problems.append(f"POINT:FRAMES {stored}, {frames} frames")
    if frames > 65535:
        if parsed.lookup("POINT", "LONG_FRAMES") is None and parsed.lookup("TRIAL", "ACTUAL_END_FIELD") is None:
            problems.append("more than 65535 frames and nothing holds the count (C12)")
    elif frames and h["last_frame"] - h["first_frame"] + 1 != frames:
        problems.append(f"header frames {h['first_frame']}..{h['last_frame']}, {frames} frames")
    if (h["label_range_key"], h["label_range_block"]) != (0, 0):
        problems.append("header words 148-149 not zeroed")
    source = bytes(f.header.raw)
    if f.processor.value == parsed.proc:
        for name, start, end in (("reserved words 13-147", 24, 294), ("event area and reserved words", 298, 512)):
            if parsed.data[start:end] != source[start:end]:
                problems.append(f"header {name} not copied")
    else:
        if parsed.data[24:294] != source[24:294] or parsed.data[302:304] != source[302:304] or \
                parsed.data[376:512] != source[376:512]:
            problems.append("header reserved words, event status or labels not copied")
        times = reals(parsed.data[304:376], parsed.proc), reals(source[304:376], f.processor.value)
        if not same_value(times[1], times[0], parsed.proc == DEC) or \
                words16(parsed.data[298:302], parsed.proc).tolist() != words16(source[298:302], f.processor.value).tolist():
            problems.append("header event key, count or times changed by the conversion")
    return problems


def frame_problems(f, parsed: Parsed) -> list[str]:
    """The frames at header word 9 hold the source's words (bytes for the same processor, values otherwise;
    a word 4 written as two int16 halves converts as two int16, D-06); then the tail at its block offset;
    then zeros."""
    problems = []
    g, buf = f.geometry, parsed.data
    start = (parsed.header["data_start"] - 1) * 512
    end = start
    if g is not None and g.frames and g.frame_size:
        source = bytes(f.buffer[g.start:g.end])
        end = start + len(source)
        written = buf[start:end]
        if f.processor.value == parsed.proc:
            if written != source:
                problems.append("frame bytes differ")
        elif not g.float_storage:
            if not np.array_equal(words16(source, f.processor.value), words16(written, parsed.proc)):
                problems.append("integer frame words differ")
        else:
            a = reals(source, f.processor.value).reshape(g.frames, -1)
            b = reals(written, parsed.proc).reshape(g.frames, -1)
            halves = np.zeros(a.shape, bool)
            if g.point_count:
                kind = f.decoded_points.word4_kind
                halves[:, 3:4 * g.point_count:4] = kind == Word4Kind.HALVES
            if not same_value(np.where(halves, 0, a), np.where(halves, 0, b), parsed.proc == DEC):
                problems.append("real frame words differ")
            if halves.any():
                ha = words16(source, f.processor.value).reshape(g.frames, -1, 2)[halves]
                hb = words16(written, parsed.proc).reshape(g.frames, -1, 2)[halves]
                if not np.array_equal(ha, hb):
                    problems.append("word-4 halves differ")
    tails = [s for s in f.spans if s.kind == "tail"]
    if tails:
        at = -(-end // 512) * 512 + tails[0].offset % 512
        tail = b"".join(s.to_bytes() for s in tails)
        if buf[at:at + len(tail)] != tail:
            problems.append(f"tail not at {at}")
        if any(buf[end:at]):
            problems.append("non-zero bytes between the frames and the tail")
        end = at + len(tail)
    if any(buf[end:]):
        problems.append("non-zero bytes after the data")
    expected = max(-(-end // 512) * 512, 512 * (1 + parsed.nblocks))
    if len(buf) != expected:
        problems.append(f"{len(buf)} bytes, expected {expected} (data or tail ending at {end}, zero-padded)")
    return problems


def dec_cannot_hold(f) -> list[str]:
    """Values the source holds that VAX F_floating cannot (NaN, Inf, |x| >= 2**127): writing DEC must refuse."""
    out = []
    for p in f.parameters:
        if p.type_code == TYPE_FLOAT:
            v = p.floats()
            if (~np.isfinite(v) | (np.abs(v) >= 2.0 ** 127)).any():
                out.append(f"{p.group.name}:{p.name}")
    g = f.geometry
    if g is not None and g.float_storage and g.frames:
        v = reals(bytes(f.buffer[g.start:g.end]), f.processor.value).reshape(g.frames, -1)
        if g.point_count:
            v[:, 3:4 * g.point_count:4][f.decoded_points.word4_kind == Word4Kind.HALVES] = 0.0
        if (~np.isfinite(v) | (np.abs(v) >= 2.0 ** 127)).any():
            out.append("frames")
    return out


def negative_zeros(f) -> bool:
    """The source holds a real -0.0 (parameters or frames), which DEC cannot hold (it has no -0, spec §2.1)."""
    for p in f.parameters:
        if p.type_code == TYPE_FLOAT:
            v = p.floats()
            if ((v == 0) & np.signbit(v)).any():
                return True
    g = f.geometry
    if g is not None and g.float_storage and g.frames:
        v = reals(bytes(f.buffer[g.start:g.end]), f.processor.value)
        return bool(((v == 0) & np.signbit(v)).any())
    return False


# === one file, canonical outputs computed once per target ================================================
class Case:
    def __init__(self, path: Path):
        self.path, self.rel = path, _name(path)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            self.f = c3dfix.read(path.read_bytes())
        self._results: dict = {}

    def result(self, target: Optional[Processor], ids: str = "sequential"):
        """canonical() of the source, or the CanonicalError it raised."""
        k = (target, ids)
        if k not in self._results:
            try:
                self._results[k] = canonical(self.f, target, ids=ids)
            except CanonicalError as error:
                self._results[k] = error
        return self._results[k]

    def parsed(self, target: Optional[Processor], ids: str = "sequential") -> Parsed:
        k = ("parsed", target, ids)
        if k not in self._results:
            self._results[k] = parse(self.output(target, ids).data)
        return self._results[k]

    def output(self, target: Optional[Processor], ids: str = "sequential"):
        result = self.result(target, ids)
        if isinstance(result, CanonicalError):
            if target is Processor.DEC and dec_cannot_hold(self.f):
                pytest.skip(f"DEC cannot hold {dec_cannot_hold(self.f)[:3]}: CanonicalError {result}")
            pytest.fail(f"CanonicalError without a value DEC cannot hold: {result}")
        return result


@pytest.fixture(scope="module", params=_cases())
def case(request) -> Case:
    return Case(request.param)


@pytest.fixture(params=list(TARGETS))
def target(request):
    return TARGETS[request.param]


# === the canonical form of every file ======================================================================
def test_layout(case, target):
    """Header block 1, parameters at block 2 behind 01 50 nblocks processor, exact next-offsets, the last 0,
    zero fill, exact block count, data right after, whole blocks; the requested processor byte."""
    parsed = case.parsed(target)
    assert parsed.problems == []
    assert parsed.proc == (target or case.f.processor).value


@pytest.mark.parametrize("ids", ["sequential", "standard"])
def test_group_ids(case, ids):
    """Sequential: 1..N in output order.  Standard: STANDARD_IDS for the common groups (the first of a
    repeated name), the others the free IDs in order.  Every parameter carries its group's ID, every group
    record is followed by its own parameters."""
    parsed = case.parsed(Processor.INTEL, ids)
    groups = parsed.groups
    assert parsed.problems == []
    got = [-g.id for g, _ in groups]
    names = [key_of(g.name) for g, _ in groups]
    if ids == "sequential":
        assert got == list(range(1, len(groups) + 1))
    else:
        fixed = {STANDARD_IDS[n] for n in names if n in STANDARD_IDS}
        spare = iter(i for i in range(1, 128) if i not in fixed)
        expected, used = [], set()
        for name in names:
            want = STANDARD_IDS.get(name)
            expected.append(want if want is not None and want not in used else next(spare))
            used.add(expected[-1])
        assert got == expected
    assert all(p.id == -g.id for g, params in groups for p in params)


def test_records_follow_the_source(case, target):
    """Groups in order of first appearance, each followed by its parameters in source order; nothing dropped;
    names, lock flags, types, dimensions, descriptions and values unchanged unless a finding names them."""
    parsed = case.parsed(target)
    assert record_problems(case.f, case.output(target), parsed) == []
    assert parsed.problems == []


def test_header_agrees_with_parameters(case, target):
    assert header_problems(case.f, case.parsed(target), case.rel) == []


def test_kept_analog_rate_is_only_where_documented(case):
    """ANALOG:RATE != word 10 x POINT:RATE stays only where spec D-08 says to keep it."""
    parsed = case.parsed(Processor.INTEL)
    used, rate = parsed.number("ANALOG", "USED"), parsed.number("ANALOG", "RATE")
    h = parsed.header
    kept = bool(used) and rate is not None and np.float32(rate) != np.float32(h["samples_per_frame"] *
                                                                               h["frame_rate"])
    assert kept == (case.rel in D08_KEPT_RATE)


def test_frames_and_tail(case, target):
    assert frame_problems(case.f, case.parsed(target)) == []


def test_same_decoded_data_and_diff_equivalent(case, target):
    """c3dfix reads the same points, camera masks, raw and scaled analog from the output, and the diff
    harness proves nothing was lost (DEC stores -0.0 as +0.0, test_dec_turns_negative_zero_into_zero)."""
    result = case.output(target)
    out = c3dfix.read(result.data)
    f = case.f
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for name in ("points", "camera_masks", "analog_raw", "analog"):
            a, b = getattr(f, name), getattr(out, name)
            assert a.shape == b.shape and np.array_equal(a, b, equal_nan=True), name
        assert diff(f, out).equivalent
        if target is not Processor.DEC:
            assert np.array_equal(np.signbit(f.points), np.signbit(out.points))


def test_idempotent(case, target):
    """canonical(read(canonical(x))) == canonical(x), for every target processor."""
    first = case.output(target).data
    again = canonical(c3dfix.read(first), target)
    assert again.data == first
    assert [x.code for x in again.findings] == []


def test_standard_ids_idempotent(case):
    first = case.output(Processor.INTEL, "standard").data
    assert canonical(c3dfix.read(first), Processor.INTEL, ids="standard").data == first


def _cycle(data: bytes, targets, ids: str = "sequential") -> bytes:
    for target in targets:
        data = canonical(c3dfix.read(data), target, ids=ids).data
    return data


def _without_negative_zero(data: bytes) -> bytes:
    """Canonical Intel bytes with every real -0.0 (parameters and frames) made +0.0 (via a DEC round trip of
    nothing else: the comparison then shows that the sign of zero is all that DEC lost)."""
    f = c3dfix.read(data)
    buf = bytearray(data)
    for p in f.parameters:
        if p.type_code == TYPE_FLOAT and p.record.data:
            v = np.frombuffer(bytes(p.record.data), "<u4").copy()
            v[v == 0x80000000] = 0
            buf[p.record.data_offset:p.record.data_offset + len(v) * 4] = v.tobytes()
    g = f.geometry
    if g is not None and g.float_storage and g.frames:
        v = np.frombuffer(data[g.start:g.end], "<u4").copy()
        v[v == 0x80000000] = 0
        buf[g.start:g.end] = v.tobytes()
    return bytes(buf)


@pytest.mark.parametrize("cycle", [("dec", "mips", "intel"), ("mips", "dec", "intel")])
def test_processor_conversion_is_exact_both_ways(case, cycle):
    """Intel -> DEC -> MIPS -> Intel (and the other way round) gives the original canonical bytes: every int16,
    byte, char and real of the parameters and the frames converts exactly.  Files with a real DEC cannot hold
    (NaN, Inf) must be refused by the DEC leg and run Intel -> MIPS -> Intel only; files with -0.0 come back
    with +0.0 and nothing else changed (test_dec_turns_negative_zero_into_zero)."""
    start = case.output(Processor.INTEL).data
    if dec_cannot_hold(case.f):
        with pytest.raises(CanonicalError):
            canonical(c3dfix.read(start), Processor.DEC)
        cycle = tuple(t for t in cycle if t != "dec")
    back = _cycle(start, [TARGETS[t] for t in cycle])
    if "dec" in cycle and negative_zeros(case.f):
        assert back == _without_negative_zero(start)
    else:
        assert back == start


def test_source_processor_round_trip(case):
    """A DEC or MIPS source converted to Intel and back gives its own canonical form (processor kept)."""
    kept = case.output(None).data
    if case.f.processor is Processor.INTEL:
        assert kept == case.output(Processor.INTEL).data
        return
    assert _cycle(case.output(Processor.INTEL).data, [case.f.processor]) == kept


def test_storage_conversion(case):
    """int -> float storage is exact (reported error 0); float -> int stays within the reported quantisation
    error, and the diff harness accepts it with that bound.  Either output is itself canonical."""
    f = case.f
    if f.geometry is None or not f.frame_count:
        pytest.skip("no frames")
    to_float = not f.geometry.float_storage
    result = canonical(f, storage="float" if to_float else "int")
    out = c3dfix.read(result.data)
    assert parse(result.data).problems == []
    assert out.geometry.float_storage is True if to_float else out.geometry.float_storage is False
    assert "STORAGE_CONVERTED" in {x.code for x in result.findings}
    valid = f.points[..., 3] >= 0
    assert np.array_equal(valid, out.points[..., 3] >= 0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        xyz = np.abs(f.points[..., :3][valid].astype(np.float64) - out.points[..., :3][valid])
        analog = np.abs(f.analog - out.analog)
    if to_float:
        assert result.coordinate_error == result.analog_error == 0.0
        assert np.array_equal(f.points[..., :3], out.points[..., :3]) and np.array_equal(f.analog, out.analog)
        assert np.array_equal(f.decoded_points.word4[valid] & 0xFF, out.decoded_points.word4[valid] & 0xFF)
        if f.geometry.scale:   # scale 0 (H-08): residual bytes are kept, their value in file units was 0
            assert np.array_equal(f.points[..., 3], out.points[..., 3])
        assert np.array_equal(f.camera_masks, out.camera_masks)
        assert diff(f, out).equivalent
    else:
        assert np.nanmax(xyz, initial=0.0) <= result.coordinate_error
        assert np.nanmax(analog, initial=0.0) <= result.analog_error * (1 + 1e-9)
        assert np.array_equal(f.camera_masks[valid], out.camera_masks[valid])
        bound = max(result.coordinate_error, result.analog_error)
        assert diff(f, out, tolerance=bound * (1 + 1e-9) if bound else 0.0).equivalent
    assert canonical(out, storage="float" if to_float else "int").data == result.data


# === required parameters, d = 0, findings ==================================================================
REQUIRED = ("POINT:USED", "POINT:SCALE", "POINT:RATE", "POINT:DATA_START", "POINT:FRAMES", "POINT:LABELS",
            "ANALOG:USED", "FORCE_PLATFORM:USED")
REQUIRED_ANALOG = ("ANALOG:RATE", "ANALOG:GEN_SCALE", "ANALOG:SCALE", "ANALOG:OFFSET", "ANALOG:LABELS")


def test_required_parameters_present_and_findings_name_additions(case):
    """Every output holds the required parameters (spec §6.1); each one the source lacked is added with a
    PARAMETER_ADDED (or PARAMETER_PADDED) finding naming it, its description 'added by c3dfix'."""
    result = case.output(Processor.INTEL)
    parsed = case.parsed(Processor.INTEL)
    wanted = REQUIRED + (REQUIRED_ANALOG if case.f.analog_channels else ())
    named = named_keys(result.findings)
    for key in wanted:
        group, name = key.split(":")
        record = parsed.lookup(group, name)
        assert record is not None, key
        if case.f.get(key) is None:
            assert key in named, key
            assert record.desc == b"added by c3dfix", key


def _minimal(groups, processor=Processor.INTEL, channels=0, frames=3):
    coordinates = np.arange(frames * 2 * 3, dtype=np.float64).reshape(frames, 2, 3)
    analog = np.arange(frames * channels, dtype=np.float64).reshape(frames, channels) if channels else None
    return bytes(builder.compose(groups, processor, coordinates=coordinates, word4=np.zeros((frames, 2)),
                                 analog=analog))


def test_missing_required_parameters_are_added():
    """A file with POINT:RATE, ANALOG:RATE, ANALOG:SCALE / OFFSET / LABELS and the FORCE_PLATFORM group
    missing gets them, derived from the header and the data, each with a finding."""
    groups = builder.standard_groups(2, 2, 3)
    groups[0].params = [p for p in groups[0].params if p.name != "RATE"]
    groups[1].params = [p for p in groups[1].params if p.name not in ("RATE", "SCALE", "OFFSET", "LABELS")]
    groups = groups[:2]
    f = c3dfix.read(_minimal(groups, channels=2))
    result = canonical(f)
    parsed = parse(result.data)
    assert parsed.problems == [] and record_problems(f, result, parsed) == []
    named = named_keys(result.findings)
    assert {"POINT:RATE", "ANALOG:RATE", "ANALOG:SCALE", "ANALOG:OFFSET", "ANALOG:LABELS",
            "FORCE_PLATFORM:USED"} <= named
    assert parsed.number("POINT", "RATE") == 100.0 and parsed.number("ANALOG", "RATE") == 100.0
    assert list(reals(parsed.lookup("ANALOG", "SCALE").data, INTEL)) == [1.0, 1.0]
    assert list(words16(parsed.lookup("ANALOG", "OFFSET").data, INTEL)) == [0, 0]
    assert parsed.lookup("ANALOG", "LABELS").dims == (4, 2)
    assert [key_of(g.name) for g, _ in parsed.groups] == ["POINT", "ANALOG", "FORCE_PLATFORM"]
    out = c3dfix.read(result.data)
    assert not [x for x in out.findings if x.code == "REQUIRED_PARAMETER_MISSING"]


def test_scalars_and_empty_dimensions_are_kept():
    """d = 0 stays d = 0 (no [1] normalisation, C5), empty arrays [0] and [4, 0] stay, byte values stay bytes."""
    extra = builder.GroupSpec("SUBJECTS", 4, "subject data", locked=True)
    extra.add("MASS", TYPE_FLOAT, (), np.array(71.5), "kg")
    extra.add("ONE", TYPE_FLOAT, (1,), np.array([2.5]), "one-element array")
    extra.add("EMPTY", TYPE_INT16, (0,), np.zeros(0))
    extra.add("NAMES", TYPE_CHAR, (4, 0), [])
    extra.add("FLAGS", TYPE_BYTE, (3,), np.array([1, 255, 128]), locked=True)
    extra.add("TEXT", TYPE_CHAR, (), "x")
    groups = builder.standard_groups(2, 0, 3) + [extra]
    for processor in Processor:
        f = c3dfix.read(_minimal(groups, processor))
        for target in Processor:
            result = canonical(f, target)
            parsed = parse(result.data)
            assert record_problems(f, result, parsed) == [] and parsed.problems == []
            dims = {key_of(r.name): (r.type, r.dims, r.name_length < 0) for r in parsed.groups[-1][1]}
            assert dims == {"MASS": (4, (), False), "ONE": (4, (1,), False), "EMPTY": (2, (0,), False),
                            "NAMES": (-1, (4, 0), False), "FLAGS": (1, (3,), True), "TEXT": (-1, (), False)}
            assert parsed.groups[-1][0].name_length < 0


def test_orphans_and_first_appearance_order():
    """Parameters stored before their group record, groups out of ID order and orphans (no group record):
    groups come in order of first appearance, orphans get an ORPHANS_ID<n> record and a finding."""
    recs = [param_bytes(b"USED", 1, 2, (), int16s([1]), b"points"),
            group_bytes(b"ANALOG", 2, b"analog"), param_bytes(b"USED", 2, 2, (), int16s([0])),
            param_bytes(b"HEIGHT", 9, 4, (), floats([1.8]), b"orphan"),
            group_bytes(b"POINT", 1, b"point group"),
            param_bytes(b"SCALE", 1, 4, (), floats([-1.0])), param_bytes(b"RATE", 1, 4, (), floats([100.0])),
            param_bytes(b"FRAMES", 1, 2, (), int16s([2])), param_bytes(b"DATA_START", 1, 2, (), int16s([3])),
            param_bytes(b"WEIGHT", 9, 4, (), floats([70.0]))]
    data = struct.pack("<8f", 1, 2, 3, 0, 4, 5, 6, 0)
    raw = assemble_file(recs, data=data, header_overrides={2: struct.pack("<H", 1), 6: struct.pack("<H", 1),
                                                          8: struct.pack("<H", 2)})
    f = c3dfix.read(raw)
    result = canonical(f)
    parsed = parse(result.data)
    assert parsed.problems == [] and record_problems(f, result, parsed) == []
    order = [(key_of(g.name), [key_of(p.name) for p in params]) for g, params in parsed.groups]
    assert order[:3] == [("POINT", ["USED", "SCALE", "RATE", "FRAMES", "DATA_START", "LABELS"]),
                         ("ANALOG", ["USED", "LABELS"]), ("ORPHANS_ID9", ["HEIGHT", "WEIGHT"])]
    assert "GROUP_RECORD_ADDED" in {x.code for x in result.findings}
    assert [-g.id for g, _ in parsed.groups] == list(range(1, len(parsed.groups) + 1))


# === hypothesis: random builder-made files ==================================================================
NAMES = st.text("ABCDEFGHIJKLMNOPQRSTUVWXYZ_0123456789", min_size=1, max_size=12).filter(
    lambda s: s not in ("USED", "SCALE", "RATE", "DATA_START", "FRAMES", "LABELS", "OFFSET", "GEN_SCALE"))
DEC_SAFE = st.floats(width=32, allow_nan=False, allow_infinity=False).filter(
    lambda x: (x == 0 and not np.signbit(x)) or 2.0 ** -128 <= abs(x) < 2.0 ** 127)
DIMS = st.one_of(st.just(()), st.tuples(st.integers(0, 4)), st.tuples(st.integers(0, 3), st.integers(0, 3)))


@st.composite
def parameters(draw):
    type_code = draw(st.sampled_from([TYPE_CHAR, TYPE_BYTE, TYPE_INT16, TYPE_FLOAT]))
    dims = draw(DIMS)
    count = int(np.prod(dims))
    if type_code == TYPE_CHAR:
        width = dims[0] if dims else 1
        number = dims[1] if len(dims) == 2 else 1
        value = draw(st.lists(st.text("AB z9.-\0", max_size=width), min_size=number, max_size=number))
        value = value[0] if len(dims) <= 1 else value
    elif type_code == TYPE_BYTE:
        value = np.array(draw(st.lists(st.integers(0, 255), min_size=count, max_size=count)))
    elif type_code == TYPE_INT16:
        value = np.array(draw(st.lists(st.integers(-32768, 32767), min_size=count, max_size=count)))
    else:
        value = np.array(draw(st.lists(DEC_SAFE, min_size=count, max_size=count)), dtype=np.float64)
    if type_code != TYPE_CHAR:
        value = value.reshape(dims, order="F") if dims else value.reshape(())
    return builder.ParamSpec(draw(NAMES), type_code, dims, value, draw(st.text("abc XYZ", max_size=30)),
                             draw(st.booleans()))


@st.composite
def files(draw):
    processor = draw(st.sampled_from(list(Processor)))
    float_storage = draw(st.booleans())
    points, channels = draw(st.integers(0, 3)), draw(st.integers(0, 3))
    frames, samples = draw(st.integers(1, 4)), draw(st.integers(1, 3))
    scale = 0.5
    groups = builder.standard_groups(points, channels, frames, samples_per_frame=samples,
                                     float_storage=float_storage, scale=scale)
    for index in range(draw(st.integers(0, 3))):
        name = draw(NAMES.filter(lambda s: s not in ("POINT", "ANALOG", "FORCE_PLATFORM")))
        group = builder.GroupSpec(name, 4 + index, draw(st.text("abc ", max_size=20)), draw(st.booleans()))
        group.params = draw(st.lists(parameters(), max_size=4))
        groups.append(group)
    if len({g.name for g in groups}) != len(groups):
        groups = [g for i, g in enumerate(groups) if g.name not in {h.name for h in groups[:i]}]
    coordinates = word4 = analog = None
    if points:
        ints = np.array(draw(st.lists(st.integers(-3000, 3000), min_size=frames * points * 3,
                                      max_size=frames * points * 3)), dtype=np.float64)
        coordinates = ints.reshape(frames, points, 3) * (scale if not float_storage else 0.25)
        word4 = np.array(draw(st.lists(st.sampled_from([-1, 0, 7, 0x0102, 0x7F33]), min_size=frames * points,
                                       max_size=frames * points))).reshape(frames, points)
    if channels:
        analog = np.array(draw(st.lists(st.integers(-2000, 2000), min_size=frames * samples * channels,
                                        max_size=frames * samples * channels)),
                          dtype=np.float64).reshape(frames * samples, channels)
    items = builder.grouped_order(groups)
    order = draw(st.permutations(items)) if draw(st.booleans()) else items
    return bytes(builder.compose(groups, processor, float_storage=float_storage, scale=scale,
                                 samples_per_frame=samples, coordinates=coordinates, word4=word4,
                                 analog=analog, order=order))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(raw=files(), target=st.sampled_from([Processor.INTEL, Processor.DEC, Processor.MIPS, None]),
       ids=st.sampled_from(["sequential", "standard"]))
def test_random_files(raw, target, ids):
    """Random well-formed files (any processor, storage, record order, types, dims, lock flags): the canonical
    form has the documented layout, keeps every record, agrees with its header, is idempotent, and
    converts exactly through every processor."""
    f = c3dfix.read(raw)
    result = canonical(f, target, ids=ids)
    parsed = parse(result.data)
    assert parsed.problems == []
    assert record_problems(f, result, parsed) == []
    assert header_problems(f, parsed, "random") == []
    assert frame_problems(f, parsed) == []
    assert canonical(c3dfix.read(result.data), target, ids=ids).data == result.data
    intel = canonical(f, Processor.INTEL, ids=ids).data
    assert _cycle(intel, [Processor.DEC, Processor.MIPS, Processor.INTEL], ids) == intel
    out = c3dfix.read(result.data)
    assert np.array_equal(f.points, out.points, equal_nan=True) and np.array_equal(f.analog, out.analog)
    assert diff(f, out).equivalent


@settings(max_examples=200, deadline=None)
@given(bits=st.lists(st.integers(0, 2 ** 32 - 1), min_size=1, max_size=16))
def test_every_ieee_real_converts_exactly_between_intel_and_mips(bits):
    """Any binary32 bit pattern except NaNs (see test_signalling_nan_keeps_its_bits) in a parameter survives
    Intel -> MIPS -> Intel bit for bit, and reads as the same value in MIPS."""
    values = np.array(bits, dtype=np.uint32)
    nan = (((values >> 23) & 0xFF) == 0xFF) & ((values & 0x7FFFFF) != 0)
    values = values[~nan]
    if not values.size:
        return
    f = c3dfix.read(_with_real_parameter(values.astype("<u4").tobytes()))
    intel = canonical(f, Processor.INTEL).data
    mips = canonical(c3dfix.read(intel), Processor.MIPS).data
    assert canonical(c3dfix.read(mips), Processor.INTEL).data == intel
    record = parse(mips).lookup("X", "V")
    assert record.data == values.astype(">u4").tobytes()


def _with_real_parameter(raw: bytes, processor=Processor.INTEL) -> bytes:
    """A minimal file whose parameter X:V holds ``raw`` (reals, already in ``processor``'s format)."""
    extra = builder.GroupSpec("X", 4, "")
    extra.add("V", TYPE_FLOAT, (len(raw) // 4,), np.zeros(len(raw) // 4))
    groups = builder.standard_groups(2, 0, 3) + [extra]
    data = bytearray(_minimal(groups, processor))
    at = c3dfix.read(bytes(data))["X:V"].record.data_offset
    data[at:at + len(raw)] = raw
    return bytes(data)


@settings(max_examples=200, deadline=None)
@given(bits=st.lists(st.integers(0, 2 ** 32 - 1), min_size=1, max_size=16))
def test_every_dec_real_converts_exactly(bits):
    """Any VAX F_floating pattern with exponent >= 3 (every real in the 19 DEC corpus files) converts to Intel
    and MIPS and back bit for bit (exponent 0 with sign clear is 0.0, whatever the fraction bits)."""
    words = np.array(bits, dtype=np.uint32)
    words = words[((words >> 23) & 0xFF) >= 3]         # bits as sign/exponent/fraction, hi word first
    if not words.size:
        return
    raw = np.stack([words >> 16, words & 0xFFFF], axis=1).astype("<u2").tobytes()
    f = c3dfix.read(_with_real_parameter(raw, Processor.DEC))
    for target in (Processor.INTEL, Processor.MIPS):
        there = canonical(f, target).data
        assert same_value(reals(parse(there).lookup("X", "V").data, target.value), reals(raw, DEC))
        back = canonical(c3dfix.read(there), Processor.DEC).data
        assert parse(back).lookup("X", "V").data == raw


# === bugs ==================================================================================================
def _point_file(data_start: bytes, extra=()) -> bytes:
    recs = [group_bytes(b"POINT", 1, b"pts"), param_bytes(b"USED", 1, 2, (), int16s([1])),
            param_bytes(b"SCALE", 1, 4, (), floats([-1.0])), param_bytes(b"RATE", 1, 4, (), floats([100.0])),
            param_bytes(b"FRAMES", 1, 2, (), int16s([2])), data_start, *extra]
    return assemble_file(recs, data=struct.pack("<8f", 1, 2, 3, 0, 4, 5, 6, 0),
                         header_overrides={2: struct.pack("<H", 1), 6: struct.pack("<H", 1),
                                           8: struct.pack("<H", 2)})


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "BUG: with POINT:DATA_START repeated, _Writer.set_data_start rewrites the FIRST record (next(...)) while "
    "lookups (c3dfix, ezc3d) and _sync_one use the LAST: the output's POINT:DATA_START still holds the old "
    "block, the re-read reports DATA_START_MISMATCH, and no finding says anything"))
def test_repeated_data_start_is_synced():
    raw = _point_file(param_bytes(b"DATA_START", 1, 2, (), int16s([3])),
                      [param_bytes(b"DATA_START", 1, 2, (), int16s([7]), b"stale copy")])
    f = c3dfix.read(raw)
    parsed = parse(canonical(f).data)
    assert header_problems(f, parsed, "bug") == []
    assert "DATA_START_MISMATCH" not in {x.code for x in c3dfix.read(parsed.data).findings}


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "BUG: an empty POINT:DATA_START (dims [0]) gets 2 value bytes in set_data_start while its dims stay [0]: "
    "the record is corrupt (CHAIN_BROKEN on re-read, the next record's bytes become its description) and the "
    "output is not idempotent"))
def test_empty_data_start_is_rewritten_consistently():
    f = c3dfix.read(_point_file(param_bytes(b"DATA_START", 1, 2, (0,), b"")))
    result = canonical(f)
    parsed = parse(result.data)
    assert parsed.problems == []
    assert "CHAIN_BROKEN" not in {x.code for x in c3dfix.read(result.data).findings}
    assert canonical(c3dfix.read(result.data)).data == result.data


def _many_groups() -> bytes:
    """POINT plus 126 groups (IDs 2..127) and no ANALOG / FORCE_PLATFORM: the writer must add two groups."""
    groups = builder.standard_groups(2, 0, 3)[:1]
    for index in range(126):
        group = builder.GroupSpec(f"G{index}", 2 + index, "")
        group.add("X", TYPE_INT16, (), np.array(index))
        groups.append(group)
    return _minimal(groups)


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "BUG: more than 127 groups (127 in the source + the added ANALOG and FORCE_PLATFORM): sequential IDs "
    "128, 129 are written as id bytes 0x80, 0x81, i.e. -128, -127, so their parameters read as group records "
    "(DUPLICATE_GROUP_ID, NEXT_OFFSET_BAD, ANALOG:USED lost); expected CanonicalError"))
def test_more_than_127_groups_sequential():
    f = c3dfix.read(_many_groups())
    try:
        data = canonical(f).data
    except CanonicalError:
        return
    parsed = parse(data)
    assert parsed.problems == []
    assert c3dfix.read(data).get("ANALOG:USED") is not None


@pytest.mark.xfail(strict=True, raises=StopIteration, reason=(
    "BUG: more than 127 groups with ids='standard': assign_ids runs out of spare IDs and next(spare) raises "
    "StopIteration (a traceback from `c3dfix repair --ids standard`), not CanonicalError"))
def test_more_than_127_groups_standard():
    f = c3dfix.read(_many_groups())
    with pytest.raises(CanonicalError):
        canonical(f, ids="standard")


def _negative_zero_file() -> bytes:
    extra = builder.GroupSpec("FORCE_PLATFORM", 3, "")
    extra.add("USED", TYPE_INT16, (), np.array(1))
    extra.add("ORIGIN", TYPE_FLOAT, (3,), np.array([0.0, -0.0, -6.0]))
    groups = builder.standard_groups(2, 0, 3)[:2] + [extra]
    coordinates = np.ones((3, 2, 3))
    coordinates[1, 0, 2] = -0.0
    return bytes(builder.compose(groups, coordinates=coordinates, word4=np.zeros((3, 2))))


def test_dec_turns_negative_zero_into_zero():
    """DEC has no -0 (spec §2.1: '0.0/-0.0 -> 00 00 00 00'): writing DEC stores +0.0 for every real -0.0, in
    parameters and frames alike (37 real files hold -0.0, e.g. FORCE_PLATFORM:ORIGIN of walking_1, 29682 frame
    values of PiG_Motion-FlatFoot-Hole), changes nothing else, and the diff harness accepts it in both places
    (before the working-tree change to diff.py it refused the parameter and accepted the frames)."""
    f = c3dfix.read(_negative_zero_file())
    result = canonical(f, Processor.DEC)
    out = c3dfix.read(result.data)
    assert np.signbit(f.points).any() and not np.signbit(out.points[..., :3]).any()
    assert np.array_equal(f.points, out.points)
    origin = out["FORCE_PLATFORM:ORIGIN"].floats()
    assert list(origin) == [0.0, 0.0, -6.0] and not np.signbit(origin[:2]).any()
    assert diff(f, out).equivalent
    assert _cycle(canonical(f).data, [Processor.DEC, Processor.INTEL]) == _without_negative_zero(canonical(f).data)


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "BUG: reals DEC cannot hold exactly are changed silently by canonical(): IEEE |x| < 2**-128 becomes 0.0 "
    "(spec §2.1 says 'underflows to 0 (flag)'), and a DEC real with exponent 1 or 2 is rounded to a float32 "
    "subnormal when writing Intel/MIPS; no CanonicalError, no finding (the CLI's diff refuses them afterwards)"))
@pytest.mark.parametrize("raw,processor,target", [
    (struct.pack("<f", 1e-39), Processor.INTEL, Processor.DEC),
    (struct.pack("<HH", (1 << 7) | 0x7F, 0xFFFF), Processor.DEC, Processor.INTEL)],
    ids=["intel-1e-39-to-dec", "dec-exponent-1-to-intel"])
def test_inexact_real_conversion_is_reported(raw, processor, target):
    f = c3dfix.read(_with_real_parameter(raw, processor))
    try:
        result = canonical(f, target)
    except CanonicalError:
        return
    before = f["X:V"].floats()
    after = c3dfix.read(result.data)["X:V"].floats()
    assert np.array_equal(before, after) or result.findings, f"{before} -> {after} silently"


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "BUG: Intel <-> MIPS conversion goes through float64 (convert_values, frames()), which quiets signalling "
    "NaNs (0x7FA00001 -> 0x7FE00001 in parameters, 0x7F800001 -> 0x7FC00001 in frames): IEEE-to-IEEE should be "
    "a byte swap; the diff harness treats all NaNs as equal, so the CLI does not notice"))
@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_signalling_nan_keeps_its_bits():
    raw = struct.pack("<II", 0x7FA00001, 0xFFC12345)
    f = c3dfix.read(_with_real_parameter(raw))
    mips = canonical(f, Processor.MIPS).data
    assert parse(mips).lookup("X", "V").data == struct.pack(">II", 0x7FA00001, 0xFFC12345)


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "BUG: canonical(..., processor=DEC/MIPS) re-encodes the frames but copies the ROTATION block (a tail span, "
    "C11) verbatim in the source's number format: the DEC output of C3DRotationExample.c3d holds Intel reals "
    "where ROTATION:DATA_START points (ezc3d then decodes identity matrices as 2.3e-41); the diff harness "
    "counts tail bytes as kept, so `repair --processor dec` exits 0"))
def test_rotation_block_is_converted():
    groups = builder.standard_groups(2, 0, 2)
    rotation = builder.GroupSpec("ROTATION", 4, "rotations")
    rotation.add("USED", TYPE_INT16, (), np.array(1))
    rotation.add("DATA_START", TYPE_INT16, (), np.array(0))
    rotation.add("RATIO", TYPE_INT16, (), np.array(1))
    groups.append(rotation)
    raw = bytearray(_minimal(groups, frames=2))
    f = c3dfix.read(bytes(raw))
    block = len(raw) // 512 + 1
    matrices = np.tile(np.eye(4, dtype="<f4").reshape(-1), 2).astype("<f4")   # 2 frames x 1 rotation
    raw += matrices.tobytes() + bytes(512 - len(matrices.tobytes()) % 512)
    at = f["ROTATION:DATA_START"].record.data_offset
    raw[at:at + 2] = struct.pack("<H", block)
    f = c3dfix.read(bytes(raw))
    assert [s.kind for s in f.spans].count("tail") >= 1
    for target in (Processor.DEC, Processor.MIPS):
        result = canonical(f, target)
        parsed = parse(result.data)
        start = (parsed.number("ROTATION", "DATA_START") - 1) * 512
        written = reals(result.data[start:start + matrices.nbytes], target.value)
        assert np.array_equal(written, matrices.astype(np.float64)), target
