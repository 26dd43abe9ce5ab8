"""uav-cell-plan: JSON output and one-line errors (exit 2) for every kind of bad input."""
import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

from uav_cell_planner.cli.plan import main
from uav_cell_planner.core import Planner, random_layout, Mission, scenario_from_dict

GOOD = {
    "mbs": {"positions": [[420.5, 130.0], [880.2, 610.7], [100.0, 800.0]]},
    "ues": {"positions": [[10.0, 20.0], [500.0, 500.0], [900.0, 100.0], [300.0, 700.0]]},
}


def _write(tmp_path, doc, name="s.yaml"):
    path = tmp_path / name
    path.write_text(json.dumps(doc) if name.endswith(".json") else yaml.safe_dump(doc))
    return str(path)


def test_json_output_is_the_core_plan(tmp_path, capsys):
    path = _write(tmp_path, GOOD)
    assert main([path, "--objective", "sum_rate", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    scenario = scenario_from_dict(GOOD)
    planner = Planner(scenario.mission, scenario.layout)
    plan = planner.plan("sum_rate")
    np.testing.assert_array_equal(out["waypoints"], plan.waypoints_xy)
    assert out["objective_value"] == pytest.approx(plan.objective_value, rel=1e-12)
    assert len(out["waypoints"]) == 31
    for key in ("capacity", "outage", "smooth_capacity", "smooth_outage"):
        assert 0 <= out[key] and (key.endswith("capacity") or out[key] <= 1)
    assert out["capacity"] == pytest.approx(planner.evaluate(plan.waypoint_trajectory()).capacity)
    assert 0 < out["plan_seconds"] < 5


def test_random_layout_and_json_scenario_agree(tmp_path, capsys):
    layout = random_layout(9, 4, 100)
    doc = {"mbs": {"positions": layout.mbs_xy.tolist()}, "ues": {"positions": layout.ue_xy.tolist()}}
    assert main([_write(tmp_path, doc, "s.json"), "--json"]) == 0
    from_file = json.loads(capsys.readouterr().out)
    assert main(["--random-layout", "--seed", "9", "--json"]) == 0
    from_seed = json.loads(capsys.readouterr().out)
    assert from_file["waypoints"] == from_seed["waypoints"]


def test_plot_is_written(tmp_path, capsys):
    out = tmp_path / "plan.png"
    assert main(["--random-layout", "--seed", "2", "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "plan.png" in capsys.readouterr().out


def _bad(**changes):
    doc = json.loads(json.dumps(GOOD))
    for key, value in changes.items():
        if key in ("mbs", "ues"):
            doc[key]["positions"] = value
        elif value is None:
            doc.pop(key)
        else:
            doc[key] = value
    return doc


@pytest.mark.parametrize(
    ("doc", "needle"),
    [
        (_bad(duration=72), "infeasible"),
        (_bad(start=[50, 0]), "start"),
        (_bad(goal=[1000, 1001]), "goal"),
        (_bad(duration=241), "multiple of delta"),
        (_bad(ues=[]), "ue"),
        (_bad(mbs=[]), "mbs"),
        (_bad(ues=[[float("nan"), 1.0]]), "not finite"),
        (_bad(mbs=[[float("inf"), 1.0]]), "not finite"),
        (_bad(ues=[[10.0, 1200.0]]), "outside"),
        (_bad(durration=240), "durration"),
        ({**GOOD, "uav": {"hieght": 100}}, "hieght"),
        ({"ues": GOOD["ues"]}, "mbs.positions"),
        (_bad(v_max=-1), "v_max"),
        (_bad(grid_step="a lot"), "grid_step"),
    ],
)
def test_bad_input_is_exit_2_with_one_line(tmp_path, capsys, doc, needle):
    with pytest.raises(SystemExit) as exit_info:
        main([_write(tmp_path, doc)])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err


def test_bad_yaml_and_missing_file_from_a_real_process(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("mbs: [unclosed\n")
    for argv in ([str(bad)], [str(tmp_path / "missing.yaml")], ["--random-layout", "--duration", "79"]):
        proc = subprocess.run([sys.executable, "-m", "uav_cell_planner.cli.plan", *argv], capture_output=True, text=True)
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr


def test_free_text_keys_are_allowed(tmp_path, capsys):
    doc = {**GOOD, "name": "x", "description": "y", "seed": 3, "comment": "z"}
    assert main([_write(tmp_path, doc), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["waypoints"][-1] == [1000.0, 1000.0]


def test_defaults_are_the_paper_section():
    m = Mission()
    assert (m.area, m.grid_step, m.start, m.goal, m.duration, m.delta, m.v_max) == (
        (0, 0, 1000, 1000), 100, (0, 0), (1000, 1000), 240, 8, 17.7)
    assert (m.uav_height, m.mbs_height, m.ue_height, m.carrier_mhz, m.mbs_power_dbm, m.uav_power_dbm) == (
        120, 30, 2, 1500, 46, 30)
    assert m.outage_threshold == 0.05 and m.n_steps == 30 and m.grid.size == 121


def test_ue_snapshot_steps_plans_moving_ues_on_coarser_snapshots(tmp_path, capsys):
    """--ue-snapshot-steps R: the core's plan on UE snapshots every R steps, said in the JSON; 0 is refused."""
    layout = random_layout(5, 4, 60, Mission().area)
    doc = {"mbs": {"positions": layout.mbs_xy.tolist()},
           "ues": {"positions": layout.ue_xy.tolist(),
                   "velocities": (np.random.default_rng(5).normal(size=(60, 2)) * 6.0).tolist()}}
    path = _write(tmp_path, doc)
    scenario = scenario_from_dict(doc)
    plans = {(r, c): Planner(scenario.mission, scenario.layout).plan("pf", period_steps=r, cell_stride=c)
             for r, c in ((1, 1), (10, 1), (10, 3))}
    assert not np.array_equal(plans[1, 1].waypoints_xy, plans[10, 1].waypoints_xy), "choose UEs whose snapshots matter"
    assert not np.array_equal(plans[10, 1].waypoints_xy, plans[10, 3].waypoints_xy)
    for (r, c), args in (((1, 1), []), ((10, 1), ["--ue-snapshot-steps", "10"]),
                         ((10, 3), ["--ue-snapshot-steps", "10", "--ue-cell-stride", "3"])):
        assert main([path, "--json", *args]) == 0
        out = json.loads(capsys.readouterr().out)
        np.testing.assert_array_equal(out["waypoints"], plans[r, c].waypoints_xy)
        assert (out["ue_snapshot_steps"], out["ue_cell_stride"]) == (r, c)
    for option, bad in (("--ue-snapshot-steps", "0"), ("--ue-snapshot-steps", "1.5"), ("--ue-cell-stride", "-2")):
        with pytest.raises(SystemExit) as exit_info:
            main([path, option, bad])
        assert exit_info.value.code == 2
        assert f"{option}: must be an integer >= 1, got '{bad}'" in capsys.readouterr().err
