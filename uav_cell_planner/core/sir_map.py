"""The SIR a receiver would get from the MBSs alone (no UAV) over a raster of the area: the network
the UAV is to help. One function, :func:`mbs_sir_db`, for the log's heat map and the study's figures.

Per raster point: the strongest MBS serves, every other MBS interferes, doc/model.md's path loss
(:func:`~.radio.hata_suburban_db`) at the mission's carrier, MBS height, UE height and MBS power.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .mission import Mission
from .radio import hata_suburban_db, received_power_mw


def mbs_sir_db(mission: Mission, mbs_xy: ArrayLike, xs_m: ArrayLike, ys_m: ArrayLike) -> NDArray[np.float64]:
    """(len(ys_m), len(xs_m)) SIR, dB, of a receiver at ``mission.ue_height`` at ``(xs_m[c], ys_m[r])``.

    :param mbs_xy: (M, 2) MBS positions, m, map frame (ENU).
    :param xs_m: (C,) raster x, m; :param ys_m: (R,) raster y, m (map frame).
    :returns: ``sir[r, c]``, dB; +inf where no MBS interferes (a single MBS).

    One MBS at a time (vectorised over the points): memory stays O(points), not O(points * MBSs),
    since the recorder computes this beside a planning node.
    """
    gx, gy = np.meshgrid(np.asarray(xs_m, dtype=np.float64), np.asarray(ys_m, dtype=np.float64))  # (R, C)
    best = np.zeros_like(gx)   # received power of the strongest MBS, mW
    total = np.zeros_like(gx)  # of all MBSs, mW
    for x, y in np.asarray(mbs_xy, dtype=np.float64).reshape(-1, 2):
        d_km = np.sqrt((gx - x) ** 2 + (gy - y) ** 2 + (mission.mbs_height - mission.ue_height) ** 2) / 1000.0
        loss_db = hata_suburban_db(d_km, mission.carrier_mhz, mission.mbs_height, mission.ue_height)
        power_mw = received_power_mw(mission.mbs_power_dbm, loss_db)
        np.maximum(best, power_mw, out=best)
        total += power_mw
    interference = total - best
    with np.errstate(divide="ignore"):
        sir: NDArray[np.float64] = 10.0 * np.log10(best) - 10.0 * np.log10(interference)
    return sir
