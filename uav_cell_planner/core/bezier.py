"""The paper's smoother: one Bezier curve of degree N through the DP waypoints as control points.

``b(t_hat) = sum_i P_i C(N, i) (1 - t_hat)^(N - i) t_hat^i`` with ``t_hat = t / T``.
"""
from __future__ import annotations

import numpy as np


def bernstein_basis(degree: int, t_hat: np.ndarray) -> np.ndarray:
    """(S, degree+1) Bernstein polynomials ``C(n, i) (1-t)^(n-i) t^i`` at ``t_hat`` in [0, 1].

    Computed in log space, so a degree in the hundreds neither overflows nor
    underflows; exact 1 and 0 at the endpoints, so the curve ends exactly on P_0 and P_N.
    """
    t = np.clip(np.asarray(t_hat, dtype=np.float64).reshape(-1, 1), 0.0, 1.0)
    i = np.arange(degree + 1, dtype=np.float64)
    log_fact = np.concatenate([[0.0], np.cumsum(np.log(np.arange(1, degree + 1, dtype=np.float64)))])
    log_binom = log_fact[degree] - log_fact - log_fact[::-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        log_t, log_1mt = np.log(t), np.log1p(-t)
        term_t = np.where(i == 0, 0.0, i * log_t)
        term_1mt = np.where(i == degree, 0.0, (degree - i) * log_1mt)
    basis: np.ndarray = np.exp(log_binom + term_t + term_1mt)
    return basis


def bezier_position(control_xy: np.ndarray, t_hat: np.ndarray) -> np.ndarray:
    """(S, 2) points of the Bezier curve with control points ``control_xy`` (N+1, 2) at ``t_hat``."""
    control_xy = np.asarray(control_xy, dtype=np.float64)
    points: np.ndarray = bernstein_basis(control_xy.shape[0] - 1, t_hat) @ control_xy
    return points


def bezier_velocity(control_xy: np.ndarray, t_hat: np.ndarray, duration_s: float) -> np.ndarray:
    """(S, 2) velocity in m/s when the curve is flown over ``duration_s``: ``db/dt``.

    ``db/dt = (N / T) sum_i (P_{i+1} - P_i) B_{i,N-1}(t_hat)``; with ``T = N delta`` its
    norm never exceeds ``max_i |P_{i+1} - P_i| / delta``.
    """
    control_xy = np.asarray(control_xy, dtype=np.float64)
    degree = control_xy.shape[0] - 1
    if degree == 0:
        return np.zeros((np.size(t_hat), 2))
    legs = np.diff(control_xy, axis=0)
    velocity: np.ndarray = (degree / duration_s) * (bernstein_basis(degree - 1, t_hat) @ legs)
    return velocity
