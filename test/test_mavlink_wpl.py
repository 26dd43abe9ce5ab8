"""QGC WPL 110 files: the items survive a write/read round trip exactly; bad files are named."""
from __future__ import annotations

import pytest

from mavlink_peers import same_items
from uav_cell_planner.core import Mission, Planner, random_layout
from uav_cell_planner.mavlink.geodesy import DEFAULT_ORIGIN
from uav_cell_planner.mavlink.mission import mission_from_plan
from uav_cell_planner.mavlink.wpl import HEADER, parse_wpl, read_wpl, write_wpl


@pytest.fixture(scope="module")
def items():
    m = Mission()
    return mission_from_plan(Planner(m, random_layout(1, 4, 100, m.area)).plan("pf"), DEFAULT_ORIGIN).items


def test_round_trip_is_exact(tmp_path, items):
    path = write_wpl(tmp_path / "m.waypoints", items)
    assert same_items(read_wpl(path), items)


def test_file_is_what_qgc_and_mission_planner_read(tmp_path, items):
    lines = write_wpl(tmp_path / "m.waypoints", items).read_text().splitlines()
    assert lines[0] == HEADER and len(lines) == len(items) + 1
    home, first = lines[1].split("\t"), lines[2].split("\t")
    assert len(home) == 12 and home[:4] == ["0", "1", "0", "16"]
    assert float(home[8]) == pytest.approx(DEFAULT_ORIGIN.lat_deg, abs=1e-7)  # degrees, not 1e7 integers
    assert first[2] == "3"  # GLOBAL_RELATIVE_ALT: the file carries degrees


@pytest.mark.parametrize("text, word", [("QGC WPL 100\n", "first line"),
                                        (HEADER + "\n0\t1\t0\t16\t0\t0\n", ":2: need 12 fields"),
                                        (HEADER + "\n0\t1\t0\t16\t0\t0\t0\t0\tnorth\t1\t2\t1\n", ":2:")])
def test_bad_files_are_named(text, word):
    with pytest.raises(ValueError, match=word):
        parse_wpl(text, "x.waypoints")
