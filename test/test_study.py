"""The paper's study: sweep results, findings, files and the uav-cell-reproduce CLI (small and fast)."""
from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pytest

from uav_cell_planner.cli.reproduce import main
from uav_cell_planner.core import Planner, ScenarioError, random_layout
from uav_cell_planner.study.figures import FIGURE_FILES
from uav_cell_planner.study.findings import check_findings
from uav_cell_planner.study.plots import plot_paths, sir_map_db
from uav_cell_planner.study.report import RESULT_COLUMNS
from uav_cell_planner.study.sweep import METHODS, SweepConfig, run_sweep, sweep_layout

SMALL = SweepConfig(mbs_counts=(4, 5), networks=2, t_max_s=240.0, t_step_s=80.0)


@pytest.fixture(scope="module")
def small_result():
    return run_sweep(SMALL, workers=1, progress=None)


def test_durations_start_at_the_minimum_and_step_by_multiples_of_delta():
    assert SweepConfig().durations().tolist() == list(np.arange(80.0, 321.0, 8.0))
    assert SMALL.durations().tolist() == [80.0, 160.0, 240.0]


@pytest.mark.parametrize("kwargs, needle", [
    ({"networks": 0}, "networks"),
    ({"t_step_s": 12.0}, "multiple of delta"),
    ({"t_max_s": 40.0}, "minimum feasible duration 80"),
    ({"mbs_counts": (0,)}, "MBS counts"),
])
def test_bad_sweep_configs_are_rejected_naming_the_value(kwargs, needle):
    with pytest.raises(ScenarioError, match=needle):
        SweepConfig(**kwargs)


def test_layout_seeds_are_deterministic_and_distinct():
    independent = SweepConfig(design="independent")
    assert len({independent.seed(m, j) for m in (4, 5, 6) for j in range(20)}) == 60
    # Paired: one seed per layout index, shared by the MBS counts.
    assert {SweepConfig().seed(m, j) for m in (4, 5, 6) for j in range(20)} == set(range(4000, 4020))
    a, b = sweep_layout(SMALL, 4, 1), sweep_layout(SMALL, 4, 1)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_results_have_every_cell_in_valid_ranges(small_result):
    r = small_result
    assert r.methods == tuple(METHODS) and "pf_bezier" in r.methods
    assert r.capacity.shape == (2, 2, 3, 4) == r.outage.shape
    assert np.isfinite(r.capacity).all() and (r.capacity > 0).all()
    assert ((r.outage >= 0) & (r.outage <= 1)).all()
    # At the minimum duration every method flies the same straight diagonal.
    assert np.allclose(r.capacity[:, :, 0, :], r.capacity[:, :, 0, :1], rtol=1e-12)


def test_sum_rate_maximises_capacity_on_every_layout(small_result):
    # Capacity is the sum-rate objective / (K (N+1)), so the sum-rate DP optimum bounds every raw path.
    sr = small_result.methods.index("sum_rate")
    assert (small_result.capacity[..., sr] >= small_result.capacity[..., :3].max(axis=-1) - 1e-12).all()


def test_parallel_sweep_equals_serial(small_result):
    parallel = run_sweep(SMALL, workers=2, progress=None)
    assert np.array_equal(parallel.capacity, small_result.capacity)
    assert np.array_equal(parallel.outage, small_result.outage)


def test_findings_are_reported_with_evidence(small_result):
    findings = check_findings(small_result)
    assert len(findings) == 5
    assert findings[0].holds  # sum-rate has the highest capacity: an identity, must hold on any sweep
    assert all(f.evidence for f in findings)


def test_sir_map_is_highest_next_to_an_mbs():
    planner = Planner(SMALL.mission, random_layout(3, 4, 10, SMALL.mission.area))
    xs, ys, sir = sir_map_db(planner, points=101)
    assert sir.shape == (101, 101)
    iy, ix = np.unravel_index(np.argmax(sir), sir.shape)
    nearest = np.hypot(*(planner.layout.mbs_xy - [xs[ix], ys[iy]]).T).min()
    assert nearest < 30.0  # m: the best link is strongest right under a base station


