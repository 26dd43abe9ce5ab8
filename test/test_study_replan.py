"""The moving-UE replanning study (issue 9 item 4): strategies, their invariants, files and the CLI mode."""
from __future__ import annotations

import csv

import numpy as np
import pytest

from uav_cell_planner.cli.reproduce import main
from uav_cell_planner.core import Mission, ScenarioError
from uav_cell_planner.study.replan import (COLUMNS, FIGURE_FILES, STRATEGIES, ReplanStudyConfig, fly_replanning,
                                           study_layout, table)

SMALL = ReplanStudyConfig(networks=2, speeds_mps=(0.0, 8.0), replan_every_s=40.0, periods_s=(24.0,),
                          period_speed_mps=8.0)


@pytest.fixture(scope="module")
def rows():
    return study_layout(SMALL, 0) + study_layout(SMALL, 1)


def test_every_case_smoothing_and_strategy_has_a_row(rows):
    assert len(rows) == 2 * len(SMALL.cases()) * 2 * len(STRATEGIES)
    assert set(rows[0]) == set(COLUMNS)
    assert all(0 < r["capacity"] and 0 <= r["outage"] <= 1 and np.isfinite(r["log_rate"]) for r in rows)


def test_static_ues_make_the_three_strategies_equal_in_the_objective(rows):
    for smoothing in ("none",):
        by = table(rows, "speed", smoothing)[(0.0, 40.0)]
        np.testing.assert_array_equal(by["once"], by["predicted"])  # static layout: the same plan
        # Replanning on the same static layout: the remainder of an optimum is optimal (equal J; ties may differ).
        np.testing.assert_allclose(by["replan"][:, 2], by["once"][:, 2], rtol=1e-12)


def test_planning_against_the_true_motion_is_the_best_dp_path_for_the_objective(rows):
    """With straight legs every strategy flies a DP path from L_s to L_f; the one planned on the time-varying
    rewards of the true motion maximises J, so its mean log10 rate is the highest, layout by layout."""
    for key, by in table(rows, "speed", "none").items():
        if key[0] > 0:
            assert (by["predicted"][:, 2] >= by["once"][:, 2] - 1e-12).all()
            assert (by["predicted"][:, 2] >= by["replan"][:, 2] - 1e-12).all()
            assert (by["predicted"][:, 2] > by["once"][:, 2]).any()  # the motion matters here


def test_replan_strategy_switches_every_k_seconds_and_flies_continuously():
    mission = Mission()
    truth = SMALL.layout(0, 8.0)
    plans, refused = fly_replanning(mission, truth, "pf", "bezier", 40.0, 2.0)
    assert [p.first_step for p in plans] == [0, 6, 11, 16, 21, 26] and refused == 0  # ceil((40k + 2) / 8)
    for old, new in zip(plans, plans[1:]):
        t = np.array([new.start_time_s])
        np.testing.assert_allclose(old.trajectory(t).velocity_mps, new.trajectory(t).velocity_mps, atol=1e-9)


def test_layouts_share_directions_across_speeds_and_positions_with_random_layout():
    from uav_cell_planner.core import random_layout

    slow, fast = SMALL.layout(1, 2.0), SMALL.layout(1, 8.0)
    np.testing.assert_allclose(fast.ue_velocity, 4.0 * slow.ue_velocity)
    np.testing.assert_array_equal(SMALL.layout(1, 0.0).ue_xy, random_layout(9001, 4, 100).ue_xy)
    assert not SMALL.layout(1, 0.0).is_moving


@pytest.mark.parametrize(("kwargs", "needle"), [
    ({"networks": 0}, "networks must be >= 1, got 0"),
    ({"speeds_mps": (1.0, -2.0)}, r"UE speeds must be finite and >= 0 m/s, got \[1.0, -2.0\]"),
    ({"periods_s": (0.0,)}, r"replan periods must be finite and > 0 s, got \[0.0\]"),
])
def test_bad_study_configs_are_named(kwargs, needle):
    with pytest.raises(ScenarioError, match=needle):
        ReplanStudyConfig(**kwargs)


def test_cli_mode_writes_the_csv_summary_and_figures(tmp_path, capsys):
    out = tmp_path / "replan"
    code = main(["replan", "--out", str(out), "--networks", "2", "--speeds", "0", "8", "--periods", "24",
                 "--period-speed", "8", "--workers", "1"])
    assert code == 0
    printed = capsys.readouterr().out.split()
    assert str(out / "summary.md") in printed
    with open(out / "results_per_layout.csv") as f:
        got = list(csv.DictReader(f))
    assert len(got) == 2 * 3 * 2 * 3 and tuple(got[0]) == COLUMNS
    summary = (out / "summary.md").read_text()
    assert "## Smoothing `bezier`: against the UE speed, replanning every 40 s" in summary
    assert "| 8 | predicted |" in summary
    for name in FIGURE_FILES:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_mode_bad_argument_exits_2_naming_it(tmp_path, capsys):
    with pytest.raises(SystemExit) as done:
        main(["replan", "--out", str(tmp_path), "--networks", "0"])
    assert done.value.code == 2
    assert "networks must be >= 1, got 0" in capsys.readouterr().err
