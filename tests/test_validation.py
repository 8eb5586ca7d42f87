"""validation.contiguous_index: a slice exactly when it selects the same elements."""

import numpy as np
import pytest

from drake_handmpc.validation import contiguous_index


@pytest.mark.parametrize("index", [[3, 4, 5], [0], list(range(6, 37))])
def test_contiguous_runs_become_equivalent_slices(index):
    converted = contiguous_index(np.array(index))
    assert isinstance(converted, slice)
    data = np.random.default_rng(0).normal(size=(40, 2))
    np.testing.assert_array_equal(data[converted], data[np.array(index)])


@pytest.mark.parametrize("index", [[3, 5, 6], [5, 4, 3], [2, 2, 3], []])
def test_other_indices_stay_arrays(index):
    converted = contiguous_index(np.array(index, dtype=int))
    assert isinstance(converted, np.ndarray)
    np.testing.assert_array_equal(converted, index)
