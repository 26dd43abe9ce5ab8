"""Confidence intervals of the study: Student t intervals on means over layouts.

Why t and not the bootstrap: every statistic the study reports is a mean over
layouts (or a mean of per-layout paired differences), the layouts are i.i.d.
draws, and n is 20 to thousands, so the t interval is exact under normality
and accurate by the CLT otherwise; it is deterministic (no resampling seed) and
costs nothing at 1,000 layouts x 31 T x 4 methods. numpy only (no scipy): the
quantile inverts the Student t CDF, written with the regularised incomplete beta.
"""
from __future__ import annotations

import math

import numpy as np

#: Confidence level of every interval of the study.
LEVEL = 0.95


def _betacf(a: float, b: float, x: float) -> float:
    """Continued fraction of the incomplete beta function (modified Lentz)."""
    tiny, qab, qap, qam = 1e-300, a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 500):
        m2 = 2 * m
        for aa in (m * (b - m) * x / ((qam + m2) * (a + m2)), -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))):
            d = 1.0 + aa * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + aa / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
            last = d * c
        if abs(last - 1.0) < 1e-15:
            break
    return h


def _betainc(a: float, b: float, x: float) -> float:
    """Regularised incomplete beta I_x(a, b), 0 <= x <= 1."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    front = math.exp(math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x))
    if x < (a + 1.0) / (a + b + 2.0):
        return front * _betacf(a, b, x) / a
    return 1.0 - front * _betacf(b, a, 1.0 - x) / b


def t_cdf(t: float, df: float) -> float:
    """CDF of Student's t distribution with ``df`` degrees of freedom."""
    tail = 0.5 * _betainc(0.5 * df, 0.5, df / (df + t * t))
    return 1.0 - tail if t >= 0 else tail


def t_quantile(p: float, df: float) -> float:
    """Quantile of Student's t, ``0 < p < 1``, ``df > 0`` (bisection on :func:`t_cdf`, ~1e-12).

    :raises ValueError: ``p`` outside (0, 1) or ``df <= 0``.
    """
    if not 0.0 < p < 1.0:
        raise ValueError(f"t quantile: p must be in (0, 1), got {p!r}")
    if not df > 0:
        raise ValueError(f"t quantile: degrees of freedom must be > 0, got {df!r}")
    if p < 0.5:
        return -t_quantile(1.0 - p, df)
    low, high = 0.0, 1.0
    while t_cdf(high, df) < p:
        high *= 2.0
    for _ in range(200):
        mid = 0.5 * (low + high)
        if t_cdf(mid, df) < p:
            low = mid
        else:
            high = mid
        if high - low < 1e-13 * max(1.0, high):
            break
    return 0.5 * (low + high)


def mean_ci(values: np.ndarray, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Mean over ``axis`` and the half-width of its 95 % t interval (NaN with fewer than 2 values).

    The interval is ``mean +- t_{0.975, n-1} * s / sqrt(n)`` with ``s`` the sample std (ddof 1).
    """
    values = np.asarray(values, dtype=np.float64)
    n = values.shape[axis]
    mean = values.mean(axis=axis)
    if n < 2:
        return mean, np.full_like(mean, np.nan)
    half = t_quantile(0.5 + LEVEL / 2, n - 1) * values.std(axis=axis, ddof=1) / math.sqrt(n)
    return mean, half


def welch_ci(a: np.ndarray, b: np.ndarray, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Mean of ``a`` minus mean of ``b`` (independent samples) and its 95 % Welch t half-width."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    na, nb = a.shape[axis], b.shape[axis]
    diff = a.mean(axis=axis) - b.mean(axis=axis)
    if na < 2 or nb < 2:
        return diff, np.full_like(diff, np.nan)
    va, vb = a.var(axis=axis, ddof=1) / na, b.var(axis=axis, ddof=1) / nb
    se2 = va + vb
    with np.errstate(divide="ignore", invalid="ignore"):
        df = np.where(se2 > 0, se2 ** 2 / (va ** 2 / (na - 1) + vb ** 2 / (nb - 1)), na + nb - 2.0)
    q = np.vectorize(lambda d: t_quantile(0.5 + LEVEL / 2, float(d)))(np.atleast_1d(df)).reshape(np.shape(df))
    return diff, q * np.sqrt(se2)
