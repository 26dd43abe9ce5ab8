"""Radio model of doc/model.md: Okumura-Hata suburban path loss, association, SIR, round-robin rate.

Positions are map-frame metres; distances in the path-loss formula are 3-D and in km;
powers are dBm (received powers mW); rates are spectral efficiencies in bps/Hz.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .errors import ScenarioError

if TYPE_CHECKING:  # types only: the Mission's validation calls check_link_budget (no import cycle)
    from .layout import Layout
    from .mission import Mission

#: Positions per block when rates are computed for many UAV positions (small blocks stay in cache and reuse freed memory).
_BLOCK_ELEMENTS = 1 << 16


def hata_suburban_db(distance_km: np.ndarray | float, f_mhz: float, h_b_m: float, h_m_m: float) -> np.ndarray:
    """Okumura-Hata suburban path loss, dB.

    :param distance_km: 3-D transmitter-receiver distance, km.
    :param f_mhz: carrier frequency, MHz.
    :param h_b_m: transmitter (base station or UAV) antenna height, m.
    :param h_m_m: receiver (UE) height, m.
    """
    a, b = _hata_coefficients(f_mhz, h_b_m, h_m_m)
    return a + b * np.log10(distance_km)


def _hata_coefficients(f_mhz: float, h_b_m: float, h_m_m: float) -> tuple[float, float]:
    """``(A + C, B)`` so that ``L = (A + C) + B log10 d``."""
    log_f = math.log10(f_mhz)
    a_hm = (1.1 * log_f - 0.7) * h_m_m - (1.56 * log_f - 0.8)
    a = 69.55 + 26.16 * log_f - 13.82 * math.log10(h_b_m) - a_hm
    b = 44.9 - 6.55 * math.log10(h_b_m)
    c = -2.0 * math.log10(f_mhz / 28.0) ** 2 - 5.4
    return a + c, b


def received_power_mw(tx_power_dbm: float, path_loss_db: np.ndarray) -> np.ndarray:
    """``S = 10^((P_tx - L) / 10)``, mW."""
    return np.power(10.0, (tx_power_dbm - path_loss_db) / 10.0)


#: Received powers the model works with, mW (-1500 to +1500 dBm): every sum over UEs, ratio (SIR)
#: and log2 of them stays finite in float64. A link budget outside is a parameter error.
POWER_RANGE_MW = (1e-150, 1e150)


def _uav_link(mission: Mission) -> tuple[float, float, float]:
    """``(exponent, gain, dh^2)`` of the UAV's received power ``S = gain * (d_m^2)^exponent``, mW (d in m).

    ``S_uav = 10^((P - A - C)/10) * d_km^(-B/10) = gain * (d_m^2)^(-B/20)``; ``gain`` is inf when it
    overflows (:func:`check_link_budget` refuses such a mission)."""
    uav_a, uav_b = _hata_coefficients(mission.carrier_mhz, mission.uav_height, mission.ue_height)
    try:
        gain = 10.0 ** ((mission.uav_power_dbm - uav_a) / 10.0) * 1000.0 ** (uav_b / 10.0)
    except OverflowError:
        gain = math.inf
    dh = mission.uav_height - mission.ue_height
    return -uav_b / 20.0, gain, dh * dh  # (a product overflows to inf, ** would raise)


def check_link_budget(mission: Mission) -> None:
    """Raise :class:`ScenarioError` unless the MBS and UAV received powers are within :data:`POWER_RANGE_MW`
    at every distance of the mission: from right above a UE (the height difference) to the area's
    diagonal. The power is monotone in the distance, so its two ends bound it."""
    x_min, y_min, x_max, y_max = mission.area
    with np.errstate(all="ignore"):
        diagonal_sq = np.float64(x_max - x_min) ** 2 + np.float64(y_max - y_min) ** 2
        exponent, gain, dh_sq = _uav_link(mission)
        uav = gain * np.power(np.array([dh_sq, dh_sq + diagonal_sq]), exponent)
        dh_mbs = mission.mbs_height - mission.ue_height
        d_km = np.sqrt(np.array([dh_mbs * dh_mbs, dh_mbs * dh_mbs + diagonal_sq])) / 1000.0
        mbs = received_power_mw(mission.mbs_power_dbm,
                                hata_suburban_db(d_km, mission.carrier_mhz, mission.mbs_height, mission.ue_height))
    low, high = POWER_RANGE_MW
    for link, power, names in (("UAV", uav, "carrier_mhz, uav_power_dbm, uav_height, ue_height"),
                               ("MBS", mbs, "carrier_mhz, mbs_power_dbm, mbs_height, ue_height")):
        if not (np.all(power >= low) and np.all(power <= high)):  # NaN fails too
            raise ScenarioError(
                f"the {link} link is outside the radio model: received power {power[0]:.3g} to {power[1]:.3g} mW "
                f"over the area (must be within {low:g} to {high:g} mW); check {names}")


class RadioModel:
    """The network of one mission and layout, with everything that does not depend on the UAV precomputed.

    Transmitters are the M MBSs in layout order, then the UAV; each UE is served by
    the largest received power, ties to the first transmitter.
    """

    def __init__(self, mission: Mission, layout: Layout) -> None:
        self.mission = mission
        self.layout = layout
        ue = layout.ue_xy
        n_ues, n_mbs = ue.shape[0], layout.mbs_xy.shape[0]
        dh_mbs = mission.mbs_height - mission.ue_height
        horizontal_sq = ((ue[:, None, :] - layout.mbs_xy[None, :, :]) ** 2).sum(axis=2)
        d_km = np.sqrt(horizontal_sq + dh_mbs**2) / 1000.0
        #: (K, M) received power at each UE from each MBS, mW.
        self.mbs_power_mw = received_power_mw(
            mission.mbs_power_dbm, hata_suburban_db(d_km, mission.carrier_mhz, mission.mbs_height, mission.ue_height)
        )
        #: (K,) index of the strongest MBS of each UE (first on ties).
        self.best_mbs = np.argmax(self.mbs_power_mw, axis=1)
        #: (K,) power of that MBS, mW.
        self.best_mbs_power_mw = self.mbs_power_mw[np.arange(n_ues), self.best_mbs]
        others = self.mbs_power_mw.copy()
        others[np.arange(n_ues), self.best_mbs] = 0.0
        #: (K,) interference from the other MBSs when the best MBS serves, mW (summed, not subtracted).
        self.other_mbs_power_mw = others.sum(axis=1)
        #: (K,) total MBS power, the interference when the UAV serves, mW.
        self.total_mbs_power_mw = self.mbs_power_mw.sum(axis=1)
        #: (K, M) one-hot of best_mbs, to count the UEs each MBS loses to the UAV.
        self._best_onehot = np.zeros((n_ues, n_mbs))
        self._best_onehot[np.arange(n_ues), self.best_mbs] = 1.0
        #: (M,) UEs per MBS when the UAV serves nobody.
        self.mbs_load = self._best_onehot.sum(axis=0)
        # S_uav = gain * (d_m^2)^exponent (the Mission checked that it stays within POWER_RANGE_MW)
        self._uav_exponent, self._uav_gain, self._uav_dh_sq = _uav_link(mission)

    @property
    def n_ues(self) -> int:
        return int(self.layout.ue_xy.shape[0])

    def uav_power_mw(self, uav_xy: np.ndarray) -> np.ndarray:
        """(P, K) power received by each UE from the UAV at each of ``uav_xy`` (P, 2), mW."""
        ue = self.layout.ue_xy
        d_sq = (uav_xy[:, 0:1] - ue[None, :, 0]) ** 2
        d_sq += (uav_xy[:, 1:2] - ue[None, :, 1]) ** 2
        d_sq += self._uav_dh_sq
        power: np.ndarray = self._uav_gain * np.power(d_sq, self._uav_exponent)
        return power

    def rates(self, uav_xy: np.ndarray) -> np.ndarray:
        """(P, K) rate ``R_k`` of every UE with the UAV at each of ``uav_xy`` (P, 2), bps/Hz."""
        uav_xy = np.asarray(uav_xy, dtype=np.float64).reshape(-1, 2)
        s_uav = self.uav_power_mw(uav_xy)
        by_uav = s_uav > self.best_mbs_power_mw  # ties go to the MBS, which comes first
        sir = np.where(
            by_uav,
            s_uav / self.total_mbs_power_mw,
            self.best_mbs_power_mw / (self.other_mbs_power_mw + s_uav),
        )
        uav_load = by_uav.sum(axis=1, keepdims=True).astype(np.float64)
        mbs_load = self.mbs_load - by_uav @ self._best_onehot  # (P, M)
        cell_load = np.where(by_uav, uav_load, mbs_load[:, self.best_mbs])
        rates: np.ndarray = np.log2(1.0 + sir) / cell_load
        return rates

    def block_size(self) -> int:
        """Positions per block so that one (block, K) float array stays near 512 KiB (cache-sized: no page faults per block)."""
        return max(1, _BLOCK_ELEMENTS // max(1, self.n_ues))
