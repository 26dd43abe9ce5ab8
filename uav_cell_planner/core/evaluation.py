"""Evaluation of a trajectory (doc/model.md): per-UE capacity and outage probability."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .layout import Layout
from .mission import Mission
from .radio import RadioModel


@dataclass(frozen=True)
class Evaluation:
    """Network performance along a trajectory sampled at ``t_i = i * delta``.

    :param capacity: mean of ``R_k(t_i)`` over the samples and all UEs, bps/Hz.
    :param outage: fraction of ``(k, i)`` pairs with ``R_k(t_i) < outage_threshold``.
    """

    capacity: float
    outage: float


class MovingNetwork(Protocol):
    """Fixed MBSs and UEs whose positions are known at any mission time: a moving :class:`~.layout.Layout`
    (constant velocity, reflected), :class:`~.ue_motion.RandomWaypointUes`, or a recorded stream of positions."""

    @property
    def mbs_xy(self) -> np.ndarray:
        """(M, 2) MBS positions, m, map frame."""
        ...

    def ue_positions_at(self, t_s: float, area: tuple[float, float, float, float]) -> np.ndarray:
        """(K, 2) UE positions, m, at mission time ``t_s`` (s); ``area`` the mission area, m."""
        ...


def evaluate(radio: RadioModel, uav_xy: np.ndarray) -> Evaluation:
    """Capacity and outage with the UAV at each of ``uav_xy`` (S, 2), m (off-grid positions allowed)."""
    rates = radio.rates(uav_xy)
    return Evaluation(
        capacity=float(rates.mean()),
        outage=float(np.mean(rates < radio.mission.outage_threshold)),
    )


def rates_moving(mission: Mission, layout: MovingNetwork, times_s: np.ndarray, uav_xy: np.ndarray) -> np.ndarray:
    """(S, K) rates ``R_k``, bps/Hz, with the UAV at ``uav_xy[i]`` (m) and the UEs where the motion model puts
    them at mission time ``times_s[i]`` (s). ``layout``: any :class:`MovingNetwork`."""
    times_s = np.asarray(times_s, dtype=np.float64).reshape(-1)
    uav_xy = np.asarray(uav_xy, dtype=np.float64).reshape(-1, 2)
    if times_s.shape[0] != uav_xy.shape[0]:
        raise ValueError(f"{times_s.shape[0]} times for {uav_xy.shape[0]} UAV positions")
    return np.vstack([
        RadioModel(mission, Layout(mbs_xy=layout.mbs_xy, ue_xy=layout.ue_positions_at(float(t), mission.area)))
        .rates(xy[None, :])
        for t, xy in zip(times_s, uav_xy)
    ])


def evaluate_moving(mission: Mission, layout: Layout, times_s: np.ndarray, uav_xy: np.ndarray) -> Evaluation:
    """Capacity and outage against moving UEs: sample ``i`` with the UAV at ``uav_xy[i]`` (m) and the UEs
    where the motion model puts them at mission time ``times_s[i]`` (s).

    Equal to :func:`evaluate` on a static layout (the same rates at every time).
    """
    rates = rates_moving(mission, layout, times_s, uav_xy)
    return Evaluation(
        capacity=float(rates.mean()),
        outage=float(np.mean(rates < mission.outage_threshold)),
    )
