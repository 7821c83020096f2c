"""Reader-compatibility profiles: the rewrites that let a named reader open a canonical file.

The canonical form keeps every quirk a reader may choke on, because it changes nothing it need
not change.  A profile is the list of declared rewrites one reader needs, each a
:class:`~c3dfix.findings.Rule` whose ``meaning`` names the reader, its version and what it fails
on, whose ``evidence`` is the exact condition under which the rewrite is made, and whose
``recovery`` says what is written and where the original is kept (always the group
``C3DFIX_COMPAT``, see :mod:`c3dfix.compat.apply`).  The readers were run on the 155 shared real
files (``tools/compat_survey.py``); ``RESIDUALS`` holds the failures no faithful file can avoid.

BTK cannot be installed here (``pip index versions btk``: no distribution); its profile is read
from BTK's source (BTKCore ``Code/IO/btkC3DFileIO.cpp``, commit 0006c1a) and tested structurally
only.  That reader takes description lengths as unsigned bytes, converts any numeric type on
access (ToInt / ToDouble) and takes the samples per frame from the header, so of the quirks above
only repeated names concern it: ``MetaData::AppendChild`` refuses a second child of one label,
so BTK keeps the *first* record of a repeated name where the C3D rules keep the last.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from ..enums import Word
from ..findings import Rule, Severity

COMPAT_GROUP = "C3DFIX_COMPAT"
MAX_SIGNED_DESCRIPTION = 127  # the largest description length a signed length byte holds


class Reader(Word):
    EZC3D = "ezc3d"
    PYC3D = "py-c3d"
    BTK = "btk"


READER_VERSIONS = {Reader.EZC3D: "ezc3d 1.7.2", Reader.PYC3D: "py-c3d 0.6.0", Reader.BTK: "BTK 0.3"}

# Parameters the readers take as integers: ezc3d reads them with valuesAsInt() and raises
# "... parameter is not an INT" on a real; py-c3d reads them with int16/uint16 getters, which
# reinterpret the 4 bytes of a real as two 16-bit words.
INTEGER_PARAMETERS = frozenset(
    {
        "POINT:USED",
        "POINT:FRAMES",
        "POINT:DATA_START",
        "ANALOG:USED",
        "ANALOG:OFFSET",
        "ANALOG:BITS",
        "FORCE_PLATFORM:USED",
        "FORCE_PLATFORM:TYPE",
        "FORCE_PLATFORM:CHANNEL",
        "FORCE_PLATFORM:ZERO",
        "ROTATION:USED",
        "ROTATION:DATA_START",
        "ROTATION:RATIO",
    }
)
# Parameters py-c3d reads with float_value / float_array, which refuse a 2-byte type
# ('Parsing parameter bytes to an array with 2 bit floating-point precission is not supported').
REAL_PARAMETERS = frozenset({"ANALOG:SCALE", "ANALOG:GEN_SCALE", "POINT:SCALE", "POINT:RATE", "ANALOG:RATE"})
# Parameters py-c3d reads with its *_array getters, which assert at least one dimension.
ARRAY_PARAMETERS = frozenset({"ANALOG:SCALE", "ANALOG:OFFSET"})
# Parameters py-c3d reads as two 16-bit words with int(words[0]): a 2-D array makes words[0] a row.
TWO_WORD_PARAMETERS = frozenset({"TRIAL:ACTUAL_START_FIELD", "TRIAL:ACTUAL_END_FIELD"})

_KEPT = f"the original record is kept in group {COMPAT_GROUP} (c3dfix restore)"

COMPAT_REAL_TO_INT = Rule(
    "COMPAT_REAL_TO_INT",
    Severity.INFO,
    "an integer parameter stored as real: ezc3d 1.7.2 raises 'OFFSET/FRAMES parameter is not an INT', "
    "py-c3d 0.6.0 reads the 4-byte reals as twice as many int16 ('cannot reshape array of size 16 "
    "into shape (8,)')",
    "a parameter of INTEGER_PARAMETERS of type real whose every value is integral and within "
    "0..32767 (-32768..32767 for ANALOG:OFFSET, which every reader takes as signed here)",
    f"re-typed to int16 with the same dimensions and values; {_KEPT}",
)
COMPAT_INT_TO_REAL = Rule(
    "COMPAT_INT_TO_REAL",
    Severity.INFO,
    "a real parameter stored as int16 or byte (AlbertoINT: ANALOG:SCALE int16): py-c3d 0.6.0's float_array "
    "raises 'Parsing parameter bytes to an array with 2 bit floating-point precission is not supported'",
    "a parameter of REAL_PARAMETERS of type int16 or byte (every such value is exact as a real)",
    f"re-typed to real with the same dimensions and values (signed, as c3dfix reads them); {_KEPT}",
)
COMPAT_SCALAR_TO_ARRAY = Rule(
    "COMPAT_SCALAR_TO_ARRAY",
    Severity.INFO,
    "ANALOG:SCALE or ANALOG:OFFSET stored as a scalar (0 dimensions): py-c3d 0.6.0's float_array / "
    "int16_array assert dimensions ('SCALE: cannot get value as <class 'numpy.float32'> array!')",
    "ANALOG:SCALE or ANALOG:OFFSET with 0 dimensions",
    f"written as a one-element array (dimensions [1]), same value bytes; {_KEPT}",
)
COMPAT_TWO_WORDS_FLATTENED = Rule(
    "COMPAT_TWO_WORDS_FLATTENED",
    Severity.INFO,
    "TRIAL:ACTUAL_START_FIELD / ACTUAL_END_FIELD stored as a 2-D array ([1, 2] or [2, 1]): py-c3d 0.6.0 "
    "does int(words[0]) on a row of its uint16_array, a TypeError under numpy 2 ('only 0-dimensional "
    "arrays can be converted to Python scalars')",
    "TRIAL:ACTUAL_START_FIELD or ACTUAL_END_FIELD with more than one dimension and exactly 2 elements",
    f"written with dimensions [2], same value bytes (the two words keep their order); {_KEPT}",
)
COMPAT_DESCRIPTION_SHORTENED = Rule(
    "COMPAT_DESCRIPTION_SHORTENED",
    Severity.INFO,
    "a description of 128..255 bytes: ezc3d 1.7.2 reads the description-length byte as a signed "
    "int8 and then allocates ~4 GiB (std::bad_alloc; 255 segfaults)",
    "a group or parameter record whose description is longer than 127 bytes",
    f"the description is cut to its first 127 bytes; {_KEPT}",
)
COMPAT_DUPLICATE_RESOLVED = Rule(
    "COMPAT_DUPLICATE_RESOLVED",
    Severity.INFO,
    "a parameter name repeated in one group: py-c3d 0.6.0 raises KeyError('Parameter already exists "
    "with key ...') on the second record; BTK 0.3 silently keeps the first (MetaData::AppendChild "
    "refuses the second), where the C3D rules keep the last",
    "two or more parameter records of one group whose names have the same key (upper case, trailing "
    "blanks and NULs ignored)",
    f"the last record stays, as the C3D rules and c3dfix's lookup resolve the name; every earlier "
    f"record is moved out of the group; {_KEPT}",
)
COMPAT_ANALOG_RATE_SYNCED = Rule(
    "COMPAT_ANALOG_RATE_SYNCED",
    Severity.INFO,
    "ANALOG:RATE is not POINT:RATE x the samples per frame of header word 10 (evart: 1000 / 60 with 17 "
    "samples): py-c3d 0.6.0 asserts 'inconsistent analog rate!', ezc3d 1.7.2 takes int(ANALOG:RATE / "
    "POINT:RATE) samples per frame and decodes shifted frames",
    "analog channels present, POINT:RATE > 0, header word 10 = S > 0, ANALOG:RATE a real with one value "
    "!= POINT:RATE x S, and POINT:RATE x S stored as a real divides back to exactly S",
    f"ANALOG:RATE = POINT:RATE x S (the rate the data were sampled at); {_KEPT}",
)
COMPAT_POINT_RATE_FROM_HEADER = Rule(
    "COMPAT_POINT_RATE_FROM_HEADER",
    Severity.INFO,
    "POINT:RATE 0: py-c3d 0.6.0 computes int(analog rate / 0) in read_frames ('cannot convert float "
    "NaN to integer'), even without analog channels",
    "POINT:RATE a real with one value 0 and a header frame rate (words 11-12) > 0",
    f"POINT:RATE = the header frame rate; {_KEPT}",
)

COMPAT_RULES = (
    COMPAT_DUPLICATE_RESOLVED,  # first: the records it moves out are not rewritten
    COMPAT_REAL_TO_INT,
    COMPAT_INT_TO_REAL,
    COMPAT_SCALAR_TO_ARRAY,
    COMPAT_TWO_WORDS_FLATTENED,
    COMPAT_DESCRIPTION_SHORTENED,
    COMPAT_ANALOG_RATE_SYNCED,
    COMPAT_POINT_RATE_FROM_HEADER,
)


@dataclass(frozen=True)
class Profile:
    """The rewrites one reader needs, in the order they are made."""

    name: str
    reader: str  # the reader and version the rewrites were measured with
    rules: tuple[Rule, ...]


PROFILES = {
    profile.name: profile
    for profile in (
        Profile(
            Reader.EZC3D,
            READER_VERSIONS[Reader.EZC3D],
            (COMPAT_REAL_TO_INT, COMPAT_DESCRIPTION_SHORTENED, COMPAT_ANALOG_RATE_SYNCED),
        ),
        Profile(
            Reader.PYC3D,
            READER_VERSIONS[Reader.PYC3D],
            (
                COMPAT_REAL_TO_INT,
                COMPAT_INT_TO_REAL,
                COMPAT_SCALAR_TO_ARRAY,
                COMPAT_TWO_WORDS_FLATTENED,
                COMPAT_DUPLICATE_RESOLVED,
                COMPAT_ANALOG_RATE_SYNCED,
                COMPAT_POINT_RATE_FROM_HEADER,
            ),
        ),
        Profile(Reader.BTK, READER_VERSIONS[Reader.BTK], (COMPAT_DUPLICATE_RESOLVED,)),  # from source, not run
    )
}
ALL = "all"


def resolve(names: str | Iterable[str]) -> tuple[str, ...]:
    """Profile names from ``"ezc3d,py-c3d"``, a list, or ``"all"``, sorted; an unknown name raises
    ValueError with the known ones."""
    items = names.split(",") if isinstance(names, str) else list(names)
    chosen: set[str] = set()
    for item in (name.strip().lower() for name in items):
        if item == ALL:
            chosen.update(PROFILES)
        elif item in PROFILES:
            chosen.add(item)
        else:
            raise ValueError(f"unknown compatibility profile {item!r} (known: {', '.join([*PROFILES, ALL])})")
    return tuple(sorted(chosen))


def rules_of(profiles: Iterable[str]) -> list[Rule]:
    """The union of the profiles' rules, in COMPAT_RULES order."""
    wanted = {rule.code for name in profiles for rule in PROFILES[name].rules}
    return [rule for rule in COMPAT_RULES if rule.code in wanted]


def readers_needing(rule: Rule, profiles: Iterable[str]) -> list[str]:
    """The readers among ``profiles`` that fail where ``rule`` is not made."""
    return [PROFILES[name].reader for name in profiles if rule in PROFILES[name].rules]
