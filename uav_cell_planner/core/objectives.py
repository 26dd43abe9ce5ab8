"""Per-step rewards C(s) of doc/model.md, and their table over many UAV positions."""
from __future__ import annotations

from typing import Callable, Iterable

import numpy as np

from .errors import ScenarioError
from .radio import RadioModel


def _pf(rates: np.ndarray) -> np.ndarray:
    reward: np.ndarray = np.log10(rates).sum(axis=1)
    return reward


def _sum_rate(rates: np.ndarray) -> np.ndarray:
    reward: np.ndarray = rates.sum(axis=1)
    return reward


def _p5(rates: np.ndarray) -> np.ndarray:
    reward: np.ndarray = np.percentile(rates, 5.0, axis=1)  # linear interpolation, numpy's default
    return reward


#: Reward of one step from the (P, K) rates (bps/Hz) -> (P,): proportional fair, sum rate, 5th percentile.
OBJECTIVES: dict[str, Callable[[np.ndarray], np.ndarray]] = {"pf": _pf, "sum_rate": _sum_rate, "p5": _p5}


def check_objective(name: str) -> str:
    """Return ``name`` if it is an objective, else raise :class:`ScenarioError` listing them."""
    if name not in OBJECTIVES:
        raise ScenarioError(f"objective must be one of {', '.join(OBJECTIVES)}, got {name!r}")
    return name


def reward_table(radio: RadioModel, uav_xy: np.ndarray, objectives: Iterable[str]) -> dict[str, np.ndarray]:
    """Reward C(s) of each objective for each UAV position of ``uav_xy`` (P, 2), in blocks.

    The rates of a block are computed once and shared by all the requested objectives.
    """
    names = [check_objective(o) for o in objectives]
    uav_xy = np.asarray(uav_xy, dtype=np.float64).reshape(-1, 2)
    tables = {name: np.empty(uav_xy.shape[0]) for name in names}
    block = radio.block_size()
    for lo in range(0, uav_xy.shape[0], block):
        rates = radio.rates(uav_xy[lo:lo + block])
        for name in names:
            tables[name][lo:lo + block] = OBJECTIVES[name](rates)
    return tables