def test_plot_paths_writes_a_png(tmp_path):
    planner = Planner(SMALL.mission, random_layout(3, 4, 10, SMALL.mission.area))
    path = tmp_path / "sub" / "paths.png"
    plot_paths(planner, {"pf": planner.plan("pf").waypoints_xy}, path, title="t")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_writes_results_summary_and_six_pngs(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--out", str(out), "--networks", "2", "--workers", "1", "--t-step", "80"]) == 0
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == RESULT_COLUMNS
    assert len(rows) == 3 * 4 * 4  # MBS counts x T (80, 160, 240, 320) x methods
    assert {r["method"] for r in rows} == set(METHODS)
    assert all(0 < float(r["capacity_mean"]) and 0 <= float(r["outage_mean"]) <= 1 for r in rows)
    summary = (out / "summary.md").read_text()
    assert "PF + Bezier" in summary and "findings" in summary
    for name in FIGURE_FILES:
        assert (out / name).stat().st_size > 10_000, name
    assert "layout 6/6 done" in capsys.readouterr().err  # progress on stderr


@pytest.mark.parametrize("argv, needle", [
    (["--networks", "0"], "networks"),
    (["--workers", "0"], "workers"),
    (["--t-step", "5"], "multiple of delta"),
    (["--networks", "x"], "invalid int value"),
    ([], "--out"),
])
def test_cli_bad_arguments_exit_2_with_one_line(tmp_path, capsys, argv, needle):
    if argv:
        argv = ["--out", str(tmp_path / "o")] + argv
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and needle in err


def test_cli_out_that_is_a_file_is_a_user_error_without_traceback(tmp_path):
    target = tmp_path / "file"
    target.write_text("x")
    done = subprocess.run([sys.executable, "-m", "uav_cell_planner.cli.reproduce", "--out", str(target)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "not a directory" in done.stderr and "Traceback" not in done.stderr


def test_findings_report_what_does_not_hold(small_result):
    r = small_result
    pf, sr, bez = r.methods.index("pf"), r.methods.index("sum_rate"), r.methods.index("pf_bezier")
    outage, capacity = r.outage.copy(), r.capacity.copy()
    outage[..., pf] = outage[..., sr] + 0.01  # PF now worse than sum-rate everywhere
    capacity[..., bez] *= 0.8  # smoothing now costs 20 % of capacity
    capacity[:, :, -1, :] = capacity[:, :, 0, :] * 0.5  # capacity falls at the largest T
    broken = type(r)(r.config, r.durations_s, r.methods, capacity, outage)
    holds = {f.claim: f.holds for f in check_findings(broken)}
    assert not holds["PF gives the lowest outage"]
    assert not holds["Bezier-smoothed PF is close to raw PF"]
    assert not holds["capacity rises with T and saturates"]


def test_progress_on_a_terminal_that_reports_zero_columns_prints_plain_lines():
    """Issue 20 defect 10: on a terminal that reports 0 columns (a fresh pty, some CI consoles) the
    tqdm bar printed nothing at all. Now the bar needs a width to draw in; without one the plain lines
    are printed, as without a terminal."""
    import os
    import pty

    code = ("from uav_cell_planner.study.progress import Progress\n"
            "from uav_cell_planner.study.sweep import stderr_progress\n"
            "p = Progress(5, sink=stderr_progress, bar=True)\n"
            "for i in range(5):\n"
            "    p.update(f'#{i}')\n"
            "p.close()\n")
    master, slave = pty.openpty()  # a new pty: 0 rows, 0 columns
    assert os.get_terminal_size(slave).columns == 0
    proc = subprocess.Popen([sys.executable, "-c", code], stdin=slave, stdout=slave, stderr=slave)
    os.close(slave)
    out = b""
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # EIO once the child closed its side
            break
        if not data:
            break
        out += data
    os.close(master)
    assert proc.wait(30) == 0, out
    assert b"layout 5/5 done (#4)" in out, out
