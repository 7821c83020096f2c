"""Per-column reductions of tall, narrow arrays: the analog samples of a block of frames.

numpy reduces ``(samples, channels)`` over axis 0 a row at a time, with an inner loop as
long as a row: four EMG channels of 170,000 samples took 7 ms for one minimum, of which
nearly all is the loop's overhead per row.  Folding the rows into wide rows of about
:data:`ROW_WIDTH` values first (a view of the same memory), reducing those, and then the
few wide results gives the same values (a minimum, a maximum, a sum of integers or an
``any`` does not depend on the order it is taken in) in a fortieth of the time.
"""

from __future__ import annotations

import numpy as np

ROW_WIDTH = 1024  # values per folded row: long enough that numpy's inner loop does the work


def reduce_columns(ufunc: np.ufunc, values: np.ndarray) -> np.ndarray:
    """``ufunc.reduce(values, axis=0)`` for a 2-D array of at least one row, folded (see the
    module docstring).  Only for order-independent reductions (fmin, fmax, minimum, maximum,
    logical_or, logical_and, and adding integers): a float sum would round differently."""
    rows, columns = values.shape
    fold = ROW_WIDTH // columns if columns else 0
    if fold < 2 or rows < 2 * fold or not values.flags.c_contiguous:
        return ufunc.reduce(values, axis=0)
    whole = rows - rows % fold
    folded = ufunc.reduce(values[:whole].reshape(whole // fold, fold * columns), axis=0)
    result = ufunc.reduce(folded.reshape(fold, columns), axis=0)
    if whole < rows:
        result = ufunc(result, ufunc.reduce(values[whole:], axis=0))
    return result
