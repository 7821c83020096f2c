"""c3dfix/columns.py: a folded per-column reduction gives exactly numpy's ``reduce(axis=0)``."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from c3dfix.columns import ROW_WIDTH, reduce_columns

UFUNCS = [np.fmin, np.fmax, np.minimum, np.maximum]
VALUES = st.one_of(
    st.floats(width=32, allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -0.0, np.nan, 32767.0, -32768.0])
)


def same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=a.dtype.kind == "f"))


@settings(max_examples=300, deadline=None)
@given(
    ufunc=st.sampled_from(UFUNCS),
    values=hnp.arrays(np.float32, hnp.array_shapes(min_dims=2, max_dims=2, min_side=1, max_side=700), elements=VALUES),
)
def test_a_folded_reduction_is_numpys(ufunc, values):
    assert same(reduce_columns(ufunc, values), ufunc.reduce(values, axis=0))


@pytest.mark.parametrize("columns", [1, 3, 4, 128, ROW_WIDTH // 2, ROW_WIDTH, ROW_WIDTH + 1])
@pytest.mark.parametrize("rows", [1, 2, 1023, 5000, 5003])
@pytest.mark.parametrize("dtype", [np.int16, np.uint16, np.float32, np.float64, np.bool_])
def test_every_shape_and_type_of_samples(rows, columns, dtype):
    """Tall and narrow (folded, with a remainder of rows) and wide (left to numpy), the
    integer and boolean reductions too; NaN in a float column is ignored by fmin only while
    the column has other values."""
    generator = np.random.default_rng(rows * columns)
    values = generator.integers(-3000, 3000, size=(rows, columns)).astype(dtype)
    if values.dtype.kind == "f":
        values[generator.random(values.shape) < 0.05] = np.nan
        values[:, 0] = np.nan  # one column NaN throughout
    for ufunc in [*UFUNCS, np.logical_or, np.logical_and]:
        assert same(reduce_columns(ufunc, values), ufunc.reduce(values, axis=0))
    if values.dtype.kind in "iu":
        assert same(reduce_columns(np.add, values), np.add.reduce(values, axis=0))


def test_a_strided_array_is_reduced_as_it_is():
    values = np.arange(40_000, dtype=np.float32).reshape(10_000, 4)[:, ::2]
    assert same(reduce_columns(np.fmax, values), np.fmax.reduce(values, axis=0))
