"""Regenerate the synthetic corpus in ``corpus/`` deterministically.

Every file is composed from scratch by :mod:`c3dfix.builder` from seeded random values, so
the corpus contains nothing taken from real files and the same command always writes the
same bytes.  ``corpus/MANIFEST.json`` records, per file, its sha256, the finding codes a
reader must report, and a digest of the decoded data computed here from the generator's
own values (not by reading the file back), so a test that compares it with
``c3dfix.read(file).data_digest()`` checks the reader against an independent truth.

    python tools/make_corpus.py [--out corpus]
"""

from __future__ import annotations

import argparse
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from c3dfix.builder import compose, standard_groups
from c3dfix.codecs import Processor
from c3dfix.model import digest_arrays

FRAMES, POINTS, CHANNELS, SAMPLES = 20, 5, 4, 3
POINT_RATE = 50.0
SCALE = 0.1
ANALOG_SCALE, ANALOG_OFFSET = 0.25, 3


@dataclass
class Sample:
    """The values a synthetic file holds, and what a correct reader must decode from it."""

    coordinates: np.ndarray   # (N, P, 3) in file units, exactly representable in the storage
    word4: np.ndarray         # (N, P) int16 word 4
    analog: np.ndarray        # (N * S, A) raw analog values
    float_storage: bool

    def expected_digest(self) -> str:
        valid = self.word4 >= 0
        points = np.empty(self.coordinates.shape[:2] + (4,), dtype=np.float32)
        points[..., :3] = self.coordinates.astype(np.float32)
        residual = (self.word4.astype(np.int32) & 0xFF).astype(np.float32) * np.float32(SCALE)
        points[..., 3] = np.where(valid, residual, np.float32(-1.0))
        masks = np.where(valid, (self.word4.astype(np.int32) >> 8) & 0x7F, 0).astype(np.uint8)
        raw = self.analog.astype(np.float32 if self.float_storage else np.int16)
        scaled = (raw.astype(np.float64) - ANALOG_OFFSET) * (ANALOG_SCALE * 1.0)
        return digest_arrays(points, masks, raw, scaled)


def make_sample(seed: int, float_storage: bool) -> Sample:
    rng = np.random.default_rng(seed)
    counts = rng.integers(-20000, 20000, (FRAMES, POINTS, 3))
    if float_storage:
        coordinates = counts / 8.0  # exact in binary32 and in VAX F_floating
    else:
        coordinates = (counts.astype(np.float32) * np.float32(SCALE)).astype(np.float64)
    word4 = (rng.integers(1, 128, (FRAMES, POINTS)) << 8) | rng.integers(0, 256, (FRAMES, POINTS))
    word4[rng.random((FRAMES, POINTS)) < 0.1] = -1
    analog = rng.integers(-2048, 2048, (FRAMES * SAMPLES, CHANNELS)).astype(np.float64)
    return Sample(coordinates, word4.astype(np.int16), analog, float_storage)


def clean_file(processor: Processor, sample: Sample) -> bytes:
    groups = standard_groups(POINTS, CHANNELS, FRAMES, point_rate=POINT_RATE, samples_per_frame=SAMPLES,
                             float_storage=sample.float_storage, scale=SCALE, analog_scale=ANALOG_SCALE,
                             analog_offset=ANALOG_OFFSET)
    return compose(groups, processor, float_storage=sample.float_storage, scale=SCALE, point_rate=POINT_RATE,
                   samples_per_frame=SAMPLES, coordinates=sample.coordinates, word4=sample.word4, analog=sample.analog,
                   events=[("RHS", 0.1), ("LTO", 0.24)])


def generate(out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    manifest = {}
    for seed, processor in enumerate(Processor):
        for storage_seed, float_storage in enumerate((False, True)):
            sample = make_sample(10 * seed + storage_seed, float_storage)
            name = f"clean_{processor.label}_{'float' if float_storage else 'int'}.c3d"
            data = clean_file(processor, sample)
            (out / name).write_bytes(data)
            manifest[name] = {"sha256": hashlib.sha256(data).hexdigest(), "findings": [],
                              "data_digest": sample.expected_digest(),
                              "about": f"clean {processor.label} file, {'float' if float_storage else 'int'} storage"}
    (out / "MANIFEST.json").write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    return manifest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "corpus")
    args = parser.parse_args()
    manifest = generate(args.out)
    print(f"wrote {len(manifest)} files and MANIFEST.json to {args.out}")


if __name__ == "__main__":
    main()
