"""Radio model against values computed by hand and a scalar re-implementation of doc/model.md."""
import math

import numpy as np
import pytest

from uav_cell_planner.core import Layout, Mission, RadioModel, hata_suburban_db
from uav_cell_planner.core.objectives import OBJECTIVES, reward_table


@pytest.mark.parametrize(
    ("d_km", "f_mhz", "h_b", "h_m", "expected_db"),
    [
        # f = 1500 MHz, h_b = 30 m, h_m = 2 m, d = 1 km:
        # a(h_m) = (1.1*3.176091 - 0.7)*2 - (1.56*3.176091 - 0.8) = 1.432698
        # A = 69.55 + 83.086547 - 20.413816 - 1.432698 = 130.790033, B log10(1) = 0
        # C = -2 (log10(53.571429))^2 - 5.4 = -11.378420  ->  L = 119.411613
        (1.0, 1500.0, 30.0, 2.0, 119.411613),
        # UAV link: h_b = 120 m, d = 0.5 km: A = 122.469566, B = 31.281364, B log10 0.5 = -9.416632
        (0.5, 1500.0, 120.0, 2.0, 101.674515),
        (2.0, 900.0, 50.0, 1.5, 123.561038),
    ],
)
def test_hata_suburban_matches_hand_computation(d_km, f_mhz, h_b, h_m, expected_db):
    assert hata_suburban_db(d_km, f_mhz, h_b, h_m) == pytest.approx(expected_db, abs=2e-6)


def _scalar_rates(mission: Mission, mbs, ues, uav):
    """Straight transcription of doc/model.md, one UE at a time, for a single UAV position."""
    def power(p_dbm, tx, h_b, ue):
        d = math.sqrt((tx[0] - ue[0]) ** 2 + (tx[1] - ue[1]) ** 2 + (h_b - mission.ue_height) ** 2) / 1000
        lf = math.log10(mission.carrier_mhz)
        a = (1.1 * lf - 0.7) * mission.ue_height - (1.56 * lf - 0.8)
        big_a = 69.55 + 26.16 * lf - 13.82 * math.log10(h_b) - a
        big_b = 44.9 - 6.55 * math.log10(h_b)
        c = -2 * math.log10(mission.carrier_mhz / 28) ** 2 - 5.4
        return 10 ** ((p_dbm - (big_a + big_b * math.log10(d) + c)) / 10)

    powers = []
    for ue in ues:
        row = [power(mission.mbs_power_dbm, b, mission.mbs_height, ue) for b in mbs]
        row.append(power(mission.uav_power_dbm, uav, mission.uav_height, ue))
        powers.append(row)
    serving = [max(range(len(row)), key=lambda j: (row[j], -j)) for row in powers]
    rates = []
    for row, j in zip(powers, serving):
        sir = row[j] / (sum(row) - row[j])
        rates.append(math.log2(1 + sir) / serving.count(j))
    return serving, rates


MBS = [(0.0, 0.0), (1000.0, 0.0)]
UES = [(100.0, 0.0), (900.0, 0.0), (500.0, 1000.0)]


def test_two_mbs_three_ues_uav_overhead_serves_the_far_ue():
    mission = Mission()
    radio = RadioModel(mission, Layout(mbs_xy=MBS, ue_xy=UES))
    uav = (500.0, 1000.0)
    serving, expected = _scalar_rates(mission, MBS, UES, uav)
    # By hand: each UE next to "its" MBS, the UAV straight above UE 2 -> one UE per cell.
    assert serving == [0, 1, 2]
    rates = radio.rates(np.array([uav]))[0]
    np.testing.assert_allclose(rates, expected, rtol=1e-12)
    # UE 0 sees MBS 1 and the UAV as interference.
    s = radio.mbs_power_mw[0]
    s_uav = radio.uav_power_mw(np.array([uav]))[0, 0]
    assert rates[0] == pytest.approx(math.log2(1 + s[0] / (s[1] + s_uav)), rel=1e-12)


def test_tie_goes_to_first_mbs_and_cells_share_round_robin():
    mission = Mission()
    radio = RadioModel(mission, Layout(mbs_xy=MBS, ue_xy=UES))
    uav = (0.0, 0.0)  # far from UE 2, which is equidistant from both MBSs: the tie goes to MBS 0
    serving, expected = _scalar_rates(mission, MBS, UES, uav)
    assert serving == [0, 1, 0]
    rates = radio.rates(np.array([uav]))[0]
    np.testing.assert_allclose(rates, expected, rtol=1e-12)
    # MBS 0 serves two UEs: each gets half of its spectral efficiency.
    s = radio.mbs_power_mw[2]
    s_uav = radio.uav_power_mw(np.array([uav]))[0, 2]
    assert rates[2] == pytest.approx(math.log2(1 + s[0] / (s[1] + s_uav)) / 2, rel=1e-12)


def test_vectorised_rates_match_scalar_model_on_random_positions():
    rng = np.random.default_rng(7)
    mission = Mission()
    mbs, ues = rng.uniform(0, 1000, (5, 2)), rng.uniform(0, 1000, (30, 2))
    radio = RadioModel(mission, Layout(mbs_xy=mbs, ue_xy=ues))
    uavs = rng.uniform(0, 1000, (6, 2))
    got = radio.rates(uavs)
    for p, uav in enumerate(uavs):
        _, expected = _scalar_rates(mission, mbs.tolist(), ues.tolist(), uav)
        np.testing.assert_allclose(got[p], expected, rtol=1e-9)


def test_objectives_follow_their_definitions():
    rates = np.array([[0.5, 0.1, 0.2, 2.0], [1.0, 1.0, 1.0, 1.0]])
    np.testing.assert_allclose(OBJECTIVES["pf"](rates), np.log10(rates).sum(axis=1))
    np.testing.assert_allclose(OBJECTIVES["sum_rate"](rates), [2.8, 4.0])
    # 5th percentile, linear interpolation: sorted [0.1, 0.2, 0.5, 2.0], rank 0.05*3 = 0.15
    assert OBJECTIVES["p5"](rates)[0] == pytest.approx(0.1 + 0.15 * 0.1)


def test_reward_table_blocks_do_not_change_values(monkeypatch):
    rng = np.random.default_rng(3)
    mission = Mission()
    radio = RadioModel(mission, Layout(mbs_xy=rng.uniform(0, 1000, (4, 2)), ue_xy=rng.uniform(0, 1000, (50, 2))))
    points = mission.grid.points()
    whole = reward_table(radio, points, OBJECTIVES)
    monkeypatch.setattr("uav_cell_planner.core.radio._BLOCK_ELEMENTS", 7 * 50)  # 7 positions a block
    blocked = reward_table(radio, points, OBJECTIVES)
    for name in OBJECTIVES:
        np.testing.assert_array_equal(whole[name], blocked[name])
