"""The perception's quantiles are numpy's to the last bit (drivers/perception/quantiles.py)."""

import numpy as np
import pytest

from drivers.perception.quantiles import median, median_columns, percentiles

PERCENTS = (0.5, 2.0, 33.3, 50.0, 98.0, 99.5)


def _samples():
    rng = np.random.default_rng(20)
    for trial in range(300):
        n = int(rng.integers(1, 2500))
        x = rng.standard_normal(n).astype(np.float32 if trial % 2 else np.float64)
        if trial % 3 == 0:
            x = np.round(x, 1)  # ties
        yield x


def test_percentiles_equal_numpy_linear_bit_for_bit():
    for x in _samples():
        np.testing.assert_array_equal(percentiles(x, PERCENTS), np.percentile(x, PERCENTS))


def test_percentiles_along_rows_equal_numpy():
    rng = np.random.default_rng(21)
    for n in (1, 2, 299, 300):
        x = rng.standard_normal((45, n))
        np.testing.assert_array_equal(
            percentiles(x, (2.0, 98.0), axis=1), np.percentile(x, (2.0, 98.0), axis=1)
        )


def test_median_equals_numpy_for_odd_and_even_counts():
    for x in _samples():
        assert median(x) == float(np.median(x))


def test_median_columns_equals_numpy():
    rng = np.random.default_rng(22)
    for n in (1, 2, 7, 1000, 1001):
        x = rng.standard_normal((n, 3))
        np.testing.assert_array_equal(median_columns(x), np.median(x, axis=0))


@pytest.mark.parametrize("fn", [lambda a: percentiles(a, (50.0,)), median, median_columns])
def test_no_values_is_an_error_not_nan(fn):
    with pytest.raises(ValueError, match="no values"):
        fn(np.zeros((0, 3)) if fn is median_columns else np.zeros(0))
