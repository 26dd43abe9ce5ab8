"""The study at scale: Dask engine, resumable results, paired layouts, confidence intervals, sweep files."""
from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from uav_cell_planner.cli.reproduce import main
from uav_cell_planner.core import ScenarioError, random_layout
from uav_cell_planner.core.layout import nested_layout
from uav_cell_planner.study import sweep as sweep_module
from uav_cell_planner.study.findings import check_findings
from uav_cell_planner.study.progress import Progress
from uav_cell_planner.study.report import summary_markdown
from uav_cell_planner.study.stats import mean_ci, t_quantile, welch_ci
from uav_cell_planner.study.store import KEY_FILE, RESULTS_FILE, ResultStore
from uav_cell_planner.study.sweep import SweepConfig, run_sweep

REPO = Path(__file__).resolve().parents[1]
SMALL = SweepConfig(mbs_counts=(4, 6), networks=2, t_max_s=240.0, t_step_s=80.0)


@pytest.fixture(scope="module")
def local_result():
    return run_sweep(SMALL, workers=1, progress=None)


# ---- paired layouts ------------------------------------------------------------------------------------------

def test_nested_layouts_share_ues_and_first_mbss_and_keep_the_old_4_mbs_layouts():
    four, five, six = (nested_layout(4007, m, 50) for m in (4, 5, 6))
    assert four == random_layout(4007, 4, 50)  # the earlier design's 4-MBS layouts, bit for bit
    assert np.array_equal(five.ue_xy, four.ue_xy) and np.array_equal(six.ue_xy, four.ue_xy)
    assert np.array_equal(five.mbs_xy[:4], four.mbs_xy) and np.array_equal(six.mbs_xy[:5], five.mbs_xy)
    assert not np.array_equal(six.mbs_xy[4], six.mbs_xy[5])
    three = nested_layout(4007, 3, 50)  # fewer than the base: the first MBSs, same UEs
    assert np.array_equal(three.mbs_xy, four.mbs_xy[:3]) and np.array_equal(three.ue_xy, four.ue_xy)
    config = SweepConfig(mbs_counts=(4, 5, 6))
    assert np.array_equal(config.layout(6, 3).mbs_xy[:4], config.layout(4, 3).mbs_xy)
    independent = SweepConfig(design="independent")
    assert independent.layout(5, 3) == random_layout(5003, 5, 100)


# ---- statistics ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("df, expected", [(1, 12.7062047), (4, 2.7764451), (19, 2.0930241), (999, 1.9623415)])
def test_t_quantile_matches_tables(df, expected):
    assert t_quantile(0.975, df) == pytest.approx(expected, abs=1e-6)
    assert t_quantile(0.025, df) == pytest.approx(-expected, abs=1e-6)


def test_mean_ci_is_the_t_interval_and_welch_reduces_to_it():
    x = np.array([1.0, 2.0, 4.0, 7.0])
    mean, half = mean_ci(x)
    assert mean == 3.5 and half == pytest.approx(3.1824463 * x.std(ddof=1) / 2, rel=1e-6)
    assert np.isnan(mean_ci(x[:1])[1])
    diff, w = welch_ci(x, x + 1.0)
    assert diff == -1.0 and w > half  # two noisy means: wider than one
    with pytest.raises(ValueError, match="got 1.5"):
        t_quantile(1.5, 3)


def test_summary_and_findings_carry_cis(local_result):
    cap_ci = local_result.ci95("capacity")
    assert cap_ci.shape == local_result.mean("capacity").shape and (cap_ci > 0).all()
    text = summary_markdown(local_result, check_findings(local_result), 1.0, "test")
    assert "95 %" in text and text.count(" ± ") >= 2 * 2 * 3 * 4  # every mean of both tables
    more = next(f for f in check_findings(local_result) if f.claim.startswith("more MBSs"))
    assert "4 -> 6 MBSs" in more.evidence and "[" in more.evidence and "paired" in more.evidence


# ---- engines -------------------------------------------------------------------------------------------------

def test_dask_local_cluster_gives_bit_identical_results(local_result, tmp_path, capsys):
    from uav_cell_planner.study.engine import DaskEngine

    with DaskEngine(workers=2) as engine:
        assert engine.workers == 2 and "127.0.0.1" in engine.describe()
        pids = engine._client.run(os.getpid)  # two worker processes, not this one
        assert len(set(pids.values())) == 2 and os.getpid() not in pids.values()
        assert all(address.startswith("tcp://127.0.0.1:") for address in pids)
        result = run_sweep(SMALL, progress=None, engine=engine)
        # The CLI on the same, existing, scheduler (as a dask-jobqueue cluster would be given).
        address = engine._cluster.scheduler_address
        argv = ["--mbs", "4", "6", "--networks", "2", "--t-max", "240", "--t-step", "80", "--no-figures"]
        assert main(["--out", str(tmp_path / "dask"), "--scheduler", address, *argv]) == 0
        assert f"Dask scheduler {address}" in capsys.readouterr().err
        assert engine._client.nthreads() == {a: 1 for a in pids}  # the CLI left the cluster running
    assert main(["--out", str(tmp_path / "pool"), "--workers", "1", *argv]) == 0
    assert _per_layout(tmp_path / "dask" / RESULTS_FILE) == _per_layout(tmp_path / "pool" / RESULTS_FILE)
    assert np.array_equal(result.capacity, local_result.capacity)
    assert np.array_equal(result.outage, local_result.outage)


