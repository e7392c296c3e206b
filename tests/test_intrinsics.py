"""aekit.hits._intrinsics: fused multiply-add, the exact-square rule and prefetch (a hint only)."""

from __future__ import annotations

import numpy as np
import pytest

from aekit.hits._intrinsics import fma, prefetch, square_is_exact
from aekit._numba import njit


@njit
def _fma(a, b, c):
    return fma(a, b, c)


@njit
def _exact(x):
    return square_is_exact(x)


@njit
def _sum_with_prefetch(x, ahead):
    s = 0.0
    for k in range(x.size):
        prefetch(x, k + ahead)          # past the end too: a prefetch never faults
        s += x[k]
    return s


def test_fma_rounds_once():
    # (1 + 2^-30)(1 - 2^-30) = 1 - 2^-60 exactly; the product alone rounds to 1.0
    a, b = 1.0 + 2.0 ** -30, 1.0 - 2.0 ** -30
    assert a * b - 1.0 == 0.0
    assert _fma(a, b, -1.0) == -(2.0 ** -60)


@pytest.mark.parametrize("dtype", [np.float32, np.int16, np.uint16, np.int8])
def test_fma_of_an_exact_square_is_the_plain_sum(dtype):
    rng = np.random.default_rng(5)
    if np.dtype(dtype).kind == "f":
        v = (rng.standard_normal(20000) * 10.0 ** rng.uniform(-30, 30, 20000)).astype(dtype)
    else:
        info = np.iinfo(dtype)
        v = rng.integers(info.min, info.max, 20000, endpoint=True).astype(dtype)
    s = rng.standard_normal(20000) * 10.0 ** rng.uniform(-60, 60, 20000)
    assert _exact(v)
    vf = v.astype(np.float64)
    got = np.array([_fma(a, a, c) for a, c in zip(vf, s)])
    np.testing.assert_array_equal(got, s + vf * vf)


@pytest.mark.parametrize("dtype, exact", [(np.float32, True), (np.float64, False),
                                          (np.int16, True), (np.int32, False),
                                          (np.int64, False), (np.uint8, True)])
def test_square_is_exact_by_dtype(dtype, exact):
    assert _exact(np.zeros(3, dtype)) is exact


def test_prefetch_changes_nothing():
    x = np.arange(1000, dtype=np.float32)
    for ahead in (0, 64, 10 ** 6):
        assert _sum_with_prefetch(x, ahead) == float(x.sum(dtype=np.float64))
