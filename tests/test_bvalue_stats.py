"""Seeded Monte-Carlo tests: bias and spread of the estimators against theory.

Each case draws ``R`` independent GR samples of ``N`` events as one long catalogue and reads the
``R`` estimates from non-overlapping windows (``window=N, stride=N``), so the window engine is
exercised too. Theory:

* continuous magnitudes: the sum of N exponential excesses is Gamma(N, beta), so the Aki MLE
  has exactly ``E[b] = b N/(N-1)`` and ``sd = b N / ((N-1) sqrt(N-2))`` (Ogata & Yamashina 1986);
* binned magnitudes: the sum of N geometric bin excesses is negative binomial, so the exact mean
  and spread of Tinti-Mulargia, Utsu and Aki follow by summing over its pmf (scipy);
* b-positive: positive differences of GR magnitudes are GR again (van der Elst 2021), about
  ``(N-1) q/(1+q)`` of them (``q = 10^(-b dm)``; 1/2 when continuous);
* censored MLE: asymptotically unbiased, spread given by its Fisher information.

Bounds are 4 standard errors of the Monte-Carlo mean (and 5 for the spread) plus, where the
theory is asymptotic, its known O(1/N) term. A negative control shows that the bounds catch
a wrong formula (Aki without binning correction on binned data).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from aekit.stats import bvalue

LN10 = math.log(10.0)
BS = (0.5, 1.0, 1.5)
DMS = (0.0, 0.05, 0.1)
NS = ((50, 1500), (100, 800), (1000, 150))  # (N, repetitions)


def _sample(b, dm, n_total, seed, mc=2.0):
    rng = np.random.default_rng(seed)
    beta = b * LN10
    if dm == 0:
        return mc + rng.exponential(1 / beta, n_total)
    return mc + dm * (rng.geometric(1 - math.exp(-beta * dm), n_total) - 1)


def _exact(b, dm, n, kind):
    """Exact mean and sd of the estimator over the distribution of the excess sum."""
    beta = b * LN10
    if dm == 0:
        if kind in ("mle", "aki", "utsu"):
            return b * n / (n - 1), b * n / ((n - 1) * math.sqrt(n - 2))
        raise AssertionError(kind)
    q = math.exp(-beta * dm)
    dist = stats.nbinom(n, 1 - q)
    s = np.arange(1, int(dist.ppf(1 - 1e-15)) + 20)
    p = dist.pmf(s)
    p = p / p.sum()  # s = 0 (every event in the lowest bin) has probability < 1e-25 here
    if kind == "mle":
        f = np.log1p(n / s) / (dm * LN10)
    elif kind == "utsu":
        f = 1 / LN10 / (dm * (s / n + 0.5))
    else:
        f = 1 / LN10 / (dm * s / n)
    mean = float((p * f).sum())
    return mean, float(math.sqrt((p * (f - mean) ** 2).sum()))


def _seed(b, dm, n):
    return int(round(b * 100 + dm * 10_000 + n * 7))


def _within(est, mean, sd, reps, extra=0.0, k_mean=4.0, k_sd=5.0):
    se_mean = sd / math.sqrt(reps)
    se_sd = sd / math.sqrt(2 * reps) * 1.3  # skewed, slightly heavy-tailed estimators
    ok_mean = abs(np.mean(est) - mean) <= k_mean * se_mean + extra
    ok_sd = abs(np.std(est, ddof=1) - sd) <= k_sd * se_sd + extra
    return ok_mean, ok_sd


@pytest.mark.parametrize("b", BS)
@pytest.mark.parametrize("dm", DMS)
@pytest.mark.parametrize("n,reps", NS)
def test_mle_bias_and_spread_match_exact_theory(b, dm, n, reps):
    m = _sample(b, dm, n * reps, _seed(b, dm, n))
    r = bvalue(m, "mle", window=n, stride=n, mc=2.0, delta_m=dm)
    assert len(r) == reps and (r.n == n).all()
    est = r.b.to_numpy()
    mean, sd = _exact(b, dm, n, "mle")
    # the theory itself: bias about b/(N-1), spread about b/sqrt(N)
    assert mean - b == pytest.approx(b / (n - 1), rel=0.05)
    assert sd == pytest.approx(b / math.sqrt(n), rel=0.06)
    ok_mean, ok_sd = _within(est, mean, sd, reps)
    assert ok_mean, (np.mean(est), mean)
    assert ok_sd, (np.std(est, ddof=1), sd)
    # Shi-Bolt sigma describes the real spread
    assert np.mean(r.b_std) == pytest.approx(np.std(est, ddof=1), rel=0.15)
    # Ogata-Yamashina (N-1)/N removes the bias
    u = bvalue(m, "mle", window=n, stride=n, mc=2.0, delta_m=dm, unbiased=True).b.to_numpy()
    assert abs(np.mean(u) - mean * (n - 1) / n) <= 4 * sd / math.sqrt(reps)
    if dm == 0:
        assert abs(np.mean(u) - b) <= 4 * sd / math.sqrt(reps)


@pytest.mark.parametrize("b", BS)
@pytest.mark.parametrize("dm", (0.05, 0.1))
@pytest.mark.parametrize("n,reps", NS)
def test_utsu_and_aki_on_binned_data_match_exact_theory(b, dm, n, reps):
    m = _sample(b, dm, n * reps, _seed(b, dm, n) + 1)
    for kind in ("utsu", "aki"):
        est = bvalue(m, kind, window=n, stride=n, mc=2.0, delta_m=dm).b.to_numpy()
        mean, sd = _exact(b, dm, n, kind)
        ok_mean, ok_sd = _within(est, mean, sd, reps)
        assert ok_mean and ok_sd, (kind, np.mean(est), mean, np.std(est, ddof=1), sd)


@pytest.mark.parametrize("b", BS)
@pytest.mark.parametrize("dm", (0.05, 0.1))
@pytest.mark.parametrize("n,reps", NS)
def test_negative_control_aki_on_binned_data_fails_the_mle_bounds(b, dm, n, reps):
    """Plain Aki ignores the binning: the MLE test would reject it (so it can fail)."""
    m = _sample(b, dm, n * reps, _seed(b, dm, n))
    est = bvalue(m, "aki", window=n, stride=n, mc=2.0, delta_m=dm).b.to_numpy()
    mean, sd = _exact(b, dm, n, "mle")
    ok_mean, _ = _within(est, mean, sd, reps)
    assert not ok_mean


@pytest.mark.parametrize("b", BS)
@pytest.mark.parametrize("dm", DMS)
@pytest.mark.parametrize("n,reps", NS)
def test_bpositive_bias_and_spread(b, dm, n, reps):
    m = _sample(b, dm, n * reps, _seed(b, dm, n) + 2)
    r = bvalue(m, "bpositive", window=n, stride=n, mc=2.0, delta_m=dm)
    q = 10 ** (-b * dm)
    frac = 0.5 if dm == 0 else q / (1 + q)
    npos = np.mean(r.n)
    assert npos == pytest.approx((n - 1) * frac, rel=0.03 if n >= 100 else 0.06)
    # GR differences: Gamma theory with the mean number of pairs
    mean = b * npos / (npos - 1)
    sd = b * npos / ((npos - 1) * math.sqrt(npos - 2))
    est = r.b.to_numpy()
    assert abs(np.mean(est) - mean) <= 4 * sd / math.sqrt(reps) + b / npos
    assert np.std(est, ddof=1) == pytest.approx(sd, rel=0.15)


@pytest.mark.parametrize("dm", DMS)
@pytest.mark.parametrize("n,reps", ((100, 800), (1000, 150)))
def test_censored_mle_removes_the_saturation_bias(dm, n, reps):
    b, mc = 0.5, 2.25
    sat = mc + 1.5  # about 18 % of the events clipped at b = 0.5
    m = np.minimum(_sample(b, dm, n * reps, _seed(b, dm, n) + 3, mc=mc), sat)
    r = bvalue(m, "censored", window=n, stride=n, mc=mc, delta_m=dm, saturation=sat)
    est = r.b.to_numpy()
    fisher = float(np.mean(r.b_std))
    assert abs(np.mean(est) - b) <= 4 * fisher / math.sqrt(reps) + 2 * b / n
    assert np.std(est, ddof=1) == pytest.approx(fisher, rel=0.15)
    naive = bvalue(m, "mle", window=n, stride=n, mc=mc, delta_m=dm).b.to_numpy()
    assert np.mean(naive) - b > 4 * fisher / math.sqrt(reps) + 2 * b / n


@pytest.mark.parametrize("dm", (0.05, 0.1))
def test_lsq_is_inefficient_and_its_ols_error_too_small(dm):
    """Guttorp (1987): OLS on the cumulative FMD is inefficient; its regression error bars
    underestimate the real spread (Sandri & Marzocchi 2007)."""
    b, n, reps = 1.0, 1000, 150
    m = _sample(b, dm, n * reps, 77)
    ls = bvalue(m, "lsq", window=n, stride=n, mc=2.0, delta_m=dm)
    ml = bvalue(m, "mle", window=n, stride=n, mc=2.0, delta_m=dm)
    sd_ls, sd_ml = np.std(ls.b, ddof=1), np.std(ml.b, ddof=1)
    assert sd_ls > 2.0 * sd_ml
    assert np.mean(ls.b_std) < 0.6 * sd_ls
    assert 0.85 * b < np.mean(ls.b) < b  # biased low, a few per cent