def test_dask_engine_argument_errors():
    from uav_cell_planner.study.engine import DaskEngine, make_engine

    with pytest.raises(ScenarioError, match="not both"):
        DaskEngine(scheduler="tcp://127.0.0.1:1", workers=2)
    with pytest.raises(ScenarioError, match="got 0"):
        DaskEngine(workers=0)
    with pytest.raises(ScenarioError, match="'ray'"):
        make_engine("ray")


def test_a_plain_local_run_imports_no_dask(tmp_path):
    code = ("import sys; from uav_cell_planner.cli.reproduce import main; "
            f"main(['--out', {str(tmp_path)!r}, '--mbs', '4', '--networks', '1', '--t-max', '80', '--no-figures', "
            "'--workers', '1']); print(sorted(m for m in ('dask', 'distributed', 'tqdm') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                          env={**os.environ, "PYTHONPATH": str(REPO)})
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "[]"


# ---- resumable results ---------------------------------------------------------------------------------------

def _per_layout(path: Path) -> dict[tuple[str, ...], tuple[str, str]]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    table = {(r["n_mbs"], r["network"], r["duration_s"], r["method"]): (r["capacity"], r["outage"]) for r in rows}
    assert len(table) == len(rows)  # no (layout, T, method) twice
    return table


def test_killed_sweep_resumes_to_the_same_results_without_recomputing(tmp_path, monkeypatch, capsys):
    args = ["--mbs", "4", "--networks", "40", "--t-max", "240", "--workers", "1", "--no-figures"]
    rows_per_layout = 21 * 4  # T 80..240 step 8, 4 methods
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "uav_cell_planner.cli.reproduce", "--out", str(out), *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env={**os.environ, "PYTHONPATH": str(REPO)})
    results = out / RESULTS_FILE
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        if results.exists() and results.read_text().count("\n") > 3 * rows_per_layout:
            break
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    killed_rows = results.read_text().count("\n") - 1
    assert 3 * rows_per_layout <= killed_rows < 40 * rows_per_layout, "the sweep was not killed mid-way"
    done_before = killed_rows // rows_per_layout
    with open(results, "a") as f:
        f.write("4,39,4039,80,pf,0.1")  # and a torn last line, as a kill mid-write leaves

    calls = []
    original = sweep_module.sweep_layout
    monkeypatch.setattr(sweep_module, "sweep_layout", lambda c, m, j: calls.append((m, j)) or original(c, m, j))
    assert main(["--out", str(out), *args]) == 0
    assert f"resuming: {done_before}/40" in capsys.readouterr().err
    assert len(calls) == 40 - done_before  # done layouts are not recomputed
    monkeypatch.setattr(sweep_module, "sweep_layout", original)

    fresh = tmp_path / "fresh"
    assert main(["--out", str(fresh), *args]) == 0
    assert _per_layout(results) == _per_layout(fresh / RESULTS_FILE)  # bit-identical (repr floats)
    assert (out / "results.csv").read_text() == (fresh / "results.csv").read_text()
    # A rerun of a finished sweep computes nothing.
    calls.clear()
    monkeypatch.setattr(sweep_module, "sweep_layout", lambda c, m, j: calls.append((m, j)) or original(c, m, j))
    assert main(["--out", str(out), *args]) == 0 and calls == []


def test_store_drops_unfinished_layouts_and_refuses_another_sweep(tmp_path, local_result):
    with ResultStore(tmp_path, SMALL) as store:
        assert store.load() == {}
        store.append(4, 0, local_result.capacity[0, 0], local_result.outage[0, 0])
        with pytest.raises(ValueError, match=r"shape \(1, 4\) and \(1, 4\), expected \(3, 4\)"):
            store.append(4, 1, local_result.capacity[0, 1][:1], local_result.outage[0, 1][:1])
    with open(tmp_path / RESULTS_FILE, "a") as f:
        f.write("4,1,4001,80,pf,0.1,0.3\n4,1,4001,80,sum_rate,0.1,0.3\n")  # a layout cut short
    with ResultStore(tmp_path, SMALL) as store:
        done = store.load()
    assert list(done) == [(4, 0)] and np.array_equal(done[(4, 0)][0], local_result.capacity[0, 0])
    assert (tmp_path / RESULTS_FILE).read_text().count("\n") == 1 + 3 * 4  # the partial rows were dropped
    assert json.loads((tmp_path / KEY_FILE).read_text())["mbs_counts"] == [4, 6]
    with pytest.raises(ScenarioError, match=r"another sweep \(mbs_counts: \[4, 6\] in the file, \[4, 5\] now"):
        ResultStore(tmp_path, SweepConfig(mbs_counts=(4, 5), networks=2, t_max_s=240.0, t_step_s=80.0))
    (tmp_path / KEY_FILE).unlink()
    with pytest.raises(ScenarioError, match="without sweep.json"):
        ResultStore(tmp_path, SMALL)
    ResultStore(tmp_path, SMALL, fresh=True)  # discards
    assert not (tmp_path / RESULTS_FILE).exists()


