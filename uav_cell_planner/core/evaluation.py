"""Evaluation of a trajectory (doc/model.md): per-UE capacity and outage probability."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .radio import RadioModel


@dataclass(frozen=True)
class Evaluation:
    """Network performance along a trajectory sampled at ``t_i = i * delta``.

    :param capacity: mean of ``R_k(t_i)`` over the samples and all UEs, bps/Hz.
    :param outage: fraction of ``(k, i)`` pairs with ``R_k(t_i) < outage_threshold``.
    """

    capacity: float
    outage: float


def evaluate(radio: RadioModel, uav_xy: np.ndarray) -> Evaluation:
    """Capacity and outage with the UAV at each of ``uav_xy`` (S, 2), m (off-grid positions allowed)."""
    rates = radio.rates(uav_xy)
    return Evaluation(
        capacity=float(rates.mean()),
        outage=float(np.mean(rates < radio.mission.outage_threshold)),
    )
