"""The networkx baseline of benchmarks/bench_plan.py finds the DP's optimum (so the benchmark compares equals)."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from nx_baseline import build_graph, longest_path_cells  # noqa: E402

from uav_cell_planner.core import ALL_ACTIONS  # noqa: E402
from uav_cell_planner.core import dp  # noqa: E402


@pytest.mark.parametrize("actions", [ALL_ACTIONS, ALL_ACTIONS[:5]], ids=["9 actions", "axis moves only"])
@pytest.mark.parametrize("seed", range(4))
def test_longest_path_value_equals_dp_optimum(actions, seed):
    rng = np.random.default_rng(seed)
    ny, nx = rng.integers(2, 6, size=2)
    reward = rng.normal(-3.0, 2.0, size=(ny, nx))  # negative rewards too, as PF has
    start, goal = (0, 0), (int(nx) - 1, int(ny) - 1)
    n_steps = (nx - 1 + ny - 1) + int(rng.integers(0, 4))  # feasible for both action sets
    solution = dp.solve(np.broadcast_to(reward, (n_steps + 1,) + reward.shape), start, goal, actions)
    cells = longest_path_cells(build_graph(reward, n_steps, start, goal, actions))
    assert len(cells) == n_steps + 1 and tuple(cells[0]) == start and tuple(cells[-1]) == goal
    assert set(map(tuple, np.diff(cells, axis=0).tolist())) <= set(actions)
    value = reward[cells[:, 1], cells[:, 0]].sum()
    assert value == pytest.approx(solution.optimal_value, rel=1e-12, abs=1e-12)


def test_bench_mcap_finds_its_recorder_script_and_measures_a_sigkill(tmp_path):
    """Issue 10 item 21: bench_mcap.py looked for mcap_record_forever.py in benchmarks/ (it is in test/)."""
    import bench_mcap

    assert bench_mcap.RECORD_FOREVER.is_file()
    [gap] = bench_mcap.sigkill_loss(tmp_path, runs=1)
    assert 0.0 <= gap < 1.0