def test_cli_refuses_to_mix_sweeps_in_one_out(tmp_path, capsys):
    base = ["--out", str(tmp_path), "--mbs", "4", "--networks", "1", "--t-max", "80", "--workers", "1", "--no-figures"]
    assert main(base) == 0
    with pytest.raises(SystemExit) as exc:
        main(base + ["--ues", "50"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "another sweep" in err and "n_ues: 100 in the file, 50 now" in err
    assert main(base[:5] + ["2"] + base[6:]) == 0  # more networks extend the same sweep
    assert "resuming: 1/2" in capsys.readouterr().err


# ---- progress ------------------------------------------------------------------------------------------------

def test_progress_lines_are_few_without_a_terminal_and_a_bar_with_one(capsys):
    lines: list[str] = []
    progress = Progress(1000, initial=100, sink=lines.append)
    for _ in range(900):
        progress.update("x")
    progress.close()
    assert lines[0] == "resuming: 100/1000 layouts already in the results file"
    assert 10 <= len(lines) <= 22 and lines[-1].startswith("layout 1000/1000 done (x); ")
    assert "layouts/s" in lines[-1] and "left" in lines[-1]
    bar = Progress(5, sink=lines.append, bar=True)
    for _ in range(5):
        bar.update()
    bar.close()
    err = capsys.readouterr().err
    assert "5/5" in err and "layout/s" in err  # tqdm: count and rate


# ---- sweep files ---------------------------------------------------------------------------------------------

def test_sweep_file_sets_the_dimensions_and_arguments_win(tmp_path):
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text("mbs: [4]\nues: [10, 20]\ngrid_step: 200\nnetworks: 3\nt_max: 160\nt_step: 80\n"
                     "methods: [pf, sum_rate]\ndesign: independent\nmission:\n  v_max: 30\n")
    out = tmp_path / "out"
    assert main(["--out", str(out), "--sweep", str(sweep), "--networks", "1", "--workers", "1", "--no-figures"]) == 0
    for sub in ("ues10_grid200m", "ues20_grid200m"):
        key = json.loads((out / sub / KEY_FILE).read_text())
        assert key["n_ues"] == int(sub[3:5]) and key["mission"]["grid_step"] == 200.0
        assert key["methods"] == ["pf", "sum_rate"] and key["design"] == "independent"
        assert key["mission"]["v_max"] == 30.0
        with open(out / sub / "results.csv") as f:
            rows = list(csv.DictReader(f))
        assert {r["networks"] for r in rows} == {"1"}  # the argument won over the file's 3
        assert len(rows) == 1 * len(key["durations_s"]) * 2


@pytest.mark.parametrize("text, needle", [
    ("mbs: [4]\ncolour: red\n", "unknown key(s) colour"),
    ("networks: many\n", "networks must be an int, got 'many'"),
    ("mission:\n  duration: 100\n", "mission.duration is swept"),
    ("methods: [pf, nope]\n", "methods must be distinct names"),
    ("- 1\n", "must be a mapping"),
])
def test_bad_sweep_files_exit_2_naming_the_value(tmp_path, capsys, text, needle):
    sweep = tmp_path / "bad.yaml"
    sweep.write_text(text)
    with pytest.raises(SystemExit) as exc:
        main(["--out", str(tmp_path / "o"), "--sweep", str(sweep)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and needle in err


def test_t_range_and_methods_are_swept_as_given():
    config = SweepConfig(t_start_s=160.0, t_max_s=240.0, t_step_s=40.0, methods=("p5", "pf"))
    assert config.durations().tolist() == [160.0, 200.0, 240.0]
    with pytest.raises(ScenarioError, match="smallest T 40 s is below the minimum feasible duration 80"):
        SweepConfig(t_start_s=40.0)
    with pytest.raises(ScenarioError, match="smallest T must be a positive multiple of delta 8 s, got 100 s"):
        SweepConfig(t_start_s=100.0)
    capacity, outage = sweep_module.sweep_layout(config, 4, 0)
    assert capacity.shape == (3, 2) and math.isfinite(float(outage.sum()))


def test_the_large_grid_example_sweep_file_is_valid():
    from uav_cell_planner.cli.reproduce import DEFAULTS, _configs
    from uav_cell_planner.study.sweep_file import load_sweep_file

    (sub, config), = _configs({**DEFAULTS, **load_sweep_file(REPO / "config" / "sweeps" / "large_grid.yaml")})
    assert sub == "" and config.mission.grid.nx * config.mission.grid.ny == 10_201 and config.n_ues == 1000
    assert config.durations()[0] == config.t_min_s and config.durations()[-1] == 600.0
