"""Recovery on the real corpus: every file reads with data consistent with its size, and the
files the spec names for each quirk report it and decode the way the spec says."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import corpus_path, requires_corpus

import c3dfix
from c3dfix.datasection import round_up_to_block


def test_every_real_file_is_consistent_with_its_size(corpus_file):
    f = c3dfix.read(corpus_file)
    codes = {x.code for x in f.findings}
    g = f.geometry
    if g is None:
        assert "NO_DATA_SECTION" in codes
        return
    assert g.end <= f.size
    assert f.points.shape == (f.frame_count, f.point_count, 4)
    assert f.analog.shape == (f.frame_count * f.samples_per_frame, f.analog_channels)
    if g.truncated:
        assert "DATA_TRUNCATED" in codes and "SOURCE_TRUNCATED" in codes
    elif f.size > round_up_to_block(g.end) + 512:
        assert "TRAILING_BYTES" in codes or "FRAMES_ZERO_WITH_DATA" in codes


# (file, codes that must be reported, frames, points, analog channels) — from the spec's quirk catalogue
NAMED = [
    ("Biomechanical-ToolKit__BTKData/sgi_int.c3d", {"NEXT_OFFSET_BAD"}, 89, 36, 16),  # P-07
    ("Biomechanical-ToolKit__BTKData/sgi_real.c3d", {"NEXT_OFFSET_BAD"}, 89, 36, 16),  # P-07
    ("Biomechanical-ToolKit__BTKData/mocap36.c3d", {"DESCRIPTION_LENGTH_MISSING"}, 1380, 36, 0),  # P-09
    (
        "biomechanics-foundation__c3dio/short-copy.c3d",
        {"DESCRIPTION_LENGTH_MISSING", "DATA_START_MISMATCH", "PARAMETER_TYPE_UNEXPECTED"},
        151,
        49,
        18,
    ),  # P-09, X-02
    ("Biomechanical-ToolKit__BTKData/bad_parameter_section.c3d", {"RECORD_CROSSES_DATA"}, 332, 45, 32),  # P-05
    ("Biomechanical-ToolKit__BTKData/TYPE-2.C3D", {"ORPHAN_PARAMETERS"}, 199, None, None),  # N-07
    ("Biomechanical-ToolKit__BTKData/static_01.c3d", {"DUPLICATE_GROUP_NAME", "DUPLICATE_PARAMETER"}, 95, 18, 0),
    (
        "biomechanics-foundation__c3dio/bigparlove.c3d",
        {"DUPLICATE_GROUP_NAME", "DUPLICATE_PARAMETER"},
        None,
        None,
        None,
    ),
    ("biomechanics-foundation__c3dio/kyowadengyo.c3d", {"POINT_COUNT_MISMATCH"}, 152, 11, None),
    (
        "Biomechanical-ToolKit__BTKData/golfswing.c3d",
        {"FRAME_COUNT_MISMATCH", "DATA_START_MISMATCH", "BLOCK_COUNT_TOO_SMALL"},
        514,
        None,
        None,
    ),  # D-10, X-01
    ("biomechanics-foundation__c3dio/golfswing1.c3d", {"FRAME_COUNT_MISMATCH"}, 513, None, None),
    ("biomechanics-foundation__c3dio/Dance1.c3d", {"FRAME_COUNT_MISMATCH"}, 498, None, None),
    ("pyomeca__ezc3d-testFiles/Optotrak.c3d", {"DATA_TRUNCATED", "SOURCE_TRUNCATED"}, 29, None, None),  # D-01
    (
        "ggustin93__emg-c3d-analyzer/Ghostly_Emg_20240304_10-05-56-0883.c3d",
        {"FRAMES_ZERO_WITH_DATA", "DATA_START_MISMATCH", "SOURCE_TRUNCATED"},
        4731,
        1,
        4,
    ),  # D-09, X-02
    ("Biomechanical-ToolKit__BTKData/MotionMonitorC3D.c3d", {"ANALOG_COUNT_MISMATCH"}, 840, 8, 16),  # D-07
    (
        "biomechanics-foundation__c3dio/evart.c3d",
        {"ANALOG_RATE_NOT_MULTIPLE", "ANALOG_CALIBRATION_SHORT"},
        243,
        22,
        28,
    ),  # D-08, V-08
    ("biomechanics-foundation__c3dio/16bitanalog.c3d", {"ANALOG_OFFSET_UNSIGNED"}, None, None, None),  # D-11
    (
        "biomechanics-foundation__c3dio/admarche2.c3d",
        {"WORD4_AS_HALVES", "PARAMETER_TYPE_UNEXPECTED"},
        None,
        None,
        None,
    ),  # D-06, V-05
    ("biomechanics-foundation__c3dio/simple.c3d", {"PROCESSOR_UNKNOWN", "NO_DATA_SECTION"}, 0, 0, 0),  # H-05
    (
        "pyomeca__ezc3d-testFiles/Kistler.c3d",
        {"BLOCK_COUNT_OVERLAPS_DATA", "REQUIRED_PARAMETER_MISSING"},
        3969,
        0,
        None,
    ),  # P-02, X-07
    (
        "biomechanics-foundation__c3dio/Mega_Electronics_Isokinetic_EMG_Angle_Torque_Sample_File.c3d",
        {"TRAILING_BYTES", "BLOCK_COUNT_TOO_SMALL"},
        29,
        0,
        4,
    ),  # D-02, P-03
    ("Biomechanical-ToolKit__BTKData/TESTDPI.c3d", {"SPARE_BLOCKS"}, None, None, None),  # H-03
    ("biomechanics-foundation__c3dio/128analogchannels.c3d", {"ANALOG_FORMAT_UNSIGNED"}, None, None, 128),
    (
        "Biomechanical-ToolKit__BTKData/FunctionalLHip.c3d",
        {"INVALID_MARKER_UNSIGNED", "ANALOG_FORMAT_UNSIGNED"},
        None,
        None,
        None,
    ),
]


@requires_corpus
@pytest.mark.parametrize("relative, expected, frames, points, channels", NAMED, ids=[n[0] for n in NAMED])
def test_named_quirk_is_reported_and_recovered(relative, expected, frames, points, channels):
    f = c3dfix.read(corpus_path(relative))
    assert expected <= {x.code for x in f.findings}
    for got, want in ((f.frame_count, frames), (f.point_count, points), (f.analog_channels, channels)):
        if want is not None:
            assert got == want


@requires_corpus
def test_clean_intel_file_reports_no_warning():
    f = c3dfix.read(corpus_path("Biomechanical-ToolKit__BTKData/Eb015pi.c3d"))
    assert [x for x in f.findings if x.severity != "info"] == []


@requires_corpus
def test_sixteen_bit_offsets_read_unsigned():
    f = c3dfix.read(corpus_path("biomechanics-foundation__c3dio/16bitanalog.c3d"))
    offsets = f.calibration.offsets
    assert set(np.unique(offsets)) <= {32767.0, 32768.0}
    raw_mean = f.analog_raw.astype(float).mean(axis=0)
    assert np.all(np.abs(raw_mean - offsets) < 2000)


@requires_corpus
def test_missing_description_length_recovers_the_descriptions():
    f = c3dfix.read(corpus_path("biomechanics-foundation__c3dio/short-copy.c3d"))
    assert f.groups["POINT"].description.startswith("3")
    assert f["POINT:FRAMES"].type_name == "float" and f["POINT:FRAMES"].int_value() == 151


@requires_corpus
def test_orphans_of_type2_are_the_subjects_parameters():
    f = c3dfix.read(corpus_path("Biomechanical-ToolKit__BTKData/TYPE-2.C3D"))
    orphans = [g for g in f.groups if g.synthetic]
    assert len(orphans) == 1 and orphans[0].id == 7
    assert {"USED", "NAMES", "IS_STATIC"} <= set(orphans[0].params.names())


@requires_corpus
def test_word4_halves_give_valid_points_in_biogesta_files():
    f = c3dfix.read(corpus_path("biomechanics-foundation__c3dio/admarche2.c3d"))
    kind = f.decoded_points.word4_kind
    assert (kind == 2).sum() > 0
    assert np.all(f.points[..., 3][kind == 2] >= 0)


@requires_corpus
@pytest.mark.parametrize(
    "relative, message",
    [
        ("pyomeca__ezc3d-testFiles/Optotrak.c3d", "data for 29 of 1,149 declared frames; the file ends after frame 29"),
        (
            "ggustin93__emg-c3d-analyzer/Ghostly_Emg_20240304_10-05-56-0883.c3d",
            "no frame count declared; data for 4,731 whole frames; frame 4,732 is cut after 182 of 496 bytes",
        ),
    ],
)
def test_the_two_incomplete_real_files_say_what_is_missing(relative, message):
    f = c3dfix.read(corpus_path(relative))
    assert [x.message for x in f.findings if x.code == "SOURCE_TRUNCATED"] == [message]


@requires_corpus
def test_a_cut_rotation_block_is_an_incomplete_source():
    data = corpus_path("pyomeca__ezc3d-testFiles/C3DRotationExample.c3d").read_bytes()
    start, length = c3dfix.read(data).rotation_region
    cut = c3dfix.read(data[: start + 1000])
    assert [x.message for x in cut.findings if x.code == "SOURCE_TRUNCATED"] == [
        f"the ROTATION block at byte {start} holds 1,000 of its {length:,} declared bytes; "
        "data for 340 of 340 declared frames"
    ]
