"""C3DFile as data: lookups that say what they searched, and the lazy views."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from conftest import corpus_files

import c3dfix
from c3dfix.model import first_number

CORPUS = Path(__file__).resolve().parents[1] / "corpus"


@pytest.fixture(scope="module")
def walk() -> c3dfix.C3DFile:
    return c3dfix.read(CORPUS / "clean_intel_float.c3d")


def test_membership_uses_the_lookup_rules(walk):
    assert "POINT:RATE" in walk and "point:rate " in walk
    assert "POINT:NOPE" not in walk and "NOGROUP:RATE" not in walk and 3 not in walk


def test_key_errors_name_the_group_that_was_searched(walk):
    with pytest.raises(KeyError, match=r"group 'POINT' has no parameter 'NOPE'"):
        walk["POINT:NOPE"]
    with pytest.raises(KeyError, match=r"no group 'NOGROUP'"):
        walk["NOGROUP:RATE"]
    with pytest.raises(KeyError, match="use GROUP:PARAMETER"):
        walk["RATE"]


def test_first_number_reads_counts_unsigned_only_when_asked(walk):
    used = walk["POINT:USED"]
    assert first_number(used) == first_number(used, unsigned_counts=True) == walk.point_count
    assert first_number(walk["POINT:LABELS"]) is None and first_number(None) is None


def test_word_names_say_point_axis_or_analog_channel(walk):
    g = walk.geometry
    assert walk.word_name(2, 5) == "points[frame 2, point 1, y]"
    assert walk.word_name(0, g.point_words) == "analog[sample 0, channel 0]"


def test_the_model_runs_no_frame_check_unless_the_reader_gives_one():
    """The content checks are the reader's (the registry's FRAME_CHECK), not the model's."""
    read = c3dfix.read(CORPUS / "all_points_invalid.c3d")
    bare = dataclasses.replace(read, frame_check=None)
    assert "ALL_POINTS_INVALID" in {f.code for f in read.findings}
    assert "ALL_POINTS_INVALID" not in {f.code for f in bare.findings}


def _order_by_objects(c3d: c3dfix.C3DFile) -> list:
    """The groups in order of first appearance, found from the record objects (the definition)."""
    owner = {}
    for group in c3d.groups:
        if group.record is not None:
            owner[id(group.record)] = group
        for parameter in group.params:
            owner[id(parameter.record)] = group
    return list(dict.fromkeys(owner[id(record)] for record in c3d.chain.records))


@pytest.mark.parametrize("path", [*sorted(CORPUS.glob("*.c3d")), *corpus_files()[:40]], ids=lambda p: p.name)
def test_groups_in_order_read_from_the_rows_are_those_of_the_records(path):
    """Parameters before their group, groups out of order, a shared ID, orphans (their own
    group after the real ones), two groups of one name: the rows give the order the records do."""
    c3d = c3dfix.read(path)
    in_order = c3d.groups_in_order  # from the rows, before any parameter object is made
    assert list(in_order) == _order_by_objects(c3d)
    assert len({id(group) for group in in_order}) == len(list(c3d.groups))
