"""The one MBS-only SIR raster (core/sir_map.py): the log's heat map and the study's figures use it."""
import numpy as np

from uav_cell_planner.core import DEFAULT_MISSION, Planner, random_layout
from uav_cell_planner.core.sir_map import mbs_sir_db
from uav_cell_planner.study.plots import SIR_CLIP_DB, sir_map_db


def test_shape_rows_are_y_and_one_mbs_has_no_interferer():
    xs, ys = np.linspace(0.0, 1000.0, 7), np.linspace(0.0, 500.0, 3)
    sir = mbs_sir_db(DEFAULT_MISSION, np.array([[500.0, 250.0]]), xs, ys)
    assert sir.shape == (3, 7)
    assert np.all(np.isposinf(sir))


def test_the_best_link_is_strongest_next_to_an_mbs_and_symmetric_between_two():
    mbs = np.array([[200.0, 500.0], [800.0, 500.0]])
    xs, ys = np.linspace(0.0, 1000.0, 101), np.array([500.0])
    sir = mbs_sir_db(DEFAULT_MISSION, mbs, xs, ys)[0]
    assert abs(sir[50]) < 1e-9  # half way: both MBSs equally strong, SIR 0 dB
    assert np.allclose(sir, sir[::-1])
    assert int(np.argmax(sir)) in (20, 80)  # right under an MBS


def test_the_study_raster_is_the_core_raster_clipped():
    planner = Planner(DEFAULT_MISSION, random_layout(3, 4, 10, DEFAULT_MISSION.area))
    xs, ys, sir = sir_map_db(planner, points=41)
    expected = np.clip(mbs_sir_db(DEFAULT_MISSION, planner.layout.mbs_xy, xs, ys), -SIR_CLIP_DB, SIR_CLIP_DB)
    assert np.array_equal(sir, expected)
