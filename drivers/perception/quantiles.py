"""np.percentile and np.median (numpy's default 'linear' method), exactly, by one np.partition.

Why not numpy's own: on the few-thousand-point arrays of a cuboid fit np.percentile and np.median
spend 30-50 us per call in argument handling, about as long as the selection itself, and a depth
fit makes some forty such calls per frame. The result is numpy's to the last bit (the same
virtual index (n - 1) q and the same two-sided interpolation), for finite inputs; NaN handling is
numpy's only job these callers do not need (their points all have a depth).
"""

from __future__ import annotations

import math

import numpy as np


def percentiles(values: np.ndarray, percents, axis: int = -1) -> np.ndarray:
    """``np.percentile(values, percents, axis=axis)`` for finite ``values`` and a sequence of
    ``percents`` (0-100): shape ``(len(percents),) + values.shape without axis``."""
    a = np.asarray(values)
    n = a.shape[axis]
    if n == 0:
        raise ValueError("percentiles: no values")
    virtual = [(n - 1) * (float(p) / 100.0) for p in percents]
    lo = [int(math.floor(v)) for v in virtual]
    hi = [min(i + 1, n - 1) for i in lo]
    part = np.partition(a, sorted(set(lo + hi)), axis=axis)
    if a.ndim == 1:
        out = np.empty(len(virtual))
        for j, (v, i, k) in enumerate(zip(virtual, lo, hi)):
            out[j] = _lerp(part[i], part[k], np.float64(v - i))
        return out
    return np.stack(
        [
            _lerp(np.take(part, i, axis=axis), np.take(part, k, axis=axis), np.float64(v - i))
            for v, i, k in zip(virtual, lo, hi)
        ]
    )


def _lerp(prev, nxt, gamma: np.float64):
    """numpy's interpolation: from the nearer end (the upper one from gamma 0.5 on), in the
    values' dtype for the difference and float64 for the product, as numpy promotes."""
    diff = nxt - prev
    return nxt - diff * (1 - gamma) if gamma >= 0.5 else prev + diff * gamma


def median(values: np.ndarray) -> float:
    """``float(np.median(values))`` of a non-empty 1-D array of finite values."""
    a = np.asarray(values)
    n = a.shape[0]
    if n == 0:
        raise ValueError("median: no values")
    half = n // 2
    if n % 2:
        return float(np.partition(a, half)[half])
    part = np.partition(a, (half - 1, half))
    return float((part[half - 1] + part[half]) / 2)


def median_columns(values: np.ndarray) -> np.ndarray:
    """``np.median(values, axis=0)`` of a non-empty (n, k) array of finite values."""
    a = np.asarray(values)
    if a.shape[0] == 0:
        raise ValueError("median_columns: no values")
    # Column by column: a partition along axis 0 of an (n, k) array strides through memory.
    return np.array([median(a[:, j]) for j in range(a.shape[1])], dtype=a.dtype)
