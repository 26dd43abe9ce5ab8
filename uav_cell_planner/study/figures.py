"""The six panels of the paper's two figures, as PNG files.

Figure 1: (a) PF, sum-rate and 5pSE paths over the SIR heat map of one layout
at T = 240 s, (b) per-UE capacity against T, (c) outage against T.
Figure 2: the same three for PF against Bezier-smoothed PF.
The example layout is the first layout (network 0) of the 4-MBS family (or of the
first MBS count swept): seed ``seed_offset + 4000`` in both designs
(the paired design's 4-MBS layouts are the independent design's).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core import Planner
from .plots import plot_metric, plot_paths
from .sweep import SweepConfig, SweepResult

#: Duration of the example paths, s (the paper's figure).
EXAMPLE_DURATION_S = 240.0
#: Samples per decision step of the drawn Bezier curve.
BEZIER_SAMPLES_PER_STEP = 10

#: Output file names of the six panels, in the paper's order.
FIGURE_FILES = (
    "fig1a_paths.png",
    "fig1b_capacity.png",
    "fig1c_outage.png",
    "fig2a_pf_bezier_paths.png",
    "fig2b_pf_bezier_capacity.png",
    "fig2c_pf_bezier_outage.png",
)


def example_planner(config: SweepConfig) -> tuple[Planner, int, int]:
    """The planner of the example layout: ``(planner, n_mbs, seed)``."""
    n_mbs = 4 if 4 in config.mbs_counts else config.mbs_counts[0]
    return Planner(config.mission, config.layout(n_mbs, 0)), n_mbs, config.seed(n_mbs, 0)


def write_figures(result: SweepResult, out_dir: str | Path) -> list[Path]:
    """Write the six panels into ``out_dir``; returns their paths in :data:`FIGURE_FILES` order."""
    out = Path(out_dir)
    config = result.config
    planner, n_mbs, seed = example_planner(config)
    duration = EXAMPLE_DURATION_S if EXAMPLE_DURATION_S >= config.t_min_s else float(result.durations_s[-1])
    timed = config.mission.replace(duration=duration)
    plans = {name: planner.plan(name, smoothing="none", mission=timed) for name in ("pf", "sum_rate", "p5")}
    where = f"{n_mbs} MBSs, {config.n_ues} UEs, seed {seed}, T = {duration:g} s"
    paths = [out / name for name in FIGURE_FILES]
    plot_paths(planner, {"PF": plans["pf"].waypoints_xy, "sum-rate": plans["sum_rate"].waypoints_xy,
                         "5pSE": plans["p5"].waypoints_xy}, paths[0], f"DP paths, {where}")
    plot_metric(result, "capacity", ("pf", "sum_rate", "p5"), paths[1], "Per-UE capacity (raw DP paths)")
    plot_metric(result, "outage", ("pf", "sum_rate", "p5"), paths[2], "Outage probability (raw DP paths)")
    smooth = planner.plan("pf", smoothing="bezier", mission=timed)
    dense_t = np.linspace(0.0, duration, BEZIER_SAMPLES_PER_STEP * timed.n_steps + 1)
    plot_paths(planner, {"PF (DP)": smooth.waypoints_xy, "PF + Bezier": smooth.trajectory(dense_t).xy_m},
               paths[3], f"PF and smoothed PF, {where}")
    plot_metric(result, "capacity", ("pf", "pf_bezier"), paths[4], "Per-UE capacity, PF vs smoothed PF")
    plot_metric(result, "outage", ("pf", "pf_bezier"), paths[5], "Outage probability, PF vs smoothed PF")
    return paths
